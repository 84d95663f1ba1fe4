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
* ``vehicle_status.vehicle_type = 2`` (fixed wing).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.errors import ArtifactError
from fwctl.io import topics
from fwctl.io.log_types import RHO0_KG_M3
from fwctl.io.mcap import read_artifact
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
    write_ulog(out_path, tlist, info={"sys_name": "fwctl", "ver_hw": "fwctl_sim",
                                      "fwctl_aircraft": aircraft.name})
