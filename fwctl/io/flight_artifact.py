"""The flight artifact (``flight.mcap`` of ``fwctl sim``): its writer.

:class:`FlightRecorder` writes a simulated flight: run metadata and attachments, flat fwctl.*
rows (Plot-ready) and Foxglove 3D topics. Topics (see :mod:`fwctl.io.topics`): STATE, REFERENCE,
INPUT, COMMAND, WIND, SOLVER, SENSORS every control step; ``/aircraft/pose`` every ``pose_every``
steps; the NMPC prediction as a LINE_STRIP on ``/nmpc/horizon`` every ``horizon_every`` steps;
the flown path (decimated, 1 Hz) on ``/aircraft/path``; the planned path once on
``/reference/path`` and its dense reference rows on ``/plan/reference``; fallbacks on ``/log``.
For Foxglove's Map panel, the aircraft's geodetic position (the NED position about the run's
``home``) on ``/aircraft/fix`` every ``pose_every`` steps and the planned path as a GeoJSON line on
``/reference/geojson``.

:func:`fwctl.io.flight_reader.flight_from_artifact` / :func:`~fwctl.io.flight_reader.load_flight`
read such a file back into a :class:`~fwctl.score.flight.Flight` (also importable from here); the
reader lives apart so that reading a flight imports nothing the writer needs.

Run metadata (``fwctl.run``) of a flight, as written and read here: ``aircraft`` and
``plant_aircraft`` (names), ``labels`` (JSON object), ``alpha_stall_rad`` (a number),
``input_lower`` / ``input_upper`` (JSON lists of 4 in the order
:data:`fwctl.model.layout.INPUT`, null = unknown), ``scenario``, ``nmpc`` and ``plan``
(JSON objects describing the run), ``home`` (JSON [lat_deg, lon_deg, alt_m]: the geodetic
origin of the NED positions), ``plant`` (a JSON object: kind, name, step, version of a plant
other than the built-in one, e.g. JSBSim; absent for the built-in plant), and ``controller``
(a JSON object) for a flight not flown by the NMPC. The closing record
``fwctl.sim_summary`` holds the solver summary, one JSON value per key.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from fwctl.aircraft import Aircraft, aircraft_to_toml
from fwctl.io import foxglove as fx
from fwctl.io import topics
from fwctl.io.flight_reader import (  # noqa: F401  (the reader's names, importable from here too)
    flight_from_artifact,
    home_of,
    load_flight,
    path_from_reference_rows,
)
from fwctl.io.mcap import ArtifactWriter, write_rows
from fwctl.model.geodesy import DEFAULT_HOME, ned_to_geodetic
from fwctl.model.layout import STATE, rotation_from_state
from fwctl.model.rotation import R_to_euler, R_to_quat

SIM_SUMMARY = "fwctl.sim_summary"
"""Metadata record written when the flight ends: solver summary, one JSON value per key."""

FLUSH_EVERY_S = 1.0
"""Flight time (s) between two flushes of a flight artifact: what a killed run can lose."""

EXCITATION = "fwctl.excitation"
"""Metadata record of an identification flight: ``windows`` (JSON list of the manoeuvres flown:
name, channel, start_s, end_s, amplitude, airspeed_m_s) and ``segments`` (JSON list of
[start_s, airspeed_m_s] of each trim-airspeed segment; empty for one airspeed). The same
windows are on ``/log`` as INFO lines ``excite: NAME CHANNEL t0-t1 s ...``."""

ATTACHMENT_PLANT_AIRCRAFT = "plant_aircraft.toml"
"""Attachment holding the simulated aircraft when it differs from the controller's model."""


# --- writer -------------------------------------------------------------------------------------

class SolveResult(Protocol):
    """What the recorder reads of one NMPC solve (:class:`fwctl.control.nmpc.ControlResult`)."""

    u: np.ndarray  # applied first input (4,), order INPUT
    solve_time_s: float
    sqp_iterations: int
    qp_iterations: int
    status: int
    cost: float
    primal_residual: float
    stationarity: float
    fallback: bool
    predicted_states: np.ndarray  # (N+1, nx), STATE layout


class PlantMeasurements(Protocol):
    """The plant's air data and accelerations at a state (:meth:`fwctl.sim.plant.Plant.measure`)."""

    airspeed_m_s: float
    alpha_rad: float
    beta_rad: float
    specific_force_body: np.ndarray  # (3,) m/s², body FRD
    omega_dot: np.ndarray  # (3,) rad/s², body FRD


class ReferenceSample(Protocol):
    """The sampled reference horizon (:class:`fwctl.control.sampling.SampledHorizon`)."""

    reference: Mapping[str, np.ndarray]  # REFERENCE_FIELDS columns at the nodes; node 0 is "now"


