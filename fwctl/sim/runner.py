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
from fwctl.control.config import NMPCConfig
from fwctl.control.nmpc import NMPC
from fwctl.io.flight_artifact import FlightRecorder, FlightRun
from fwctl.model.geodesy import DEFAULT_HOME
from fwctl.plan.plan import Plan
from fwctl.plan.planner import make_plan
from fwctl.sim.closed_loop import Scenario, SimStats, run

DEFAULT_AIRCRAFT = "aerosonde"
DEFAULT_MISSION = {"shape": "circle", "radius_m": 150.0, "airspeed_m_s": 22.0, "altitude_m": 100.0}
DEFAULT_WIND_NED = (0.0, 8.0, 0.0)  # 8 m/s towards east


def default_plan(aircraft: Aircraft, *, airspeed_m_s: float | None = None) -> Plan:
    """The built-in mission: a 150 m circle at 100 m altitude, 22 m/s (or the aircraft's cruise
    airspeed when 22 m/s lies outside its envelope)."""
    env = aircraft.envelope
    V = airspeed_m_s or DEFAULT_MISSION["airspeed_m_s"]
    if not (env.airspeed_min_m_s <= V <= env.airspeed_max_m_s):
        V = env.cruise_airspeed_m_s
    return make_plan(aircraft, shape="circle", airspeed_m_s=V, altitude_m=DEFAULT_MISSION["altitude_m"],
                     shape_options={"radius_m": DEFAULT_MISSION["radius_m"]})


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
             home: tuple[float, float, float] = DEFAULT_HOME, live: Any = None) -> SimOutcome:
    """Fly ``plan`` under ``scenario`` with the NMPC and write the flight artifact ``output``
    (:mod:`fwctl.io.flight_artifact`).

    ``plant_aircraft``: the simulated aircraft when it differs from the plan's (the controller's
    model); ``excitation(t) -> (4,)``: manoeuvres added to the commands; ``progress(step,
    n_steps)``: called every step; ``labels``: stored with the flight (over the defaults
    aircraft, sampling, actuation, wind_m_s, seed); ``controller``: an NMPC to reuse; ``home``:
    the geodetic origin (lat_deg, lon_deg, altitude_m AMSL) of the flight's NED frame, recorded
    in the artifact (maps, the ULog export); ``live``: a live view
    (:class:`fwctl.io.live.FoxgloveLive`) that receives every message of the artifact as it is
    written.
    """
    cfg = nmpc_config or NMPCConfig()
    ac = plan.aircraft
    mpc = controller or NMPC(ac, cfg, control_period_s=scenario.control_period_s)
    lab = {"aircraft": ac.name, "sampling": scenario.sampling, "actuation": scenario.actuation,
           "wind_m_s": round(float(np.linalg.norm(scenario.wind_ned)), 3), "seed": scenario.seed}
    lab.update(labels or {})
    flight_run = FlightRun(
        aircraft=ac, plant_aircraft=plant_aircraft, labels=lab, scenario=scenario.as_dict(),
        nmpc={"horizon_steps": mpc.N, "horizon_s": cfg.horizon_s, "rk4_substeps": mpc.substeps,
              "mode": cfg.mode, "u_ref": cfg.u_ref, "weights": cfg.weights.__dict__},
        plan=plan.summary(), command_line=command_line, home=tuple(float(v) for v in home))
    recorder = FlightRecorder(output, flight_run, plan.sample(), horizon_every=scenario.horizon_every,
                              pose_every=scenario.pose_every, live=live)
    try:
        stats = run(plan, scenario, nmpc_config=cfg, plant_aircraft=plant_aircraft, controller=mpc,
                    recorder=recorder, progress=progress, excitation=excitation)
        if stats.interrupted and recorder.steps == 0:
            raise KeyboardInterrupt  # nothing flown: nothing to keep
        summary = solver_summary(stats.solve_times_s, stats.sqp_iterations)
        summary.update(fallbacks=stats.fallbacks, not_converged=stats.not_converged, interrupted=stats.interrupted)
        recorder.write_summary(summary)
    except KeyboardInterrupt:
        recorder.close_interrupted()
        raise
    except BaseException:
        recorder.abort()
        raise
    path = recorder.close()
    return SimOutcome(path=path, stats=stats, build_info=mpc.build_info, solver=summary)
