"""ArduPilot DataFlash binary log (.bin) → :class:`fwctl.io.log_types.FlightLog` (pymavlink DFReader).

Timestamps are ``TimeUS`` (µs since boot); ``t_s`` counts from the first one read. Instanced
messages (IMU ``I``, EKF core ``C``, ARSP ``I``) use instance 0.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from fwctl.errors import LogError
from fwctl.io.log_types import (
    FlightLog,
    Series,
    TransformContext,
    WarningSink,
    collect_series,
    describe_read_error,
    intervals,
    library_output,
    topics_for,
    trim_segments_to_airspeed,
)
from fwctl.io.mavlink import ARDUPLANE_DEFAULT_FBW_MIN_M_S, ARDUPLANE_Q_MODES

_MAX_PARSE_ERRORS = 200
_EXTRA_TYPES = ["PARM", "MSG", "MODE", "ORGN", "BARO", "QTUN"]


class _DfTable:
    def __init__(self, msgs):
        self.msgs = msgs
        self.names = set(msgs[0].get_fieldnames()) if msgs else set()

    def __contains__(self, key: str) -> bool:
        return key in self.names

    def __getitem__(self, key: str) -> np.ndarray:
        return np.array([float(getattr(m, key)) for m in self.msgs])


def _vehicle_type(texts: list[str], params: dict[str, float], types: set[str]) -> str:
    joined = " ".join(texts)
    plane = "ArduPlane" in joined or "ARSPD_FBW_MIN" in params
    if plane:
        return "vtol" if params.get("Q_ENABLE", 0) >= 1 or "QTUN" in types else "fixed_wing"
    if "ArduCopter" in joined or "APM:Copter" in joined or "ATC_RAT_RLL_P" in params:
        return "multicopter"
    return "unknown"


def _collect(reader, wanted, msgs, warn) -> None:
    """Append every wanted record to ``msgs[type]``; parse errors become one warning."""
    errors = 0
    while True:
        try:
            m = reader.recv_match(type=wanted)
        except LogError:
            raise
        except Exception as exc:
            errors += 1
            if errors > _MAX_PARSE_ERRORS:
                warn(f"stopped reading after {errors} DataFlash parse errors (last: "
                     f"{describe_read_error(exc)})")
                break
            continue
        if m is None:
            break
        if m.get_type() == "BAD_DATA":
            errors += 1
            continue
        msgs[m.get_type()].append(m)
    if errors:
        warn(f"{errors} DataFlash records could not be parsed and were skipped")


def _guarded_reader(path: Path):
    """pymavlink's DataFlash reader, refusing a record that does not move it forward: a damaged
    FMT record declaring a length below the 3 header bytes makes DFReader step back and parse
    the same bytes for ever (found by fuzzing; the file would hang ``fwctl``)."""
    from pymavlink import DFReader

    class GuardedReader(DFReader.DFReader_binary):
        def _parse_next(self):
            before = self.offset
            message = super()._parse_next()
            if message is not None and self.offset <= before:
                raise LogError(f"damaged FMT table: message type {message.get_type()} declares a "
                               "record length shorter than its header (the reader cannot advance)",
                               path=path)
            return message

    return GuardedReader(str(path), zero_time_base=False)


def read_dataflash(path: Path) -> FlightLog:
    """Read a DataFlash .bin log; corrupt records are skipped with a warning."""
    warn = WarningSink(str(path))
    try:
        with library_output(warn, "DataFlash reader", native=True):
            reader = _guarded_reader(path)
    except LogError:
        raise
    except Exception as exc:  # DFReader raises on damaged FMT tables and truncated headers
        raise LogError(f"unreadable DataFlash log: {describe_read_error(exc)}", path=path) from None
    wanted = sorted(set(topics_for("dataflash")) | set(_EXTRA_TYPES))
    msgs: dict[str, list] = defaultdict(list)
    try:
        with library_output(warn, "DataFlash reader", native=True):
            _collect(reader, wanted, msgs, warn)
    finally:
        reader.close()
    try:
        return _flight_log(path, msgs, warn)
    except (AttributeError, KeyError, TypeError, ValueError, IndexError) as exc:
        # a damaged FMT table can define a known message type without the fields it must have
        raise LogError(f"unreadable DataFlash log: a record lacks a field its message type "
                       f"must have ({_field_of(exc)})", path=path) from None


def _field_of(exc: BaseException) -> str:
    text = str(exc).strip("'\" ")
    return text if text.isidentifier() else type(exc).__name__


def _flight_log(path: Path, msgs: dict[str, list], warn: WarningSink) -> FlightLog:
    """The FlightLog of the records read (``msgs``: message type -> records)."""

    params = {}
    for m in msgs.get("PARM", ()):
        params[str(m.Name)] = float(m.Value)
    texts = [str(m.Message) for m in msgs.get("MSG", ())]
    vehicle = _vehicle_type(texts, params, set(msgs))

    stamps = [m.TimeUS for ms in msgs.values() for m in ms[:1] if hasattr(m, "TimeUS")]
    t0_us = int(min(stamps)) if stamps else 0

    origin = None
    for m in msgs.get("ORGN", ()):
        if getattr(m, "Type", 0) == 0 and (m.Lat or m.Lng):
            origin = (float(m.Lat), float(m.Lng), float(m.Alt))
            break
    pressure = None
    baro = [m for m in msgs.get("BARO", ()) if getattr(m, "I", 0) == 0]
    if baro:
        pressure = Series((np.array([m.TimeUS for m in baro]) - t0_us) * 1e-6,
                          np.array([m.Press for m in baro]), ("p_pa",))
    ctx = TransformContext(warn=warn, t_s=np.empty(0), origin=origin, pressure=pressure,
                           raw_imu_mg_known=True)


    def table_of(src):
        entries = msgs.get(src.topic)
        if not entries:
            return None
        if src.instance_field and src.instance_field in entries[0].get_fieldnames():
            entries = [m for m in entries if getattr(m, src.instance_field) == src.instance]
            if not entries:
                return None
        table = _DfTable(entries)
        if "TimeUS" not in table:
            return None
        return (table["TimeUS"] - t0_us) * 1e-6, table

    series = collect_series("dataflash", vehicle, ctx, table_of)

    log = FlightLog(path=str(path), format="dataflash", vehicle_type=vehicle, series=series,
                    params=params, origin=origin, warnings=warn.messages)
    t_end = log.duration_s
    if vehicle == "fixed_wing":
        log.fixed_wing_segments = [(0.0, t_end)] if t_end > 0 else []
    elif vehicle == "vtol":
        modes = msgs.get("MODE", ())
        if modes:
            t_mode = (np.array([m.TimeUS for m in modes]) - t0_us) * 1e-6
            mask = np.array([int(getattr(m, "ModeNum", getattr(m, "Mode", -1)))
                             not in ARDUPLANE_Q_MODES for m in modes])
            segments = intervals(t_mode, mask, t_end)
            fbw_min = params.get("ARSPD_FBW_MIN", ARDUPLANE_DEFAULT_FBW_MIN_M_S)
            log.fixed_wing_segments = trim_segments_to_airspeed(segments, series.get("airspeed"),
                                                                fbw_min)
        else:
            warn("QuadPlane log without MODE messages: fixed-wing segments unknown")
    return log
