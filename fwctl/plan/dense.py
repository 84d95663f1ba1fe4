"""Dense inversion: the reference on a uniform arc-length grid, all nodes solved together.

Along a dense sample the angle rates (α̇, β̇, Δμ̇, α̈, ...) that enter ω and ω̇ are finite
differences of the solution along s, and every node is solved together by Newton with the sparse
global Jacobian (collocation; a boundary-value problem along the path, see docs/planner.md).
Isolated nodes use the local ±h stencil of :class:`~fwctl.plan.flatness.FlatInversion` instead
(:func:`fwctl.plan.reference.reference_at`). Frames and units: NED m, s, rad.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from fwctl.errors import ConfigError
from fwctl.plan.flatness import N_ANGLES, FlatInversion, ReferenceSample
from fwctl.plan.jets import path_jets
from fwctl.plan.path import BernsteinPath


def _difference_matrices(n: int, ds: float, scheme: str):
    """Sparse first/second derivative operators (n x n) on a uniform grid of spacing ds.

    ``periodic``: central 3-point stencils around a closed path. ``central``: central stencils
    with zero end rows (an open path starts and ends in steady flight: zero angle rates there).
    ``backward``: zero rates at s = 0, then backward (BDF2-type) stencils, i.e. marching forward.
    """
    k = np.arange(n)
    if scheme == "periodic":
        rows = np.repeat(k, 3)
        cols = (rows + np.tile([-1, 0, 1], n)) % n
        d1 = np.tile([-0.5, 0.0, 0.5], n) / ds
        d2 = np.tile([1.0, -2.0, 1.0], n) / ds**2
        rows1 = rows2 = rows
        cols1 = cols2 = cols
    elif scheme == "central":
        inner = k[1:-1]
        rows1 = rows2 = np.repeat(inner, 3)
        cols1 = cols2 = rows1 + np.tile([-1, 0, 1], n - 2)
        d1 = np.tile([-0.5, 0.0, 0.5], n - 2) / ds
        d2 = np.tile([1.0, -2.0, 1.0], n - 2) / ds**2
    else:
        kk = k[3:]
        rows1 = np.r_[[1, 1, 2, 2, 2], np.repeat(kk, 3)]
        cols1 = np.r_[[0, 1, 0, 1, 2], (np.repeat(kk, 3) + np.tile([-2, -1, 0], n - 3))]
        d1 = np.r_[[-1.0, 1.0, 0.5, -2.0, 1.5], np.tile([0.5, -2.0, 1.5], n - 3)] / ds
        rows2 = np.r_[[1, 1, 2, 2, 2], np.repeat(kk, 4)]
        cols2 = np.r_[[0, 1, 0, 1, 2], (np.repeat(kk, 4) + np.tile([-3, -2, -1, 0], n - 3))]
        d2 = np.r_[[-1.0, 1.0, 1.0, -2.0, 1.0], np.tile([-1.0, 4.0, -5.0, 2.0], n - 3)] / ds**2
    D1 = scipy.sparse.csr_matrix((d1, (rows1, cols1)), shape=(n, n))
    D2 = scipy.sparse.csr_matrix((d2, (rows2, cols2)), shape=(n, n))
    return D1, D2

def invert_dense(inv: FlatInversion, path: BernsteinPath, s: np.ndarray, *, airspeed_m_s: float,
                 wind=(0.0, 0.0, 0.0), sampling: str = "time", periodic: bool = False,
                 guess: ReferenceSample | None = None, max_iterations: int = 10) -> tuple[ReferenceSample, np.ndarray]:
    """Invert on a uniform grid s (m) by collocation: the angle rates are finite differences of
    the angles along s (ẏ = y' ṡ, ÿ = y'' ṡ² + y' s̈; periodic for closed paths) and all nodes
    are solved together by Newton with the sparse global Jacobian. This treats the parts of the
    inversion that are dynamic rather than algebraic (e.g. sideslip on an aircraft without a
    rudder, whose yaw balance involves β̈) correctly, as a boundary-value problem along the path.
    Starts from node-wise Newton with zero rates (or ``guess``). Returns (sample, ground speed ṡ)."""
    p, jet, s1, s2, _ = path_jets(path, s, airspeed_m_s=airspeed_m_s, wind=wind, sampling=sampling)
    n = s.size
    if n < 3:
        raise ConfigError("a dense inversion needs at least 3 samples")
    ds = float(s[1] - s[0])
    if guess is not None and len(guess) == n:
        z = guess.z.copy()
    else:
        z = inv.solve_with_rates(p, jet, wind, np.zeros((n, 2 * N_ANGLES)), iterations=4).z
    # Angle rates = M y per angle (α, β, Δμ): M1 = diag(ṡ) D1, M2 = diag(ṡ²) D2 + diag(s̈) D1.
    # The inversion is a DAE: α has the (saddle-type) zero dynamics of the pitch axis and is
    # solved as a boundary-value problem (central differences, steady ends); without a rudder β
    # and Δμ follow the stable lateral zero dynamics and are marched forward from a steady
    # start. Closed paths are periodic for every angle.
    if periodic:
        schemes = ("periodic",) * N_ANGLES
    else:
        schemes = ("central",) * N_ANGLES if inv.has_rudder else ("central", "backward", "backward")
    mats = {}
    for sc in set(schemes):
        D1, D2 = _difference_matrices(n, ds, sc)
        M1 = scipy.sparse.diags(s1.astype(float)) @ D1
        M2 = scipy.sparse.diags((s1**2).astype(float)) @ D2 + scipy.sparse.diags(s2.astype(float)) @ D1
        mats[sc] = (M1.tocsr(), M2.tocsr())

    def rates_of(zz):
        y = zz[:, 0:N_ANGLES]
        r1 = np.column_stack([mats[schemes[c]][0] @ y[:, c] for c in range(N_ANGLES)])
        r2 = np.column_stack([mats[schemes[c]][1] @ y[:, c] for c in range(N_ANGLES)])
        return np.concatenate([r1, r2], axis=1)

    nz = z.shape[1]
    bi = np.arange(n)[:, None, None] * nz
    diag_rows = np.broadcast_to(bi + np.arange(nz)[None, :, None], (n, nz, nz)).ravel()
    diag_cols = np.broadcast_to(bi + np.arange(nz)[None, None, :], (n, nz, nz)).ravel()
    coupling = []
    for c in range(N_ANGLES):
        for M, off in ((mats[schemes[c]][0].tocoo(), 0), (mats[schemes[c]][1].tocoo(), N_ANGLES)):
            # entry (k, m, val) couples rows 7k+i to column 7m+c with value Jr[k, i, off+c] * val
            coupling.append(((M.row[:, None] * nz + np.arange(nz)[None, :]).ravel(), np.repeat(M.col * nz + c, nz),
                             M.row, M.data, off + c))
    all_rows = np.concatenate([diag_rows] + [cp[0] for cp in coupling])
    all_cols = np.concatenate([diag_cols] + [cp[1] for cp in coupling])
    ref, r, Jz, Jr = inv.residuals(p, jet, wind, z, rates_of(z))
    for _ in range(max_iterations):
        if np.all(ref.converged):
            break
        vals = [Jz.ravel()] + [(Jr[krow, :, col] * data[:, None]).ravel() for _, _, krow, data, col in coupling]
        J = scipy.sparse.csc_matrix((np.concatenate(vals), (all_rows, all_cols)), shape=(n * nz, n * nz))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", scipy.sparse.linalg.MatrixRankWarning)
            dz = scipy.sparse.linalg.spsolve(J, -r.ravel()).reshape(n, nz)
        if not np.all(np.isfinite(dz)):
            break
        # backtracking on the max-norm of the residual (full steps near the solution); the
        # accepted trial's evaluation is the next iteration's
        r0 = float(np.max(np.abs(r)))
        step = 1.0
        for _ in range(6):
            zt = z + step * dz
            trial = inv.residuals(p, jet, wind, zt, rates_of(zt))
            if np.all(np.isfinite(trial[1])) and float(np.max(np.abs(trial[1]))) < r0:
                break
            step *= 0.5
        z = zt
        ref, r, Jz, Jr = trial
    return ref, s1