class SensorModel(Protocol):
    """A noisy sensor view of the truth (:class:`fwctl.sim.sensors.SensorModel`); when it has an
    ``aux`` model (:class:`fwctl.sim.sensors.AuxiliarySensors`: ``setup()`` and ``measure(t,
    truth) -> (aux row, GNSS row or None)``), its air data, magnetometer and GNSS are recorded too."""

    def measure(self, truth: Mapping[str, object]) -> Mapping[str, float]: ...


@dataclass(frozen=True)
class FlightRun:
    """What a flight artifact records about its run besides the time series.

    ``aircraft``: the controller's model; ``plant_aircraft``: the simulated aircraft when it
    differs (else None); ``labels``: sweep parameters (str -> JSON value); ``scenario``,
    ``nmpc``, ``plan``: JSON-ready descriptions of the scenario, the NMPC set-up and the plan;
    ``command_line``: replaces the one taken from ``sys.argv`` when given; ``plant``: a JSON-ready
    description of a plant other than the built-in one (its ``name`` becomes ``plant_aircraft``);
    ``controller``: a JSON-ready description of a controller other than the NMPC (the PX4-style
    baseline's name and parameters), written as the ``controller`` metadata key when given.
    ``home``: the geodetic origin (lat_deg, lon_deg, altitude_m AMSL) of the NED positions
    (default :data:`fwctl.model.geodesy.DEFAULT_HOME`).
    """

    aircraft: Aircraft
    labels: Mapping[str, Any]
    scenario: Mapping[str, Any]
    nmpc: Mapping[str, Any]
    plan: Mapping[str, Any]
    plant_aircraft: Aircraft | None = None
    command_line: str | None = None
    plant: Mapping[str, Any] | None = None
    controller: Mapping[str, Any] | None = None
    home: tuple[float, float, float] = DEFAULT_HOME

    def metadata(self) -> dict[str, str]:
        """The run metadata (``fwctl.run``, str -> str) of the artifact (module docstring)."""
        ac = self.aircraft
        meta = {
            "aircraft": ac.name,
            "plant_aircraft": (self.plant_aircraft or ac).name,
            "labels": json.dumps(dict(self.labels)),
            "alpha_stall_rad": repr(ac.alpha_stall_rad),
            "input_lower": json.dumps(ac.input_lower.tolist()),
            "input_upper": json.dumps(ac.input_upper.tolist()),
            "scenario": json.dumps(dict(self.scenario)),
            "nmpc": json.dumps(dict(self.nmpc)),
            "plan": json.dumps(dict(self.plan), default=float),
            "home": json.dumps([float(v) for v in self.home]),
        }
        if self.command_line is not None:
            meta["command_line"] = self.command_line
        if self.plant is not None:
            meta["plant_aircraft"] = str(self.plant["name"])
            meta["plant"] = json.dumps(dict(self.plant), default=float)
        if self.controller is not None:
            meta["controller"] = json.dumps(dict(self.controller))
        return meta


