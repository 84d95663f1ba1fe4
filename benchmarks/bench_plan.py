"""Benchmark of the planner: a 20-waypoint plan, and one inversion call of a 10-node horizon.

Run from the repository root::

    python benchmarks/bench_plan.py [--repeats 15] [--calls 2000] [--json]

Reports median and p99 over repeats, with the machine (platform, CPU model from /proc/cpuinfo,
core count). Targets: plan < 100 ms; one inversion of a 10-node horizon < 0.2 ms. Each case runs
in CasADi's SX virtual machine and with the Functions compiled to C (``jit``; the one-off compile
time is reported separately and not counted in the per-call numbers).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from fwctl.aircraft import load_aircraft
from fwctl.plan.planner import make_plan
from fwctl.plan.plan import reference_at

from _machine import describe_machine  # benchmarks/ is the script directory

TARGET_PLAN_S = 0.100
TARGET_INVERSION_S = 0.2e-3


def waypoints_20(seed: int = 3) -> np.ndarray:
    """20 waypoints 300 m apart with heading changes up to ±0.6 rad, 100 m above home (NED m)."""
    rng = np.random.default_rng(seed)
    heading, p, out = 0.0, np.zeros(3), [np.array([0.0, 0.0, -100.0])]
    for _ in range(19):
        heading += rng.uniform(-0.6, 0.6)
        p = p + 300.0 * np.array([np.cos(heading), np.sin(heading), 0.0])
        out.append(p + np.array([0.0, 0.0, -100.0]))
    return np.array(out)


def stats(samples) -> dict:
    a = np.asarray(samples, dtype=float)
    return {"median_s": float(np.median(a)), "p99_s": float(np.percentile(a, 99)), "n": int(a.size)}


def bench_plan(ac, wp, repeats: int, jit: bool) -> dict:
    t0 = time.perf_counter()
    plan = make_plan(ac, waypoints=wp, jit=jit)  # warm-up: builds (and compiles) the Functions
    setup = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        plan = make_plan(ac, waypoints=wp, jit=jit)
        times.append(time.perf_counter() - t0)
    out = stats(times)
    out.update(first_call_s=setup, length_m=plan.length_m, dense_samples=int(plan.grid().size),
               feasible=plan.feasibility.feasible)
    return out


def bench_inversion(ac, calls: int, jit: bool, nodes: int = 10) -> dict:
    plan = make_plan(ac, shape="figure8", airspeed_m_s=25.0, shape_options={"radius_m": 150.0}, jit=jit)
    wind = np.array([5.0, -3.0, 0.0])
    s0 = 200.0
    horizon = s0 + np.arange(nodes) * 25.0 * 0.1  # 10 nodes, 0.1 s apart at 25 m/s
    first = reference_at(plan, horizon, wind, sampling="wind-triangle")
    guess = first["sample"]
    inv = plan.inversion
    from fwctl.plan.jets import path_jets

    _, jet, _, _, _ = path_jets(plan.path, horizon, airspeed_m_s=25.0, wind=wind, sampling="wind-triangle")
    p = plan.path.position(horizon)
    args = (p, jet[:, 0:3], jet[:, 3:6], jet[:, 6:9], jet[:, 9:12], wind)
    t0 = time.perf_counter()
    inv.invert(*args, guess)  # builds / compiles the warm Function
    setup = time.perf_counter() - t0
    times = np.empty(calls)
    for k in range(calls):
        t0 = time.perf_counter()
        out = inv.invert(*args, guess)
        times[k] = time.perf_counter() - t0
        guess = out
    full = []
    for _ in range(max(10, calls // 20)):
        t0 = time.perf_counter()
        reference_at(plan, horizon, wind, sampling="wind-triangle", guess=guess)
        full.append(time.perf_counter() - t0)
    res = stats(times)
    res.update(first_call_s=setup, nodes=nodes, max_residual=float(np.max(out.residual)),
               reference_at=stats(full))
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--aircraft", default="aerosonde")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    ac = load_aircraft(a.aircraft)
    wp = waypoints_20()
    result = {"machine": describe_machine(), "aircraft": ac.name, "targets": {"plan_s": TARGET_PLAN_S,
                                                                      "inversion_10_nodes_s": TARGET_INVERSION_S}}
    for jit in (False, True):
        key = "jit" if jit else "vm"
        result[f"plan_20_waypoints_{key}"] = bench_plan(ac, wp, a.repeats, jit)
        result[f"inversion_10_nodes_{key}"] = bench_inversion(ac, a.calls, jit)
    if a.json:
        print(json.dumps(result, indent=2))
        return
    m = result["machine"]
    print(f"machine: {m['platform']}, {m['cpu']}, {m['cores']} cores, Python {m['python']}")
    for key in ("vm", "jit"):
        pr, ir = result[f"plan_20_waypoints_{key}"], result[f"inversion_10_nodes_{key}"]
        print(f"[{key}] 20-waypoint plan ({pr['length_m']:.0f} m, {pr['dense_samples']} samples): "
              f"median {pr['median_s'] * 1e3:.1f} ms, p99 {pr['p99_s'] * 1e3:.1f} ms "
              f"(target {TARGET_PLAN_S * 1e3:.0f} ms: {'met' if pr['median_s'] < TARGET_PLAN_S else 'NOT met'}; "
              f"first call {pr['first_call_s']:.2f} s)")
        print(f"[{key}] inversion, 10-node horizon (warm): median {ir['median_s'] * 1e3:.3f} ms, "
              f"p99 {ir['p99_s'] * 1e3:.3f} ms (target {TARGET_INVERSION_S * 1e3:.1f} ms: "
              f"{'met' if ir['median_s'] < TARGET_INVERSION_S else 'NOT met'}; first call {ir['first_call_s']:.2f} s); "
              f"reference_at incl. path evaluation: median {ir['reference_at']['median_s'] * 1e3:.3f} ms")


if __name__ == "__main__":
    main()
