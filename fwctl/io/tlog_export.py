"""Export an fwctl flight MCAP as the MAVLink 2 telemetry log a PX4 fixed wing streams to its
ground station (:class:`fwctl.io.tlog_writer.TlogWriter`).

The sender is system 1, component 1 (MAV_TYPE_FIXED_WING, MAV_AUTOPILOT_PX4, armed, custom mode
OFFBOARD: fwctl's NMPC flies the aircraft as an offboard controller would). Times: the vehicle's
boot clock is the flight time plus ``boot_offset_s`` (``time_boot_ms``/``time_usec``); the
reception time of each frame (the tlog's record time) is the unix time ``start_unix_s`` + boot
time + ``link_latency_s``. Rates (Hz, :data:`TLOG_RATES_HZ`) are PX4's USB ("config") stream
rates, with the IMU, attitude and servo streams raised as an identification flight raises them
with MAV_CMD_SET_MESSAGE_INTERVAL:

=====================  =====  ===========================================================
message                Hz     content (from the MCAP)
=====================  =====  ===========================================================
HEARTBEAT              1      fixed wing, PX4, armed, OFFBOARD
SYS_STATUS             1      sensors present/healthy; battery unknown (not simulated)
HIGHRES_IMU            100    gyro, accelerometer (SENSORS), magnetometer, static and
                              differential pressure (hPa), pressure altitude, baro temperature
                              (SENSORS_AUX)
ATTITUDE               100    Euler angles of the estimate + gyro rates
ATTITUDE_QUATERNION    50     estimate quaternion (w, x, y, z) + rates
LOCAL_POSITION_NED     30     estimate position/velocity (SENSORS)
GLOBAL_POSITION_INT    10     the same about the flight's home (degE7, mm AMSL, cm/s)
GPS_RAW_INT            GNSS   the receiver's fixes (GNSS topic, its rate and latency)
VFR_HUD                20     calibrated airspeed √(2 Δp/ρ₀), ground speed, heading, throttle %
SCALED_PRESSURE        10     static/differential pressure (hPa), baro and air temperature
SERVO_OUTPUT_RAW       50     MAIN1..8 PWM through PX4's output functions
                              (:mod:`fwctl.io.px4_outputs`)
WIND_COV               10     the wind estimate (air-mass velocity, NED towards), horizontal:
                              wind_z = 0, as PX4's WIND_COV stream sends it (PX4 estimates
                              no vertical wind)
STATUSTEXT             event  the identification windows (``/log`` lines ``excite: ...``)
PARAM_VALUE            once   PX4's output and allocation parameters at the start; INT32
                              values bytewise in the float, as PX4 sends them
=====================  =====  ===========================================================
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.errors import ArtifactError
from fwctl.io import topics
from fwctl.io.flight_reader import home_of
from fwctl.io.log_types import RHO0_KG_M3
from fwctl.io.mcap import read_artifact
from fwctl.io.px4_outputs import pwm_from_controls, px4_output_params
from fwctl.io.tlog_writer import TlogWriter
from fwctl.model.geodesy import ned_to_geodetic
from fwctl.model.rotation import R_to_euler, quat_to_R

TLOG_RATES_HZ = {"HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "HIGHRES_IMU": 100.0, "ATTITUDE": 100.0,
                 "ATTITUDE_QUATERNION": 50.0, "LOCAL_POSITION_NED": 30.0, "GLOBAL_POSITION_INT": 10.0,
                 "VFR_HUD": 20.0, "SCALED_PRESSURE": 10.0, "SERVO_OUTPUT_RAW": 50.0, "WIND_COV": 10.0}
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_SAFETY_ARMED = 1, 128
PX4_CUSTOM_MAIN_MODE_OFFBOARD = 6
MAV_STATE_ACTIVE = 4
MAV_SEVERITY_INFO = 6
HIGHRES_ALL_FIELDS = 0x1FFF  # acc, gyro, mag, abs/diff pressure, pressure altitude, temperature
_INT_PARAM = 6  # MAV_PARAM_TYPE_INT32
_REAL_PARAM = 9  # MAV_PARAM_TYPE_REAL32


def _pick(t: np.ndarray, rate_hz: float) -> np.ndarray:
    """Indices of the rows nearest to a ``rate_hz`` grid over the samples ``t`` (s)."""
    if len(t) == 0:
        return np.zeros(0, dtype=int)
    grid = np.arange(t[0], t[-1] + 1e-9, 1.0 / rate_hz)
    idx = np.clip(np.searchsorted(t, grid - 1e-9), 0, len(t) - 1)
    return np.unique(idx)


def _param_float(value) -> tuple[float, int]:
    """(param_value, param_type) as PX4 sends it: INT32 bytewise in the float."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return struct.unpack("<f", struct.pack("<i", int(value)))[0], _INT_PARAM
    return float(value), _REAL_PARAM


