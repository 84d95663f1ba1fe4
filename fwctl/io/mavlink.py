"""MAVLink telemetry log (.tlog) → :class:`fwctl.io.log_types.FlightLog` (through pymavlink).

A .tlog stores each MAVLink frame (v1 or v2, mixed) behind a big-endian uint64 unix time in µs,
the time the ground station received it. Reception times are bursty (seconds of radio/SITL
latency), so messages that carry the vehicle's boot time (``time_boot_ms``, ``time_usec``) are
placed on the vehicle clock: t = boot time + per-boot offset (the smallest reception delay seen).
Messages without a boot time are placed after the latest boot time seen so far in the stream,
advanced by the reception gap but kept before the next boot-timed message (telemetry is sent in
bursts from one scheduler tick; this keeps the vehicle clock and the order inside a burst).
"""

from __future__ import annotations

import math
import struct
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from fwctl.errors import LogError
from fwctl.io.log_types import (
    FlightLog,
    Series,
    TransformContext,
    WarningSink,
    collect_series,
    intervals,
    topics_for,
    trim_segments_to_airspeed,
    vehicle_type_of_mav_type,
)
from fwctl.model.geodesy import radii_of_curvature

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_INVALID = 8
MAV_TYPE_GCS = 6
MAV_TYPES_NOT_VEHICLE = {MAV_TYPE_GCS, 18, 26, 27, 30, 31}  # GCS, onboard computer, gimbal, ...
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_VTOL_STATE_FW = 4
# ArduPlane custom modes flown as a multicopter (QSTABILIZE .. QACRO, LOITER_ALT_QLAND)
ARDUPLANE_Q_MODES = {17, 18, 19, 20, 21, 22, 23, 25}
ARDUPLANE_DEFAULT_FBW_MIN_M_S = 9.0

_MAX_PARSE_ERRORS = 200
_PLAUSIBLE_UNIX_S = (9.0e8, 4.1e9)
_EXTRA_TYPES = {"HEARTBEAT", "PARAM_VALUE", "GPS_GLOBAL_ORIGIN", "HOME_POSITION",
                "SCALED_PRESSURE", "EXTENDED_SYS_STATE", "GLOBAL_POSITION_INT",
                "LOCAL_POSITION_NED"}


class _MsgTable:
    """Column access to a list of pymavlink messages: ``table["x"]``, ``table["q[2]"]``."""

    def __init__(self, msgs):
        self.msgs = msgs
        self.names = set(msgs[0].get_fieldnames()) if msgs else set()

    def __contains__(self, key: str) -> bool:
        base = key.split("[", 1)[0]
        return base in self.names

    def __getitem__(self, key: str) -> np.ndarray:
        if "[" in key:
            base, idx = key[:-1].split("[")
            i = int(idx)
            return np.array([float(getattr(m, base)[i]) for m in self.msgs])
        return np.array([float(getattr(m, key)) for m in self.msgs])


def _boot_time_s(msg) -> float | None:
    t = getattr(msg, "time_boot_ms", None)
    if t is not None:
        return t * 1e-3
    t = getattr(msg, "time_usec", None)
    if t is not None and 0 < t < 1e14:  # µs since boot (not a unix time)
        return t * 1e-6
    return None


def _read_messages(path: Path, warn: WarningSink):
    """All relevant messages in file order, as (msg, recv_s, boot_s or None)."""
    from pymavlink import mavutil
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    wanted = set(topics_for("tlog")) | _EXTRA_TYPES
    try:
        conn = mavutil.mavlogfile(str(path), robust_parsing=True, notimestamps=False)
        # The v2 parser reads MAVLink 1 and 2 frames alike (mixed logs are common).
        conn.mav = mavlink2.MAVLink(conn, srcSystem=conn.source_system,
                                    srcComponent=conn.source_component)
        conn.mav.robust_parsing = True
    except Exception as exc:
        raise LogError(f"cannot open MAVLink log ({type(exc).__name__}: {exc})", path=path) from None
    out = []
    errors = 0
    bad = 0
    try:
        while True:
            pos = conn.f.tell()
            try:
                msg = conn.recv_msg()
            except Exception as exc:  # pymavlink raises on some corrupt frames
                errors += 1
                if errors > _MAX_PARSE_ERRORS or conn.f.tell() == pos:
                    warn(f"stopped reading after MAVLink parse errors ({type(exc).__name__}: {exc})")
                    break
                continue
            if msg is None:
                if conn.f.tell() == pos or conn.f.tell() >= conn.filesize:
                    break
                continue
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                bad += 1
                continue
            if mtype in wanted:
                out.append((msg, float(getattr(msg, "_timestamp", np.nan)), _boot_time_s(msg)))
    finally:
        conn.close()
    if errors:
        warn(f"{errors} MAVLink frames could not be parsed and were skipped")
    if bad:
        warn(f"{bad} chunks of corrupt MAVLink data were skipped")
    return out


