"""One flown trajectory on a common time base: the :class:`Flight` every scoring metric and plot
reads, and the pure resampling it is built with.

All arrays share the time base ``t_s`` (seconds); unknown values are NaN. Frames and units
(docs/conventions.md): positions and velocities NED (m, m/s), quaternions body(FRD)-to-NED
stored w-first, angles in rad, wind NED "towards" (the velocity of the air mass), inputs
``delta_t`` in [0, 1] and surfaces in rad.

Solver statistics keep their own time base ``solver_t_s`` (one row per NMPC solve): resampling
solve times onto the state clock would duplicate or drop solves and bias the percentiles.

Resampling rules used by the loaders (:mod:`fwctl.io.flight_reader` for sim MCAPs,
:mod:`fwctl.io.log_flight` for real logs): continuous signals (states, reference, wind) are
linearly interpolated, quaternions are interpolated component-wise after sign alignment and
renormalised (:func:`fwctl.model.rotation.quat_interp`; fine for the dense sampling of a sim or
log), held signals (actuator inputs) use the
previous sample (zero-order hold). Outside a signal's own time span the value is NaN.

Nothing here reads or writes files.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fwctl.errors import ConfigError

DEFAULT_INPUT_LOWER = np.array([0.0, np.nan, np.nan, np.nan])
DEFAULT_INPUT_UPPER = np.array([1.0, np.nan, np.nan, np.nan])
"""Input limits when a file does not say: throttle [0, 1] (project convention), surfaces
unknown (their saturation time is then not scored)."""


def label_text(value: Any) -> str:
    """A label value as text (:attr:`Flight.labels`): integral numbers without ``.0``, booleans
    ``true``/``false``, anything else as ``str``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        return str(int(value))
    return str(value)


