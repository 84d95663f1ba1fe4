"""NMPC step-time benchmark on the pinned problem of the acados anchor, side by side.

Problem (``../shared/anchors/nmpc_bench`` README): aerosonde_simple, steady 150 m turn at 25 m/s
in the air mass, wind (5, 0, 0) m/s, initial offset (0, 10, -5) m, N = 10, T = 2 s, 2 RK4
sub-steps, Q = diag(2 I3, I3, 20 I9, I3), R = diag(10, 20, 20, 20), Q_N = 5 Q, primal tolerance
1e-6, stationarity 1e-4, 20 s closed loop at 100 Hz, plant RK4 at 2 ms re-orthonormalised every
10 ms, warm start from the shifted previous solution.

    python benchmarks/bench_nmpc.py [--repeat 3] [--acados-python /path/to/acados/venv/bin/python]

Reports median / p99 / max step time, SQP iterations, success rate, the build times (first build
into an empty cache, then cached), and — when the acados environment is given (or
$ACADOS_PYTHON is set) — the anchor's numbers for both acados variants (partial and full
condensing) from the same run on the same machine, the ratios to the faster variant (targets:
median <= 0.8, p99 <= 0.5), and the closed-loop agreement over the first 5 s
(``closed_loop_agreement``, also asserted by tests/control/test_nmpc_acados.py). Exits 1 when
fwctl and either acados variant disagree: largest position difference > 0.05 m or largest
applied-input difference > 1e-3. Both solvers use the same convergence measure (:data:`CONVERGENCE`).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ANCHOR = HERE.parent.parent / "shared" / "anchors" / "nmpc_bench"


def fwctl_closed_loop(duration: float = 20.0) -> dict:
    from fwctl.aircraft import load_aircraft
    from fwctl.control.config import NMPCConfig
    from fwctl.control.nmpc import NMPC, STATUS_CONVERGED
    from fwctl.control.reference import SteadyTrimReference
    from fwctl.model.dynamics import rk4_function
    from fwctl.model.layout import STATE, orthonormalize

    ac = load_aircraft("aerosonde_simple")
    t0 = time.perf_counter()
    mpc = NMPC(ac, NMPCConfig(rk4_substeps=2), control_period_s=0.01)
    build = time.perf_counter() - t0
    wind = np.array([5.0, 0.0, 0.0])
    ref = SteadyTrimReference(ac, 25.0, turn_radius_m=150.0, wind_ned=wind, p0_ned=(0.0, 0.0, -100.0),
                              coordination="zero_sideslip", initial_heading="body")  # as the anchor
    x = ref.state(0.0)
    x[STATE.slice("p")] += [0.0, 10.0, -5.0]
    plant = rk4_function(5)
    params = ac.param_vector()
    n = int(round(duration / 0.01))
    walls, iters, ok, xs, us = [], [], [], [], []
    for i in range(n):
        res = mpc.step(x, ref.horizon(i * 0.01, mpc.N, mpc.dt), wind)
        walls.append(res.solve_time_s)
        iters.append(res.sqp_iterations)
        ok.append(res.status == STATUS_CONVERGED)
        x = orthonormalize(np.asarray(plant(x, res.u, wind, params, 0.01)).ravel())
        xs.append(x[0:3].tolist())
        us.append(np.asarray(res.u, dtype=float).tolist())
    w = 1e3 * np.array(walls)
    return {"solver": "fwctl", "build_s": build, "cached": mpc.build_info["cached"], "median_ms": float(np.median(w)),
            "p99_ms": float(np.percentile(w, 99)), "max_ms": float(w.max()), "iters_mean": float(np.mean(iters)),
            "success_pct": 100.0 * float(np.mean(ok)), "positions": xs, "inputs": us}


ACADOS_VARIANTS = ("acados_pcond", "acados_fcond")
"""The anchor's two acados configurations: partial condensing + HPIPM, full condensing + HPIPM."""

CONVERGENCE = ("both solvers stop when the primal residual (dynamics gaps, bounds) <= 1e-6 and the "
               "stationarity, the inf-norm of the Lagrangian's gradient with the QP's multipliers, <= 1e-4 "
               "(fwctl: NMPCConfig tol_primal / tol_stationarity; acados: nlp_solver_tol_eq/ineq and "
               "nlp_solver_tol_stat)")

MAX_POSITION_DIFFERENCE_M = 0.05
MAX_INPUT_DIFFERENCE = 1e-3


def acados_closed_loop(python: str, duration: float, anchor: Path = ANCHOR, variant: str = "acados_pcond") -> dict | None:
    """The anchor's acados closed loop (copied to a scratch folder, run by ``python``) with
    ``variant`` (:data:`ACADOS_VARIANTS`), or None with the reason on stderr."""
    if not anchor.is_dir():
        print(f"acados anchor not found at {anchor}", file=sys.stderr)
        return None
    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp) / "nmpc_bench"
        shutil.copytree(anchor, scratch)
        env = dict(os.environ, PYTHONPATH=str(scratch))
        proc = subprocess.run([python, str(HERE / "acados_driver.py"), variant, str(duration)],
                              cwd=scratch, env=env, capture_output=True, text=True)
        if proc.returncode != 0:
            print("acados run failed:\n" + proc.stderr[-2000:], file=sys.stderr)
            return None
        return json.loads(proc.stdout.strip().splitlines()[-1])


