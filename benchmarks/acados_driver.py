"""Runs the acados anchor (../shared/anchors/nmpc_bench, copied to a scratch folder that is on
PYTHONPATH) on the pinned problem and prints a JSON summary including every step's position and
applied input (for the agreement check of bench_nmpc.py and tests/control/test_nmpc_acados.py).
Executed by bench_nmpc.py in the separate acados environment; not part of fwctl."""

import json
import sys
import time

import numpy as np

import bench as B  # the anchor's bench.py (from PYTHONPATH)
import model as M  # the anchor's model.py


def main():
    solver = sys.argv[1] if len(sys.argv) > 1 else "acados_pcond"
    duration = float(sys.argv[2]) if len(sys.argv) > 2 else 20.0
    t0 = time.perf_counter()
    mpc = B.AcadosMPC("pcond" if solver == "acados_pcond" else "fcond", 2)
    build = time.perf_counter() - t0
    wind = np.array([5.0, 0.0, 0.0])
    ref = M.Reference("turn", wind=wind)
    plant = M.Plant(wind)
    x = M.initial_state(ref)
    xr, ur = ref.horizon(0.0)
    Xg = xr.copy()
    Xg[0] = x
    mpc.reset()
    mpc.init_guess(Xg, ur.copy())
    n = int(round(duration / M.DT_CTRL))
    shift = M.DT_CTRL / M.DT_OCP
    walls, iters, succ, xs, us = [], [], [], [], []
    for i in range(n):
        xr, ur = ref.horizon(i * M.DT_CTRL)
        r = mpc.solve(x, xr, ur, wind, shift if i > 0 else 0.0)
        walls.append(r["wall"])
        iters.append(r["iters"])
        succ.append(r["success"])
        u = np.clip(r["u0"], M.U_LB, M.U_UB)
        x = plant.step(x, u)
        xs.append(x[0:3].tolist())
        us.append(u.tolist())
    w = 1e3 * np.array(walls)
    print(json.dumps({"solver": solver, "build_s": build, "median_ms": float(np.median(w)),
                      "p99_ms": float(np.percentile(w, 99)), "max_ms": float(w.max()),
                      "iters_mean": float(np.mean(iters)), "success_pct": 100.0 * float(np.mean(succ)),
                      "positions": xs, "inputs": us}))


if __name__ == "__main__":
    main()