def export_tlog(mcap_path: str | Path, aircraft: Aircraft, out_path: str | Path, *,
                start_unix_s: float = 1_700_000_000.0, boot_offset_s: float = 60.0,
                link_latency_s: float = 0.004, rates_hz: dict[str, float] | None = None) -> Path:
    """Write ``out_path`` (.tlog) from the fwctl flight MCAP ``mcap_path`` (module docstring);
    ArtifactError when the flight has no SENSORS topic."""
    art = read_artifact(mcap_path)
    if not art.has(topics.SENSORS):
        raise ArtifactError(f"needs the {topics.SENSORS} topic (a flight flown with sensor noise) to "
                            "export a tlog", path=mcap_path)
    rates = {**TLOG_RATES_HZ, **(rates_hz or {})}
    s = art.table(topics.SENSORS)
    t = np.asarray(s["t_s"], dtype=float)
    if len(t) == 0:
        raise ArtifactError("flight has no samples to export", path=mcap_path)
    aux = art.table(topics.SENSORS_AUX) if art.has(topics.SENSORS_AUX) else None
    gnss = art.table(topics.GNSS) if art.has(topics.GNSS) else None
    home = home_of(art)
    q = np.column_stack([s[f] for f in ("qw", "qx", "qy", "qz")])
    gyro = np.column_stack([s[f] for f in ("gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s")])
    acc = np.column_stack([s[f] for f in ("accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2")])
    pos = np.column_stack([s[f] for f in ("north_m", "east_m", "down_m")])
    vel = np.column_stack([s[f] for f in ("vn_m_s", "ve_m_s", "vd_m_s")])
    wind = np.column_stack([s[f] for f in ("wind_n_m_s", "wind_e_m_s")])
    u = np.column_stack([s[f] for f in ("delta_t", "delta_e_rad", "delta_a_rad", "delta_r_rad")])
    params = px4_output_params(aircraft.has_rudder)
    controls = aircraft.actuator_map.px4.to_controls(u, aircraft.actuators)
    pwm = pwm_from_controls(controls, params)
    R = quat_to_R(q)
    eul = np.array([R_to_euler(r) for r in R])
    if aux is not None:
        aux_at = {f: np.interp(t, aux["t_s"], aux[f]) for f in topics.SENSORS_AUX_FIELDS}
        cas = np.sqrt(2.0 * np.maximum(aux_at["diff_pressure_pa"], 0.0) / RHO0_KG_M3)
    else:
        aux_at = None
        cas = s["airspeed_m_s"] * np.sqrt(s["rho_kg_m3"] / RHO0_KG_M3)

    w = TlogWriter(out_path)
    mav = w.mav
    boot = t + float(boot_offset_s)

    def recv_us(boot_s: float) -> int:
        return int(round((start_unix_s + boot_s + link_latency_s) * 1e6))

    def ms(k: int) -> int:
        return int(round(boot[k] * 1e3))

    def us(k: int) -> int:
        return int(round(boot[k] * 1e6))

    # parameters first (the ground station's parameter download at connection)
    names = sorted(params)
    for i, name in enumerate(names):
        val, typ = _param_float(params[name])
        w.add(recv_us(boot[0]) - len(names) + i, mav.param_value_encode(name.encode("ascii"), val, typ, len(names), i))
    for k in _pick(t, rates["HEARTBEAT"]):
        w.add(recv_us(boot[k]), mav.heartbeat_encode(1, 12, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV_MODE_FLAG_SAFETY_ARMED,
                                                     PX4_CUSTOM_MAIN_MODE_OFFBOARD << 16, MAV_STATE_ACTIVE, 3))
    sensors_bits = 0x1 | 0x2 | 0x4 | 0x8 | 0x20  # gyro, accel, mag, abs pressure, GPS
    if aux is not None:
        sensors_bits |= 0x10  # differential pressure
    for k in _pick(t, rates["SYS_STATUS"]):
        w.add(recv_us(boot[k]), mav.sys_status_encode(sensors_bits, sensors_bits, sensors_bits, 250, 0xFFFF, -1, -1,
                                                      0, 0, 0, 0, 0, 0))
    for k in _pick(t, rates["HIGHRES_IMU"]):
        if aux_at is not None:
            mag = (aux_at["mag_x_gauss"][k], aux_at["mag_y_gauss"][k], aux_at["mag_z_gauss"][k])
            press = (aux_at["baro_pressure_pa"][k] / 100.0, aux_at["diff_pressure_pa"][k] / 100.0,
                     aux_at["baro_altitude_m"][k], aux_at["baro_temperature_c"][k])
            bits = HIGHRES_ALL_FIELDS
        else:
            mag, press, bits = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0), 0x3F
        w.add(recv_us(boot[k]), mav.highres_imu_encode(us(k), *acc[k], *gyro[k], *mag, *press, bits, 0))
    for k in _pick(t, rates["ATTITUDE"]):
        w.add(recv_us(boot[k]), mav.attitude_encode(ms(k), *eul[k], *gyro[k]))
    for k in _pick(t, rates["ATTITUDE_QUATERNION"]):
        w.add(recv_us(boot[k]), mav.attitude_quaternion_encode(ms(k), *q[k], *gyro[k], [0.0, 0.0, 0.0, 0.0]))
    for k in _pick(t, rates["LOCAL_POSITION_NED"]):
        w.add(recv_us(boot[k]), mav.local_position_ned_encode(ms(k), *pos[k], *vel[k]))
    idx = _pick(t, rates["GLOBAL_POSITION_INT"])
    lat, lon, alt = ned_to_geodetic(pos[idx], home)
    for j, k in enumerate(idx):
        hdg = int(round(math.degrees(eul[k, 2]) % 360.0 * 100)) % 36000
        w.add(recv_us(boot[k]), mav.global_position_int_encode(
            ms(k), int(round(lat[j] * 1e7)), int(round(lon[j] * 1e7)), int(round(alt[j] * 1e3)),
            int(round(-pos[k, 2] * 1e3)), *(int(round(x * 100)) for x in vel[k]), hdg))
    if gnss is not None:
        for k in range(len(gnss["t_s"])):
            b = float(gnss["t_s"][k]) + boot_offset_s
            vn, ve = float(gnss["vn_m_s"][k]), float(gnss["ve_m_s"][k])
            cog = int(round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100)) % 36000
            w.add(recv_us(b), mav.gps_raw_int_encode(
                int(round((float(gnss["sample_t_s"][k]) + boot_offset_s) * 1e6)), int(gnss["fix_type"][k]),
                int(round(gnss["lat_deg"][k] * 1e7)), int(round(gnss["lon_deg"][k] * 1e7)),
                int(round(gnss["alt_m"][k] * 1e3)), 80, 120, int(round(math.hypot(vn, ve) * 100)), cog,
                int(gnss["satellites"][k]), int(round(gnss["alt_m"][k] * 1e3)),
                int(round(gnss["eph_m"][k] * 1e3)), int(round(gnss["epv_m"][k] * 1e3)), 80, 0, 0))
    for k in _pick(t, rates["VFR_HUD"]):
        gs = float(np.hypot(vel[k, 0], vel[k, 1]))
        heading = int(round(math.degrees(eul[k, 2]) % 360.0)) % 360
        w.add(recv_us(boot[k]), mav.vfr_hud_encode(float(cas[k]), gs, heading, int(round(100 * u[k, 0])),
                                                   float(home[2] - pos[k, 2]), float(-vel[k, 2])))
    if aux_at is not None:
        for k in _pick(t, rates["SCALED_PRESSURE"]):
            w.add(recv_us(boot[k]), mav.scaled_pressure_encode(
                ms(k), aux_at["baro_pressure_pa"][k] / 100.0, aux_at["diff_pressure_pa"][k] / 100.0,
                int(round(aux_at["baro_temperature_c"][k] * 100)), int(round(aux_at["air_temperature_c"][k] * 100))))
    for k in _pick(t, rates["SERVO_OUTPUT_RAW"]):
        ch = [int(x) for x in pwm[k]] + [0] * 8
        w.add(recv_us(boot[k]), mav.servo_output_raw_encode(us(k) & 0xFFFFFFFF, 0, *ch[:16]))
    for k in _pick(t, rates["WIND_COV"]):
        w.add(recv_us(boot[k]), mav.wind_cov_encode(us(k), wind[k, 0], wind[k, 1], 0.0, 0.5, 0.5,
                                                    float(home[2] - pos[k, 2]), 0.7, 0.7))
    if art.has(topics.LOG):
        for t_log, msg in art.messages(topics.LOG):
            text = str(msg.get("message", ""))
            if not text.startswith("excite:"):
                continue
            w.add(recv_us(float(t_log) + boot_offset_s), mav.statustext_encode(
                MAV_SEVERITY_INFO, _statustext(text).encode("ascii", "replace"), 0, 0))
    return w.write()


def _statustext(text: str) -> str:
    """A ``/log`` line ``excite: NAME CHANNEL t0-t1 s amplitude A [at V m/s]`` shortened to
    STATUSTEXT's 50 characters (``excite NAME CHANNEL t0-t1 s@V``)."""
    words = text.replace("excite:", "").split()
    if len(words) >= 3 and words[0] == "segment":
        out = "excite " + " ".join(words)
    else:
        v = f" @{words[-2]}" if "at" in words and len(words) >= 2 else ""
        out = f"excite {' '.join(words[:3])}s{v}"
    return out[:50]
