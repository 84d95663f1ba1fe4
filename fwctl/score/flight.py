"""One flown trajectory on a common time base, built from a sim MCAP or a real flight log.

:class:`Flight` is what every scoring metric and plot reads. All arrays share the time base
``t_s`` (seconds); unknown values are NaN. Frames and units (DESIGN.md section 2): positions and
velocities NED (m, m/s), quaternions body(FRD)-to-NED stored w-first, angles in rad, wind NED
"towards" (the velocity of the air mass), inputs ``delta_t`` in [0, 1] and surfaces in rad.

Solver statistics keep their own time base ``solver_t_s`` (one row per NMPC solve): resampling
solve times onto the state clock would duplicate or drop solves and bias the percentiles.

Resampling rules used by the loaders: continuous signals (states, reference, wind) are linearly
interpolated, quaternions are interpolated component-wise after sign alignment and renormalised
(fine for the dense sampling of a sim or log), held signals (actuator inputs) use the previous
sample (zero-order hold). Outside a signal's own time span the value is NaN.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fwctl.errors import ArtifactError, ConfigError, LogError
from fwctl.io import topics
from fwctl.model.airdata import air_data_from_kinematics
from fwctl.model.geodesy import geodetic_to_ned
from fwctl.model.layout import INPUT
from fwctl.model.rotation import quat_interp, quat_to_R

_INPUT_FIELDS = dict(zip(INPUT.element_names, topics.INPUT_FIELDS, strict=True))
_POS_FIELDS = ("north_m", "east_m", "down_m")
_VEL_FIELDS = ("vn_m_s", "ve_m_s", "vd_m_s")
_Q_FIELDS = ("qw", "qx", "qy", "qz")
_WIND_FIELDS = ("wn_m_s", "we_m_s", "wd_m_s")

DEFAULT_INPUT_LOWER = np.array([0.0, np.nan, np.nan, np.nan])
DEFAULT_INPUT_UPPER = np.array([1.0, np.nan, np.nan, np.nan])
"""Input limits when a file does not say: throttle [0, 1] (project convention), surfaces
unknown (their saturation time is then not scored)."""

ALIGN_TIME = "time"
ALIGN_NEAREST = "nearest-path-point"
ALIGN_SETPOINTS = "log-setpoints"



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
    the time law); solver statistics per solve on ``solver_t_s`` (k,): ``solve_time_s``,
    ``sqp_iterations``, ``qp_iterations``, ``fallback`` (non-zero = the solve fell back);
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

    @property
    def has_solver_stats(self) -> bool:
        return self.solve_time_s is not None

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
                  "inputs", "ref_position_ned", "ref_q_wxyz", "ref_airspeed_m_s", "ref_s_m", "wind_ned")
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


# --- sim MCAP artifacts -------------------------------------------------------------------------

def _stack(table: Mapping[str, np.ndarray], names: Sequence[str], n: int) -> np.ndarray:
    cols = [np.asarray(table[f], float) if f in table else np.full(n, np.nan) for f in names]
    return np.column_stack(cols) if cols else np.empty((n, 0))


def _run_metadata(artifact: Any) -> dict[str, str]:
    meta = getattr(artifact, "metadata", None) or {}
    run = meta.get(topics.METADATA_RUN, {})
    return dict(run)


def _json_field(run: Mapping[str, str], key: str, where: str | None) -> Any:
    try:
        return json.loads(run[key])
    except (TypeError, ValueError) as exc:
        raise ArtifactError(f"metadata {topics.METADATA_RUN}.{key} is not valid JSON ({exc})",
                            path=where) from exc


def _limits(run: Mapping[str, str], key: str, default: np.ndarray, where: str | None) -> np.ndarray:
    if key not in run:
        return default.copy()
    value = _json_field(run, key, where)
    arr = np.array([np.nan if v is None else v for v in value], dtype=float) \
        if isinstance(value, list) else None
    if arr is None or arr.shape != (4,):
        raise ArtifactError(f"metadata {topics.METADATA_RUN}.{key} must be a JSON list of 4 numbers",
                            path=where)
    return arr


def _path_from_poses(messages: list[tuple[float, dict]], where: str | None) -> np.ndarray | None:
    if not messages:
        return None
    _, msg = messages[-1]
    try:
        pts = np.array([[p["position"]["x"], p["position"]["y"], p["position"]["z"]]
                        for p in msg["poses"]], dtype=float)
    except (KeyError, TypeError) as exc:
        raise ArtifactError(f"{topics.REFERENCE_PATH} message lacks poses/position ({exc})",
                            path=where) from exc
    return pts if pts.shape[0] >= 2 else None


def _path_from_reference_rows(table: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
    pts = _stack(table, _POS_FIELDS, len(table["t_s"]))
    ok = np.all(np.isfinite(pts), axis=1)
    if "s_m" in table:
        s = np.asarray(table["s_m"], float)
        ok &= np.isfinite(s)
        order = np.argsort(s[ok], kind="stable")
        pts, s = pts[ok][order], s[ok][order]
        keep = np.concatenate([[True], np.diff(s) > 0])
        pts, s = pts[keep], s[keep]
    else:
        pts = pts[ok]
        s = arc_length(pts)
    if pts.shape[0] < 2:
        return None
    return pts, s


def flight_from_artifact(artifact: Any, *, name: str | None = None) -> Flight:
    """Build a :class:`Flight` from a sim MCAP artifact (see :mod:`fwctl.io.topics`).

    Reads STATE (the time base; required), REFERENCE, INPUT, WIND (truth columns) and SOLVER.
    The dense reference path comes from PLAN_REFERENCE rows if present, else from the last
    REFERENCE_PATH message, else from the REFERENCE rows themselves (sorted by ``s_m``).
    Metadata ``fwctl.run`` may carry ``labels`` (JSON object), ``alpha_stall_rad`` and
    ``input_lower`` / ``input_upper`` (JSON lists of 4, order :data:`fwctl.model.layout.INPUT`).
    Raises ArtifactError when STATE is missing or metadata is malformed.
    """
    where = str(getattr(artifact, "path", "") or "") or None
    if not artifact.has(topics.STATE):
        raise ArtifactError(f"artifact has no {topics.STATE} topic (not a sim flight?)", path=where)
    state = artifact.table(topics.STATE)
    t = np.asarray(state["t_s"], float)
    n = t.size
    if n == 0:
        raise ArtifactError(f"{topics.STATE} has no messages", path=where)
    for f in _POS_FIELDS + _Q_FIELDS:
        if f not in state:
            raise ArtifactError(f"{topics.STATE} lacks field {f}", path=where)

    position = _stack(state, _POS_FIELDS, n)
    velocity = _stack(state, _VEL_FIELDS, n)
    q = _stack(state, _Q_FIELDS, n)

    wind = None
    if artifact.has(topics.WIND):
        wt = artifact.table(topics.WIND)
        wind = interp_linear(wt["t_s"], _stack(wt, _WIND_FIELDS, len(wt["t_s"])), t)

    if all(f in state for f in ("airspeed_m_s", "alpha_rad", "beta_rad")):
        airspeed = np.asarray(state["airspeed_m_s"], float)
        alpha = np.asarray(state["alpha_rad"], float)
        beta = np.asarray(state["beta_rad"], float)
    else:
        w = wind if wind is not None else np.zeros((n, 3))
        airspeed, alpha, beta = air_data_from_kinematics(velocity, w, quat_to_R(q))

    if artifact.has(topics.INPUT):
        it = artifact.table(topics.INPUT)
        inputs = interp_hold(it["t_s"], _stack(it, topics.INPUT_FIELDS, len(it["t_s"])), t)
    else:
        inputs = np.full((n, 4), np.nan)

    ref_pos = ref_q = ref_va = ref_s = None
    if artifact.has(topics.REFERENCE):
        rt = artifact.table(topics.REFERENCE)
        rn = len(rt["t_s"])
        if "s_m" in rt:
            ref_s = interp_linear(rt["t_s"], rt["s_m"], t)
        ref_pos = interp_linear(rt["t_s"], _stack(rt, _POS_FIELDS, rn), t)
        if all(f in rt for f in _Q_FIELDS):
            ref_q = quat_interp(rt["t_s"], _stack(rt, _Q_FIELDS, rn), t)
        if "airspeed_m_s" in rt:
            ref_va = interp_linear(rt["t_s"], rt["airspeed_m_s"], t)

    path_points = path_s = None
    s_consistent = False  # is path_s on the same arc-length scale as REFERENCE.s_m?
    if artifact.has(topics.PLAN_REFERENCE):
        plan_rows = artifact.table(topics.PLAN_REFERENCE)
        found = _path_from_reference_rows(plan_rows)
        if found is not None:
            path_points, path_s = found
            s_consistent = "s_m" in plan_rows
    if path_points is None and artifact.has(topics.REFERENCE_PATH):
        path_points = _path_from_poses(artifact.messages(topics.REFERENCE_PATH), where)
    if path_points is None and artifact.has(topics.REFERENCE):
        ref_rows = artifact.table(topics.REFERENCE)
        found = _path_from_reference_rows(ref_rows)
        if found is not None:
            path_points, path_s = found
            s_consistent = "s_m" in ref_rows
    if not s_consistent:
        ref_s = None

    solver_kw: dict[str, np.ndarray] = {}
    if artifact.has(topics.SOLVER):
        st = artifact.table(topics.SOLVER)
        solver_kw["solver_t_s"] = np.asarray(st["t_s"], float)
        for key in ("solve_time_s", "sqp_iterations", "qp_iterations", "fallback"):
            if key in st:
                solver_kw[key] = np.asarray(st[key], float)
        if "solve_time_s" not in solver_kw:
            solver_kw = {}

    run = _run_metadata(artifact)
    labels: dict[str, str] = {}
    if "labels" in run:
        parsed = _json_field(run, "labels", where)
        if not isinstance(parsed, dict):
            raise ArtifactError(f"metadata {topics.METADATA_RUN}.labels must be a JSON object",
                                path=where)
        labels = {str(k): _label_text(v) for k, v in parsed.items()}
    alpha_stall = None
    if "alpha_stall_rad" in run:
        try:
            alpha_stall = float(run["alpha_stall_rad"])
        except ValueError as exc:
            raise ArtifactError(f"metadata {topics.METADATA_RUN}.alpha_stall_rad is not a number",
                                path=where) from exc
    lower = _limits(run, "input_lower", DEFAULT_INPUT_LOWER, where)
    upper = _limits(run, "input_upper", DEFAULT_INPUT_UPPER, where)

    if name is None:
        name = Path(where).stem if where else run.get("name", "flight")
    return Flight(
        t_s=t, position_ned=position, velocity_ned=velocity, q_wxyz=q,
        airspeed_m_s=airspeed, alpha_rad=alpha, beta_rad=beta, inputs=inputs,
        input_lower=lower, input_upper=upper,
        ref_position_ned=ref_pos, ref_q_wxyz=ref_q, ref_airspeed_m_s=ref_va, ref_s_m=ref_s,
        wind_ned=wind, path_points=path_points, path_s=path_s, alpha_stall_rad=alpha_stall,
        name=name, labels=labels, **solver_kw,
    )


def _label_text(value: Any) -> str:
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


def load_flight(path: str | Path, *, name: str | None = None) -> Flight:
    """Read a sim MCAP file (:func:`fwctl.io.mcap.read_artifact`) and build its :class:`Flight`."""
    from fwctl.io.mcap import read_artifact  # imported here: io.mcap is optional for array users

    return flight_from_artifact(read_artifact(path), name=name or Path(path).stem)


# --- real flight logs ---------------------------------------------------------------------------

def _series_columns(flight_log: Any, series_name: str, fields: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    series = flight_log.series[series_name]
    names = list(series.fields)
    missing = [f for f in fields if f not in names]
    if missing:
        raise LogError(f"series {series_name} lacks fields {', '.join(missing)}",
                       path=getattr(flight_log, "path", None))
    values = np.asarray(series.values, float).reshape(len(series.t_s), -1)
    return np.asarray(series.t_s, float), values[:, [names.index(f) for f in fields]]


def _segments(flight_log: Any) -> list[tuple[float, float]]:
    """The log's fixed-wing intervals as (t0_s, t1_s) pairs."""
    return [(float(a), float(b)) for a, b in (getattr(flight_log, "fixed_wing_segments", None) or [])]


