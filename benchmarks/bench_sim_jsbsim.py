"""Wall time of a 60 s flight on the JSBSim plant against the same flight on the built-in plant
(target: JSBSim ≤ 1.5 × built-in).

    python benchmarks/bench_sim_jsbsim.py [--aircraft c172p] [--plant jsbsim:c172p] [--repeat 3]
                                          [--duration 60] [--plant-dt 0.008333]

The same flight twice: the NMPC with the fwctl model ``--aircraft`` on a level circle of the
radius of a 30° bank at its cruise airspeed, wind-triangle sampling, 30 % of cruise wind
towards east, the whole ``fwctl sim`` pipeline (NMPC to convergence, sensors, MCAP recording)
with the solver build cached; the plant is the built-in one (the model itself, 1 kHz) or JSBSim
(``--plant``, its own step). Reported per plant: the wall time of the flight (median and max over
the repeats; the first round warms the caches and is not counted; the two plants alternate in
every round and the ratio is the median of the rounds' ratios) and the wall time of one
``plant.step`` call (median and p99 over every control period of the repeats), with the machine
described.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from fwctl.aircraft import load_aircraft
from fwctl.model.layout import STATE
from fwctl.plan.planner import make_plan
from fwctl.sim.closed_loop import Scenario
from fwctl.sim.jsbsim_plant import JSBSimPlant, jsbsim_version
from fwctl.sim.plant import Plant
from fwctl.sim.runner import simulate

from _machine import describe_machine  # benchmarks/ is the script directory


class TimedPlant:
    """A plant block that times every ``step`` of the plant it wraps (and otherwise is it)."""

    def __init__(self, plant):
        self.plant = plant
        self.step_s: list[float] = []

    def __getattr__(self, name):
        return getattr(self.plant, name)

    @property
    def x(self):
        return self.plant.x

    def step(self, actuators, u_cmd, duration_s, wind_fn):
        t0 = time.perf_counter()
        u = self.plant.step(actuators, u_cmd, duration_s, wind_fn)
        self.step_s.append(time.perf_counter() - t0)
        return u


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--aircraft", default="c172p", help="the NMPC's model (fwctl aircraft name or TOML)")
    ap.add_argument("--plant", default="jsbsim:c172p")
    ap.add_argument("--plant-dt", type=float, default=1.0 / 120.0, help="JSBSim's step, s")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=60.0)
    a = ap.parse_args()
    machine = describe_machine()
    machine["jsbsim"] = jsbsim_version()
    print("machine:", json.dumps(machine))
    ac = load_aircraft(a.aircraft)
    V = ac.envelope.cruise_airspeed_m_s
    radius = V * V / (ac.environment.gravity_m_s2 * math.tan(math.radians(30.0)))
    plan = make_plan(ac, shape="circle", airspeed_m_s=V, altitude_m=300.0, shape_options={"radius_m": radius})
    wind = (0.0, 0.3 * V, 0.0)
    print(f"\nflight: {ac.name} NMPC, {radius:.0f} m circle at {V:g} m/s, wind {wind} m/s, wind-triangle, "
          f"{a.duration:g} s at 100 Hz")
    print("\n| plant | plant step s | wall median s | wall max s | plant.step median ms | plant.step p99 ms "
          "| NMPC median ms |")
    print("|---|---|---|---|---|---|---|")
    names = ("builtin", a.plant)
    dts = {"builtin": 0.001, a.plant: a.plant_dt}  # plant step, s
    walls = {n: [] for n in names}
    steps = {n: [] for n in names}
    solver = {}
    with tempfile.TemporaryDirectory() as tmp:
        # the plants alternate within each repeat, so that a machine whose speed drifts (it does,
        # by 2x within minutes on a shared host) shows in both alike; the ratio is taken per repeat
        for k in range(a.repeat + 1):  # the first round warms the build caches and is not counted
            for name in names:
                dt = dts[name]
                scn = Scenario(duration_s=a.duration, wind_ned=wind, sampling="wind-triangle", plant_dt_s=dt)
                if name == "builtin":
                    inner = Plant(ac, np.zeros(STATE.size), dt_s=dt, period_s=scn.control_period_s)
                else:
                    inner = JSBSimPlant(name, dt_s=dt)
                plant = TimedPlant(inner)
                t0 = time.perf_counter()
                out = simulate(plan, scn, Path(tmp) / f"{k}.mcap", plant=plant)
                if k > 0:
                    walls[name].append(time.perf_counter() - t0)
                    steps[name] += plant.step_s
                    solver[name] = out.solver
    for name in names:
        st = np.array(steps[name]) * 1e3
        print(f"| {name} | {dts[name]:.6g} | {np.median(walls[name]):.2f} | {max(walls[name]):.2f} | {np.median(st):.3f} | "
              f"{np.percentile(st, 99):.3f} | {solver[name]['solve_time_median_ms']:.3f} |")
    pairs = np.array(walls[a.plant]) / np.array(walls["builtin"])
    ratio = float(np.median(pairs))
    print(f"\nper-repeat ratios {a.plant} / builtin: {', '.join(f'{r:.2f}' for r in pairs)}")
    print(f"\nwall-time ratio {a.plant} / builtin: {ratio:.2f} (target <= 1.5)")


if __name__ == "__main__":
    main()
