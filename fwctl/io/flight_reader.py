"""Read a flight artifact (``flight.mcap`` of ``fwctl sim`` or ``fwctl fly``, written by
:class:`fwctl.io.flight_artifact.FlightRecorder`) back into a :class:`~fwctl.score.flight.Flight`.

:func:`flight_from_artifact` / :func:`load_flight` build the flight (resampling rules in
:mod:`fwctl.score.flight`; the topics in :mod:`fwctl.io.topics`, the run metadata in
:mod:`fwctl.io.flight_artifact`); :func:`home_of` is the geodetic home of its NED positions. Apart
from the writer, so that reading a flight (``fwctl score``) imports none of what writing one needs
(the aircraft files, the Foxglove builders).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fwctl.errors import ArtifactError
from fwctl.io import topics
from fwctl.io.mcap import Artifact, read_artifact
from fwctl.model.airdata import air_data_from_kinematics
from fwctl.model.geodesy import DEFAULT_HOME
from fwctl.model.rotation import quat_interp, quat_to_R
from fwctl.score.flight import (
    DEFAULT_INPUT_LOWER,
    DEFAULT_INPUT_UPPER,
    Flight,
    arc_length,
    interp_hold,
    interp_linear,
    label_text,
)

_SOLVER_STATS = ("solve_time_s", "sqp_iterations", "qp_iterations", "fallback")
"""SOLVER columns a :class:`Flight` keeps (one value per solve)."""


def _stack(table: Mapping[str, np.ndarray], names: Sequence[str], n: int) -> np.ndarray:
    """Columns ``names`` of a flat table as (n, len(names)); absent columns are NaN."""
    cols = [np.asarray(table[f], float) if f in table else np.full(n, np.nan) for f in names]
    return np.column_stack(cols) if cols else np.empty((n, 0))


def path_from_reference_rows(table: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
    """The dense reference path (m, 3) NED and its arc length (m,) m from fwctl.Reference rows:
    sorted by ``s_m`` when the rows carry it (repeated arc lengths dropped), else in row order
    with chord lengths. None when fewer than two finite points remain."""
    pts = _stack(table, topics.POSITION_FIELDS, len(table["t_s"]))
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


def _path_from_poses(messages: list[tuple[float, dict]], where: str) -> np.ndarray | None:
    """Positions (m, 3) of the last foxglove.PosesInFrame message, None when too short."""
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


def _state_table(artifact: Artifact, where: str) -> dict[str, np.ndarray]:
    """The STATE rows (the flight's time base); ArtifactError when absent, empty or lacking
    position or attitude."""
    if not artifact.has(topics.STATE):
        raise ArtifactError(f"artifact has no {topics.STATE} topic (not a sim flight?)", path=where)
    state = artifact.table(topics.STATE)
    if np.asarray(state["t_s"]).size == 0:
        raise ArtifactError(f"{topics.STATE} has no messages", path=where)
    for f in topics.POSITION_FIELDS + topics.QUATERNION_FIELDS:
        if f not in state:
            raise ArtifactError(f"{topics.STATE} lacks field {f}", path=where)
    return state


def _wind_truth(artifact: Artifact, t: np.ndarray) -> np.ndarray | None:
    """True wind (n, 3) NED towards, m/s, on ``t``; None without a WIND topic."""
    if not artifact.has(topics.WIND):
        return None
    wt = artifact.table(topics.WIND)
    return interp_linear(wt["t_s"], _stack(wt, topics.WIND_TRUTH_FIELDS, len(wt["t_s"])), t)


def _air_data(state: Mapping[str, np.ndarray], velocity: np.ndarray, wind: np.ndarray | None,
              q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Airspeed (m/s), α, β (rad): as recorded in STATE, else from kinematics (no wind topic:
    still air)."""
    if all(f in state for f in ("airspeed_m_s", "alpha_rad", "beta_rad")):
        return (np.asarray(state["airspeed_m_s"], float), np.asarray(state["alpha_rad"], float),
                np.asarray(state["beta_rad"], float))
    w = wind if wind is not None else np.zeros((velocity.shape[0], 3))
    return air_data_from_kinematics(velocity, w, quat_to_R(q))


def _rates(state: Mapping[str, np.ndarray], n: int) -> np.ndarray | None:
    """Flown body rates (n, 3) FRD rad/s from STATE; None when it does not record them."""
    return _stack(state, topics.RATE_FIELDS, n) if all(f in state for f in topics.RATE_FIELDS) else None


def _rate_setpoint(artifact: Artifact, t: np.ndarray) -> np.ndarray | None:
    """The controller's body-rate setpoint (n, 3) FRD rad/s from COMMAND, held onto ``t``; None
    without it."""
    if not artifact.has(topics.COMMAND):
        return None
    ct = artifact.table(topics.COMMAND)
    if not all(f in ct for f in topics.RATE_SETPOINT_FIELDS):
        return None
    return interp_hold(ct["t_s"], _stack(ct, topics.RATE_SETPOINT_FIELDS, len(ct["t_s"])), t)


def _inputs(artifact: Artifact, t: np.ndarray) -> np.ndarray:
    """Applied inputs (n, 4) held (zero-order) onto ``t``; NaN without an INPUT topic."""
    if not artifact.has(topics.INPUT):
        return np.full((t.size, 4), np.nan)
    it = artifact.table(topics.INPUT)
    return interp_hold(it["t_s"], _stack(it, topics.INPUT_FIELDS, len(it["t_s"])), t)


def _reference(artifact: Artifact, t: np.ndarray, where: str) -> dict[str, np.ndarray | None]:
    """The reference as :class:`Flight` keyword arguments (None = unknown): REFERENCE rows
    resampled onto ``t``, and the dense reference path from PLAN_REFERENCE rows if present, else
    from the last REFERENCE_PATH message, else from the REFERENCE rows themselves. The
    reference's arc length is kept only when the path's arc length is on the same scale."""
    ref: dict[str, np.ndarray | None] = dict.fromkeys(
        ("ref_position_ned", "ref_q_wxyz", "ref_airspeed_m_s", "ref_s_m", "ref_omega_rad_s", "path_points", "path_s"))
    if artifact.has(topics.REFERENCE):
        rt = artifact.table(topics.REFERENCE)
        rn = len(rt["t_s"])
        if "s_m" in rt:
            ref["ref_s_m"] = interp_linear(rt["t_s"], rt["s_m"], t)
        if all(f in rt for f in topics.RATE_FIELDS):
            ref["ref_omega_rad_s"] = interp_linear(rt["t_s"], _stack(rt, topics.RATE_FIELDS, rn), t)
        ref["ref_position_ned"] = interp_linear(rt["t_s"], _stack(rt, topics.POSITION_FIELDS, rn), t)
        if all(f in rt for f in topics.QUATERNION_FIELDS):
            ref["ref_q_wxyz"] = quat_interp(rt["t_s"], _stack(rt, topics.QUATERNION_FIELDS, rn), t)
        if "airspeed_m_s" in rt:
            ref["ref_airspeed_m_s"] = interp_linear(rt["t_s"], rt["airspeed_m_s"], t)

    s_consistent = False  # is path_s on the same arc-length scale as REFERENCE.s_m?
    if artifact.has(topics.PLAN_REFERENCE):
        plan_rows = artifact.table(topics.PLAN_REFERENCE)
        found = path_from_reference_rows(plan_rows)
        if found is not None:
            ref["path_points"], ref["path_s"] = found
            s_consistent = "s_m" in plan_rows
    if ref["path_points"] is None and artifact.has(topics.REFERENCE_PATH):
        ref["path_points"] = _path_from_poses(artifact.messages(topics.REFERENCE_PATH), where)
    if ref["path_points"] is None and artifact.has(topics.REFERENCE):
        ref_rows = artifact.table(topics.REFERENCE)
        found = path_from_reference_rows(ref_rows)
        if found is not None:
            ref["path_points"], ref["path_s"] = found
            s_consistent = "s_m" in ref_rows
    if not s_consistent:
        ref["ref_s_m"] = None
    return ref


def _solver_stats(artifact: Artifact) -> dict[str, np.ndarray]:
    """Per-solve statistics on their own time base ``solver_t_s``; empty without solve times."""
    if not artifact.has(topics.SOLVER):
        return {}
    st = artifact.table(topics.SOLVER)
    stats = {"solver_t_s": np.asarray(st["t_s"], float)}
    for key in _SOLVER_STATS:
        if key in st:
            stats[key] = np.asarray(st[key], float)
    return stats if "solve_time_s" in stats else {}


def _json_field(run: Mapping[str, str], key: str, where: str) -> Any:
    try:
        return json.loads(run[key])
    except (TypeError, ValueError) as exc:
        raise ArtifactError(f"metadata {topics.METADATA_RUN}.{key} is not valid JSON ({exc})",
                            path=where) from exc


def home_of(artifact: Artifact) -> tuple[float, float, float]:
    """The geodetic home (lat_deg, lon_deg, altitude_m AMSL) of a flight artifact's NED
    positions: run metadata ``home``, else (files written before it was recorded)
    :data:`~fwctl.model.geodesy.DEFAULT_HOME`. ArtifactError when it is malformed."""
    where = str(artifact.path)
    run = artifact.metadata.get(topics.METADATA_RUN, {})
    if "home" not in run:
        return DEFAULT_HOME
    value = _json_field(run, "home", where)
    ok = isinstance(value, list) and len(value) == 3 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    if not ok or not (-90.0 <= value[0] <= 90.0 and -180.0 <= value[1] <= 180.0):
        raise ArtifactError(f"metadata {topics.METADATA_RUN}.home must be [lat_deg, lon_deg, alt_m] "
                            f"with |lat| <= 90 and |lon| <= 180", path=where)
    return float(value[0]), float(value[1]), float(value[2])


def _labels(run: Mapping[str, str], where: str) -> dict[str, str]:
    if "labels" not in run:
        return {}
    parsed = _json_field(run, "labels", where)
    if not isinstance(parsed, dict):
        raise ArtifactError(f"metadata {topics.METADATA_RUN}.labels must be a JSON object",
                            path=where)
    return {str(k): label_text(v) for k, v in parsed.items()}


def _alpha_stall(run: Mapping[str, str], where: str) -> float | None:
    if "alpha_stall_rad" not in run:
        return None
    try:
        return float(run["alpha_stall_rad"])
    except ValueError as exc:
        raise ArtifactError(f"metadata {topics.METADATA_RUN}.alpha_stall_rad is not a number",
                            path=where) from exc


def _limits(run: Mapping[str, str], key: str, default: np.ndarray, where: str) -> np.ndarray:
    if key not in run:
        return default.copy()
    value = _json_field(run, key, where)
    arr = np.array([np.nan if v is None else v for v in value], dtype=float) \
        if isinstance(value, list) else None
    if arr is None or arr.shape != (4,):
        raise ArtifactError(f"metadata {topics.METADATA_RUN}.{key} must be a JSON list of 4 numbers",
                            path=where)
    return arr


def flight_from_artifact(artifact: Artifact, *, name: str | None = None) -> Flight:
    """Build a :class:`Flight` from a sim MCAP artifact (see :mod:`fwctl.io.topics`).

    Reads STATE (the time base; required), REFERENCE, INPUT, WIND (truth columns) and SOLVER.
    The dense reference path comes from PLAN_REFERENCE rows if present, else from the last
    REFERENCE_PATH message, else from the REFERENCE rows themselves (sorted by ``s_m``).
    Run metadata (module docstring) gives the labels, the stall angle and the input limits.
    ``name`` defaults to the file stem. Raises ArtifactError when STATE is missing or metadata is
    malformed.
    """
    where = str(artifact.path)
    state = _state_table(artifact, where)
    t = np.asarray(state["t_s"], float)
    n = t.size
    position = _stack(state, topics.POSITION_FIELDS, n)
    velocity = _stack(state, topics.VELOCITY_FIELDS, n)
    q = _stack(state, topics.QUATERNION_FIELDS, n)
    wind = _wind_truth(artifact, t)
    airspeed, alpha, beta = _air_data(state, velocity, wind, q)
    reference = _reference(artifact, t, where)
    run = dict(artifact.metadata.get(topics.METADATA_RUN, {}))
    return Flight(
        t_s=t, position_ned=position, velocity_ned=velocity, q_wxyz=q,
        airspeed_m_s=airspeed, alpha_rad=alpha, beta_rad=beta, inputs=_inputs(artifact, t),
        input_lower=_limits(run, "input_lower", DEFAULT_INPUT_LOWER, where),
        input_upper=_limits(run, "input_upper", DEFAULT_INPUT_UPPER, where),
        wind_ned=wind, **reference, omega_rad_s=_rates(state, n), omega_sp_rad_s=_rate_setpoint(artifact, t),
        alpha_stall_rad=_alpha_stall(run, where), name=Path(where).stem if name is None else name,
        labels=_labels(run, where), **_solver_stats(artifact),
    )


def load_flight(path: str | Path, *, name: str | None = None) -> Flight:
    """Read a sim MCAP file (:func:`fwctl.io.mcap.read_artifact`) and build its :class:`Flight`
    (``name`` defaults to the file stem)."""
    return flight_from_artifact(read_artifact(path), name=name or Path(path).stem)
