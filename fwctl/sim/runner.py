"""``simulate``: one function that flies a plan and writes the flight MCAP (what ``fwctl sim`` calls).

The MCAP is written atomically: it appears only when complete, and an interrupted flight
(Ctrl-C) still leaves a valid file holding everything flown up to the interruption.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.errors import ConfigError
from fwctl.control.config import NMPCConfig
from fwctl.control.nmpc import NMPC
from fwctl.control.px4.gains import fitted_params
from fwctl.control.px4.params import Px4Params
from fwctl.io.flight_artifact import EXCITATION, FlightRecorder, FlightRun
from fwctl.model.geodesy import DEFAULT_HOME
from fwctl.plan.plan import Plan
from fwctl.plan.planner import make_plan
from fwctl.sim.closed_loop import Scenario, SimStats, run
from fwctl.sim.defaults import CONTROLLERS, DEFAULT_AIRCRAFT, DEFAULT_MISSION, DEFAULT_WIND_NED  # noqa: F401
from fwctl.sim.excitation import ExcitationProgram, identification_program, parse_excitation, schedule_program
from fwctl.sim.plant import PlantBlock
from fwctl.sim.px4 import run_px4


def default_plan(aircraft: Aircraft, *, airspeed_m_s: float | None = None) -> Plan:
    """The built-in mission (:data:`fwctl.sim.defaults.DEFAULT_MISSION`): a 150 m circle at 100 m
    altitude, 22 m/s (or the aircraft's cruise airspeed when 22 m/s lies outside its envelope),
    widened to the radius of a 30° bank in still air where 150 m would need more."""
    env = aircraft.envelope
    V = airspeed_m_s or DEFAULT_MISSION["airspeed_m_s"]
    if not (env.airspeed_min_m_s <= V <= env.airspeed_max_m_s):
        V = env.cruise_airspeed_m_s
    g = aircraft.environment.gravity_m_s2
    radius = max(DEFAULT_MISSION["radius_m"], V**2 / (g * np.tan(np.radians(DEFAULT_MISSION["max_bank_deg"]))))
    return make_plan(aircraft, shape="circle", airspeed_m_s=V, altitude_m=DEFAULT_MISSION["altitude_m"],
                     shape_options={"radius_m": round(float(radius), 1)})


IDENTIFICATION_BANK_DEG = 15.0
IDENTIFICATION_ALTITUDE_M = 150.0


def identification_plan(aircraft: Aircraft, airspeeds_m_s: Sequence[float] | None = None) -> Plan:
    """The identification flights' mission: a circle at 150 m whose radius needs 15° of bank at
    the fastest of ``airspeeds_m_s`` (default cruise) in still air, so the manoeuvres start from
    near wings-level flight and the heading (and the wind relative to the body) turns slowly."""
    env = aircraft.envelope
    speeds = tuple(airspeeds_m_s or (env.cruise_airspeed_m_s,))
    v_max = max(speeds)
    radius = max(v_max**2 / (aircraft.environment.gravity_m_s2 * np.tan(np.radians(IDENTIFICATION_BANK_DEG))), 100.0)
    return make_plan(aircraft, shape="circle", airspeed_m_s=speeds[0], altitude_m=IDENTIFICATION_ALTITUDE_M,
                     shape_options={"radius_m": round(float(radius), 1)})


def excitation_program(spec: str | None, aircraft: Aircraft, *, airspeeds_m_s: Sequence[float] | None = None,
                       amplitude_scale: float = 1.0, duration_s: float | None = None) -> ExcitationProgram | None:
    """The program of ``fwctl sim --excite SPEC [--excite-airspeeds ...]``: None for ``none``;
    the named manoeuvres in turn (:func:`identification_program`), at each airspeed of
    ``airspeeds_m_s`` in turn when given (:func:`schedule_program`). ``multisine`` alone at one
    airspeed spans the flight's ``duration_s`` (:func:`default_excitation`); at several airspeeds
    it is the per-axis multisines in turn."""
    names = parse_excitation(spec)
    if not names:
        if airspeeds_m_s:
            raise ConfigError("--excite-airspeeds needs manoeuvres (--excite)")
        return None
    if airspeeds_m_s:
        return schedule_program(names, aircraft, airspeeds_m_s, amplitude_scale=amplitude_scale)
    return identification_program(names, aircraft, amplitude_scale=amplitude_scale, duration_s=duration_s)


def uses_identification_plan(spec: str | None, airspeeds_m_s: Sequence[float] | None) -> bool:
    """Whether ``fwctl sim --excite SPEC`` without ``--plan`` flies :func:`identification_plan`
    (every manoeuvre but the historical ``multisine`` at one airspeed, which keeps the built-in
    mission)."""
    names = parse_excitation(spec)
    return bool(names) and (names != ("multisine",) or bool(airspeeds_m_s))


@dataclass
class SimOutcome:
    """What :func:`simulate` did: the MCAP written (None if aborted), the closed loop's
    statistics, the NMPC's build information and the solver summary (:func:`solver_summary`)."""

    path: Path | None
    stats: SimStats
    build_info: dict
    solver: dict


def solver_summary(times_s: Sequence[float], iterations: Sequence[float]) -> dict:
    """Median, 99th percentile and max solve time (ms), mean SQP iterations and the number of
    steps, from per-step solve times (s) and iteration counts; empty without steps."""
    t = np.asarray(times_s, dtype=float) * 1e3
    if t.size == 0:
        return {}
    return {"solve_time_median_ms": float(np.median(t)), "solve_time_p99_ms": float(np.percentile(t, 99)),
            "solve_time_max_ms": float(t.max()), "sqp_iterations_mean": float(np.mean(iterations)),
            "steps": int(t.size)}


def simulate(plan: Plan, scenario: Scenario, output: str | Path, *, nmpc_config: NMPCConfig | None = None,
             plant_aircraft: Aircraft | None = None, excitation: Callable[[float], np.ndarray] | None = None,
             progress: Callable[[int, int], None] | None = None, labels: Mapping[str, object] | None = None,
             command_line: str | None = None, controller: NMPC | None = None,
             plant: PlantBlock | None = None, program: ExcitationProgram | None = None,
             controller_kind: str = "nmpc", px4_params: Px4Params | None = None,
             home: tuple[float, float, float] = DEFAULT_HOME, live: Any = None) -> SimOutcome:
    """Fly ``plan`` under ``scenario`` with the NMPC (``controller_kind`` "nmpc") or the PX4-style
    baseline ("px4", with ``px4_params``, default: PX4's defaults fitted to the plan's aircraft,
    :func:`fwctl.control.px4.gains.fitted_params`) and write the flight artifact ``output``
    (:mod:`fwctl.io.flight_artifact`). The flight's labels carry ``controller``; a PX4-style
    flight's ``sampling`` label is "px4" (it samples no reference), so that it is a column of
    its own in a sweep's pivot.

    ``plant_aircraft``: the simulated aircraft when it differs from the plan's (the controller's
    model); ``excitation(t) -> (4,)``: manoeuvres added to the commands; ``progress(step,
    n_steps)``: called every step; ``labels``: stored with the flight (over the defaults
    aircraft, sampling, actuation, wind_m_s, seed, and for another plant block: plant and its
    version); ``controller``: an NMPC to reuse; ``plant``: a plant block replacing the built-in
    plant (e.g. :class:`fwctl.sim.jsbsim_plant.JSBSimPlant`), described in the run metadata;
    ``program``: an identification program (:func:`fwctl.sim.excitation.identification_program`,
    instead of ``excitation``) whose manoeuvre windows and airspeed segments the flight records
    (metadata :data:`fwctl.io.flight_artifact.EXCITATION` and INFO lines on ``/log``) and whose
    airspeed schedule it flies; ``home``: the geodetic origin (lat_deg, lon_deg, altitude_m AMSL)
    of the flight's NED frame, recorded in the artifact (maps, the ULog export); ``live``: a live
    view (:class:`fwctl.io.live.FoxgloveLive`) that receives every message of the artifact as it
    is written.
    """
    if controller_kind not in CONTROLLERS:
        raise ConfigError(f"unknown controller {controller_kind!r} (known: {', '.join(CONTROLLERS)})")
    if controller_kind == "px4":
        if program is not None:
            raise ConfigError("identification programs fly with the NMPC only (--controller nmpc)")
        return _simulate_px4(plan, scenario, output, plant_aircraft=plant_aircraft, excitation=excitation,
                             progress=progress, labels=labels, command_line=command_line, plant=plant,
                             params=px4_params or fitted_params(plan.aircraft))
    schedule = ()
    if program is not None:
        if excitation is not None:
            raise ValueError("give an excitation or a program, not both")
        n = int(round(scenario.duration_s / scenario.control_period_s))
        excitation = program.signal.on_grid(scenario.control_period_s, n)
        schedule = program.segments
    cfg = nmpc_config or NMPCConfig()
    ac = plan.aircraft
    mpc = controller or NMPC(ac, cfg, control_period_s=scenario.control_period_s)
    lab = {"aircraft": ac.name, "controller": "nmpc", "sampling": scenario.sampling, "actuation": scenario.actuation,
           "wind_m_s": round(float(np.linalg.norm(scenario.wind_ned)), 3), "seed": scenario.seed}
    plant_desc = None
    if plant is not None:
        plant_desc = plant.description()
        lab["plant"] = plant_desc["name"]
        if "jsbsim_version" in plant_desc:
            lab["jsbsim_version"] = plant_desc["jsbsim_version"]
    lab.update(labels or {})
    flight_run = FlightRun(
        aircraft=ac, plant_aircraft=plant_aircraft, labels=lab, scenario=scenario.as_dict(),
        nmpc={"horizon_steps": mpc.N, "horizon_s": cfg.horizon_s, "rk4_substeps": mpc.substeps,
              "mode": cfg.mode, "u_ref": cfg.u_ref, "weights": cfg.weights.__dict__},
        plan=plan.summary(), command_line=command_line, plant=plant_desc,
        home=tuple(float(v) for v in home))
    recorder = FlightRecorder(output, flight_run, plan.sample(), horizon_every=scenario.horizon_every,
                              pose_every=scenario.pose_every, live=live)
    def fly() -> SimStats:
        if program is not None:
            recorder.add_metadata(EXCITATION, {"windows": [w.as_dict() for w in program.windows],
                                               "segments": [list(seg) for seg in program.segments]})
            for t0, v in program.segments:
                recorder.log(t0, f"excite: segment trim airspeed {v:g} m/s from {t0:.2f} s", level="INFO")
            for w in program.windows:
                recorder.log(w.start_s, w.text(), level="INFO")
        return run(plan, scenario, nmpc_config=cfg, plant_aircraft=plant_aircraft, controller=mpc,
                   recorder=recorder, progress=progress, excitation=excitation, plant=plant,
                   airspeed_schedule=schedule)

    def summarize(stats: SimStats) -> dict:
        summary = solver_summary(stats.solve_times_s, stats.sqp_iterations)
        summary.update(fallbacks=stats.fallbacks, not_converged=stats.not_converged, interrupted=stats.interrupted)
        return summary

    path, stats, summary = _fly_recorded(recorder, fly, summarize)
    return SimOutcome(path=path, stats=stats, build_info=mpc.build_info, solver=summary)


def _fly_recorded(recorder: FlightRecorder, fly: Callable[[], SimStats], summarize: Callable[[SimStats], dict]):
    """Fly (``fly()``) into ``recorder`` and close it: (path, statistics, summary). The summary
    record is written after the flight; an interrupt keeps what was flown (nothing when no step
    was), any other failure writes nothing."""
    try:
        stats = fly()
        if stats.interrupted and recorder.steps == 0:
            raise KeyboardInterrupt  # nothing flown: nothing to keep
        summary = summarize(stats)
        recorder.write_summary(summary)
    except KeyboardInterrupt:
        recorder.close_interrupted()
        raise
    except BaseException:
        recorder.abort()
        raise
    return recorder.close(), stats, summary


def _simulate_px4(plan: Plan, scenario: Scenario, output: str | Path, *, plant_aircraft, excitation, progress,
                  labels, command_line, plant, params: Px4Params) -> SimOutcome:
    """:func:`simulate` with the PX4-style baseline (no solver: the summary counts steps only)."""
    ac = plan.aircraft
    lab = {"aircraft": ac.name, "controller": "px4", "sampling": "px4", "actuation": "rates",
           "wind_m_s": round(float(np.linalg.norm(scenario.wind_ned)), 3), "seed": scenario.seed}
    plant_desc = None
    if plant is not None:
        plant_desc = plant.description()
        lab["plant"] = plant_desc["name"]
    lab.update(labels or {})
    flight_run = FlightRun(aircraft=ac, plant_aircraft=plant_aircraft, labels=lab, scenario=scenario.as_dict(),
                           nmpc={}, plan=plan.summary(), command_line=command_line, plant=plant_desc,
                           controller={"name": "px4", "params": params.as_dict()})
    recorder = FlightRecorder(output, flight_run, plan.sample(), horizon_every=scenario.horizon_every,
                              pose_every=scenario.pose_every)
    path, stats, summary = _fly_recorded(recorder, lambda: run_px4(
        plan, scenario, params, plant_aircraft=plant_aircraft, recorder=recorder, progress=progress,
        excitation=excitation, plant=plant), lambda st: {"steps": st.steps, "interrupted": st.interrupted})
    return SimOutcome(path=path, stats=stats, build_info={"controller": "px4"}, solver=summary)
