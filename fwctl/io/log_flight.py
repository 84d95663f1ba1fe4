"""A :class:`~fwctl.score.flight.Flight` from a real flight log (:class:`FlightLog`), referenced
to a plan or to the setpoints the log recorded.

Resampling rules are those of :mod:`fwctl.score.flight`; series names and fields those of
:data:`fwctl.io.log_types.CANONICAL_FIELDS`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from fwctl.errors import ArtifactError, ConfigError, LogError
from fwctl.io import topics
from fwctl.io.choices import ALIGN_NEAREST, ALIGN_SETPOINTS, ALIGN_TIME, ALIGNMENTS  # noqa: F401
from fwctl.io.flight_reader import path_from_reference_rows
from fwctl.io.log_types import CANONICAL_FIELDS, FlightLog
from fwctl.io.mcap import Artifact
from fwctl.model.airdata import air_data_from_kinematics
from fwctl.model.geodesy import geodetic_to_ned
from fwctl.model.layout import INPUT
from fwctl.model.rotation import quat_interp, quat_to_R
from fwctl.score.flight import Flight, arc_length, interp_hold, interp_linear

_INPUT_FIELDS = dict(zip(INPUT.element_names, topics.INPUT_FIELDS, strict=True))
"""Flight input name -> the field that holds it in fwctl's convention (as in fwctl.Input)."""

Origin = tuple[float, float, float]
"""A geodetic origin: (lat_deg, lon_deg, alt_m AMSL)."""

PlanReference = Artifact | Mapping[str, np.ndarray]
"""A plan artifact holding PLAN_REFERENCE rows, or such a table of fwctl.Reference columns."""


def origin_offset_ned(plan_origin: Origin | None, log_origin: Origin | None) -> np.ndarray:
    """NED position (m) of ``plan_origin`` relative to ``log_origin``, both (lat_deg, lon_deg,
    alt_m AMSL); zero when either is unknown (the plan is then taken in the log's NED frame)."""
    if plan_origin is None or log_origin is None:
        return np.zeros(3)
    lat, lon, alt = (float(v) for v in plan_origin)
    return geodetic_to_ned(lat, lon, alt, tuple(float(v) for v in log_origin))