def _vehicle_system(records) -> tuple[int | None, int | None, int | None]:
    """(sysid, MAV_TYPE, MAV_AUTOPILOT) of the vehicle that sent most heartbeats."""
    beats = Counter()
    kinds: dict[int, Counter] = defaultdict(Counter)
    for msg, _, _ in records:
        if msg.get_type() != "HEARTBEAT":
            continue
        if msg.autopilot == MAV_AUTOPILOT_INVALID or msg.type in MAV_TYPES_NOT_VEHICLE:
            continue
        beats[msg.get_srcSystem()] += 1
        kinds[msg.get_srcSystem()][(msg.type, msg.autopilot)] += 1
    if not beats:
        return None, None, None
    sysid = beats.most_common(1)[0][0]
    mav_type, autopilot = kinds[sysid].most_common(1)[0][0]
    return sysid, mav_type, autopilot


def _unified_times(records) -> np.ndarray:
    """Time of every record on the vehicle's clock (module docstring), in seconds after a
    reference unix time (the earliest plausible reception time); relative values keep µs
    resolution in float64."""
    n = len(records)
    recv = np.array([r[1] for r in records], dtype=float)
    recv[(recv < _PLAUSIBLE_UNIX_S[0]) | (recv > _PLAUSIBLE_UNIX_S[1])] = np.nan
    ref = float(np.nanmin(recv)) if np.isfinite(recv).any() else 0.0
    recv = recv - ref
    boot = np.array([np.nan if r[2] is None else r[2] for r in records], dtype=float)
    epoch = np.zeros(n, dtype=int)
    last_boot, current = None, 0
    for i in range(n):
        if np.isfinite(boot[i]):
            if last_boot is not None and boot[i] < last_boot - 1.0:  # vehicle rebooted
                current += 1
            last_boot = boot[i]
        epoch[i] = current
    out = np.full(n, np.nan)
    for e in range(current + 1):
        sel = epoch == e
        timed = sel & np.isfinite(boot) & np.isfinite(recv)
        if timed.any():
            offset = float(np.min(recv[timed] - boot[timed]))
            has_boot = sel & np.isfinite(boot)
            out[has_boot] = boot[has_boot] + offset
            latency = float(np.median(recv[timed] - out[timed]))
        else:
            latency = 0.0
        idx = np.flatnonzero(sel)
        next_time = np.full(len(idx), np.inf)
        upcoming = np.inf
        for j in range(len(idx) - 1, -1, -1):
            next_time[j] = upcoming
            if np.isfinite(out[idx[j]]):
                upcoming = out[idx[j]]
        last_time, last_recv = np.nan, np.nan
        for j, i in enumerate(idx):
            if np.isfinite(out[i]):
                if not out[i] <= last_time:  # streams sample at different ticks: keep the latest
                    last_time, last_recv = out[i], recv[i]
            elif np.isfinite(last_time):
                # later in the same burst: advance by the reception gap, stay before the next
                # boot-timed message (1 ms, the boot clock's resolution)
                gap = recv[i] - last_recv if np.isfinite(recv[i] - last_recv) else 0.0
                out[i] = min(last_time + max(gap, 0.0), max(next_time[j] - 1e-3, last_time))
            elif np.isfinite(recv[i]):
                out[i] = min(recv[i] - latency, next_time[j] - 1e-3)
    return out


def _origin(by_type, warn) -> tuple[float, float, float] | None:
    for name in ("GPS_GLOBAL_ORIGIN",):
        msgs = by_type.get(name)
        if msgs:
            m = msgs[-1][0]
            return m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3
    lpos, gpos = by_type.get("LOCAL_POSITION_NED"), by_type.get("GLOBAL_POSITION_INT")
    if lpos and gpos:
        # EKF origin = global position minus local position at the same boot time.
        local = {m.time_boot_ms: (m.x, m.y, m.z) for m, _, _ in lpos}
        pairs = [(g.lat * 1e-7, g.lon * 1e-7, g.alt * 1e-3, local[g.time_boot_ms])
                 for g, _, _ in gpos if g.time_boot_ms in local and (g.lat or g.lon)]
        if pairs:
            lat = np.array([p[0] for p in pairs])
            lon = np.array([p[1] for p in pairs])
            alt = np.array([p[2] for p in pairs])
            ned = np.array([p[3] for p in pairs])
            # one fixed-point step: radii of curvature at the first guess are ample for km ranges
            guess = (float(np.median(lat)), float(np.median(lon)), float(np.median(alt + ned[:, 2])))
            r_meridian, r_normal = radii_of_curvature(math.radians(guess[0]))
            lat0 = lat - np.degrees(ned[:, 0] / r_meridian)
            lon0 = lon - np.degrees(ned[:, 1] / (r_normal * math.cos(math.radians(guess[0]))))
            return float(np.median(lat0)), float(np.median(lon0)), float(np.median(alt + ned[:, 2]))
    home = by_type.get("HOME_POSITION")
    if home:
        m = home[-1][0]
        return m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3
    if gpos:
        for g, _, _ in gpos:
            if g.lat or g.lon:
                warn("no GPS_GLOBAL_ORIGIN or HOME_POSITION: origin set at the first position fix")
                return g.lat * 1e-7, g.lon * 1e-7, g.alt * 1e-3
    return None