def origin_offset_ned(plan_origin: tuple[float, float, float] | None,
                      log_origin: tuple[float, float, float] | None) -> np.ndarray:
    """NED position (m) of ``plan_origin`` relative to ``log_origin``, both (lat_deg, lon_deg,
    alt_m AMSL); zero when either is unknown (the plan is then taken in the log's NED frame)."""
    if plan_origin is None or log_origin is None:
        return np.zeros(3)
    lat, lon, alt = (float(v) for v in plan_origin)
    return geodetic_to_ned(np.array([lat]), np.array([lon]), np.array([alt]),
                           tuple(float(v) for v in log_origin))[0]


def _plan_table(plan_reference: Any) -> Mapping[str, np.ndarray]:
    if hasattr(plan_reference, "table"):
        if not plan_reference.has(topics.PLAN_REFERENCE):
            raise ArtifactError(f"plan artifact has no {topics.PLAN_REFERENCE} topic",
                                path=getattr(plan_reference, "path", None))
        return plan_reference.table(topics.PLAN_REFERENCE)
    if isinstance(plan_reference, Mapping):
        return plan_reference
    raise ConfigError("plan_reference must be a plan artifact or a table of fwctl.Reference rows")


def flight_from_log(
    flight_log: Any,
    plan_reference: Any = None,
    *,
    alignment: str = ALIGN_TIME,
    plan_origin: Any = None,
    name: str | None = None,
) -> Flight:
    """Build a :class:`Flight` from a real :class:`~fwctl.io.logs.FlightLog`.

    Time base: the ``position_ned`` series, restricted to the log's fixed-wing segments when the
    log names any. Attitude is nlerp-resampled onto it, the other series linearly (actuators
    with zero-order hold). α and β are computed from velocity, wind (``wind`` series; zero with
    ``labels["wind"] = "assumed-zero"`` when absent) and attitude; the airspeed magnitude is the
    ``airspeed`` series' true airspeed when logged (else |v − w|).

    Reference: with ``plan_reference`` (a plan artifact holding PLAN_REFERENCE rows, or such a
    table with ``t_s``), either ``alignment="time"`` (plan t = 0 at the first sample inside the
    fixed-wing segment) or ``alignment="nearest-path-point"`` (each sample is referenced to the
    plan point nearest to the aircraft, so position error then equals the cross-track error).
    The plan's positions are shifted by ``plan_origin`` relative to the log's EKF origin when
    both are known (lat_deg, lon_deg, alt_m). Without a plan the log's own ``position_setpoint``
    / ``attitude_setpoint`` / ``airspeed_setpoint`` series are used
    (``labels["alignment"] = "log-setpoints"``).
    Raises LogError naming the missing series.
    """
    where = getattr(flight_log, "path", None)
    series = flight_log.series
    flight_log.require("position_ned", "velocity_ned", "attitude")

    t_pos, position = _series_columns(flight_log, "position_ned", _POS_FIELDS)
    segs = _segments(flight_log)
    keep = np.isfinite(t_pos)
    if segs:
        inside = np.zeros(t_pos.shape, bool)
        for a, b in segs:
            inside |= (t_pos >= a) & (t_pos <= b)
        keep &= inside
    if keep.sum() < 2:
        raise LogError("log has fewer than 2 position samples inside its fixed-wing segments",
                       path=where)
    t = t_pos[keep]
    position = position[keep]
    t_fw0 = float(t[0])

    t_v, vel = _series_columns(flight_log, "velocity_ned", _VEL_FIELDS)
    velocity = interp_linear(t_v, vel, t)
    t_q, q_raw = _series_columns(flight_log, "attitude", _Q_FIELDS)
    q = quat_interp(t_q, q_raw, t)

    labels: dict[str, str] = {}
    if "wind" in series:
        t_w, w = _series_columns(flight_log, "wind", _WIND_FIELDS)
        wind = interp_linear(t_w, w, t)
        wind[:, 2] = np.where(np.isfinite(wind[:, 2]), wind[:, 2], 0.0)  # PX4: horizontal only
    else:
        wind = np.zeros((len(t), 3))
        labels["wind"] = "assumed-zero"
    airspeed_kin, alpha, beta = air_data_from_kinematics(
        velocity, np.where(np.isfinite(wind), wind, 0.0), quat_to_R(q))
    airspeed = airspeed_kin
    if "airspeed" in series:
        names = list(series["airspeed"].fields)
        col = "true_m_s" if "true_m_s" in names else ("indicated_m_s" if "indicated_m_s" in names else None)
        if col is None:
            raise LogError("series airspeed lacks true_m_s and indicated_m_s", path=where)
        t_a, a = _series_columns(flight_log, "airspeed", (col,))
        airspeed = interp_linear(t_a, a[:, 0], t)
        labels["airspeed_source"] = col

    # Inputs only where the log carries them in fwctl's convention: throttle [0, 1] from
    # actuator_controls, surfaces only when a series already holds internal deflections (fields
    # named as in fwctl.Input); normalised servo outputs need the aircraft's sign/scale map first.
    inputs = np.full((len(t), 4), np.nan)
    if "actuator_controls" in series and "throttle" in series["actuator_controls"].fields:
        t_ac, thr = _series_columns(flight_log, "actuator_controls", ("throttle",))
        inputs[:, 0] = interp_hold(t_ac, thr[:, 0], t)
    for series_name in ("servos", "actuator_controls"):
        if series_name not in series:
            continue
        names = list(series[series_name].fields)
        t_sv = np.asarray(series[series_name].t_s, float)
        vals = np.asarray(series[series_name].values, float).reshape(len(t_sv), -1)
        for i, key in enumerate(INPUT.element_names):
            if np.isfinite(inputs[:, i]).any():
                continue
            for cand in (_INPUT_FIELDS[key], key):
                if cand in names:
                    inputs[:, i] = interp_hold(t_sv, vals[:, names.index(cand)], t)
                    break

    ref_pos = ref_q = ref_va = ref_s = None
    path_points = path_s = None
    if plan_reference is not None:
        table = _plan_table(plan_reference)
        missing = [f for f in ("t_s",) + _POS_FIELDS if f not in table]
        if missing:
            raise ArtifactError(f"plan reference lacks fields {', '.join(missing)}",
                                path=getattr(plan_reference, "path", None))
        offset = origin_offset_ned(plan_origin, getattr(flight_log, "origin", None))
        pt = np.asarray(table["t_s"], float)
        p_pos = _stack(table, _POS_FIELDS, pt.size) + offset
        p_q = _stack(table, _Q_FIELDS, pt.size) if all(f in table for f in _Q_FIELDS) else None
        p_va = np.asarray(table["airspeed_m_s"], float) if "airspeed_m_s" in table else None
        p_s = np.asarray(table["s_m"], float) if "s_m" in table else None
        found = _path_from_reference_rows({**table, **dict(zip(_POS_FIELDS, p_pos.T))})
        if found is not None:
            path_points, path_s = found
        if alignment == ALIGN_TIME:
            tau = t - t_fw0 + pt[0]
            ref_pos = interp_linear(pt, p_pos, tau)
            ref_q = None if p_q is None else quat_interp(pt, p_q, tau)
            ref_va = None if p_va is None else interp_linear(pt, p_va, tau)
            ref_s = None if p_s is None else interp_linear(pt, p_s, tau)
        elif alignment == ALIGN_NEAREST:
            from scipy.spatial import cKDTree

            good = np.all(np.isfinite(p_pos), axis=1)
            idx_good = np.flatnonzero(good)
            pos_ok = np.all(np.isfinite(position), axis=1)
            idx = np.zeros(len(t), int)
            _, nearest = cKDTree(p_pos[good]).query(np.where(pos_ok[:, None], position, 0.0))
            idx[:] = idx_good[nearest]
            ref_pos = p_pos[idx]
            ref_pos[~pos_ok] = np.nan
            ref_q = None if p_q is None else p_q[idx]
            ref_va = None if p_va is None else p_va[idx]
            ref_s = None if p_s is None else p_s[idx]
            if ref_s is not None:
                ref_s[~pos_ok] = np.nan
        else:
            raise ConfigError(f"unknown alignment {alignment!r} (use {ALIGN_TIME!r} or {ALIGN_NEAREST!r})")
        labels["alignment"] = alignment
    else:
        if not any(k in series for k in ("position_setpoint", "attitude_setpoint", "airspeed_setpoint")):
            raise LogError("log has no position, attitude or airspeed setpoints and no plan was "
                           "given: nothing to score against", path=where)
        if "position_setpoint" in series:
            t_sp, sp = _series_columns(flight_log, "position_setpoint", _POS_FIELDS)
            ref_pos = interp_hold(t_sp, sp, t)
            ok = np.all(np.isfinite(sp), axis=1)
            pts = sp[ok]
            if pts.shape[0] >= 2:
                keep_pts = np.concatenate([[True], np.any(np.diff(pts, axis=0) != 0, axis=1)])
                pts = pts[keep_pts]
                if pts.shape[0] >= 2:
                    path_points = pts
                    path_s = arc_length(pts)
        if "attitude_setpoint" in series:
            t_qs, qs = _series_columns(flight_log, "attitude_setpoint", _Q_FIELDS)
            ref_q = quat_interp(t_qs, qs, t)
        if "airspeed_setpoint" in series:
            t_vs, vs = _series_columns(flight_log, "airspeed_setpoint", ("true_m_s",))
            ref_va = interp_hold(t_vs, vs[:, 0], t)
        labels["alignment"] = ALIGN_SETPOINTS

    if name is None:
        name = Path(where).stem if where else "log"
    return Flight(
        t_s=t, position_ned=position, velocity_ned=velocity, q_wxyz=q,
        airspeed_m_s=airspeed, alpha_rad=alpha, beta_rad=beta, inputs=inputs,
        ref_position_ned=ref_pos, ref_q_wxyz=ref_q, ref_airspeed_m_s=ref_va, ref_s_m=ref_s,
        wind_ned=None if labels.get("wind") == "assumed-zero" else wind,
        path_points=path_points, path_s=path_s, name=name, labels=labels,
    )

