"""``simulate``: one function that flies a plan and writes the flight MCAP (what ``fwctl sim`` calls).

The MCAP is written atomically: it appears only when complete, and an interrupted flight
(Ctrl-C) still leaves a valid file holding everything flown up to the interruption.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fwctl import __version__
from fwctl.aircraft import Aircraft, aircraft_to_toml
from fwctl.control.config import NMPCConfig
from fwctl.control.nmpc import NMPC
from fwctl.io import topics
from fwctl.io.mcap import ArtifactWriter
from fwctl.plan.plan import Plan
from fwctl.plan.planner import make_plan
from fwctl.sim.closed_loop import Scenario, SimStats, run
from fwctl.sim.recorder import FlightRecorder, solver_summary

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
    path: Path | None
    stats: SimStats
    build_info: dict
    solver: dict


def simulate(plan: Plan, scenario: Scenario, output: str | Path, *, nmpc_config: NMPCConfig | None = None,
             plant_aircraft: Aircraft | None = None, excitation=None, progress=None, labels: dict | None = None,
             command_line: str | None = None, controller: NMPC | None = None) -> SimOutcome:
    cfg = nmpc_config or NMPCConfig()
    ac = plan.aircraft
    mpc = controller or NMPC(ac, cfg, control_period_s=scenario.control_period_s)
    lab = {"aircraft": ac.name, "sampling": scenario.sampling, "actuation": scenario.actuation,
           "wind_m_s": round(float(np.linalg.norm(scenario.wind_ned)), 3), "seed": scenario.seed}
    lab.update(labels or {})
    meta = {
        "aircraft": ac.name,
        "plant_aircraft": (plant_aircraft or ac).name,
        "labels": json.dumps(lab),
        "alpha_stall_rad": repr(ac.alpha_stall_rad),
        "input_lower": json.dumps(ac.input_lower.tolist()),
        "input_upper": json.dumps(ac.input_upper.tolist()),
        "scenario": json.dumps(scenario.as_dict()),
        "nmpc": json.dumps({"horizon_steps": mpc.N, "horizon_s": cfg.horizon_s, "rk4_substeps": mpc.substeps,
                            "mode": cfg.mode, "u_ref": cfg.u_ref, "weights": cfg.weights.__dict__}),
        "plan": json.dumps(plan.summary(), default=float),
        "fwctl_version": __version__,
    }
    if command_line is not None:
        meta["command_line"] = command_line
    writer = ArtifactWriter(str(output), kind="sim", metadata=meta)
    try:
        writer.attach(topics.ATTACHMENT_AIRCRAFT, aircraft_to_toml(ac).encode(), "application/toml")
        if plant_aircraft is not None:
            writer.attach("plant_aircraft.toml", aircraft_to_toml(plant_aircraft).encode(), "application/toml")
        writer.attach(topics.ATTACHMENT_SCENARIO, json.dumps(scenario.as_dict(), indent=1).encode(),
                      "application/json")
        rec = FlightRecorder(writer, rho=ac.environment.rho_kg_m3, horizon_every=scenario.horizon_every,
                             pose_every=scenario.pose_every)
        table = plan.sample()
        rec.write_static(table)
        from fwctl.io.mcap import write_rows

        write_rows(writer, topics.PLAN_REFERENCE, topics.REFERENCE_SCHEMA, topics.REFERENCE_FIELDS,
                   table["t_s"], np.column_stack([table[f] for f in topics.REFERENCE_FIELDS]))
        stats = run(plan, scenario, nmpc_config=cfg, plant_aircraft=plant_aircraft, controller=mpc, recorder=rec,
                    progress=progress, excitation=excitation)
        summary = solver_summary(stats.solve_times_s, stats.sqp_iterations)
        summary.update(fallbacks=stats.fallbacks, not_converged=stats.not_converged, interrupted=stats.interrupted)
        writer.add_metadata("fwctl.sim_summary", {k: json.dumps(v) for k, v in summary.items()})
    except KeyboardInterrupt:
        writer.close()
        raise
    except BaseException:
        writer.abort()
        raise
    path = writer.close()
    return SimOutcome(path=path, stats=stats, build_info=mpc.build_info, solver=summary)