@dataclass
class Flight:
    """A flown trajectory and its reference, sampled on ``t_s`` (n,).

    Required arrays: ``t_s`` (n,) s; ``position_ned`` (n, 3) m; ``velocity_ned`` (n, 3) m/s;
    ``q_wxyz`` (n, 4) body(FRD)-to-NED, w first; ``airspeed_m_s`` (n,); ``alpha_rad`` and
    ``beta_rad`` (n,); ``inputs`` (n, 4) in the order of :data:`fwctl.model.layout.INPUT` with limits
    ``input_lower`` / ``input_upper`` (4,) (NaN = unknown limit).

    Optional (``None`` when unknown, which removes the metrics that need them):
    ``ref_position_ned`` (n, 3), ``ref_q_wxyz`` (n, 4), ``ref_airspeed_m_s`` (n,),
    ``ref_s_m`` (n,) the reference's arc length on the same scale as ``path_s`` (when absent the
    reference point is projected onto the path), ``wind_ned`` (n, 3) m/s towards; ``path_points`` (m, 3) a dense sample of the reference
    path in NED with arc length ``path_s`` (m,) m (used for cross-track error, independent of
    the time law); body rates FRD (n, 3) rad/s: ``omega_rad_s`` flown, ``ref_omega_rad_s`` the
    reference's, ``omega_sp_rad_s`` the controller's setpoint; solver statistics per solve on
    ``solver_t_s`` (k,): ``solve_time_s``, ``sqp_iterations``, ``qp_iterations``, ``fallback`` (non-zero = the solve fell back);
    ``alpha_stall_rad``.

    ``labels`` carries sweep parameters as text (e.g. ``wind_m_s``, ``sampling``,
    ``wind_dir_deg``, ``seed``) and provenance such as ``alignment``.
    """

    t_s: np.ndarray
    position_ned: np.ndarray
    velocity_ned: np.ndarray
    q_wxyz: np.ndarray
    airspeed_m_s: np.ndarray
    alpha_rad: np.ndarray
    beta_rad: np.ndarray
    inputs: np.ndarray
    input_lower: np.ndarray = field(default_factory=lambda: DEFAULT_INPUT_LOWER.copy())
    input_upper: np.ndarray = field(default_factory=lambda: DEFAULT_INPUT_UPPER.copy())
    ref_position_ned: np.ndarray | None = None
    ref_q_wxyz: np.ndarray | None = None
    ref_airspeed_m_s: np.ndarray | None = None
    ref_s_m: np.ndarray | None = None
    wind_ned: np.ndarray | None = None
    omega_rad_s: np.ndarray | None = None
    ref_omega_rad_s: np.ndarray | None = None
    omega_sp_rad_s: np.ndarray | None = None
    solver_t_s: np.ndarray | None = None
    solve_time_s: np.ndarray | None = None
    sqp_iterations: np.ndarray | None = None
    qp_iterations: np.ndarray | None = None
    fallback: np.ndarray | None = None
    path_points: np.ndarray | None = None
    path_s: np.ndarray | None = None
    alpha_stall_rad: float | None = None
    name: str = "flight"
    labels: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.t_s = np.asarray(self.t_s, dtype=float).reshape(-1)
        n = self.t_s.size
        if n == 0:
            raise ConfigError(f"flight {self.name!r} has no samples")
        if np.any(np.diff(self.t_s) < 0):
            raise ConfigError(f"flight {self.name!r}: t_s is not monotonically increasing")
        shapes = {
            "position_ned": (n, 3), "velocity_ned": (n, 3), "q_wxyz": (n, 4),
            "airspeed_m_s": (n,), "alpha_rad": (n,), "beta_rad": (n,), "inputs": (n, 4),
        }
        for key, shape in shapes.items():
            setattr(self, key, _checked(self.name, key, getattr(self, key), shape))
        self.input_lower = _checked(self.name, "input_lower", self.input_lower, (4,))
        self.input_upper = _checked(self.name, "input_upper", self.input_upper, (4,))
        optional = {
            "ref_position_ned": (n, 3), "ref_q_wxyz": (n, 4), "ref_airspeed_m_s": (n,),
            "ref_s_m": (n,), "wind_ned": (n, 3),
            "omega_rad_s": (n, 3), "ref_omega_rad_s": (n, 3), "omega_sp_rad_s": (n, 3),
        }
        for key, shape in optional.items():
            value = getattr(self, key)
            if value is not None:
                setattr(self, key, _checked(self.name, key, value, shape))
        if self.solver_t_s is not None:
            self.solver_t_s = np.asarray(self.solver_t_s, dtype=float).reshape(-1)
            k = self.solver_t_s.size
            for key in ("solve_time_s", "sqp_iterations", "qp_iterations", "fallback"):
                value = getattr(self, key)
                if value is not None:
                    setattr(self, key, _checked(self.name, key, value, (k,)))
        elif any(getattr(self, key) is not None
                 for key in ("solve_time_s", "sqp_iterations", "qp_iterations", "fallback")):
            raise ConfigError(f"flight {self.name!r}: solver statistics given without solver_t_s")
        if self.path_points is not None:
            pts = np.asarray(self.path_points, dtype=float)
            if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
                raise ConfigError(f"flight {self.name!r}: path_points must be (m>=2, 3), got {pts.shape}")
            self.path_points = pts
            if self.path_s is None:
                self.path_s = arc_length(pts)
            self.path_s = _checked(self.name, "path_s", self.path_s, (pts.shape[0],))
        elif self.path_s is not None:
            raise ConfigError(f"flight {self.name!r}: path_s given without path_points")
        self.labels = {str(k): str(v) for k, v in self.labels.items()}

    @property
    def n(self) -> int:
        """Number of samples on the common time base."""
        return self.t_s.size

    @property
    def has_reference(self) -> bool:
        return self.ref_position_ned is not None

    def window_bounds(self, t_from: float | None = None, t_to: float | None = None,
                      skip_s: float = 0.0) -> tuple[float, float]:
        """(start, end) = (max(t_from, t_0) + skip_s, t_to or t_end), s on the flight time base."""
        t = self.t_s
        start = (t[0] if t_from is None else max(float(t_from), t[0])) + float(skip_s)
        return float(start), float(t[-1] if t_to is None else t_to)

    def window_mask(self, t_from: float | None = None, t_to: float | None = None,
                    skip_s: float = 0.0) -> np.ndarray:
        """Samples inside :meth:`window_bounds`; ConfigError when fewer than two."""
        t = self.t_s
        start, end = self.window_bounds(t_from, t_to, skip_s)
        sel = (t >= start - 1e-12) & (t <= end + 1e-12)
        if sel.sum() < 2:
            raise ConfigError(f"flight {self.name!r}: scoring window [{start:.3f}, {end:.3f}] s "
                              f"holds fewer than 2 samples (flight spans {t[0]:.3f}..{t[-1]:.3f} s)")
        return sel

    def solver_mask(self, t_from: float | None = None, t_to: float | None = None, skip_s: float = 0.0) -> np.ndarray:
        """Solves (on ``solver_t_s``) inside :meth:`window_bounds`."""
        start, end = self.window_bounds(t_from, t_to, skip_s)
        return (self.solver_t_s >= start - 1e-12) & (self.solver_t_s <= end + 1e-12)

    def window(self, t_from: float | None = None, t_to: float | None = None, skip_s: float = 0.0) -> Flight:
        """The flight cut to :meth:`window_mask` (solver statistics to the same time span; the
        reference path stays whole)."""
        sel = self.window_mask(t_from, t_to, skip_s)
        if sel.all():
            return self
        cut = {k: getattr(self, k)[sel] for k in _SAMPLE_FIELDS if getattr(self, k) is not None}
        if self.solver_t_s is not None:
            ssel = self.solver_mask(t_from, t_to, skip_s)
            cut.update({k: getattr(self, k)[ssel] for k in _SOLVER_FIELDS if getattr(self, k) is not None})
        return dataclasses.replace(self, **cut)


