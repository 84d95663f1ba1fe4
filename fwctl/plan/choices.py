"""The names of the planner's shapes and of the reference sampling strategies, defined once here.

This module imports nothing, so that the command line's ``--help`` and tab completion can list
them without loading NumPy or SciPy; :mod:`fwctl.plan.shapes` and :mod:`fwctl.plan.sampling`
(and through it :mod:`fwctl.control.sampling`) use them.
"""

from __future__ import annotations

SHAPES = ("circle", "ellipse", "figure8", "spiral", "racetrack", "lawnmower")
"""Every pattern :func:`fwctl.plan.shapes.shape_path` can make."""

SAMPLINGS = ("time", "wind-aware", "wind-triangle")
"""Every sampling strategy, in the order the command line lists them."""

PROGRESS_MODES = ("integrate", "project")
"""How the reference advances along the path: by integrating the progress speed, or by projecting
the aircraft onto the path."""
