"""Export an fwctl flight MCAP as a PX4 ULog (through :func:`fwctl.io.ulog_writer.write_ulog`).

Every topic carries the full field set of its current PX4 message (:mod:`fwctl.io.px4_msgs`),
typed as PX4 types it; frames are PX4's (NED, body FRD, quaternions w-first); timestamps µs =
t_s · 10⁶ + ``start_us``. The estimate topics use the noisy SENSORS record when present (what a
real log holds), else the STATE truth; the ``*_groundtruth`` topics always hold the STATE truth,
as PX4 SITL logs the simulator's truth. Geodetic positions are the NED positions about the
flight's home (run metadata ``home``, :func:`fwctl.io.flight_reader.home_of`).

* estimate: ``vehicle_attitude``, ``vehicle_angular_velocity`` (+ ``xyz_derivative``),
  ``vehicle_acceleration``, ``sensor_combined``, ``vehicle_local_position`` (with
  ``ref_lat/ref_lon/ref_alt`` = home, ``xy_global``/``z_global`` and the validity flags set),
  ``vehicle_global_position``, raw ``airspeed`` and ``airspeed_validated`` (true, indicated =
  calibrated = TAS·√(ρ/ρ₀)), ``wind`` (horizontal: PX4 estimates no vertical wind),
  ``vehicle_air_data`` (ρ; the barometer's pressure and pressure altitude and the outside air
  temperature of ``/fwctl/sensors_aux`` when the flight has it, else the ISA pressure and
  temperature of the altitude);
* sensors, when the flight records its air data, magnetometer and GNSS (``/fwctl/sensors_aux``,
  ``/fwctl/gnss``): ``sensor_baro`` (Pa, °C of the board), ``differential_pressure`` (Pa, °C of
  the outside air), ``vehicle_magnetometer`` (Gauss, body FRD), and ``vehicle_gps_position`` at
  the receiver's rate (the recorded fixes: ``timestamp_sample`` the fix's own time, one latency
  before its ``timestamp``; eph/epv, satellites, fix type as recorded); without a GNSS record,
  ``vehicle_gps_position`` is the position estimate at 10 Hz as a 3D fix;
* setpoints: ``vehicle_attitude_setpoint`` (the reference attitude), ``vehicle_rates_setpoint``
  (the controller's body-rate setpoint), ``vehicle_local_position_setpoint`` (the reference
  position and velocity), ``tecs_status`` (reference airspeed and height rate against the
  flown ones; TECS internals fwctl has no counterpart for are NaN);
* outputs: ``vehicle_torque_setpoint`` / ``vehicle_thrust_setpoint`` (normalised roll, pitch,
  yaw and throttle of the applied inputs through the aircraft's PX4 actuator map,
  :meth:`fwctl.aircraft.ActuatorMap.to_controls`), ``actuator_servos`` (the allocation's servo
  outputs of :data:`fwctl.io.px4_outputs.PX4_FIXED_WING_LAYOUT`: left aileron, right aileron,
  elevator, rudder as servos 1–4, through :func:`fwctl.io.px4_outputs.servo_values`; unused servos
  NaN) and ``actuator_motors`` (motor 1 = throttle) — the same outputs the tlog export sends as
  servo PWM;
* ``vehicle_status`` (fixed wing, armed, OFFBOARD: the NMPC flies as an offboard controller),
  ``home_position`` (once);
* truth: ``vehicle_attitude_groundtruth``, ``vehicle_angular_velocity_groundtruth``,
  ``vehicle_local_position_groundtruth``, ``vehicle_global_position_groundtruth``;
* the identification windows (``/log`` lines ``excite: ...``) as 'L' logged messages (INFO).

Quantities fwctl does not model (estimator variances, GPS dilution, reset deltas) are NaN or
zero as PX4 documents for "not estimated". Parameters: ``SYS_AUTOSTART`` 2100 (PX4's generic
"Standard Plane"), ``MAV_TYPE`` 1 (fixed wing), the output and allocation parameters of the
outputs above (:func:`fwctl.io.px4_outputs.px4_output_params`: ``CA_AIRFRAME``, ``CA_ROTOR*``,
``CA_SV_CS{i}_TYPE`` / ``_TRQ_*``, ``PWM_MAIN_FUNC{n}``, ...), the envelope's airspeeds
(``FW_AIRSPD_MIN/TRIM/MAX``). Info: ``sys_name``,
``ver_sw`` / ``ver_sw_release`` (fwctl's version), ``ver_hw``, ``ver_data_format`` 2.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from fwctl import __version__
from fwctl.aircraft import Aircraft
from fwctl.errors import ArtifactError
from fwctl.io import px4_msgs, topics
from fwctl.io.flight_reader import home_of
from fwctl.io.log_types import P0_PA, R_AIR_J_KGK, RHO0_KG_M3, T0_K
from fwctl.io.mcap import Artifact, read_artifact
from fwctl.io.px4_outputs import px4_output_params, servo_values
from fwctl.io.ulog_writer import write_ulog
from fwctl.model.geodesy import ned_to_geodetic
from fwctl.model.rotation import R_to_euler, quat_to_R

PX4_VEHICLE_TYPE_FIXED_WING = 2
PX4_ARMING_STATE_ARMED = 2
PX4_NAV_STATE_OFFBOARD = 14
MAV_TYPE_FIXED_WING = 1
PX4_SYS_AUTOSTART_STANDARD_PLANE = 2100
GPS_EVERY = 10  # without a GNSS record: vehicle_gps_position at a tenth of the control rate
PX4_TEMPERATURE_SOURCE_AIRSPEED = 2  # vehicle_air_data.temperature_source
PX4_LOG_LEVEL_INFO = 6
STATUS_SAMPLES = 50  # vehicle_status messages over the flight
_ISA_LAPSE_K_M = 0.0065
_G0 = 9.80665


def _cols(table, names) -> np.ndarray:
    return np.column_stack([np.asarray(table[f], float) for f in names])


def _interp(t_src, values, t) -> np.ndarray:
    v = np.asarray(values, float)
    if v.ndim == 1:
        return np.interp(t, t_src, v)
    return np.column_stack([np.interp(t, t_src, v[:, k]) for k in range(v.shape[1])])


class _Topic:
    """Fills one topic: every field of its message, NaN/zero/false unless set."""

    def __init__(self, name: str, ts: np.ndarray):
        self.name = name
        self.ts = ts
        n = len(ts)
        self.data: dict[str, np.ndarray] = {"timestamp": ts}
        for typ, field, count in px4_msgs.ulog_fields(name)[1:]:
            shape = (n, count) if count else (n,)
            if typ.startswith("float"):
                self.data[field] = np.full(shape, np.nan)
            else:
                self.data[field] = np.zeros(shape, dtype=np.dtype(_NUMPY[typ]))
        if "timestamp_sample" in self.data:
            self.data["timestamp_sample"] = ts.copy()

    def set(self, **values) -> _Topic:
        for key, value in values.items():
            if key not in self.data:
                raise KeyError(f"{self.name} has no field {key}")
            target = self.data[key]
            self.data[key] = np.broadcast_to(np.asarray(value, dtype=target.dtype), target.shape).copy()
        return self


_NUMPY = {"bool": "bool", "int8": "int8", "uint8": "uint8", "int16": "int16", "uint16": "uint16",
          "int32": "int32", "uint32": "uint32", "int64": "int64", "uint64": "uint64"}


def _estimate(art: Artifact, aircraft: Aircraft, where) -> dict[str, np.ndarray]:
    """The estimate view: the SENSORS record, else the STATE truth (+ INPUT, WIND)."""
    if art.has(topics.SENSORS):
        s = art.table(topics.SENSORS)
        return {"t": np.asarray(s["t_s"], float), "q": _cols(s, ("qw", "qx", "qy", "qz")),
                "gyro": _cols(s, ("gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s")),
                "acc": _cols(s, ("accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2")),
                "pos": _cols(s, topics.POSITION_FIELDS), "vel": _cols(s, topics.VELOCITY_FIELDS),
                "tas": np.asarray(s["airspeed_m_s"], float), "wind": _cols(s, ("wind_n_m_s", "wind_e_m_s")),
                "rho": np.asarray(s["rho_kg_m3"], float),
                "u": _cols(s, ("delta_t", "delta_e_rad", "delta_a_rad", "delta_r_rad"))}
    if art.has(topics.STATE) and art.has(topics.INPUT):
        s = art.table(topics.STATE)
        t = np.asarray(s["t_s"], float)
        if art.has(topics.WIND):
            w = art.table(topics.WIND)
            wind = _interp(w["t_s"], _cols(w, ("est_wn_m_s", "est_we_m_s")), t)
        else:
            wind = np.zeros((len(t), 2))
        i = art.table(topics.INPUT)
        return {"t": t, "q": _cols(s, topics.QUATERNION_FIELDS), "gyro": _cols(s, topics.RATE_FIELDS),
                "acc": _cols(s, ("fx_m_s2", "fy_m_s2", "fz_m_s2")), "pos": _cols(s, topics.POSITION_FIELDS),
                "vel": _cols(s, topics.VELOCITY_FIELDS), "tas": np.asarray(s["airspeed_m_s"], float),
                "wind": wind, "rho": np.full(len(t), aircraft.environment.rho_kg_m3),
                "u": _interp(i["t_s"], _cols(i, topics.INPUT_FIELDS), t)}
    raise ArtifactError(f"needs {topics.SENSORS} or {topics.STATE} + {topics.INPUT} to export a ULog",
                        path=where)


def _release_code(version: str) -> int:
    """PX4's ver_sw_release encoding 0xMMmmppTT of ``major.minor.patch`` (type 0xFF = release)."""
    parts = [int(x) for x in re.findall(r"\d+", version)[:3]] + [0, 0, 0]
    return (parts[0] & 0xFF) << 24 | (parts[1] & 0xFF) << 16 | (parts[2] & 0xFF) << 8 | 0xFF


