"""The NMPC's closed loop agrees with acados on the benchmark problem, over the whole first 5 s.

Both closed loops come from ``benchmarks/bench_nmpc.py`` (fwctl's and, through
``benchmarks/acados_driver.py``, the acados anchor's in ``shared/anchors/nmpc_bench``), which is
loaded from its file. The comparison needs the acados environment: ``ACADOS_PYTHON`` naming a
Python that has the anchor's acados build (``acados.acados_template``, see the anchor's README)
and the anchor folder; without them the agreement test is skipped, saying which is missing.

Tolerances: positions ≤ 0.05 m (the benchmark's acceptance bound). Inputs ≤ 1e-4 (throttle, and
rad for the surfaces): both solvers stop at the same convergence test (primal residual 1e-6,
stationarity 1e-4), and on this machine the largest difference over the 500 applied inputs was
1.4e-6 rad (positions 1e-6 m), so 1e-4 leaves a margin of ~70 while a difference in the problem
itself (a weight, the integrator, the wind) moves the inputs by 1e-3 or more.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import numpy as np
import pytest

POSITION_TOL_M = 0.05
INPUT_TOL = 1e-4
AGREEMENT_S = 5.0


@pytest.fixture(scope="module")
def bench_nmpc(repo_root):
    """``benchmarks/bench_nmpc.py`` as a module (the benchmarks folder is not a package)."""
    path = repo_root / "benchmarks" / "bench_nmpc.py"
    spec = importlib.util.spec_from_file_location("bench_nmpc", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_agreement_measures_every_step_of_the_window(bench_nmpc):
    n = 500
    a = {"positions": np.zeros((n + 10, 3)).tolist(), "inputs": np.zeros((n + 10, 4)).tolist()}
    b = {"positions": np.zeros((n + 10, 3)), "inputs": np.zeros((n + 10, 4))}
    b["positions"][137] = [0.0, 0.03, 0.04]  # 0.05 m apart at one step inside the window
    b["inputs"][3, 2] = -2e-3
    b["positions"][n] = [9.0, 9.0, 9.0]  # after 5 s: not compared
    d, du = bench_nmpc.closed_loop_agreement(a, {k: v.tolist() for k, v in b.items()})
    assert d == pytest.approx(0.05)
    np.testing.assert_allclose(du, [0.0, 0.0, 2e-3, 0.0])
    with pytest.raises(ValueError, match="shorter than 5 s"):
        bench_nmpc.closed_loop_agreement({"positions": a["positions"][:100], "inputs": a["inputs"][:100]}, a)


@pytest.mark.slow
def test_closed_loop_matches_acados_over_the_first_5_s(bench_nmpc, shared_dir):
    python = os.environ.get("ACADOS_PYTHON")
    if not python:
        pytest.skip("ACADOS_PYTHON is not set (a Python with the anchor's acados build)")
    if not (Path(python).is_file() and os.access(python, os.X_OK)):
        pytest.skip(f"ACADOS_PYTHON={python} is not an executable")
    anchor = shared_dir / "anchors" / "nmpc_bench"
    if not anchor.is_dir():
        pytest.skip(f"acados anchor not found at {anchor}")
    ours = bench_nmpc.fwctl_closed_loop(AGREEMENT_S)
    theirs = bench_nmpc.acados_closed_loop(python, AGREEMENT_S, anchor)
    assert theirs is not None, "the acados closed loop failed (its stderr is in the captured output)"
    assert ours["success_pct"] == 100.0 and theirs["success_pct"] == 100.0
    d, du = bench_nmpc.closed_loop_agreement(ours, theirs, AGREEMENT_S)
    assert d <= POSITION_TOL_M, d
    assert np.all(du <= INPUT_TOL), du
