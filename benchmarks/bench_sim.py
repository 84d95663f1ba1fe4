"""Wall time of a 60 s simulated flight at 100 Hz (target: <= 15 s), per sampling strategy.

    python benchmarks/bench_sim.py [--repeat 3] [--duration 60]

The built-in mission of ``fwctl sim`` (Aerosonde, 150 m circle, 22 m/s, 8 m/s wind), the full
pipeline of the command (NMPC to convergence, 1 kHz plant, sensors, MCAP recording) with the
solver build cached; median and max over repeats, with the machine described.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from fwctl.aircraft import load_aircraft
from fwctl.sim.closed_loop import Scenario
from fwctl.sim.runner import DEFAULT_WIND_NED, default_plan, simulate

from _machine import describe_machine  # benchmarks/ is the script directory


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=60.0)
    a = ap.parse_args()
    print("machine:", json.dumps(describe_machine()))
    plan = default_plan(load_aircraft("aerosonde"))
    print("\n| sampling | flight s | wall median s | wall max s | NMPC median ms | NMPC p99 ms | SQP it. "
          "| not converged % |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for sampling in ("wind-aware", "wind-triangle", "time"):
            walls, solver = [], None
            for k in range(a.repeat + 1):  # the first run warms the build cache and is not counted
                t0 = time.perf_counter()
                out = simulate(plan, Scenario(duration_s=a.duration, wind_ned=DEFAULT_WIND_NED, sampling=sampling),
                               Path(tmp) / f"{sampling}_{k}.mcap")
                if k > 0:
                    walls.append(time.perf_counter() - t0)
                    solver = out.solver
            print(f"| {sampling} | {a.duration:g} | {np.median(walls):.2f} | {max(walls):.2f} | "
                  f"{solver['solve_time_median_ms']:.3f} | {solver['solve_time_p99_ms']:.3f} | "
                  f"{solver['sqp_iterations_mean']:.2f} | {100.0 * solver['not_converged'] / solver['steps']:.1f} |")
    print("\ntarget: a 60 s flight at 100 Hz in <= 15 s wall")


if __name__ == "__main__":
    main()
