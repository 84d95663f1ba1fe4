"""Writes a simulated flight to MCAP: flat fwctl.* rows (Plot-ready) and Foxglove 3D topics.

Topics (see :mod:`fwctl.io.topics`): STATE, REFERENCE, INPUT, COMMAND, WIND, SOLVER, SENSORS
every control step; ``/aircraft/pose`` every ``pose_every`` steps; the NMPC prediction as a
LINE_STRIP on ``/nmpc/horizon`` every ``horizon_every`` steps; the flown path (decimated,
1 Hz) on ``/aircraft/path``; the planned path once on ``/reference/path``; fallbacks on ``/log``.
"""

from __future__ import annotations

import numpy as np

from fwctl.io import foxglove as fx
from fwctl.io import topics
from fwctl.io.mcap import ArtifactWriter
from fwctl.model.layout import STATE, rotation_from_state
from fwctl.model.rotation import R_to_euler, R_to_quat


class FlightRecorder:
    def __init__(self, writer: ArtifactWriter, *, rho: float, horizon_every: int = 10, pose_every: int = 5,
                 path_every_s: float = 1.0):
        self.w = writer
        self.rho = rho
        self.horizon_every = max(1, horizon_every)
        self.pose_every = max(1, pose_every)
        self.path_every_s = path_every_s
        self._k = 0
        self._path: list[tuple[np.ndarray, np.ndarray]] = []
        self._next_path_t = 0.0

    def write_static(self, plan_table: dict) -> None:
        """The world→ned transform and the planned path (positions and attitudes)."""
        self.w.write_message(topics.TF, "foxglove.FrameTransform", fx.frame_transform_world_ned(0.0), 0.0)
        pts = np.column_stack([plan_table["north_m"], plan_table["east_m"], plan_table["down_m"]])
        qs = np.column_stack([plan_table["qw"], plan_table["qx"], plan_table["qy"], plan_table["qz"]])
        step = max(1, len(pts) // 2000)
        self.w.write_message(topics.REFERENCE_PATH, "foxglove.PosesInFrame",
                             fx.poses_in_frame(0.0, pts[::step], qs[::step]), 0.0)

    def log(self, t: float, text: str, level: str = "WARNING") -> None:
        self.w.write_message(topics.LOG, "foxglove.Log", fx.log_message(t, level, text), t)

    def record(self, *, t, x, x_hat, u_applied, u_cmd, omega_sp, wind, wind_est, sampled, result, meas, sensors):
        w = self.w
        R = rotation_from_state(x)
        q = R_to_quat(R)
        eul = R_to_euler(R)
        p, v, om = STATE.get(x, "p"), STATE.get(x, "v"), STATE.get(x, "omega")
        w.write_row(topics.STATE, topics.STATE_SCHEMA, topics.STATE_FIELDS, (
            *p, *v, *q, *om, meas.airspeed_m_s, meas.alpha_rad, meas.beta_rad, *eul,
            *meas.specific_force_body, *meas.omega_dot), t)
        ref = sampled.reference
        w.write_row(topics.REFERENCE, topics.REFERENCE_SCHEMA, topics.REFERENCE_FIELDS,
                    tuple(float(ref[f][0]) for f in topics.REFERENCE_FIELDS), t)
        w.write_row(topics.INPUT, topics.INPUT_SCHEMA, topics.INPUT_FIELDS, tuple(u_applied), t)
        thrust = float(result.u[0])
        w.write_row(topics.COMMAND, topics.COMMAND_SCHEMA, topics.COMMAND_FIELDS,
                    (*u_cmd, *omega_sp, thrust), t)
        w.write_row(topics.WIND, topics.WIND_SCHEMA, topics.WIND_FIELDS, (*wind, *wind_est), t)
        w.write_row(topics.SOLVER, topics.SOLVER_SCHEMA, topics.SOLVER_FIELDS, (
            result.solve_time_s, result.sqp_iterations, result.qp_iterations, result.status, result.cost,
            result.primal_residual, result.stationarity, int(result.fallback)), t)
        if sensors is not None:
            m = sensors.measure({"q_wxyz": q, "omega_body": om, "specific_force_body": meas.specific_force_body,
                                 "p_ned": p, "v_ned": v, "airspeed": meas.airspeed_m_s, "wind_est_ned": wind_est,
                                 "rho": self.rho, "inputs": u_applied})
            w.write_row(topics.SENSORS, topics.SENSORS_SCHEMA, topics.SENSORS_FIELDS,
                        tuple(m[f] for f in topics.SENSORS_FIELDS), t)
        if self._k % self.pose_every == 0:
            w.write_message(topics.AIRCRAFT_POSE, "foxglove.PoseInFrame", fx.pose_in_frame(t, p, q), t)
        if self._k % self.horizon_every == 0:
            pts = result.predicted_states[:, 0:3]
            if np.all(np.isfinite(pts)):
                w.write_message(topics.HORIZON, "foxglove.SceneUpdate",
                                fx.line_strip_scene(t, "nmpc_horizon", pts, (0.1, 0.8, 0.2, 1.0)), t)
        if t >= self._next_path_t:
            self._path.append((p.copy(), q.copy()))
            self._next_path_t = t + self.path_every_s
            pts = np.array([a for a, _ in self._path])
            qs = np.array([b for _, b in self._path])
            w.write_message(topics.FLOWN_PATH, "foxglove.PosesInFrame", fx.poses_in_frame(t, pts, qs), t)
        self._k += 1


def solver_summary(times_s, iterations) -> dict:
    t = np.asarray(times_s, dtype=float) * 1e3
    if t.size == 0:
        return {}
    return {"solve_time_median_ms": float(np.median(t)), "solve_time_p99_ms": float(np.percentile(t, 99)),
            "solve_time_max_ms": float(t.max()), "sqp_iterations_mean": float(np.mean(iterations)),
            "steps": int(t.size)}

