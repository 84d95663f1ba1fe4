"""Timing of the geometric planner: 20-waypoint plans (open and closed), with and without the
arc-length table, plus eval_s of a 50-node horizon. Prints median and p99 over repeats."""

from __future__ import annotations

import time

import numpy as np

from fwctl.plan.corridor import Corridor
from fwctl.plan.path import BernsteinPath
from fwctl.plan.qp import plan_geometry

from _machine import describe_machine  # benchmarks/ is the script directory

REPEATS = 200


def waypoints(n: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    steps = rng.normal(0.0, 80.0, (n, 3)) * [1.0, 1.0, 0.1]
    steps[:, 0] += 60.0
    return np.cumsum(steps, axis=0) + [0.0, 0.0, -100.0]


def timed(fn, repeats: int = REPEATS) -> tuple[float, float]:
    fn()  # warm-up (imports, caches)
    t = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        t.append(time.perf_counter() - t0)
    t = np.array(t) * 1e3
    return float(np.median(t)), float(np.percentile(t, 99))


def main() -> None:
    m = describe_machine()
    print(f"machine: {m['platform']}, {m['cpu']}, {m['cores']} CPUs, Python {m['python']}")
    wp = waypoints(20)
    path = plan_geometry(wp)
    ctrl, dur = path.control_points, path.durations
    rows = [
        ("plan_geometry open, 20 waypoints (incl. arc table)", lambda: plan_geometry(wp)),
        ("plan_geometry closed, 20 waypoints (incl. arc table)", lambda: plan_geometry(wp, closed=True)),
        ("arc-length table only (BernsteinPath construction)", lambda: BernsteinPath(ctrl, dur, closed=False)),
        ("plan_geometry open + corridor (DAQP), 20 waypoints",
         lambda: plan_geometry(wp, corridor=Corridor(half_width_m=60.0)), 50),
        ("eval_s(order=4) of 50 horizon nodes", lambda: path.eval_s(np.linspace(100.0, 600.0, 50), 4)),
    ]
    for row in rows:
        name, fn = row[0], row[1]
        med, p99 = timed(fn, row[2] if len(row) > 2 else REPEATS)
        print(f"{name:58s} median {med:8.3f} ms   p99 {p99:8.3f} ms")


if __name__ == "__main__":
    main()
