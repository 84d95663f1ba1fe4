"""The planning QP: a minimum-derivative Bernstein path through NED waypoints.

:func:`plan_geometry` solves min Σ_i ∫ ‖dᵏp/dσᵏ‖² dσ (k = ``min_derivative``) subject to
passing through the waypoints at the joints, Cʳ continuity at the joints (periodic for closed
paths) and optional linear corridor constraints on the control points (convex hull property,
:mod:`fwctl.plan.corridor`). With equalities only the KKT system is solved directly; with
inequalities the equality constraints are eliminated (null space) and the reduced QP is solved
by DAQP. Frames and units: NED metres; σ in metres of parametric duration (see
:mod:`fwctl.plan.path` and docs/planner.md).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from fwctl.errors import ConfigError, SolverError
from fwctl.plan.bernstein import BernsteinBasis
from fwctl.plan.corridor import Corridor, solve_corridor
from fwctl.plan.budget import check_segments
from fwctl.plan.path import BernsteinPath


def plan_geometry(
    waypoints,
    *,
    closed: bool = False,
    degree: int = 7,
    min_derivative: int = 4,
    continuity: int = 3,
    segment_lengths=None,
    corridor: Corridor | None = None,
    start_tangent=None,
    end_tangent=None,
    joint_derivatives=None,
    regularization: float = 0.0,
) -> BernsteinPath:
    """Minimum-derivative Bernstein path through NED waypoints (m).

    Minimises Σ_i ∫ ‖dᵏp/dσᵏ‖² dσ + ε L̄^(4−2k) Σ_i ∫ ‖d²p/dσ²‖² dσ (k = ``min_derivative``,
    ε = ``regularization``, default 0; L̄ the mean segment length) subject to p = waypoint at
    every joint and continuity of dʳp/dσʳ, r = 1..``continuity``, at interior joints (every
    joint when closed). When too few waypoints leave the k-th-derivative cost singular (e.g.
    two waypoints), the ∫‖d²p/dσ²‖² term breaks the tie lexicographically: among all
    minimisers the one with least curvature energy is returned (a straight line for two).

    The equality constraints are eliminated exactly: each segment is written in terms of its
    end derivatives (orders 0..continuity, shared by neighbouring segments) and its remaining
    interior control points, so waypoint passage and continuity hold by construction and the
    unconstrained problem is one symmetric positive-(semi)definite solve (Jacobi-scaled
    Cholesky, eigen-decomposition when singular) with three right-hand sides (N, E, D).

    waypoints: (n, 3) NED, metres; n ≥ 2 (≥ 3 when closed). Consecutive duplicates are refused.
    segment_lengths: parametric durations T_i (m of σ); default the chord lengths, so σ is
        close to arc length.
    corridor: optional :class:`Corridor` (inequalities, solved with DAQP).
    start_tangent / end_tangent: optional direction (3,) NED of the path at the first / last
        waypoint of an open path; imposed as dp/dσ = unit vector (σ ≈ arc length).
    joint_derivatives: optional array (n_joints, q, 3) fixing dʳp/dσʳ (r = 1..q ≤ continuity)
        at every joint (Hermite data, e.g. from an analytic curve); all-NaN vectors stay free.
        n_joints = n for closed paths, n for open ones (joint i is waypoint i).
    Raises ConfigError for bad input, InfeasibleError when the corridor cannot be met, and
    SolverError when the linear algebra fails.
    """
    closed = bool(closed)
    wp = _checked_waypoints(waypoints, closed)
    m, k, c_ord = int(degree), int(min_derivative), int(continuity)
    if not 1 <= k <= m:
        raise ConfigError(f"min_derivative must be in [1, degree={m}], got {k}")
    if c_ord < 0 or m < 2 * c_ord + 1:
        raise ConfigError(f"continuity C{c_ord} needs degree >= {2 * c_ord + 1}, got {m}")
    T = _segment_durations(wp, closed, segment_lengths)
    scale = float(np.mean(T))
    Th = T / scale  # normalised durations (σ̂ = σ / L̄) keep the numbers O(1)
    basis = BernsteinBasis(m)
    lay = _Layout(basis, Th, closed, c_ord)
    Q, R = _cost(basis, lay, Th, k, regularization)
    fixed, value = _fixed_variables(lay, wp, scale, closed, joint_derivatives, start_tangent, end_tangent)
    z, Qs_pd, dscale, free = _minimise(Q, R, fixed, value)
    if corridor is not None and (corridor.half_width_m is not None or corridor.down_min_m is not None
                                 or corridor.down_max_m is not None):
        z = solve_corridor(Qs_pd, dscale, z, free, lay.seg_vars, np.stack(lay.seg_maps), wp, wp.shape[0], corridor)
    if not np.all(np.isfinite(z)):
        raise SolverError("planning QP produced non-finite control points")
    ctrl = np.stack([lay.seg_maps[i] @ z[lay.seg_vars[i]] for i in range(lay.n_seg)])  # (n_seg, nc, 3)
    return BernsteinPath(ctrl, T, closed=closed)


def _checked_waypoints(waypoints, closed: bool) -> np.ndarray:
    """(n, 3) NED waypoints (m), finite, enough of them; a closed list's repeated first point
    at the end is dropped."""
    wp = np.asarray(waypoints, dtype=float)
    if wp.ndim != 2 or wp.shape[1] != 3:
        raise ConfigError(f"waypoints must have shape (n, 3), got {wp.shape}")
    if not np.all(np.isfinite(wp)):
        raise ConfigError("waypoints contain non-finite numbers")
    if closed and wp.shape[0] >= 2 and np.allclose(wp[0], wp[-1], atol=1e-9, rtol=0):
        wp = wp[:-1]  # a closed list may repeat its first waypoint at the end
    n_wp = wp.shape[0]
    if n_wp < (3 if closed else 2):
        raise ConfigError(f"a {'closed' if closed else 'open'} path needs at least "
                          f"{3 if closed else 2} distinct waypoints, got {n_wp}")
    check_segments(n_wp if closed else n_wp - 1, f"a path through {n_wp} waypoints")
    return wp


def _segment_durations(wp: np.ndarray, closed: bool, segment_lengths) -> np.ndarray:
    """Parametric duration T_i (m of σ) of each segment: the given ones, or the chord lengths."""
    n_wp = wp.shape[0]
    nxt = np.roll(wp, -1, axis=0) if closed else wp[1:]
    chords = np.linalg.norm(nxt - wp[: nxt.shape[0]], axis=1)
    n_seg = chords.size
    if np.any(chords <= 1e-9):
        i = int(np.argmax(chords <= 1e-9))
        raise ConfigError(f"waypoints {i} and {(i + 1) % n_wp} coincide")
    if segment_lengths is None:
        return chords.copy()
    T = np.asarray(segment_lengths, dtype=float).ravel()
    if T.shape != (n_seg,) or not np.all(np.isfinite(T)) or np.any(T <= 0):
        raise ConfigError(f"segment_lengths must be {n_seg} positive finite numbers")
    return T


class _Layout:
    """The QP's variables: joint data (n_joints × (C+1): derivatives 0..C in σ̂), then the
    interior control points (n_seg × n_int). Segment i's control points are
    ``seg_maps[i] @ z[seg_vars[i]]`` with z_i = [left derivatives, interior, right derivatives],
    so waypoint passage and continuity hold by construction."""

    def __init__(self, basis: BernsteinBasis, Th: np.ndarray, closed: bool, c_ord: int):
        m = basis.degree
        nc = m + 1
        self.n_seg = n_seg = Th.size
        self.n_joints = n_joints = n_seg if closed else n_seg + 1
        self.n_int = n_int = m - 2 * c_ord - 1  # interior control points per segment
        self.nd = nd = c_ord + 1  # joint data per joint: derivatives 0..C
        self.c_ord = c_ord
        self.n_var = n_joints * nd + n_seg * n_int
        Lm = np.array([basis.derivative_matrix(r)[0, :nd] for r in range(nd)])
        Rm = np.array([basis.derivative_matrix(r)[-1, nc - nd:] for r in range(nd)])
        Linv = scipy.linalg.solve_triangular(Lm, np.eye(nd), lower=True)
        Rinv = np.linalg.inv(Rm)
        self.seg_vars, self.seg_maps = [], []
        for i in range(n_seg):
            sc = Th[i] ** np.arange(nd)
            E = np.zeros((nc, 2 * nd + n_int))
            E[:nd, :nd] = Linv * sc
            E[nd:nd + n_int, nd:nd + n_int] = np.eye(n_int)
            E[nc - nd:, nd + n_int:] = Rinv * sc
            left = [self.jvar(i, r) for r in range(nd)]
            right = [self.jvar((i + 1) % n_joints, r) for r in range(nd)]
            interior = [n_joints * nd + i * n_int + q for q in range(n_int)]
            self.seg_vars.append(np.array(left + interior + right))
            self.seg_maps.append(E)

    def jvar(self, joint: int, r: int) -> int:
        """Index of the r-th derivative at ``joint``."""
        return joint * self.nd + r


def _cost(basis: BernsteinBasis, lay: _Layout, Th: np.ndarray, k: int, regularization: float):
    """(Q, R): the k-th-derivative cost and the curvature-like tie-break ∫‖p''‖² on the variables."""
    gk = basis.gram(k)
    g2 = basis.gram(2)
    Q = np.zeros((lay.n_var, lay.n_var))
    R = np.zeros((lay.n_var, lay.n_var))
    for i in range(lay.n_seg):
        E = lay.seg_maps[i]
        idx = np.ix_(lay.seg_vars[i], lay.seg_vars[i])
        Q[idx] += E.T @ (Th[i] ** (1 - 2 * k) * gk) @ E
        R[idx] += E.T @ (Th[i] ** (-3) * g2) @ E
    if regularization > 0:
        Q = Q + regularization * R
    return Q, R


def _fixed_variables(lay: _Layout, wp: np.ndarray, scale: float, closed: bool, joint_derivatives,
                     start_tangent, end_tangent) -> tuple[np.ndarray, np.ndarray]:
    """(fixed mask, values (n_var, 3)): the waypoints, and any prescribed joint derivatives and
    end tangents (scaled to σ̂)."""
    n_joints, c_ord, jvar = lay.n_joints, lay.c_ord, lay.jvar
    fixed = np.zeros(lay.n_var, bool)
    value = np.zeros((lay.n_var, 3))
    for j in range(n_joints):
        fixed[jvar(j, 0)] = True
        value[jvar(j, 0)] = wp[j]

    def fix(joint: int, r: int, vec: np.ndarray, what: str):
        if r > c_ord:
            raise ConfigError(f"{what}: derivative order {r} exceeds continuity C{c_ord}")
        fixed[jvar(joint, r)] = True
        value[jvar(joint, r)] = vec * scale**r

    if joint_derivatives is not None:
        jd = np.asarray(joint_derivatives, dtype=float)
        if jd.ndim != 3 or jd.shape[0] != n_joints or jd.shape[2] != 3 or not 1 <= jd.shape[1] <= c_ord:
            raise ConfigError(f"joint_derivatives must have shape ({n_joints}, q <= {c_ord}, 3), got {jd.shape}")
        for j in range(n_joints):
            for r in range(1, jd.shape[1] + 1):
                vec = jd[j, r - 1]
                if np.all(np.isnan(vec)):
                    continue
                if not np.all(np.isfinite(vec)):
                    raise ConfigError("joint_derivatives vectors must be all-NaN or all-finite")
                fix(j, r, vec, "joint_derivatives")
    for name, vec, joint in (("start_tangent", start_tangent, 0), ("end_tangent", end_tangent, n_joints - 1)):
        if vec is None:
            continue
        if closed:
            raise ConfigError(f"{name} applies to open paths only")
        u = np.asarray(vec, dtype=float).reshape(3)
        nu = float(np.linalg.norm(u))
        if not (np.isfinite(nu) and nu > 0):
            raise ConfigError(f"{name} must be a finite non-zero vector")
        fix(joint, 1, u / nu, name)
    return fixed, value


def _minimise(Q: np.ndarray, R: np.ndarray, fixed: np.ndarray, value: np.ndarray):
    """The unconstrained minimiser over the free variables (Jacobi-scaled): (z (n_var, 3), the
    positive-definite scaled Hessian, the scaling, the free mask) for the corridor re-solve."""
    free = ~fixed
    Qff = Q[np.ix_(free, free)]
    dscale = 1.0 / np.sqrt(np.maximum(np.diag(Qff), 1e-300))
    Qs = Qff * dscale[:, None] * dscale[None, :]
    rhs = -(Q[np.ix_(free, fixed)] @ value[fixed]) * dscale[:, None]  # (n_free, 3)
    Rs = R[np.ix_(free, free)] * dscale[:, None] * dscale[None, :]
    rhs_r = -(R[np.ix_(free, fixed)] @ value[fixed]) * dscale[:, None]
    ys, Qs_pd = _solve_lexicographic(Qs, rhs, Rs, rhs_r)
    z = value.copy()
    z[free] = ys * dscale[:, None]
    return z, Qs_pd, dscale, free


def _solve_lexicographic(Qs, rhs, Rs, rhs_r) -> tuple[np.ndarray, np.ndarray]:
    """Minimise ½yᵀQs y − rhsᵀy; where Qs is singular (too few waypoints for the k-th
    derivative to fix the path), pick among the minimisers the one minimising the tie-break
    ½yᵀRs y − rhs_rᵀy. Returns (y, a positive-definite Hessian for the corridor re-solve)."""
    try:
        cho = scipy.linalg.cho_factor(Qs, lower=True)
        d = np.diag(cho[0]) ** 2
        if d.min() > 1e-10 * d.max():
            return scipy.linalg.cho_solve(cho, rhs), Qs
    except np.linalg.LinAlgError:
        pass
    w, V = np.linalg.eigh(Qs)
    null = w < 1e-10 * w.max()
    Vr, Vn = V[:, ~null], V[:, null]
    y = Vr @ ((Vr.T @ rhs) / w[~null][:, None])
    Rn = Vn.T @ Rs @ Vn
    try:
        eta = np.linalg.solve(Rn, Vn.T @ (rhs_r - Rs @ y))
    except np.linalg.LinAlgError as exc:
        raise SolverError("planning QP is singular even with the curvature tie-break") from exc
    y = y + Vn @ eta
    if not np.all(np.isfinite(y)):
        raise SolverError("planning QP produced non-finite control points")
    # a strictly convex stand-in for the corridor QP: the tie-break enters only the null space
    return y, Qs + Vn @ Rn @ Vn.T * (1e-6 * w.max() / max(np.abs(Rn).max(), 1e-300))