def closed_loop_agreement(a: dict, b: dict, until_s: float = 5.0, dt_s: float = 0.01) -> tuple[float, np.ndarray]:
    """How far two closed-loop runs (``fwctl_closed_loop`` / ``acados_closed_loop`` results) differ
    over their first ``until_s`` seconds: the largest position distance (m) and, per input
    (δt, δe, δa, δr in the layout's order; 1, rad, rad, rad), the largest applied-input difference."""
    n = int(round(until_s / dt_s))
    pa, pb = np.asarray(a["positions"][:n]), np.asarray(b["positions"][:n])
    ua, ub = np.asarray(a["inputs"][:n]), np.asarray(b["inputs"][:n])
    if len(pa) < n or len(pb) < n:
        raise ValueError(f"a closed loop is shorter than {until_s:g} s")
    return float(np.linalg.norm(pa - pb, axis=1).max()), np.abs(ua - ub).max(axis=0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3, help="closed loops (fresh controller each, cached build)")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--acados-python", default=os.environ.get("ACADOS_PYTHON"))
    ap.add_argument("--skip-first-build", action="store_true", help="do not time a build into an empty cache")
    a = ap.parse_args()
    from _machine import describe_machine

    print("machine:", json.dumps(describe_machine()))
    print("convergence:", CONVERGENCE)
    first_build = None
    if not a.skip_first_build:
        with tempfile.TemporaryDirectory() as tmp:
            env = dict(os.environ, FWCTL_CACHE_DIR=tmp)
            code = ("import time;t=time.perf_counter();from fwctl.aircraft import load_aircraft;"
                    "from fwctl.control.nmpc import NMPC;from fwctl.control.config import NMPCConfig;"
                    "NMPC(load_aircraft('aerosonde_simple'),NMPCConfig(rk4_substeps=2));print(time.perf_counter()-t)")
            out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
            first_build = float(out.stdout.strip().splitlines()[-1])
    runs = [fwctl_closed_loop(a.duration) for _ in range(a.repeat)]
    rows = [("fwctl", r) for r in runs]
    acados: dict[str, list[dict]] = {}
    if a.acados_python:
        for variant in ACADOS_VARIANTS:
            for _ in range(a.repeat):
                r = acados_closed_loop(a.acados_python, a.duration, variant=variant)
                if r is not None:
                    acados.setdefault(variant, []).append(r)
                    rows.append((variant, r))
    print(f"\nfirst build (empty cache): {first_build:.1f} s (target <= 15 s)" if first_build is not None else "")
    print(f"cached build: {runs[-1]['build_s']:.3f} s (target <= 0.1 s)")
    print("\n| solver | run | median ms | p99 ms | max ms | SQP it. mean | success % | build s |")
    print("|---|---|---|---|---|---|---|---|")
    for k, (name, r) in enumerate(rows):
        print(f"| {name} | {k} | {r['median_ms']:.3f} | {r['p99_ms']:.3f} | {r['max_ms']:.2f} | "
              f"{r['iters_mean']:.2f} | {r['success_pct']:.1f} | {r['build_s']:.2f} |")
    med = float(np.median([r["median_ms"] for r in runs]))
    p99 = float(np.median([r["p99_ms"] for r in runs]))
    print(f"\nfwctl (median over runs): median {med:.3f} ms, p99 {p99:.3f} ms")
    if not a.acados_python:
        print("no acados environment (--acados-python or $ACADOS_PYTHON): no comparison, no agreement check")
        return 0
    if set(acados) != set(ACADOS_VARIANTS):
        print(f"acados variants missing: {sorted(set(ACADOS_VARIANTS) - set(acados))}", file=sys.stderr)
        return 1
    summary = {v: (float(np.median([r["median_ms"] for r in rs])), float(np.median([r["p99_ms"] for r in rs])))
               for v, rs in acados.items()}
    for v, (am, ap99) in summary.items():
        print(f"{v} (median over runs): median {am:.3f} ms, p99 {ap99:.3f} ms; fwctl/{v}: median "
              f"{med / am:.2f}, p99 {p99 / ap99:.2f}")
    best_med = min(m for m, _ in summary.values())
    best_p99 = min(p for _, p in summary.values())
    ok_med, ok_p99 = med <= 0.8 * best_med, p99 <= 0.5 * best_p99
    print(f"against the faster acados variant: median ratio {med / best_med:.2f} (target <= 0.8: "
          f"{'met' if ok_med else 'NOT met'}), p99 ratio {p99 / best_p99:.2f} (target <= 0.5: "
          f"{'met' if ok_p99 else 'NOT met'})")
    agree = True
    for v, rs in acados.items():
        d_max, du_max = closed_loop_agreement(runs[0], rs[0])
        good = d_max <= MAX_POSITION_DIFFERENCE_M and float(du_max.max()) <= MAX_INPUT_DIFFERENCE
        agree &= good
        print(f"fwctl vs {v}, first 5 s: max position difference {d_max:.4f} m (<= {MAX_POSITION_DIFFERENCE_M}), "
              "max input difference " + ", ".join(f"{x:.2e}" for x in du_max)
              + f" (delta_t, delta_e, delta_a, delta_r; <= {MAX_INPUT_DIFFERENCE:g}): {'agree' if good else 'DISAGREE'}")
    if not agree:
        print("fwctl and acados disagree on the anchor problem", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