def _local_position(name, ts, t, pos, vel, yaw, home, valid=True) -> _Topic:
    acc = np.column_stack([np.gradient(vel[:, k], t) for k in range(3)]) if len(t) > 1 else np.zeros_like(vel)
    return _Topic(name, ts).set(
        xy_valid=valid, z_valid=valid, v_xy_valid=valid, v_z_valid=valid,
        x=pos[:, 0], y=pos[:, 1], z=pos[:, 2], delta_xy=0.0, delta_z=0.0, vx=vel[:, 0], vy=vel[:, 1],
        vz=vel[:, 2], z_deriv=vel[:, 2], delta_vxy=0.0, delta_vz=0.0, ax=acc[:, 0], ay=acc[:, 1], az=acc[:, 2],
        heading=yaw, unaided_heading=yaw, delta_heading=0.0, heading_good_for_control=True,
        xy_global=True, z_global=True, ref_timestamp=ts[0], ref_lat=home[0], ref_lon=home[1], ref_alt=home[2],
        dist_bottom=-pos[:, 2], dist_bottom_valid=False, vxy_max=0.0, vz_max=0.0, hagl_min=0.0, hagl_max=0.0)


def _global_position(name, ts, pos, vel, home) -> _Topic:
    lat, lon, alt = ned_to_geodetic(pos, home)
    return _Topic(name, ts).set(
        lat=lat, lon=lon, alt=alt, lat_lon_valid=True, alt_valid=True, alt_ellipsoid_valid=False,
        delta_alt=0.0, delta_terrain=0.0, terrain_alt=home[2], terrain_alt_valid=True,
        vel_n=vel[:, 0], vel_e=vel[:, 1], vel_d=vel[:, 2])


