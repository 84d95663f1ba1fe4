"""The flight-log data model shared by the format readers (:mod:`fwctl.io.ulog`,
:mod:`fwctl.io.mavlink`, :mod:`fwctl.io.dataflash`): :class:`FlightLog` and its :class:`Series`,
the alias table :data:`ALIASES` of where each canonical series lives in each format, the named
unit/frame conversions, and :class:`WarningSink`. The dispatcher that opens a file of any format,
:func:`fwctl.io.logs.read_log`, imports the readers; the readers import only this module.

Conventions of every series (docs/conventions.md): inertial frame NED (m, m/s), body frame FRD,
quaternions body(FRD)→NED stored w-first, body rates in rad/s, specific force (what an
accelerometer measures) in m/s² body axes, wind = velocity of the air mass in NED ("towards", not
the meteorological "from"), air density in kg/m³, times ``t_s`` in seconds from the start of the
log.

Version drift of topic and field names is handled by one table, :data:`ALIASES`: for every format
and canonical series an ordered list of sources; the first source present in the log wins.

Readers never raise on a partly bad log: they keep what is readable and record a warning in
``FlightLog.warnings`` (also issued through :func:`warnings.warn` as :class:`LogWarning`, which
carries the file). A log that cannot be opened at all raises :class:`fwctl.errors.LogError`
naming the file.
"""

from __future__ import annotations

import contextlib
import io
import math
import re
import struct
import warnings as _warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fwctl.errors import FwctlWarning, LogError
from fwctl.model.geodesy import geodetic_to_ned
from fwctl.model.rotation import euler_to_quat

G0_M_S2 = 9.80665  # standard gravity, converts milli-g to m/s²
RHO0_KG_M3 = 1.225  # ISA sea-level density
P0_PA = 101325.0  # ISA sea-level pressure
T0_K = 288.15  # ISA sea-level temperature
ISA_LAPSE_K_M = 0.0065
R_AIR_J_KGK = 287.05287

# MAVLink MAV_TYPE values (common.xml) by the vehicle class fwctl tells apart; a MAVLink
# HEARTBEAT carries one, and PX4 stores its own in the MAV_TYPE parameter
MAV_TYPE_FIXED_WING = 1
MAV_TYPES_MULTICOPTER = frozenset({2, 3, 4, 13, 14, 15, 29, 35})
MAV_TYPES_VTOL = frozenset(range(19, 26))


def vehicle_type_of_mav_type(mav_type: int | None) -> str:
    """"fixed_wing", "multicopter", "vtol" or "unknown" for a MAVLink MAV_TYPE value."""
    if mav_type == MAV_TYPE_FIXED_WING:
        return "fixed_wing"
    if mav_type in MAV_TYPES_MULTICOPTER:
        return "multicopter"
    if mav_type in MAV_TYPES_VTOL:
        return "vtol"
    return "unknown"



class LogWarning(FwctlWarning):
    """A log was read only in part, or a value had to be assumed; ``path`` names the file."""


# --- canonical series ----------------------------------------------------------------------------
CANONICAL_FIELDS: dict[str, tuple[str, ...]] = {
    "attitude": ("qw", "qx", "qy", "qz"),  # body FRD -> NED, w-first
    "rates": ("p_rad_s", "q_rad_s", "r_rad_s"),  # body FRD
    "specific_force": ("ax_m_s2", "ay_m_s2", "az_m_s2"),  # body FRD, accelerometer
    "position_ned": ("north_m", "east_m", "down_m"),  # relative to FlightLog.origin
    "velocity_ned": ("vn_m_s", "ve_m_s", "vd_m_s"),
    "airspeed": ("true_m_s", "indicated_m_s"),
    "wind": ("wn_m_s", "we_m_s", "wd_m_s"),  # air-mass velocity, NED "towards"
    "rho": ("rho_kg_m3",),
    "actuator_controls": ("roll", "pitch", "yaw", "throttle"),  # normalised [-1,1], throttle [0,1]
    "servos": tuple(f"s{i}" for i in range(8)),  # normalised [-1,1]
    "motors": tuple(f"m{i}" for i in range(8)),  # normalised [0,1] (NaN = output disabled)
    "servo_pwm": tuple(f"ch{i}" for i in range(1, 17)),  # µs; 0 = channel not driven
    "attitude_setpoint": ("qw", "qx", "qy", "qz"),
    "rates_setpoint": ("p_rad_s", "q_rad_s", "r_rad_s"),
    "position_setpoint": ("north_m", "east_m", "down_m"),
    "airspeed_setpoint": ("true_m_s",),  # the autopilot's airspeed target, as true airspeed
    "truth_attitude": ("qw", "qx", "qy", "qz"),  # simulator ground truth (ArduPilot SIMSTATE/SIM)
    "truth_position_geodetic": ("lat_deg", "lon_deg", "alt_m"),  # alt NaN when not logged
}


