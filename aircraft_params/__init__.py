"""The aircraft files shipped with fwctl (``*.toml``).

This folder stays at the top of the repository and is installed as the package
``fwctl.aircraft_params`` (see ``pyproject.toml``), so that :mod:`fwctl.aircraft` finds the
files with :mod:`importlib.resources` in a wheel as in an editable checkout. It holds no code.
"""
