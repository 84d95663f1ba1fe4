"""The ways a real log is paired with a plan, defined once here.

This module imports nothing, so that ``fwctl score --help`` can list them without loading the
log readers (NumPy, mcap); :mod:`fwctl.io.log_flight` and :mod:`fwctl.io.score_inputs` use them.
"""

from __future__ import annotations

ALIGN_TIME = "time"
ALIGN_NEAREST = "nearest-path-point"
ALIGN_SETPOINTS = "log-setpoints"
ALIGNMENTS = (ALIGN_TIME, ALIGN_NEAREST)
"""Ways of pairing a real log with a plan: by time since the start of fixed-wing flight, or each
sample with the nearest plan point. (Without a plan the label ``alignment`` is
:data:`ALIGN_SETPOINTS`.)"""