class FlightRecorder:
    """Writes one flight artifact atomically (see :class:`~fwctl.io.mcap.ArtifactWriter`).

    Opening writes the run metadata, the aircraft (and plant aircraft) TOML and the scenario as
    attachments, the world→ned transform, the planned path and the plan's dense reference rows
    ``plan_table`` (columns :data:`~fwctl.io.topics.REFERENCE_FIELDS` and ``t_s``, s). Then
    :meth:`record` once per control step, :meth:`log` for events, :meth:`write_summary` and
    :meth:`close` (or :meth:`abort`: no file). ``horizon_every`` / ``pose_every``: write the NMPC
    prediction / the aircraft pose every that many steps; ``path_every_s``: spacing (s) of the
    flown-path poses; ``live``: a live view (:class:`fwctl.io.live.FoxgloveLive`) that gets
    every message too; ``kind``: the artifact kind (``"sim"``, or ``"fly"`` for a flown flight);
    ``flush_every_s``: flight time (s) between two flushes of the file.

    Every ``flush_every_s`` of flight time (after a whole step) the open chunk is ended and
    handed to the operating system (:meth:`ArtifactWriter.flush`), so a run killed without a
    chance to close the file (SIGKILL, power to the process cut) leaves a ``.partial`` that
    :func:`~fwctl.io.mcap.read_artifact` recovers up to at most that much flight before the kill.
    """

    def __init__(self, path: str | Path, run: FlightRun, plan_table: Mapping[str, np.ndarray], *,
                 horizon_every: int = 10, pose_every: int = 5, path_every_s: float = 1.0,
                 live: Any = None, kind: str = "sim", flush_every_s: float = FLUSH_EVERY_S):
        if not (flush_every_s > 0 and np.isfinite(flush_every_s)):
            raise ValueError(f"flush_every_s must be a positive number of seconds, got {flush_every_s!r}")
        self.w = ArtifactWriter(str(path), kind=kind, metadata=run.metadata(), live=live)
        self.flush_every_s = float(flush_every_s)
        self._next_flush_t: float | None = None
        self.rho = run.aircraft.environment.rho_kg_m3
        self.horizon_every = max(1, horizon_every)
        self.pose_every = max(1, pose_every)
        self.path_every_s = path_every_s
        self.home = tuple(float(v) for v in run.home)
        self._k = 0
        self._path: list[tuple[np.ndarray, np.ndarray]] = []
        self._next_path_t = 0.0
        try:
            self._write_run(run)
            self._write_plan(plan_table)
            self.w.flush()  # the run and the plan are on disk before the first step
        except BaseException:  # interrupted or failed before any step: no flight, no file
            self.w.abort()
            raise

    def _write_run(self, run: FlightRun) -> None:
        w = self.w
        w.attach(topics.ATTACHMENT_AIRCRAFT, aircraft_to_toml(run.aircraft).encode(), "application/toml")
        if run.plant_aircraft is not None:
            w.attach(ATTACHMENT_PLANT_AIRCRAFT, aircraft_to_toml(run.plant_aircraft).encode(),
                     "application/toml")
        w.attach(topics.ATTACHMENT_SCENARIO, json.dumps(dict(run.scenario), indent=1).encode(),
                 "application/json")

    def _write_plan(self, plan_table: Mapping[str, np.ndarray]) -> None:
        """The world→ned transform, the planned path (positions and attitudes, at most ~2000
        poses; and as a GeoJSON line about the home for the Map panel) and the plan's reference
        rows. The rows keep their plan time in ``t_s`` but are logged at flight time 0 (when the
        flight knew them), so that a plan longer than the flight does not stretch the timeline."""
        w = self.w
        w.write_message(topics.TF, "foxglove.FrameTransform", fx.frame_transform_world_ned(0.0), 0.0)
        pts = np.column_stack([plan_table[f] for f in topics.POSITION_FIELDS])
        qs = np.column_stack([plan_table[f] for f in topics.QUATERNION_FIELDS])
        step = max(1, len(pts) // 2000)
        w.write_message(topics.REFERENCE_PATH, "foxglove.PosesInFrame",
                        fx.poses_in_frame(0.0, pts[::step], qs[::step]), 0.0)
        good = pts[::step][np.all(np.isfinite(pts[::step]), axis=1)]
        if len(good) >= 2:
            lat, lon, alt = ned_to_geodetic(good, self.home)
            w.write_message(topics.REFERENCE_GEOJSON, "foxglove.GeoJSON",
                            fx.geojson_line(lat, lon, alt, {"name": "reference path"}), 0.0)
        write_rows(w, topics.PLAN_REFERENCE, topics.REFERENCE_SCHEMA, topics.REFERENCE_FIELDS,
                   plan_table["t_s"], np.column_stack([plan_table[f] for f in topics.REFERENCE_FIELDS]),
                   log_time_s=0.0)

    def log(self, t: float, text: str, level: str = "WARNING") -> None:
        """A text event at flight time ``t`` (s) on ``/log``."""
        self.w.write_message(topics.LOG, "foxglove.Log", fx.log_message(t, level, text), t)

    def record(self, *, t: float, x: np.ndarray, x_hat: np.ndarray, u_applied: np.ndarray, u_cmd: np.ndarray,
               omega_sp: np.ndarray, wind: np.ndarray, wind_est: np.ndarray, sampled: ReferenceSample,
               result: SolveResult, meas: PlantMeasurements, sensors: SensorModel | None) -> None:
        """One control step at flight time ``t`` (s).

        ``x``: true plant state (:data:`fwctl.model.layout.STATE`); ``u_applied``: inputs the
        plant received, ``u_cmd``: what the controller asked for (order ``INPUT``); ``omega_sp``:
        body-rate set-point (rad/s, FRD); ``wind`` / ``wind_est``: true and estimated wind (NED,
        towards, m/s); ``sampled.reference``: the reference row (columns REFERENCE_FIELDS);
        ``result``: the NMPC solve (``u``, solver statistics, ``predicted_states``), or None for a
        controller without a solver (no SOLVER row, no horizon; the thrust setpoint is the
        commanded throttle); ``meas``:
        the plant's air data, specific force and angular acceleration; ``sensors``: a sensor
        model whose ``measure`` gives the SENSORS row, or None. ``x_hat`` is not recorded.
        """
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
        thrust = float(result.u[0]) if result is not None else float(u_cmd[0])
        w.write_row(topics.COMMAND, topics.COMMAND_SCHEMA, topics.COMMAND_FIELDS,
                    (*u_cmd, *omega_sp, thrust), t)
        w.write_row(topics.WIND, topics.WIND_SCHEMA, topics.WIND_FIELDS, (*wind, *wind_est), t)
        if result is not None:
            w.write_row(topics.SOLVER, topics.SOLVER_SCHEMA, topics.SOLVER_FIELDS, (
                result.solve_time_s, result.sqp_iterations, result.qp_iterations, result.status, result.cost,
                result.primal_residual, result.stationarity, int(result.fallback)), t)
        if sensors is not None:
            m = sensors.measure({"q_wxyz": q, "omega_body": om, "specific_force_body": meas.specific_force_body,
                                 "p_ned": p, "v_ned": v, "airspeed": meas.airspeed_m_s, "wind_est_ned": wind_est,
                                 "rho": self.rho, "inputs": u_applied})
            w.write_row(topics.SENSORS, topics.SENSORS_SCHEMA, topics.SENSORS_FIELDS,
                        tuple(m[f] for f in topics.SENSORS_FIELDS), t)
            aux_model = getattr(sensors, "aux", None)
            if aux_model is not None:
                if self._k == 0:
                    self.add_metadata(topics.METADATA_SENSORS, aux_model.setup(home=self.home))
                aux, fix = aux_model.measure(t, {"p_ned": p, "v_ned": v, "q_wxyz": q, "rho": self.rho,
                                                 "airspeed_meas": m["airspeed_m_s"]})
                w.write_row(topics.SENSORS_AUX, topics.SENSORS_AUX_SCHEMA, topics.SENSORS_AUX_FIELDS,
                            tuple(aux[f] for f in topics.SENSORS_AUX_FIELDS), t)
                if fix is not None:
                    w.write_row(topics.GNSS, topics.GNSS_SCHEMA, topics.GNSS_FIELDS,
                                tuple(fix[f] for f in topics.GNSS_FIELDS), t)
        self._write_3d(t, p, q, None if result is None else result.predicted_states)
        self._k += 1
        if self._next_flush_t is None:
            self._next_flush_t = t + self.flush_every_s
        elif t >= self._next_flush_t - 1e-9:
            self.w.flush()
            self._next_flush_t = t + self.flush_every_s

    def _write_3d(self, t: float, p: np.ndarray, q: np.ndarray, predicted_states: np.ndarray | None) -> None:
        """The Foxglove 3D topics of one step: pose, NMPC horizon, flown path (decimated)."""
        w = self.w
        if self._k % self.pose_every == 0:
            w.write_message(topics.AIRCRAFT_POSE, "foxglove.PoseInFrame", fx.pose_in_frame(t, p, q), t)
            if np.all(np.isfinite(p)):
                lat, lon, alt = ned_to_geodetic(p, self.home)
                w.write_message(topics.LOCATION, "foxglove.LocationFix",
                                fx.location_fix(t, float(lat), float(lon), float(alt)), t)
        if predicted_states is not None and self._k % self.horizon_every == 0:
            pts = predicted_states[:, 0:3]
            if np.all(np.isfinite(pts)):
                w.write_message(topics.HORIZON, "foxglove.SceneUpdate",
                                fx.line_strip_scene(t, "nmpc_horizon", pts, (0.1, 0.8, 0.2, 1.0)), t)
        if t >= self._next_path_t:
            self._path.append((p.copy(), q.copy()))
            self._next_path_t = t + self.path_every_s
            pts = np.array([a for a, _ in self._path])
            qs = np.array([b for _, b in self._path])
            w.write_message(topics.FLOWN_PATH, "foxglove.PosesInFrame", fx.poses_in_frame(t, pts, qs), t)

    def add_metadata(self, name: str, record: Mapping[str, Any]) -> None:
        """A metadata record ``name`` of the flight (one JSON value per key), e.g.
        :data:`EXCITATION` (the identification manoeuvres flown)."""
        self.w.add_metadata(name, {k: json.dumps(v) for k, v in record.items()})

    def write_summary(self, summary: Mapping[str, Any]) -> None:
        """The solver summary of the whole flight (:data:`SIM_SUMMARY`, one JSON value per key)."""
        self.w.add_metadata(SIM_SUMMARY, {k: json.dumps(v) for k, v in summary.items()})

    def close(self) -> Path | None:
        """Seal the file and rename it onto its path; returns the path (None when aborted).
        Safe from a KeyboardInterrupt handler (see :meth:`ArtifactWriter.close`)."""
        return self.w.close()

    def abort(self) -> None:
        """Stop writing and delete the partial file (nothing appears at the path)."""
        self.w.abort()

    @property
    def steps(self) -> int:
        """Control steps recorded so far."""
        return self._k

    def close_interrupted(self) -> Path | None:
        """End an interrupted flight: seal what was flown when at least one step was recorded
        (:meth:`close`); otherwise write nothing, so an existing file at the path stays as it was
        (returns None)."""
        if self._k == 0:
            self.w.abort()
            return None
        return self.w.close()
