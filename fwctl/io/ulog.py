"""PX4 ULog → :class:`fwctl.io.log_types.FlightLog` (through pyulog, always with a topic filter).

Timestamps are µs since boot; ``t_s`` counts from the ULog header's start time (or from the first
sample when the header time is unusable). Multi-instance topics use instance 0 unless the alias
table asks for another one (VTOL fixed-wing controls).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fwctl.errors import LogError
from fwctl.io.log_types import (
    FlightLog,
    Source,
    TransformContext,
    WarningSink,
    collect_series,
    describe_read_error,
    intervals,
    library_output,
    topics_for,
    vehicle_type_of_mav_type,
)

# PX4 vehicle_status.vehicle_type
_PX4_ROTARY_WING = 1
_PX4_FIXED_WING = 2
# PX4 vtol_vehicle_status.vehicle_vtol_state (≥ 1.14)
_PX4_VTOL_STATE_FW = 4

_STATUS_TOPICS = ["vehicle_status", "vtol_vehicle_status", "vehicle_thrust_setpoint",
                  "vehicle_local_position"]


def _truncation(path: Path) -> str | None:
    """Walk the message headers; report a file that ends inside a message (cut-off log)."""
    data = path.read_bytes()
    n = len(data)
    pos = 16
    while pos + 3 <= n:
        size = data[pos] | (data[pos + 1] << 8)
        if pos + 3 + size > n:
            return f"log is truncated: the last message at byte {pos} runs past the end ({n} bytes)"
        pos += 3 + size
    if pos != n:
        return f"log is truncated: {n - pos} stray bytes at the end"
    return None


def _pick(datasets: dict[tuple[str, int], object], topic: str, instance: int):
    if (topic, instance) in datasets:
        return datasets[(topic, instance)]
    if instance == 0:
        ids = sorted(mid for (name, mid) in datasets if name == topic)
        if ids:
            return datasets[(topic, ids[0])]
    return None


def _vehicle_type(status: dict | None, params: dict[str, float]) -> str:
    if status is not None:
        if "is_vtol" in status and np.any(status["is_vtol"]):
            return "vtol"
        if "vehicle_type" in status and len(status["vehicle_type"]):
            values, counts = np.unique(np.asarray(status["vehicle_type"]), return_counts=True)
            dominant = int(values[np.argmax(counts)])
            if dominant == _PX4_ROTARY_WING:
                return "multicopter"
            if dominant == _PX4_FIXED_WING:
                return "fixed_wing"
        elif "is_rotary_wing" in status and len(status["is_rotary_wing"]):  # PX4 ≤ 1.9
            return "multicopter" if np.mean(status["is_rotary_wing"]) > 0.5 else "fixed_wing"
    mav_type = params.get("MAV_TYPE")
    return vehicle_type_of_mav_type(None if mav_type is None else int(mav_type))


def _vtol_fw_mask(status, vtol_status):
    """(timestamps µs, fixed-wing mask) of a VTOL, or None when no state is logged."""
    if status is not None and "vehicle_type" in status:
        fw = np.asarray(status["vehicle_type"]) == _PX4_FIXED_WING
        if "in_transition_mode" in status:
            fw &= np.asarray(status["in_transition_mode"]) == 0
        return status["timestamp"], fw
    if status is not None and "is_rotary_wing" in status:
        fw = np.asarray(status["is_rotary_wing"]) == 0
        if "in_transition_mode" in status:
            fw &= np.asarray(status["in_transition_mode"]) == 0
        return status["timestamp"], fw
    if vtol_status is not None:
        if "vehicle_vtol_state" in vtol_status:
            return vtol_status["timestamp"], np.asarray(vtol_status["vehicle_vtol_state"]) == \
                _PX4_VTOL_STATE_FW
        if "vtol_in_rw_mode" in vtol_status:
            fw = np.asarray(vtol_status["vtol_in_rw_mode"]) == 0
            if "vtol_in_trans_mode" in vtol_status:
                fw &= np.asarray(vtol_status["vtol_in_trans_mode"]) == 0
            return vtol_status["timestamp"], fw
    return None


def _origin(lpos) -> tuple[float, float, float] | None:
    if lpos is None or not all(k in lpos for k in ("ref_lat", "ref_lon", "ref_alt")):
        return None
    lat = np.asarray(lpos["ref_lat"], dtype=float)
    lon = np.asarray(lpos["ref_lon"], dtype=float)
    alt = np.asarray(lpos["ref_alt"], dtype=float)
    ok = np.isfinite(lat) & np.isfinite(lon) & np.isfinite(alt) & ((lat != 0) | (lon != 0))
    if "xy_global" in lpos:
        ok &= np.asarray(lpos["xy_global"]) != 0
    if not ok.any():
        return None
    i = int(np.argmax(ok))
    return float(lat[i]), float(lon[i]), float(alt[i])


def _thrust_column(datasets, src: Source, t_us: np.ndarray, fixed_wing_instance: bool):
    """Throttle [0,1] from vehicle_thrust_setpoint (same instance), held onto ``t_us``: forward
    thrust xyz[0] for a fixed-wing instance, upward thrust -xyz[2] for a multicopter one."""
    thrust = _pick(datasets, "vehicle_thrust_setpoint", src.instance)
    out = np.full(len(t_us), np.nan)
    if thrust is None:
        return out
    key = "xyz[0]" if fixed_wing_instance else "xyz[2]"
    if key not in thrust.data:
        return out
    tt = thrust.data["timestamp"].astype(np.int64)
    val = thrust.data[key].astype(float) * (1.0 if fixed_wing_instance else -1.0)
    idx = np.searchsorted(tt, t_us.astype(np.int64), side="right") - 1
    valid = idx >= 0
    out[valid] = val[idx[valid]]
    return out


def read_ulog(path: Path) -> FlightLog:
    """Read a ULog file; corrupt or truncated files yield their readable part with warnings."""
    from pyulog import ULog

    warn = WarningSink(str(path))
    wanted = sorted(set(topics_for("ulog")) | set(_STATUS_TOPICS))
    try:
        with library_output(warn, "pyulog", max_lines=20):
            ulog = ULog(str(path), message_name_filter_list=wanted, disable_str_exceptions=True)
    except Exception as exc:  # pyulog raises many types on foreign/corrupt input
        raise LogError(f"unreadable ULog: {describe_read_error(exc)}", path=path) from None
    if ulog.file_corruption:
        warn("file corruption detected; unreadable messages were skipped")
    cut = _truncation(path)
    if cut and not ulog.file_corruption:
        warn(cut)

    datasets = {(d.name, d.multi_id): d for d in ulog.data_list if len(d.data.get("timestamp", ()))}
    params = {k: float(v) for k, v in ulog.initial_parameters.items()
              if isinstance(v, (int, float, np.integer, np.floating))}
    return px4_flight_log(path, "ulog", datasets, params, int(ulog.start_timestamp), warn)


def px4_flight_log(path: Path, fmt: str, datasets: dict, params: dict[str, float], start_us: int,
                   warn: WarningSink) -> FlightLog:
    """The FlightLog of PX4 topics through the ULog alias table, shared by the ULog reader and
    the ROS 2 bag reader (PX4's uXRCE-DDS topics carry the same messages). ``datasets``:
    (topic, instance) -> an object whose ``data`` maps field names (arrays as ``name[i]``) to
    arrays, ``timestamp`` in µs since boot; ``start_us``: the log's start (0 or later than the
    first sample: the first sample is used). ``fmt`` is the FlightLog's format label."""
    first = [int(d.data["timestamp"][0]) for d in datasets.values()]
    t0_us = int(start_us)
    if first and (t0_us <= 0 or t0_us > min(first)):
        t0_us = min(first)

    status_ds = _pick(datasets, "vehicle_status", 0)
    status = status_ds.data if status_ds is not None else None
    vtol_ds = _pick(datasets, "vtol_vehicle_status", 0)
    vtol_status = vtol_ds.data if vtol_ds is not None else None
    vehicle = _vehicle_type(status, params)
    lpos_ds = _pick(datasets, "vehicle_local_position", 0)
    origin = _origin(lpos_ds.data if lpos_ds is not None else None)

    ctx = TransformContext(warn=warn, t_s=np.empty(0), origin=origin)

    def table_of(src):
        ds = _pick(datasets, src.topic, src.instance)
        if ds is None:
            return None
        table = ds.data
        t_us = table["timestamp"]
        if any("@thrust" in c for c in src.fields):
            fw_instance = vehicle == "fixed_wing" or (vehicle == "vtol" and src.instance == 1)
            table = dict(table)
            table["@thrust"] = _thrust_column(datasets, src, t_us, fw_instance)
        return (t_us.astype(np.int64) - t0_us) * 1e-6, table

    series = collect_series("ulog", vehicle, ctx, table_of)

    log = FlightLog(path=str(path), format=fmt, vehicle_type=vehicle, series=series,
                    params=params, origin=origin, warnings=warn.messages)
    t_end = log.duration_s
    if vehicle == "fixed_wing":
        log.fixed_wing_segments = [(0.0, t_end)] if t_end > 0 else []
    elif vehicle == "vtol":
        state = _vtol_fw_mask(status, vtol_status)
        if state is not None:
            ts, mask = state
            log.fixed_wing_segments = intervals((ts.astype(np.int64) - t0_us) * 1e-6, mask, t_end)
        else:
            warn("VTOL without vehicle_status/vtol_vehicle_status: fixed-wing segments unknown")
    return log
