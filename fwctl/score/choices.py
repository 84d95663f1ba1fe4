"""The output formats of ``fwctl score`` and its threshold options, defined once here.

This module imports nothing, so that ``fwctl score --help`` can show them without loading the
metrics (NumPy); :mod:`fwctl.score.table` uses them.
"""

from __future__ import annotations

from typing import NamedTuple

FORMATS = ("text", "json", "csv", "markdown")
"""The formats of the score table on stdout."""


class ThresholdOption(NamedTuple):
    """A ``fwctl score`` command-line threshold: the metric it bounds from above and its unit."""

    metric: str
    unit: str
    help: str


THRESHOLD_OPTIONS: dict[str, ThresholdOption] = {
    "max-airspeed-error": ThresholdOption("airspeed_error_mean_m_s", "m/s",
                                          "fail if the mean |V_a - V_a,ref| exceeds this (m/s)"),
    "max-alpha-deg": ThresholdOption("alpha_max_deg", "deg",
                                     "fail if the maximum angle of attack exceeds this (deg)"),
    "max-position-rmse": ThresholdOption("position_rmse_m", "m",
                                         "fail if the 3D position RMSE exceeds this (m)"),
    "max-cross-track": ThresholdOption("cross_track_max_m", "m",
                                       "fail if the maximum cross-track error exceeds this (m)"),
    "max-solver-p99-ms": ThresholdOption("solver_time_p99_ms", "ms",
                                         "fail if the 99th percentile solve time exceeds this (ms)"),
    "max-beta-deg": ThresholdOption("beta_max_abs_deg", "deg",
                                    "fail if the maximum |sideslip| exceeds this (deg)"),
}
"""CLI option name (without ``--``) -> the metric it bounds. ``fwctl score`` exits 3 on a failure."""
