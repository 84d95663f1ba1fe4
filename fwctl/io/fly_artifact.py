"""The artifact of a flown flight (``fwctl fly``): a flight artifact of kind ``"fly"``.

It holds the topics of a ``fwctl sim`` flight where they mean the same (:mod:`fwctl.io.flight_artifact`:
STATE from the vehicle's telemetry, REFERENCE, COMMAND, SOLVER, WIND, the Foxglove 3D topics), so
``fwctl score`` reads it like a simulated one, plus one REALTIME row per control period (the
deadline accounting, :data:`fwctl.io.topics.REALTIME_FIELDS`). What a vehicle does not report is
NaN: the surface deflections (PX4's rate loop computes them) and the true wind (only the vehicle's
estimate is known).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from fwctl.io import topics
from fwctl.io.flight_artifact import FlightRecorder, FlightRun

FLY_KIND = "fly"


class FlyRecorder(FlightRecorder):
    """:class:`FlightRecorder` of kind ``"fly"`` with :meth:`record_realtime`."""

    def __init__(self, path: str | Path, run: FlightRun, plan_table: Mapping[str, np.ndarray], **kwargs):
        super().__init__(path, run, plan_table, kind=FLY_KIND, **kwargs)

    def record_realtime(self, t: float, row: Mapping[str, float]) -> None:
        """One REALTIME row at flight time ``t`` (s): every field of ``REALTIME_FIELDS``."""
        self.w.write_row(topics.REALTIME, topics.REALTIME_SCHEMA, topics.REALTIME_FIELDS,
                         tuple(float(row[f]) for f in topics.REALTIME_FIELDS), t)