@dataclass(frozen=True)
class Source:
    """Where one canonical series lives in one log format.

    ``fields`` holds, per canonical field, the candidate source field names (the first one present
    is used; an empty tuple means "not logged", a trailing None "optional": such a column is filled
    with ``fill``). Array elements
    are written ``name[i]``. ``scale`` multiplies every column (unit conversion). ``transform``
    names a conversion applied after scaling (see :func:`apply_transform`). ``instance`` selects a
    ULog multi-instance or, with ``instance_field``, a DataFlash instance/core column.
    ``vehicles`` restricts the source to some vehicle types (None = any).
    """

    topic: str
    fields: tuple[tuple[str | None, ...], ...]
    scale: float = 1.0
    transform: str | None = None
    instance: int = 0
    instance_field: str | None = None
    fill: float = math.nan
    vehicles: tuple[str, ...] | None = None


def _arr(name: str, n: int, start: int = 0) -> tuple[tuple[str, ...], ...]:
    return tuple((f"{name}[{i}]",) for i in range(start, start + n))


def _plain(*names: str) -> tuple[tuple[str, ...], ...]:
    return tuple((n,) for n in names)


_DEG = math.pi / 180.0
_MG = G0_M_S2 / 1000.0

# One alias table for all formats and all version drift. Order matters: first source present wins.
ALIASES: dict[str, dict[str, tuple[Source, ...]]] = {
    "ulog": {
        "attitude": (Source("vehicle_attitude", _arr("q", 4)),),
        "rates": (
            Source("vehicle_angular_velocity", _arr("xyz", 3)),
            Source("sensor_combined", _arr("gyro_rad", 3)),
            Source("vehicle_attitude", _plain("rollspeed", "pitchspeed", "yawspeed")),  # ≤ 1.8
        ),
        "specific_force": (
            Source("vehicle_acceleration", _arr("xyz", 3)),  # bias-corrected
            Source("sensor_combined", _arr("accelerometer_m_s2", 3)),
        ),
        "position_ned": (Source("vehicle_local_position", _plain("x", "y", "z")),),
        "velocity_ned": (Source("vehicle_local_position", _plain("vx", "vy", "vz")),),
        "airspeed": (
            Source("airspeed_validated", (("true_airspeed_m_s",),
                                          ("indicated_airspeed_m_s", "calibrated_airspeed_m_s"))),
            Source("airspeed", (("true_airspeed_m_s",), ("indicated_airspeed_m_s",))),
        ),
        # PX4 estimates horizontal wind only: the vertical component is taken as zero.
        "wind": (
            Source("wind", (("windspeed_north",), ("windspeed_east",), ()), fill=0.0),
            Source("wind_estimate", (("windspeed_north",), ("windspeed_east",), ()), fill=0.0),
        ),
        "rho": (Source("vehicle_air_data", _plain("rho")),),
        # VTOL: group 1 / instance 1 carries the fixed-wing controls, which is what fwctl models.
        # "@thrust" marks the throttle column taken from vehicle_thrust_setpoint (same instance).
        "actuator_controls": (
            Source("actuator_controls_1", _arr("control", 4), vehicles=("vtol",)),
            Source("vehicle_torque_setpoint", _arr("xyz", 3) + (("@thrust",),), instance=1,
                   vehicles=("vtol",)),
            Source("actuator_controls_0", _arr("control", 4)),
            Source("vehicle_torque_setpoint", _arr("xyz", 3) + (("@thrust",),)),
        ),
        "servos": (Source("actuator_servos", _arr("control", 8)),),
        "motors": (Source("actuator_motors", _arr("control", 8)),),
        "attitude_setpoint": (
            Source("vehicle_attitude_setpoint", _arr("q_d", 4)),
            Source("fw_virtual_attitude_setpoint", _arr("q_d", 4), vehicles=("vtol",)),
        ),
        "rates_setpoint": (Source("vehicle_rates_setpoint", _plain("roll", "pitch", "yaw")),),
        "position_setpoint": (
            Source("vehicle_local_position_setpoint", _plain("x", "y", "z")),
            Source("trajectory_setpoint", (("position[0]", "x"), ("position[1]", "y"),
                                           ("position[2]", "z"))),
        ),
        "airspeed_setpoint": (Source("tecs_status", (("true_airspeed_sp",),)),),
    },
    "tlog": {
        "attitude": (
            Source("ATTITUDE_QUATERNION", _plain("q1", "q2", "q3", "q4")),
            Source("ATTITUDE", _plain("roll", "pitch", "yaw"), transform="euler_to_quat"),
        ),
        "rates": (
            Source("ATTITUDE", _plain("rollspeed", "pitchspeed", "yawspeed")),
            Source("ATTITUDE_QUATERNION", _plain("rollspeed", "pitchspeed", "yawspeed")),
        ),
        "specific_force": (
            Source("HIGHRES_IMU", _plain("xacc", "yacc", "zacc")),
            Source("SCALED_IMU", _plain("xacc", "yacc", "zacc"), scale=_MG),
            Source("SCALED_IMU2", _plain("xacc", "yacc", "zacc"), scale=_MG),
            Source("SCALED_IMU3", _plain("xacc", "yacc", "zacc"), scale=_MG),
            Source("RAW_IMU", _plain("xacc", "yacc", "zacc"), transform="raw_imu_mg"),
        ),
        "position_ned": (
            Source("LOCAL_POSITION_NED", _plain("x", "y", "z")),
            Source("GLOBAL_POSITION_INT", _plain("lat", "lon", "alt"), transform="global_int_to_ned"),
        ),
        "velocity_ned": (
            Source("LOCAL_POSITION_NED", _plain("vx", "vy", "vz")),
            Source("GLOBAL_POSITION_INT", _plain("vx", "vy", "vz"), scale=0.01),
        ),
        # air density from SCALED_PRESSURE's static pressure and the differential-pressure
        # sensor's temperature (the air's; the baro's own is the board's), read before the
        # airspeed, which it turns from calibrated into true.
        "rho": (Source("SCALED_PRESSURE", (("press_abs",), ("temperature_press_diff", None)), fill=0.0,
                       transform="pressure_temperature_to_rho"),),
        # VFR_HUD carries calibrated airspeed; true airspeed is derived with the density above.
        "airspeed": (Source("VFR_HUD", _plain("airspeed", "airspeed"), transform="cas_to_tas"),),
        "wind": (
            Source("WIND_COV", _plain("wind_x", "wind_y", "wind_z")),
            Source("WIND", _plain("direction", "speed", "speed_z"), transform="wind_from_deg"),
        ),
        "servo_pwm": (Source("SERVO_OUTPUT_RAW", tuple((f"servo{i}_raw",) for i in range(1, 9))
                             + tuple((f"servo{i}_raw", None) for i in range(9, 17)), fill=0.0),),
        "attitude_setpoint": (Source("ATTITUDE_TARGET", _arr("q", 4)),),
        "rates_setpoint": (Source("ATTITUDE_TARGET", _plain("body_roll_rate", "body_pitch_rate",
                                                            "body_yaw_rate")),),
        "position_setpoint": (Source("POSITION_TARGET_LOCAL_NED", _plain("x", "y", "z")),),
        "truth_attitude": (Source("SIMSTATE", _plain("roll", "pitch", "yaw"),
                                  transform="euler_to_quat"),),
        "truth_position_geodetic": (Source("SIMSTATE", (("lat",), ("lng",), ("alt",)),
                                           transform="deg_e7_latlon"),),
        # ArduPlane sends NAV_CONTROLLER_OUTPUT.aspd_error as target − measured in cm/s of
        # equivalent airspeed (not the m/s of the message definition: in the project's SITL log
        # it reads −30 at 12.35 m/s in CIRCLE with TRIM_ARSPD_CM = 1200)
        "airspeed_setpoint": (Source("NAV_CONTROLLER_OUTPUT", _plain("aspd_error"), scale=0.01,
                                     transform="airspeed_error_to_setpoint"),),
    },
    "dataflash": {
        "attitude": (
            Source("ATT", _plain("Roll", "Pitch", "Yaw"), scale=_DEG, transform="euler_to_quat"),
            Source("XKQ", _plain("Q1", "Q2", "Q3", "Q4"), instance_field="C"),
        ),
        "rates": (
            Source("IMU", _plain("GyrX", "GyrY", "GyrZ"), instance_field="I"),
            Source("RATE", _plain("R", "P", "Y"), scale=_DEG),
        ),
        "specific_force": (Source("IMU", _plain("AccX", "AccY", "AccZ"), instance_field="I"),),
        "position_ned": (
            Source("XKF1", _plain("PN", "PE", "PD"), instance_field="C"),
            Source("NKF1", _plain("PN", "PE", "PD")),
            Source("POS", _plain("Lat", "Lng", "Alt"), transform="global_deg_to_ned"),
        ),
        "velocity_ned": (
            Source("XKF1", _plain("VN", "VE", "VD"), instance_field="C"),
            Source("NKF1", _plain("VN", "VE", "VD")),
        ),
        "airspeed": (Source("ARSP", _plain("Airspeed", "Airspeed"), instance_field="I",
                            transform="cas_to_tas"),),
        # ArduPilot's EKF estimates horizontal wind only: the vertical component is taken as zero.
        "wind": (
            Source("XKF2", (("VWN",), ("VWE",), ()), instance_field="C", fill=0.0),
            Source("NKF2", (("VWN",), ("VWE",), ()), fill=0.0),
        ),
        "servo_pwm": (Source("RCOU", tuple((f"C{i}",) for i in range(1, 9))
                             + tuple((f"C{i}", None) for i in range(9, 17)), fill=0.0),),
        "attitude_setpoint": (Source("ATT", _plain("DesRoll", "DesPitch", "DesYaw"), scale=_DEG,
                                     transform="euler_to_quat"),),
        "rates_setpoint": (Source("RATE", _plain("RDes", "PDes", "YDes"), scale=_DEG),),
        "truth_attitude": (Source("SIM", _plain("Roll", "Pitch", "Yaw"), scale=_DEG,
                                  transform="euler_to_quat"),),
        "truth_position_geodetic": (Source("SIM", _plain("Lat", "Lng", "Alt")),),
        "airspeed_setpoint": (Source("TECS", _plain("spdem")),),  # AP_TECS logs its true-airspeed demand
    },
}