MAV_AUTOPILOT_PX4 = 12
_MAV_PARAM_INT_FORMATS = {1: "<B", 2: "<b", 3: "<H", 4: "<h", 5: "<I", 6: "<i"}  # MAV_PARAM_TYPE 1..6


def _param_value(msg, autopilot: int | None) -> float:
    """A PARAM_VALUE's number: PX4 sends integer parameters bytewise in the float field
    (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE), ArduPilot as the float of the integer."""
    fmt = _MAV_PARAM_INT_FORMATS.get(int(getattr(msg, "param_type", 0)))
    if autopilot == MAV_AUTOPILOT_PX4 and fmt is not None:
        raw = struct.pack("<f", float(msg.param_value))
        size = struct.calcsize(fmt)
        return float(struct.unpack(fmt, raw[:size])[0])
    return float(msg.param_value)


def read_tlog(path: Path) -> FlightLog:
    """Read a MAVLink .tlog; corrupt frames are skipped with a warning."""
    warn = WarningSink(str(path))
    records = _read_messages(path, warn)
    sysid, mav_type, autopilot = _vehicle_system(records)
    if sysid is not None:
        records = [r for r in records if r[0].get_srcSystem() == sysid]
    if not records:
        return FlightLog(path=str(path), format="tlog", warnings=warn.messages)
    t_abs = _unified_times(records)
    finite = np.isfinite(t_abs)
    t0 = float(np.min(t_abs[finite])) if finite.any() else 0.0

    by_type: dict[str, list] = defaultdict(list)
    times: dict[str, list] = defaultdict(list)
    for (msg, recv, boot), t in zip(records, t_abs):
        by_type[msg.get_type()].append((msg, recv, boot))
        times[msg.get_type()].append(t - t0)

    params: dict[str, float] = {}
    for m, _, _ in by_type.get("PARAM_VALUE", ()):
        pid = m.param_id.decode("ascii", "ignore") if isinstance(m.param_id, bytes) else m.param_id
        params[pid.rstrip("\x00")] = _param_value(m, autopilot)

    vehicle = vehicle_type_of_mav_type(mav_type)
    if vehicle == "fixed_wing" and params.get("Q_ENABLE", 0) >= 1:  # an ArduPlane QuadPlane
        vehicle = "vtol"

    origin = _origin(by_type, warn)
    pressure = None
    if by_type.get("SCALED_PRESSURE"):
        tp = np.array(times["SCALED_PRESSURE"])
        pp = np.array([m.press_abs * 100.0 for m, _, _ in by_type["SCALED_PRESSURE"]])
        order = np.argsort(tp, kind="stable")
        pressure = Series(tp[order], pp[order], ("p_pa",))
    ctx = TransformContext(warn=warn, t_s=np.empty(0), origin=origin, pressure=pressure,
                           raw_imu_mg_known=autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA)


    def table_of(src):
        entries = by_type.get(src.topic)
        if not entries:
            return None
        # one component per message type: the one that sent most of them (the autopilot)
        comp = Counter(m.get_srcComponent() for m, _, _ in entries).most_common(1)[0][0]
        keep = [i for i, (m, _, _) in enumerate(entries) if m.get_srcComponent() == comp]
        return np.array(times[src.topic])[keep], _MsgTable([entries[i][0] for i in keep])

    series = collect_series("tlog", vehicle, ctx, table_of)

    log = FlightLog(path=str(path), format="tlog", vehicle_type=vehicle, series=series,
                    params=params, origin=origin, warnings=warn.messages)
    log.fixed_wing_segments = _fixed_wing_segments(log, by_type, times, autopilot, warn)
    return log


def _fixed_wing_segments(log: FlightLog, by_type, times, autopilot, warn):
    t_end = log.duration_s
    if log.vehicle_type == "fixed_wing":
        return [(0.0, t_end)] if t_end > 0 else []
    if log.vehicle_type != "vtol":
        return []
    ext = by_type.get("EXTENDED_SYS_STATE")
    if ext and any(m.vtol_state for m, _, _ in ext):
        mask = np.array([m.vtol_state == MAV_VTOL_STATE_FW for m, _, _ in ext])
        return intervals(np.array(times["EXTENDED_SYS_STATE"]), mask, t_end)
    beats = by_type.get("HEARTBEAT")
    if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA and beats:
        t_hb = np.array(times["HEARTBEAT"])
        mask = np.array([(m.custom_mode not in ARDUPLANE_Q_MODES)
                         and bool(m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED) for m, _, _ in beats])
        order = np.argsort(t_hb, kind="stable")
        segments = intervals(t_hb[order], mask[order], t_end)
        fbw_min = log.params.get("ARSPD_FBW_MIN", ARDUPLANE_DEFAULT_FBW_MIN_M_S)
        return trim_segments_to_airspeed(segments, log.series.get("airspeed"), fbw_min)
    warn("VTOL log without EXTENDED_SYS_STATE or ArduPilot modes: fixed-wing segments unknown")
    return []