_SAMPLE_FIELDS = ("t_s", "position_ned", "velocity_ned", "q_wxyz", "airspeed_m_s", "alpha_rad", "beta_rad",
                  "inputs", "ref_position_ned", "ref_q_wxyz", "ref_airspeed_m_s", "ref_s_m", "wind_ned",
                  "omega_rad_s", "ref_omega_rad_s", "omega_sp_rad_s")
_SOLVER_FIELDS = ("solver_t_s", "solve_time_s", "sqp_iterations", "qp_iterations", "fallback")


def _checked(name: str, key: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ConfigError(f"flight {name!r}: {key} must have shape {shape}, got {arr.shape}")
    return arr


def arc_length(points: np.ndarray) -> np.ndarray:
    """Cumulative chord length (m) along a polyline of NED points (m, 3), starting at 0."""
    pts = np.asarray(points, dtype=float)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


# --- resampling ---------------------------------------------------------------------------------

def interp_linear(t_src: np.ndarray, values: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``values`` (k,) or (k, c) from ``t_src`` onto ``t_dst``.

    NaN outside ``[t_src[0], t_src[-1]]``; non-finite source samples are dropped per column.
    """
    t_src = np.asarray(t_src, dtype=float)
    vals = np.asarray(values, dtype=float)
    t_dst = np.asarray(t_dst, dtype=float)
    squeeze = vals.ndim == 1
    vals2 = vals.reshape(vals.shape[0], -1)
    out = np.full((t_dst.size, vals2.shape[1]), np.nan)
    for c in range(vals2.shape[1]):
        ok = np.isfinite(vals2[:, c]) & np.isfinite(t_src)
        if ok.sum() == 0:
            continue
        ts, vs = t_src[ok], vals2[ok, c]
        if ts.size == 1:
            out[t_dst == ts[0], c] = vs[0]
            continue
        col = np.interp(t_dst, ts, vs)
        col[(t_dst < ts[0]) | (t_dst > ts[-1])] = np.nan
        out[:, c] = col
    return out[:, 0] if squeeze else out


def interp_hold(t_src: np.ndarray, values: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Zero-order hold (previous sample) of ``values`` onto ``t_dst``; NaN before the first
    sample and after the last one."""
    t_src = np.asarray(t_src, dtype=float)
    vals = np.asarray(values, dtype=float)
    t_dst = np.asarray(t_dst, dtype=float)
    idx = np.searchsorted(t_src, t_dst, side="right") - 1
    valid = (idx >= 0) & (t_dst <= t_src[-1]) if t_src.size else np.zeros(t_dst.shape, bool)
    out = vals[np.clip(idx, 0, max(t_src.size - 1, 0))].astype(float)
    out[~valid] = np.nan
    return out