def topics_for(fmt: str) -> list[str]:
    """Every topic/message name the alias table can use for format ``fmt`` (sorted)."""
    return sorted({src.topic for sources in ALIASES[fmt].values() for src in sources})


# --- data classes --------------------------------------------------------------------------------
@dataclass
class Series:
    """One canonical time series: ``t_s`` (n,) seconds from log start, strictly increasing;
    ``values`` (n, k) in the units named by ``fields``."""

    t_s: np.ndarray
    values: np.ndarray
    fields: tuple[str, ...]

    def __post_init__(self) -> None:
        self.t_s = np.asarray(self.t_s, dtype=float).reshape(-1)
        self.values = np.asarray(self.values, dtype=float).reshape(len(self.t_s), -1)
        if self.values.shape[1] != len(self.fields):
            raise ValueError(f"Series has {self.values.shape[1]} columns but {len(self.fields)} fields")

    def __len__(self) -> int:
        return len(self.t_s)

    def column(self, name: str) -> np.ndarray:
        """The column called ``name`` (one of ``fields``)."""
        return self.values[:, self.fields.index(name)]

    def window(self, t0: float, t1: float) -> Series:
        """The samples with t0 <= t_s <= t1."""
        keep = (self.t_s >= t0) & (self.t_s <= t1)
        return Series(self.t_s[keep], self.values[keep], self.fields)