def px4_ulog_topics(art: Artifact, aircraft: Aircraft, *, start_us: int = 1_000_000) -> dict[str, dict[str, np.ndarray]]:
    """The ULog topics (name -> field arrays, module docstring) of the flight artifact ``art``."""
    where = art.path
    est = _estimate(art, aircraft, where)
    t = est["t"]
    if len(t) == 0:
        raise ArtifactError("flight has no samples to export", path=where)
    home = home_of(art)
    ts = _us(t, start_us)
    n = len(ts)
    q, gyro, acc, pos, vel, tas, rho, u = (est[k] for k in ("q", "gyro", "acc", "pos", "vel", "tas", "rho", "u"))
    wind2 = est["wind"]
    eul = R_to_euler(quat_to_R(q))
    ctl = aircraft.actuator_map.px4.to_controls(u, aircraft.actuators)
    ias = tas * np.sqrt(rho / RHO0_KG_M3)
    air_rel = vel[:, :2] - wind2
    ground_minus_wind = np.hypot(air_rel[:, 0], air_rel[:, 1])
    rates_dot = np.column_stack([np.gradient(gyro[:, k], t) for k in range(3)]) if n > 1 else np.zeros_like(gyro)
    alt = home[2] - pos[:, 2]
    temp_k = T0_K - _ISA_LAPSE_K_M * alt
    pressure = P0_PA * (temp_k / T0_K) ** (_G0 / (R_AIR_J_KGK * _ISA_LAPSE_K_M))

    out: list[_Topic] = [
        _Topic("vehicle_attitude", ts).set(q=q, delta_q_reset=0.0),
        _Topic("vehicle_angular_velocity", ts).set(xyz=gyro, xyz_derivative=rates_dot),
        _Topic("vehicle_acceleration", ts).set(xyz=acc),
        _Topic("sensor_combined", ts).set(gyro_rad=gyro, accelerometer_m_s2=acc,
                                          gyro_integral_dt=10_000 if n < 2 else int(round(np.median(np.diff(t)) * 1e6)),
                                          accelerometer_integral_dt=10_000 if n < 2 else int(round(np.median(np.diff(t)) * 1e6))),
        _local_position("vehicle_local_position", ts, t, pos, vel, eul[:, 2], home),
        _global_position("vehicle_global_position", ts, pos, vel, home),
        _Topic("airspeed", ts).set(indicated_airspeed_m_s=ias, true_airspeed_m_s=tas, confidence=1.0),
        _Topic("airspeed_validated", ts).set(
            indicated_airspeed_m_s=ias, calibrated_airspeed_m_s=ias, true_airspeed_m_s=tas,
            calibrated_ground_minus_wind_m_s=ground_minus_wind * np.sqrt(rho / RHO0_KG_M3),
            airspeed_source=1, airspeed_derivative_filtered=np.gradient(ias, t) if n > 1 else 0.0,
            throttle_filtered=u[:, 0], pitch_filtered=eul[:, 1],
            airspeed_sensor_measurement_valid=True, true_ground_minus_wind_m_s=ground_minus_wind),
        _Topic("wind", ts).set(windspeed_north=wind2[:, 0], windspeed_east=wind2[:, 1], variance_north=0.0,
                               variance_east=0.0),
    ]
    air_data = _Topic("vehicle_air_data", ts).set(baro_alt_meter=alt, baro_pressure_pa=pressure,
                                                  ambient_temperature=temp_k - 273.15, rho=rho)
    out.append(air_data)
    out += _sensors(art, t, start_us, air_data)
    if not art.has(topics.GNSS):
        gi = np.arange(0, n, GPS_EVERY)
        lat, lon, galt = ned_to_geodetic(pos[gi], home)
        out.append(_gps_position(ts[gi], ts[gi], lat, lon, galt, vel[gi]))
    out += _setpoints(art, t, ts, tas, vel, home)
    servo_out, motor_out = servo_values(ctl, px4_output_params(aircraft.has_rudder))
    servos = np.full((n, px4_msgs.field_count("actuator_servos", "control")), np.nan)
    servos[:, :servo_out.shape[1]] = servo_out
    motors = np.full((n, px4_msgs.field_count("actuator_motors", "control")), np.nan)
    motors[:, 0] = motor_out
    zeros3 = np.zeros((n, 3))
    out += [
        _Topic("vehicle_torque_setpoint", ts).set(xyz=ctl[:, :3], filtered_xyz=ctl[:, :3], g1_term=zeros3,
                                                  g2_term=zeros3, delta_xyz=zeros3),
        _Topic("vehicle_thrust_setpoint", ts).set(xyz=np.column_stack([ctl[:, 3], zeros3[:, :2]])),
        _Topic("actuator_servos", ts).set(control=servos),
        _Topic("actuator_motors", ts).set(control=motors),
    ]
    st = ts[:: max(1, n // STATUS_SAMPLES)]
    out.append(_Topic("vehicle_status", st).set(
        armed_time=ts[0], takeoff_time=ts[0], arming_state=PX4_ARMING_STATE_ARMED, nav_state_timestamp=ts[0],
        nav_state_user_intention=PX4_NAV_STATE_OFFBOARD, nav_state=PX4_NAV_STATE_OFFBOARD,
        valid_nav_states_mask=1 << PX4_NAV_STATE_OFFBOARD, can_set_nav_states_mask=1 << PX4_NAV_STATE_OFFBOARD,
        vehicle_type=PX4_VEHICLE_TYPE_FIXED_WING, system_type=MAV_TYPE_FIXED_WING, system_id=1, component_id=1,
        safety_off=True, power_input_valid=True, pre_flight_checks_pass=True))
    out.append(_Topic("home_position", ts[:1]).set(
        lat=home[0], lon=home[1], alt=home[2], x=0.0, y=0.0, z=0.0, yaw=0.0, valid_alt=True, valid_hpos=True,
        valid_lpos=True, update_count=1))
    out += _groundtruth(art, start_us, home)
    return {tp.name: tp.data for tp in out}


def _us(t_s, start_us: int) -> np.ndarray:
    return (np.round(np.asarray(t_s, float) * 1e6).astype(np.int64) + int(start_us)).astype(np.uint64)


def _gps_position(ts, ts_sample, lat, lon, alt, vel, **extra) -> _Topic:
    return _Topic("vehicle_gps_position", ts).set(
        timestamp_sample=ts_sample, latitude_deg=lat, longitude_deg=lon, altitude_msl_m=alt,
        vel_m_s=np.hypot(vel[:, 0], vel[:, 1]), vel_n_m_s=vel[:, 0], vel_e_m_s=vel[:, 1], vel_d_m_s=vel[:, 2],
        cog_rad=np.arctan2(vel[:, 1], vel[:, 0]), vel_ned_valid=True, antenna_offset_x=0.0,
        antenna_offset_y=0.0, antenna_offset_z=0.0, **{"fix_type": 3, **extra})


def _sensors(art: Artifact, t, start_us: int, air_data: _Topic) -> list[_Topic]:
    """``sensor_baro``, ``differential_pressure``, ``vehicle_magnetometer`` (from SENSORS_AUX) and
    ``vehicle_gps_position`` (the GNSS fixes at the receiver's rate), when the flight has them;
    ``air_data`` (vehicle_air_data) takes the barometer's readings."""
    out: list[_Topic] = []
    if art.has(topics.SENSORS_AUX):
        a = art.table(topics.SENSORS_AUX)
        ta = _us(a["t_s"], start_us)
        air_data.set(baro_pressure_pa=np.interp(t, a["t_s"], a["baro_pressure_pa"]),
                     baro_alt_meter=np.interp(t, a["t_s"], a["baro_altitude_m"]),
                     ambient_temperature=np.interp(t, a["t_s"], a["air_temperature_c"]),
                     temperature_source=PX4_TEMPERATURE_SOURCE_AIRSPEED)
        out += [
            _Topic("sensor_baro", ta).set(pressure=a["baro_pressure_pa"], temperature=a["baro_temperature_c"]),
            _Topic("differential_pressure", ta).set(differential_pressure_pa=a["diff_pressure_pa"],
                                                    temperature=a["air_temperature_c"]),
            _Topic("vehicle_magnetometer", ta).set(
                magnetometer_ga=_cols(a, ("mag_x_gauss", "mag_y_gauss", "mag_z_gauss"))),
        ]
    if art.has(topics.GNSS):
        g = art.table(topics.GNSS)
        out.append(_gps_position(
            _us(g["t_s"], start_us), _us(g["sample_t_s"], start_us), g["lat_deg"], g["lon_deg"], g["alt_m"],
            _cols(g, ("vn_m_s", "ve_m_s", "vd_m_s")), fix_type=g["fix_type"], eph=g["eph_m"], epv=g["epv_m"],
            satellites_used=g["satellites"]))
    return out


def _logged(art: Artifact, start_us: int) -> list[tuple[int, int, str]]:
    """The identification windows (``/log`` lines ``excite: ...``) as 'L' messages (INFO)."""
    if not art.has(topics.LOG):
        return []
    return [(int(_us([t_log], start_us)[0]), PX4_LOG_LEVEL_INFO, str(m.get("message", "")))
            for t_log, m in art.messages(topics.LOG) if str(m.get("message", "")).startswith("excite:")]


def _setpoints(art: Artifact, t, ts, tas, vel, home) -> list[_Topic]:
    """Attitude, rate, position and TECS setpoints from REFERENCE and COMMAND (when recorded)."""
    out: list[_Topic] = []
    n = len(t)
    thrust = np.full(n, np.nan)
    if art.has(topics.COMMAND):
        c = art.table(topics.COMMAND)
        rates = _interp(c["t_s"], _cols(c, ("p_sp_rad_s", "q_sp_rad_s", "r_sp_rad_s")), t)
        thrust = _interp(c["t_s"], np.asarray(c["thrust_sp"], float), t)
        thrust_body = np.column_stack([thrust, np.zeros(n), np.zeros(n)])
        out.append(_Topic("vehicle_rates_setpoint", ts).set(roll=rates[:, 0], pitch=rates[:, 1], yaw=rates[:, 2],
                                                            thrust_body=thrust_body))
    if not art.has(topics.REFERENCE):
        return out
    r = art.table(topics.REFERENCE)
    rq = _interp(r["t_s"], _cols(r, topics.QUATERNION_FIELDS), t)
    rq /= np.linalg.norm(rq, axis=1, keepdims=True)
    reul = R_to_euler(quat_to_R(rq))
    rpos = _interp(r["t_s"], _cols(r, topics.POSITION_FIELDS), t)
    rvel = _interp(r["t_s"], _cols(r, topics.VELOCITY_FIELDS), t)
    rtas = _interp(r["t_s"], np.asarray(r["airspeed_m_s"], float), t)
    thrust_body = np.column_stack([thrust, np.zeros(n), np.zeros(n)])
    out.append(_Topic("vehicle_attitude_setpoint", ts).set(
        roll_body=reul[:, 0], pitch_body=reul[:, 1], yaw_body=reul[:, 2], yaw_sp_move_rate=0.0, q_d=rq,
        thrust_body=thrust_body))
    out.append(_Topic("vehicle_local_position_setpoint", ts).set(
        x=rpos[:, 0], y=rpos[:, 1], z=rpos[:, 2], yaw=reul[:, 2], vx=rvel[:, 0], vy=rvel[:, 1], vz=rvel[:, 2],
        thrust=thrust_body))
    tas_dot = np.gradient(tas, t) if n > 1 else np.zeros(n)
    rtas_dot = np.gradient(rtas, t) if n > 1 else np.zeros(n)
    out.append(_Topic("tecs_status", ts).set(
        altitude_sp=home[2] - rpos[:, 2], altitude_sp_filtered=home[2] - rpos[:, 2],
        height_rate_setpoint=-rvel[:, 2], height_rate=-vel[:, 2], true_airspeed_sp=rtas,
        true_airspeed_filtered=tas, true_airspeed_derivative_sp=rtas_dot, true_airspeed_derivative=tas_dot,
        true_airspeed_derivative_raw=tas_dot, throttle_sp=thrust, pitch_sp_rad=reul[:, 1], mode=0))
    return out


def _groundtruth(art: Artifact, start_us: int, home) -> list[_Topic]:
    """The ``*_groundtruth`` topics from the STATE truth (none without STATE)."""
    if not art.has(topics.STATE):
        return []
    s = art.table(topics.STATE)
    t = np.asarray(s["t_s"], float)
    if len(t) == 0:
        return []
    ts = _us(t, start_us)
    q = _cols(s, topics.QUATERNION_FIELDS)
    pos, vel, om = _cols(s, topics.POSITION_FIELDS), _cols(s, topics.VELOCITY_FIELDS), _cols(s, topics.RATE_FIELDS)
    om_dot = _cols(s, ("p_dot_rad_s2", "q_dot_rad_s2", "r_dot_rad_s2"))
    yaw = R_to_euler(quat_to_R(q))[:, 2]
    return [
        _Topic("vehicle_attitude_groundtruth", ts).set(q=q, delta_q_reset=0.0),
        _Topic("vehicle_angular_velocity_groundtruth", ts).set(xyz=om, xyz_derivative=om_dot),
        _local_position("vehicle_local_position_groundtruth", ts, t, pos, vel, yaw, home),
        _global_position("vehicle_global_position_groundtruth", ts, pos, vel, home),
    ]


def px4_params(art: Artifact, aircraft: Aircraft) -> dict[str, float | int]:
    """The ULog parameters of the export (module docstring)."""
    env = aircraft.envelope
    params: dict[str, float | int] = {
        "SYS_AUTOSTART": PX4_SYS_AUTOSTART_STANDARD_PLANE, "MAV_TYPE": MAV_TYPE_FIXED_WING, "MAV_SYS_ID": 1,
        **px4_output_params(aircraft.has_rudder),
        "FW_AIRSPD_MIN": float(env.airspeed_min_m_s), "FW_AIRSPD_MAX": float(env.airspeed_max_m_s),
    }
    if env.cruise_airspeed_m_s > 0:
        params["FW_AIRSPD_TRIM"] = float(env.cruise_airspeed_m_s)
    return params


def px4_info(aircraft: Aircraft) -> dict[str, str | int]:
    """The ULog info messages of the export (module docstring)."""
    return {"sys_name": "fwctl", "ver_hw": "FWCTL_SIM", "ver_sw": f"fwctl-{__version__}",
            "ver_sw_release": _release_code(__version__), "ver_data_format": 2, "sys_toolchain": "python",
            "fwctl_aircraft": aircraft.name}


def export_px4_ulog(mcap_path: str | Path, aircraft: Aircraft, out_path: str | Path, *,
                    start_us: int = 1_000_000) -> None:
    """Write ``out_path`` (ULog) from the fwctl flight MCAP ``mcap_path`` (module docstring)."""
    art = read_artifact(mcap_path)
    tlist = px4_ulog_topics(art, aircraft, start_us=start_us)
    formats = {name: px4_msgs.ulog_fields(name)[1:] for name in tlist}
    write_ulog(out_path, tlist, params=px4_params(art, aircraft), info=px4_info(aircraft), formats=formats,
               logged=_logged(art, start_us))
