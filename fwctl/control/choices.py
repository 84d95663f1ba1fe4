"""The names of the NMPC's options that the command line lists, defined once here.

This module imports nothing, so that ``--help`` and tab completion can list them without loading
NumPy or CasADi; :mod:`fwctl.control.config` checks its values against them.
"""

from __future__ import annotations

U_REFS = ("reference", "trim")
"""The NMPC's input reference (``u_ref``): the plan's nominal inputs, or level trim at every node."""

DEFAULT_U_REF = "reference"