@dataclass
class FlightLog:
    """Everything fwctl reads from a flight log, in fwctl's conventions (module docstring).

    ``origin`` is the geodetic origin (lat_deg, lon_deg, alt_m AMSL) of ``position_ned``, or None.
    ``fixed_wing_segments`` lists (t0_s, t1_s) intervals in fixed-wing flight (whole log for a plain
    fixed wing, the fixed-wing-mode intervals for a VTOL/QuadPlane, empty for a multicopter).
    """

    path: str
    format: str
    vehicle_type: str = "unknown"
    series: dict[str, Series] = field(default_factory=dict)
    params: dict[str, float] = field(default_factory=dict)
    origin: tuple[float, float, float] | None = None
    fixed_wing_segments: list[tuple[float, float]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        """Time of the last sample of any series (s from log start); 0 for an empty log."""
        ends = [float(s.t_s[-1]) for s in self.series.values() if len(s)]
        return max(ends) if ends else 0.0

    def require(self, *names: str) -> None:
        """Raise :class:`LogError` naming every missing canonical series (and what the log has)."""
        unknown = [n for n in names if n not in CANONICAL_FIELDS]
        if unknown:
            raise ValueError(f"not canonical series names: {', '.join(unknown)}")
        missing = [n for n in names if n not in self.series or len(self.series[n]) == 0]
        if not missing:
            return
        looked = []
        for name in missing:
            topics = [s.topic for s in ALIASES.get(self.format, {}).get(name, ())]
            where = ", ".join(dict.fromkeys(topics)) if topics else f"not available from {self.format}"
            looked.append(f"{name} ({where})")
        have = ", ".join(sorted(self.series)) or "no series at all"
        raise LogError(
            f"{self.format} log ({self.vehicle_type}) lacks {', '.join(looked)}; it has: {have}",
            path=self.path,
        )


# --- helpers shared by the format readers ---------------------------------------------------------
class WarningSink:
    """Collects warnings for one file (deduplicated) and issues them through :mod:`warnings`."""

    def __init__(self, path: str):
        self.path = path
        self.messages: list[str] = []

    def __call__(self, message: str) -> None:
        if message in self.messages:
            return
        self.messages.append(message)
        _warnings.warn(LogWarning(message, path=self.path), stacklevel=3)


def describe_read_error(exc: BaseException) -> str:
    """What a log library's exception says about the file, in words (not the library's
    internals such as "unpack requires a buffer of 8 bytes")."""
    if isinstance(exc, (struct.error, EOFError)):
        return "the file ends inside a record, or a record's length is damaged"
    if isinstance(exc, UnicodeDecodeError):
        return "a text field of a record is not valid text"
    if isinstance(exc, MemoryError):
        return "a record claims more memory than there is (a damaged length)"
    if isinstance(exc, OverflowError):
        return "a number in a record is out of range"
    if isinstance(exc, (KeyError, IndexError)):
        return "a record refers to a message format or field the file does not define"
    if isinstance(exc, OSError) and exc.strerror:
        return f"the file cannot be read as a log ({exc.strerror.lower()})"
    text = " ".join(str(exc).split())
    if type(exc) is Exception and text and len(text) <= 120:
        return f"a record is malformed ({text})"  # a reader's own words about the file
    return f"a record is malformed ({type(exc).__name__})"


def _own_words(line: str) -> str:
    """A library's printed line with Python's own exception texts put in words."""
    if re.fullmatch(r"unpack requires a buffer of \d+ bytes", line):
        return "a record is cut short (the file ends inside it, or its length is damaged)"
    return line


@contextlib.contextmanager
def _native_output(sink: io.StringIO) -> Iterator[None]:
    """Capture what compiled code writes to file descriptors 1 and 2 (C ``fprintf``), which
    :func:`contextlib.redirect_stdout` cannot see, into ``sink``."""
    import ctypes
    import os
    import sys
    import tempfile

    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    with tempfile.TemporaryFile() as tmp:
        saved = (os.dup(1), os.dup(2))
        try:
            os.dup2(tmp.fileno(), 1)
            os.dup2(tmp.fileno(), 2)
            yield
        finally:
            with contextlib.suppress(Exception):
                ctypes.CDLL(None).fflush(None)  # C stdio buffers go to the capture, not later
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            tmp.seek(0)
            sink.write(tmp.read().decode("utf-8", errors="replace"))


@contextlib.contextmanager
def library_output(warn: WarningSink, reader: str, max_lines: int = 5,
                   native: bool = False) -> Iterator[None]:
    """Inside the block, what a log library prints on stdout or stderr (pymavlink's DFReader
    prints "bad header 0x..." per skipped byte, from compiled code: ``native=True`` captures
    that too; pyulog prints its warnings) becomes warnings ``<reader>: <line>`` of the file
    instead of reaching the user's terminal (or a JSON result on stdout): the first
    ``max_lines`` distinct lines, then one line counting the rest."""
    printed = io.StringIO()
    try:
        with contextlib.ExitStack() as stack:
            if native:
                stack.enter_context(_native_output(printed))
            stack.enter_context(contextlib.redirect_stdout(printed))
            stack.enter_context(contextlib.redirect_stderr(printed))
            yield
    finally:
        lines = list(dict.fromkeys(_own_words(ln.strip()) for ln in printed.getvalue().splitlines()
                                   if ln.strip()))
        for line in lines[:max_lines]:
            warn(f"{reader}: {line}")
        if len(lines) > max_lines:
            warn(f"{reader}: {len(lines) - max_lines} more messages like these")


def make_series(name: str, t_s: np.ndarray, values: np.ndarray, warn: WarningSink) -> Series | None:
    """Build a canonical series; drop non-finite and non-monotonic timestamps with a warning."""
    t = np.asarray(t_s, dtype=float).reshape(-1)
    v = np.asarray(values, dtype=float).reshape(len(t), -1)
    if len(t) == 0:
        return None
    finite = np.isfinite(t)
    if not finite.all():
        warn(f"{name}: dropped {int((~finite).sum())} samples with invalid timestamps")
        t, v = t[finite], v[finite]
    if len(t) == 0:
        return None
    running_max = np.maximum.accumulate(t)
    keep = np.ones(len(t), dtype=bool)
    keep[1:] = t[1:] > running_max[:-1]
    if not keep.all():
        warn(f"{name}: dropped {int((~keep).sum())} samples whose timestamps were not increasing")
        t, v = t[keep], v[keep]
    return Series(t, v, CANONICAL_FIELDS[name])


def isa_density_from_pressure(p_pa: np.ndarray) -> np.ndarray:
    """ISA troposphere density (kg/m³) at static pressure ``p_pa`` (temperature from the ISA lapse
    rate at that pressure altitude, since a board thermometer does not read the air)."""
    p = np.asarray(p_pa, dtype=float)
    expo = R_AIR_J_KGK * ISA_LAPSE_K_M / G0_M_S2
    temp_k = T0_K * (p / P0_PA) ** expo
    return p / (R_AIR_J_KGK * temp_k)


@dataclass
class TransformContext:
    """What a named transform may need besides the raw columns."""

    warn: WarningSink
    t_s: np.ndarray
    origin: tuple[float, float, float] | None = None
    pressure: Series | None = None  # static pressure, single column in Pa
    raw_imu_mg_known: bool = False
    series: dict | None = None  # the canonical series read so far (in ALIASES order)


def apply_transform(name: str | None, raw: np.ndarray, ctx: TransformContext) -> np.ndarray | None:
    """Apply the named conversion of :data:`ALIASES` to the scaled raw columns (n, m).

    Returns the canonical columns, or None when the conversion is impossible (e.g. no origin).
    """
    if name is None:
        return raw
    if name == "euler_to_quat":
        return euler_to_quat(raw[:, 0], raw[:, 1], raw[:, 2])
    if name == "wind_from_deg":
        # MAVLink WIND: direction the wind blows FROM (deg, 0 = north), horizontal speed, vertical
        # speed (NED, positive down as ArduPilot sends it). Air-mass velocity points the other way.
        direction = np.radians(raw[:, 0])
        speed = raw[:, 1]
        return np.column_stack([-speed * np.cos(direction), -speed * np.sin(direction), raw[:, 2]])
    if name == "raw_imu_mg":
        if not ctx.raw_imu_mg_known:
            ctx.warn("RAW_IMU accelerometer scale unknown for this autopilot; assumed 1 mg/LSB")
        return raw * _MG
    if name == "deg_e7_latlon":
        return np.column_stack([raw[:, 0] * 1e-7, raw[:, 1] * 1e-7, raw[:, 2]])
    if name in ("global_int_to_ned", "global_deg_to_ned"):
        if ctx.origin is None:
            return None
        if name == "global_int_to_ned":  # degE7, degE7, mm AMSL
            lat, lon, alt = raw[:, 0] * 1e-7, raw[:, 1] * 1e-7, raw[:, 2] * 1e-3
        else:
            lat, lon, alt = raw[:, 0], raw[:, 1], raw[:, 2]
        return geodetic_to_ned(lat, lon, alt, ctx.origin)
    if name == "airspeed_error_to_setpoint":
        # target − measured equivalent airspeed → the true airspeed target, with the log's own
        # true/indicated ratio at those times
        air = (ctx.series or {}).get("airspeed")
        if air is None or len(air) < 2:
            ctx.warn("airspeed setpoint dropped: the log has no airspeed series to refer it to")
            return None
        true_m_s = np.interp(ctx.t_s, air.t_s, air.values[:, 0])
        ind_m_s = np.interp(ctx.t_s, air.t_s, air.values[:, 1])
        ratio = np.where(ind_m_s > 1.0, true_m_s / np.where(ind_m_s > 1.0, ind_m_s, 1.0), 1.0)
        return ((raw[:, 0] + ind_m_s) * ratio)[:, None]
    if name == "pressure_temperature_to_rho":
        # MAVLink SCALED_PRESSURE: press_abs hPa; temperature_press_diff cdegC, 0 = not available
        # (values 0 or 1 are reported as 1 cdegC)
        p_pa = raw[:, 0] * 100.0
        t_c = raw[:, 1] / 100.0
        has_t = np.isfinite(t_c) & (np.abs(raw[:, 1]) > 1.5)
        if np.mean(has_t) < 0.5:
            ctx.warn("air density from the ISA temperature at the logged static pressure (SCALED_PRESSURE "
                     "has no air temperature)")
            return isa_density_from_pressure(p_pa)[:, None]
        rho = p_pa / (R_AIR_J_KGK * (np.where(has_t, t_c, np.nan) + 273.15))
        return rho[:, None]
    if name == "cas_to_tas":
        cas = raw[:, 0]
        rho_series = (ctx.series or {}).get("rho")
        if rho_series is not None and len(rho_series) > 1:
            good = np.isfinite(rho_series.values[:, 0])
            rho = np.interp(ctx.t_s, rho_series.t_s[good], rho_series.values[good, 0])
            return np.column_stack([cas * np.sqrt(RHO0_KG_M3 / rho), cas])
        p = ctx.pressure
        if p is not None and len(p) > 1:
            pressure = np.interp(ctx.t_s, p.t_s, p.values[:, 0])
            rho = isa_density_from_pressure(pressure)
            ctx.warn("true airspeed derived from calibrated airspeed with ISA density at the "
                     "logged static pressure")
            return np.column_stack([cas * np.sqrt(RHO0_KG_M3 / rho), cas])
        ctx.warn("true airspeed unknown (no static pressure in the log); set equal to the "
                 "calibrated airspeed")
        return np.column_stack([cas, cas])
    raise KeyError(f"unknown transform {name!r}")


def resolve_fields(src: Source, available) -> list[str | None] | None:
    """Pick, per canonical column of ``src``, the first candidate present in ``available``.

    Returns None when a column that should be logged is absent (the source does not apply);
    a column with no candidates maps to None (filled with ``src.fill``).
    """
    chosen: list[str | None] = []
    for candidates in src.fields:
        if not candidates:
            chosen.append(None)
            continue
        hit = next((c for c in candidates if c is not None and c in available), None)
        if hit is None and None not in candidates:
            return None
        chosen.append(hit)
    return chosen


def collect_series(fmt: str, vehicle: str, ctx: TransformContext,
                   table_of: Callable[[Source], tuple[np.ndarray, Any] | None]) -> dict[str, Series]:
    """The canonical series of one log: for every name in ``ALIASES[fmt]``, the first source (in
    the table's order of preference, for this ``vehicle``) that the log holds and that gives
    samples. ``table_of(src)`` returns ``(t_s, table)`` of that source in the log (times in s
    from the log start, a column mapping), or None when the log lacks it. Series are added to
    ``ctx.series`` as they are made, so a later transform may use an earlier series."""
    series: dict[str, Series] = {}
    ctx.series = series
    for name, sources in ALIASES[fmt].items():
        for src in sources:
            if src.vehicles is not None and vehicle not in src.vehicles:
                continue
            found = table_of(src)
            if found is None:
                continue
            t_s, table = found
            chosen = resolve_fields(src, table)
            if chosen is None:
                continue
            s = series_from_table(name, src, t_s, table, ctx, chosen)
            if s is not None and len(s):
                series[name] = s
                break
    return series


def series_from_table(name: str, src: Source, t_s: np.ndarray, table, ctx: TransformContext,
                      chosen: list[str | None]) -> Series | None:
    """Canonical series ``name`` from raw columns ``table[field]`` sampled at ``t_s``."""
    n = len(t_s)
    cols = [np.full(n, src.fill) if f is None else np.asarray(table[f], dtype=float)
            for f in chosen]
    raw = np.column_stack(cols) if cols else np.empty((n, 0))
    scaled = raw * src.scale
    for j, f in enumerate(chosen):  # a filled column is already in canonical units
        if f is None:
            scaled[:, j] = src.fill
    ctx.t_s = np.asarray(t_s, dtype=float)
    values = apply_transform(src.transform, scaled, ctx)
    if values is None:
        return None
    return make_series(name, t_s, values, ctx.warn)


def intervals(t_s: np.ndarray, mask: np.ndarray, t_end: float) -> list[tuple[float, float]]:
    """Intervals where a piecewise-constant boolean state sampled at ``t_s`` is true; each sample
    holds until the next one, the last until ``t_end``."""
    t = np.asarray(t_s, dtype=float)
    m = np.asarray(mask, dtype=bool)
    out: list[tuple[float, float]] = []
    start = None
    for i in range(len(t)):
        if m[i] and start is None:
            start = float(t[i])
        elif not m[i] and start is not None:
            if t[i] > start:
                out.append((start, float(t[i])))
            start = None
    if start is not None and t_end > start:
        out.append((start, float(t_end)))
    return out


def trim_segments_to_airspeed(segments: list[tuple[float, float]], airspeed: Series | None,
                              min_airspeed_m_s: float) -> list[tuple[float, float]]:
    """For a QuadPlane: a fixed-wing-mode interval becomes fixed-wing flight once the transition is
    complete, i.e. from the first sample with airspeed >= ``min_airspeed_m_s`` (ArduPilot's
    transition criterion, ARSPD_FBW_MIN). Intervals that never reach it are dropped."""
    if airspeed is None or len(airspeed) == 0:
        return segments
    out = []
    ias = airspeed.values[:, 1]
    for t0, t1 in segments:
        inside = (airspeed.t_s >= t0) & (airspeed.t_s <= t1) & (ias >= min_airspeed_m_s)
        if inside.any():
            start = float(airspeed.t_s[np.argmax(inside)])
            if t1 > start:
                out.append((start, t1))
    return out
