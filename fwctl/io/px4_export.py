"""Export an fwctl flight MCAP as a PX4 ULog (through :func:`fwctl.io.ulog_writer.write_ulog`).

Mapping (frames unchanged: NED, body FRD, quaternions w-first; timestamps µs = t_s · 10⁶ +
``start_us``). The noisy SENSORS topic is used when present (what a real log holds), else the
STATE truth:

* ``vehicle_attitude.q[0..3]``; ``vehicle_angular_velocity.xyz[0..2]`` (gyro, rad/s);
* ``vehicle_acceleration.xyz`` and ``sensor_combined.accelerometer_m_s2`` / ``gyro_rad``
  (specific force, m/s², body FRD);
* ``vehicle_local_position.x,y,z,vx,vy,vz`` (NED);
* ``airspeed_validated.true_airspeed_m_s`` (+ indicated = TAS·√(ρ/ρ₀));
* ``wind.windspeed_north/east`` (air-mass velocity, "towards"; PX4 has no vertical wind);
* ``vehicle_air_data.rho``;
* ``actuator_controls_0.control[0..3]`` = roll, pitch, yaw, throttle through the aircraft's
  PX4 actuator map (:meth:`fwctl.aircraft.ActuatorMap.to_controls`);
* ``actuator_servos.control[0..7]`` / ``actuator_motors.control[0..7]`` (PX4 ≥ 1.14: the
  allocation's servo and motor outputs, NaN = unused) with the output and allocation parameters
  of :func:`fwctl.io.px4_outputs.px4_output_params` (``CA_SV_CS{i}_TYPE``, ``PWM_MAIN_FUNC{n}``, …);
* ``vehicle_status.vehicle_type = 2`` (fixed wing);
* with the flight's air data, magnetometer and GNSS (``/fwctl/sensors_aux``, ``/fwctl/gnss``):
  ``sensor_baro.pressure`` (Pa) / ``temperature`` (°C), ``vehicle_air_data.baro_pressure_pa`` /
  ``baro_alt_meter`` / ``baro_temp_celcius``, ``differential_pressure.differential_pressure_pa`` /
  ``temperature``, ``vehicle_magnetometer.magnetometer_ga[3]`` (body FRD), and
  ``vehicle_gps_position`` at the receiver's rate (PX4 ≤ 1.13 layout: ``lat``/``lon`` degE7,
  ``alt`` mm AMSL, ``vel_n/e/d_m_s``, ``eph``, ``epv``, ``fix_type``, ``satellites_used``,
  ``timestamp_sample`` the fix's own time, one latency before its ``timestamp``);
* the identification windows (``/log`` lines ``excite: ...``) as 'L' logged messages (INFO).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.errors import ArtifactError
from fwctl.io import topics
from fwctl.io.log_types import RHO0_KG_M3
from fwctl.io.mcap import read_artifact
from fwctl.io.px4_outputs import px4_output_params, servo_values
from fwctl.io.ulog_writer import write_ulog

PX4_VEHICLE_TYPE_FIXED_WING = 2


def export_px4_ulog(mcap_path: str | Path, aircraft: Aircraft, out_path: str | Path, *,
                    start_us: int = 1_000_000) -> None:
    """Write ``out_path`` (ULog) from the fwctl flight MCAP ``mcap_path`` (module docstring)."""
    art = read_artifact(mcap_path)
    if art.has(topics.SENSORS):
        s = art.table(topics.SENSORS)
        t = s["t_s"]
        q = np.column_stack([s["qw"], s["qx"], s["qy"], s["qz"]])
        gyro = np.column_stack([s["gyro_x_rad_s"], s["gyro_y_rad_s"], s["gyro_z_rad_s"]])
        acc = np.column_stack([s["accel_x_m_s2"], s["accel_y_m_s2"], s["accel_z_m_s2"]])
        pos = np.column_stack([s["north_m"], s["east_m"], s["down_m"]])
        vel = np.column_stack([s["vn_m_s"], s["ve_m_s"], s["vd_m_s"]])
        tas = s["airspeed_m_s"]
        wind = np.column_stack([s["wind_n_m_s"], s["wind_e_m_s"]])
        rho = s["rho_kg_m3"]
        u = np.column_stack([s["delta_t"], s["delta_e_rad"], s["delta_a_rad"], s["delta_r_rad"]])
    elif art.has(topics.STATE) and art.has(topics.INPUT):
        s = art.table(topics.STATE)
        t = s["t_s"]
        q = np.column_stack([s["qw"], s["qx"], s["qy"], s["qz"]])
        gyro = np.column_stack([s["p_rad_s"], s["q_rad_s"], s["r_rad_s"]])
        acc = np.column_stack([s["fx_m_s2"], s["fy_m_s2"], s["fz_m_s2"]])
        pos = np.column_stack([s["north_m"], s["east_m"], s["down_m"]])
        vel = np.column_stack([s["vn_m_s"], s["ve_m_s"], s["vd_m_s"]])
        tas = s["airspeed_m_s"]
        if art.has(topics.WIND):
            w = art.table(topics.WIND)
            wind = np.column_stack([np.interp(t, w["t_s"], w["est_wn_m_s"]), np.interp(t, w["t_s"], w["est_we_m_s"])])
        else:
            wind = np.zeros((len(t), 2))
        rho = np.full(len(t), aircraft.environment.rho_kg_m3)
        i = art.table(topics.INPUT)
        u = np.column_stack([np.interp(t, i["t_s"], i[f]) for f in topics.INPUT_FIELDS])
    else:
        raise ArtifactError(f"needs {topics.SENSORS} or {topics.STATE} + {topics.INPUT} to export a ULog",
                            path=mcap_path)
    if len(t) == 0:
        raise ArtifactError("flight has no samples to export", path=mcap_path)
    ts = (np.round(np.asarray(t) * 1e6).astype(np.int64) + int(start_us)).astype(np.uint64)
    ctl = aircraft.actuator_map.px4.to_controls(u, aircraft.actuators)
    n = len(ts)
    status_ts = ts[:: max(1, n // 50)]
    tlist = {
        "vehicle_attitude": {"timestamp": ts, "q": q.astype(np.float32)},
        "vehicle_angular_velocity": {"timestamp": ts, "xyz": gyro.astype(np.float32)},
        "vehicle_acceleration": {"timestamp": ts, "xyz": acc.astype(np.float32)},
        "sensor_combined": {"timestamp": ts, "gyro_rad": gyro.astype(np.float32),
                            "accelerometer_m_s2": acc.astype(np.float32)},
        "vehicle_local_position": {"timestamp": ts, "x": pos[:, 0].astype(np.float32),
                                   "y": pos[:, 1].astype(np.float32), "z": pos[:, 2].astype(np.float32),
                                   "vx": vel[:, 0].astype(np.float32), "vy": vel[:, 1].astype(np.float32),
                                   "vz": vel[:, 2].astype(np.float32)},
        "airspeed_validated": {"timestamp": ts, "true_airspeed_m_s": tas.astype(np.float32),
                               "indicated_airspeed_m_s": (tas * np.sqrt(rho / RHO0_KG_M3)).astype(np.float32)},
        "wind": {"timestamp": ts, "windspeed_north": wind[:, 0].astype(np.float32),
                 "windspeed_east": wind[:, 1].astype(np.float32)},
        "vehicle_air_data": {"timestamp": ts, "rho": rho.astype(np.float32)},
        "actuator_controls_0": {"timestamp": ts, "control": ctl.astype(np.float32)},
        "vehicle_status": {"timestamp": status_ts,
                           "vehicle_type": np.full(len(status_ts), PX4_VEHICLE_TYPE_FIXED_WING, dtype=np.uint8)},
    }
    params = px4_output_params(aircraft.has_rudder)
    servos, motor = servo_values(ctl, params)
    sv = np.full((n, 8), np.nan, dtype=np.float32)
    sv[:, :servos.shape[1]] = servos
    mo = np.full((n, 8), np.nan, dtype=np.float32)
    mo[:, 0] = motor
    tlist["actuator_servos"] = {"timestamp": ts, "control": sv}
    tlist["actuator_motors"] = {"timestamp": ts, "control": mo}

    def us(x):
        return (np.round(np.asarray(x, dtype=float) * 1e6).astype(np.int64) + int(start_us)).astype(np.uint64)

    if art.has(topics.SENSORS_AUX):
        a = art.table(topics.SENSORS_AUX)
        ta = us(a["t_s"])
        tlist["sensor_baro"] = {"timestamp": ta, "pressure": a["baro_pressure_pa"].astype(np.float32),
                                "temperature": a["baro_temperature_c"].astype(np.float32)}
        tlist["vehicle_air_data"].update(
            baro_pressure_pa=np.interp(t, a["t_s"], a["baro_pressure_pa"]).astype(np.float32),
            baro_alt_meter=np.interp(t, a["t_s"], a["baro_altitude_m"]).astype(np.float32),
            baro_temp_celcius=np.interp(t, a["t_s"], a["baro_temperature_c"]).astype(np.float32))
        tlist["differential_pressure"] = {"timestamp": ta,
                                          "differential_pressure_pa": a["diff_pressure_pa"].astype(np.float32),
                                          "temperature": a["air_temperature_c"].astype(np.float32)}
        tlist["vehicle_magnetometer"] = {"timestamp": ta, "magnetometer_ga": np.column_stack(
            [a["mag_x_gauss"], a["mag_y_gauss"], a["mag_z_gauss"]]).astype(np.float32)}
    if art.has(topics.GNSS):
        g = art.table(topics.GNSS)
        tlist["vehicle_gps_position"] = {
            "timestamp": us(g["t_s"]), "timestamp_sample": us(g["sample_t_s"]),
            "lat": np.round(g["lat_deg"] * 1e7).astype(np.int32), "lon": np.round(g["lon_deg"] * 1e7).astype(np.int32),
            "alt": np.round(g["alt_m"] * 1e3).astype(np.int32), "eph": g["eph_m"].astype(np.float32),
            "epv": g["epv_m"].astype(np.float32), "vel_n_m_s": g["vn_m_s"].astype(np.float32),
            "vel_e_m_s": g["ve_m_s"].astype(np.float32), "vel_d_m_s": g["vd_m_s"].astype(np.float32),
            "fix_type": g["fix_type"].astype(np.uint8), "satellites_used": g["satellites"].astype(np.uint8)}
    logged = []
    if art.has(topics.LOG):
        logged = [(int(us([tl])[0]), 6, str(m.get("message", ""))) for tl, m in art.messages(topics.LOG)
                  if str(m.get("message", "")).startswith("excite:")]
    write_ulog(out_path, tlist, params=params, logged=logged,
               info={"sys_name": "fwctl", "ver_hw": "fwctl_sim", "fwctl_aircraft": aircraft.name})
