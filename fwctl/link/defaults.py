"""Defaults of ``fwctl fly`` that its help shows, defined once here.

This module imports nothing, so that ``fwctl fly --help`` can show them without loading the
controller and the link (NumPy, SciPy, CasADi, pymavlink); :class:`fwctl.link.fly.FlyConfig`
uses them.
"""

from __future__ import annotations

LATENCY_COMPENSATION = True
"""Predict the vehicle's state over the link's dead time (:mod:`fwctl.link.fly`)."""