def _series_columns(flight_log: FlightLog, series_name: str,
                    fields: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(t_s (k,), values (k, len(fields))) of one series; LogError naming missing fields."""
    series = flight_log.series[series_name]
    names = list(series.fields)
    missing = [f for f in fields if f not in names]
    if missing:
        raise LogError(f"series {series_name} lacks fields {', '.join(missing)}", path=flight_log.path)
    values = np.asarray(series.values, float).reshape(len(series.t_s), -1)
    return np.asarray(series.t_s, float), values[:, [names.index(f) for f in fields]]


def _canonical(flight_log: FlightLog, series_name: str) -> tuple[np.ndarray, np.ndarray]:
    return _series_columns(flight_log, series_name, CANONICAL_FIELDS[series_name])


def _time_base(flight_log: FlightLog) -> tuple[np.ndarray, np.ndarray]:
    """The flight's time base (s) and position (n, 3) m NED: the ``position_ned`` samples inside
    the log's fixed-wing segments (all of them when the log names none)."""
    t_pos, position = _canonical(flight_log, "position_ned")
    keep = np.isfinite(t_pos)
    segments = [(float(a), float(b)) for a, b in (flight_log.fixed_wing_segments or [])]
    if segments:
        inside = np.zeros(t_pos.shape, bool)
        for a, b in segments:
            inside |= (t_pos >= a) & (t_pos <= b)
        keep &= inside
    if keep.sum() < 2:
        raise LogError("log has fewer than 2 position samples inside its fixed-wing segments",
                       path=flight_log.path)
    return t_pos[keep], position[keep]


def _wind(flight_log: FlightLog, t: np.ndarray, labels: dict[str, str]) -> np.ndarray:
    """Wind (n, 3) NED towards on ``t``: the ``wind`` series (missing vertical taken as zero),
    else zero with ``labels["wind"] = "assumed-zero"``."""
    if "wind" not in flight_log.series:
        labels["wind"] = "assumed-zero"
        return np.zeros((len(t), 3))
    t_w, w = _canonical(flight_log, "wind")
    wind = interp_linear(t_w, w, t)
    wind[:, 2] = np.where(np.isfinite(wind[:, 2]), wind[:, 2], 0.0)  # PX4: horizontal only
    return wind


def _air_data(flight_log: FlightLog, t: np.ndarray, velocity: np.ndarray, wind: np.ndarray,
              q: np.ndarray, labels: dict[str, str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Airspeed (m/s), α and β (rad): α, β from kinematics; the airspeed magnitude is the
    ``airspeed`` series' true (else indicated) airspeed when logged, recorded in
    ``labels["airspeed_source"]``, else |v − w|."""
    airspeed, alpha, beta = air_data_from_kinematics(velocity, np.where(np.isfinite(wind), wind, 0.0),
                                                     quat_to_R(q))
    if "airspeed" in flight_log.series:
        names = list(flight_log.series["airspeed"].fields)
        col = "true_m_s" if "true_m_s" in names else ("indicated_m_s" if "indicated_m_s" in names else None)
        if col is None:
            raise LogError("series airspeed lacks true_m_s and indicated_m_s", path=flight_log.path)
        t_a, a = _series_columns(flight_log, "airspeed", (col,))
        airspeed = interp_linear(t_a, a[:, 0], t)
        labels["airspeed_source"] = col
    return airspeed, alpha, beta


def _inputs(flight_log: FlightLog, t: np.ndarray) -> np.ndarray:
    """Inputs (n, 4) held onto ``t``, only where the log carries them in fwctl's convention:
    throttle [0, 1] from actuator_controls, surfaces only when a series already holds internal
    deflections (fields named as in fwctl.Input); normalised servo outputs need the aircraft's
    sign/scale map first, so they stay NaN."""
    series = flight_log.series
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
    return inputs


def _plan_table(plan_reference: PlanReference) -> Mapping[str, np.ndarray]:
    if isinstance(plan_reference, Artifact):
        if not plan_reference.has(topics.PLAN_REFERENCE):
            raise ArtifactError(f"plan artifact has no {topics.PLAN_REFERENCE} topic",
                                path=plan_reference.path)
        return plan_reference.table(topics.PLAN_REFERENCE)
    if isinstance(plan_reference, Mapping):
        return plan_reference
    raise ConfigError("plan_reference must be a plan artifact or a table of fwctl.Reference rows")


def _plan_reference(flight_log: FlightLog, plan_reference: PlanReference, alignment: str,
                    plan_origin: Origin | None, t: np.ndarray,
                    position: np.ndarray) -> dict[str, np.ndarray | None]:
    """The plan as the flight's reference (:class:`Flight` keyword arguments), shifted by
    ``plan_origin`` relative to the log's origin and paired with the samples by ``alignment``."""
    table = _plan_table(plan_reference)
    missing = [f for f in ("t_s",) + topics.POSITION_FIELDS if f not in table]
    if missing:
        raise ArtifactError(f"plan reference lacks fields {', '.join(missing)}",
                            path=getattr(plan_reference, "path", None))
    offset = origin_offset_ned(plan_origin, flight_log.origin)
    pt = np.asarray(table["t_s"], float)
    p_pos = np.column_stack([np.asarray(table[f], float) for f in topics.POSITION_FIELDS]) + offset
    p_q = (np.column_stack([np.asarray(table[f], float) for f in topics.QUATERNION_FIELDS])
           if all(f in table for f in topics.QUATERNION_FIELDS) else None)
    p_va = np.asarray(table["airspeed_m_s"], float) if "airspeed_m_s" in table else None
    p_s = np.asarray(table["s_m"], float) if "s_m" in table else None
    ref: dict[str, np.ndarray | None] = {"path_points": None, "path_s": None}
    found = path_from_reference_rows({**table, **dict(zip(topics.POSITION_FIELDS, p_pos.T))})
    if found is not None:
        ref["path_points"], ref["path_s"] = found
    if alignment == ALIGN_TIME:
        ref.update(_align_by_time(t, pt, p_pos, p_q, p_va, p_s))
    elif alignment == ALIGN_NEAREST:
        ref.update(_align_to_nearest(position, p_pos, p_q, p_va, p_s))
    else:
        raise ConfigError(f"unknown alignment {alignment!r} (use {ALIGN_TIME!r} or {ALIGN_NEAREST!r})")
    return ref


def _align_by_time(t: np.ndarray, pt: np.ndarray, p_pos: np.ndarray, p_q: np.ndarray | None,
                   p_va: np.ndarray | None, p_s: np.ndarray | None) -> dict[str, np.ndarray | None]:
    """Plan time t = pt[0] at the first sample of the time base ``t`` (the start of fixed-wing
    flight), resampled onto ``t``."""
    tau = t - float(t[0]) + pt[0]
    return {"ref_position_ned": interp_linear(pt, p_pos, tau),
            "ref_q_wxyz": None if p_q is None else quat_interp(pt, p_q, tau),
            "ref_airspeed_m_s": None if p_va is None else interp_linear(pt, p_va, tau),
            "ref_s_m": None if p_s is None else interp_linear(pt, p_s, tau)}


def _align_to_nearest(position: np.ndarray, p_pos: np.ndarray, p_q: np.ndarray | None,
                      p_va: np.ndarray | None, p_s: np.ndarray | None) -> dict[str, np.ndarray | None]:
    """Each sample referenced to the plan point nearest to the aircraft (position error then
    equals the cross-track error); NaN where the aircraft's position is unknown."""
    from scipy.spatial import cKDTree

    good = np.all(np.isfinite(p_pos), axis=1)
    idx_good = np.flatnonzero(good)
    pos_ok = np.all(np.isfinite(position), axis=1)
    _, nearest = cKDTree(p_pos[good]).query(np.where(pos_ok[:, None], position, 0.0))
    idx = idx_good[nearest]
    ref_pos = p_pos[idx]
    ref_pos[~pos_ok] = np.nan
    ref_s = None if p_s is None else p_s[idx]
    if ref_s is not None:
        ref_s[~pos_ok] = np.nan
    return {"ref_position_ned": ref_pos,
            "ref_q_wxyz": None if p_q is None else p_q[idx],
            "ref_airspeed_m_s": None if p_va is None else p_va[idx],
            "ref_s_m": ref_s}


def _setpoint_reference(flight_log: FlightLog, t: np.ndarray) -> dict[str, np.ndarray | None]:
    """The log's own ``position_setpoint`` / ``attitude_setpoint`` / ``airspeed_setpoint``
    series as the reference (held onto ``t``; attitude interpolated), the distinct position
    setpoints as the path. LogError when the log has none of them."""
    series = flight_log.series
    if not any(k in series for k in ("position_setpoint", "attitude_setpoint", "airspeed_setpoint")):
        raise LogError("log has no position, attitude or airspeed setpoints and no plan was "
                       "given: nothing to score against", path=flight_log.path)
    ref: dict[str, np.ndarray | None] = dict.fromkeys(
        ("ref_position_ned", "ref_q_wxyz", "ref_airspeed_m_s", "path_points", "path_s"))
    if "position_setpoint" in series:
        t_sp, sp = _canonical(flight_log, "position_setpoint")
        ref["ref_position_ned"] = interp_hold(t_sp, sp, t)
        pts = sp[np.all(np.isfinite(sp), axis=1)]
        if pts.shape[0] >= 2:
            pts = pts[np.concatenate([[True], np.any(np.diff(pts, axis=0) != 0, axis=1)])]
            if pts.shape[0] >= 2:
                ref["path_points"], ref["path_s"] = pts, arc_length(pts)
    if "attitude_setpoint" in series:
        t_qs, qs = _canonical(flight_log, "attitude_setpoint")
        ref["ref_q_wxyz"] = quat_interp(t_qs, qs, t)
    if "airspeed_setpoint" in series:
        t_vs, vs = _canonical(flight_log, "airspeed_setpoint")
        ref["ref_airspeed_m_s"] = interp_hold(t_vs, vs[:, 0], t)
    return ref


def flight_from_log(
    flight_log: FlightLog,
    plan_reference: PlanReference | None = None,
    *,
    alignment: str = ALIGN_TIME,
    plan_origin: Origin | None = None,
    name: str | None = None,
) -> Flight:
    """Build a :class:`Flight` from a real :class:`~fwctl.io.log_types.FlightLog`.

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
    (``labels["alignment"] = "log-setpoints"``). ``name`` defaults to the log's file stem.
    Raises LogError naming the missing series.
    """
    flight_log.require("position_ned", "velocity_ned", "attitude")
    t, position = _time_base(flight_log)
    velocity = interp_linear(*_canonical(flight_log, "velocity_ned"), t)
    q = quat_interp(*_canonical(flight_log, "attitude"), t)
    labels: dict[str, str] = {}
    wind = _wind(flight_log, t, labels)
    airspeed, alpha, beta = _air_data(flight_log, t, velocity, wind, q, labels)
    inputs = _inputs(flight_log, t)
    if plan_reference is not None:
        reference = _plan_reference(flight_log, plan_reference, alignment, plan_origin, t, position)
        labels["alignment"] = alignment
    else:
        reference = _setpoint_reference(flight_log, t)
        labels["alignment"] = ALIGN_SETPOINTS
    if name is None:
        name = Path(flight_log.path).stem if flight_log.path else "log"
    return Flight(
        t_s=t, position_ned=position, velocity_ned=velocity, q_wxyz=q,
        airspeed_m_s=airspeed, alpha_rad=alpha, beta_rad=beta, inputs=inputs,
        wind_ned=None if labels.get("wind") == "assumed-zero" else wind,
        omega_rad_s=_optional(flight_log, "rates", t, interp_linear),
        omega_sp_rad_s=_optional(flight_log, "rates_setpoint", t, interp_hold),
        name=name, labels=labels, **reference,
    )


def _optional(flight_log: FlightLog, series_name: str, t: np.ndarray, resample) -> np.ndarray | None:
    """A canonical series resampled onto ``t`` with ``resample``; None when the log lacks it."""
    if series_name not in flight_log.series:
        return None
    return resample(*_canonical(flight_log, series_name), t)
