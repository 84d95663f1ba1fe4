"""Corridor constraints of the planning QP: linear bounds on the control points.

By the convex-hull property of Bernstein polynomials, bounding every control point of a segment
bounds the whole curve. :func:`solve_corridor` re-solves the (already equality-eliminated,
Jacobi-scaled) problem of :func:`fwctl.plan.qp.plan_geometry` with these inequalities by DAQP.
Frames and units: NED metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.linalg

from fwctl.errors import ConfigError, InfeasibleError, SolverError


@dataclass(frozen=True)
class Corridor:
    """Linear (convex-hull) bounds on every control point, hence on the whole curve.

    half_width_m: scalar or one value per segment; each control point of segment i stays within
        ±w of the chord w_i→w_{i+1} along two directions perpendicular to it (the horizontal
        normal and the normal in the vertical plane): a square tube of half-side w.
    down_min_m / down_max_m: bounds on the NED down coordinate (m); altitude above home is −down.
    """

    half_width_m: float | Sequence[float] | None = None
    down_min_m: float | None = None
    down_max_m: float | None = None


def _chord_frame(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    down = np.array([0.0, 0.0, 1.0])
    n1 = np.cross(down, u)
    if np.linalg.norm(n1) < 1e-6:
        n1 = np.array([0.0, 1.0, 0.0])
    n1 /= np.linalg.norm(n1)
    n2 = np.cross(u, n1)
    return n1, n2 / np.linalg.norm(n2)


def solve_corridor(Qs, dscale, z0, free, seg_vars, seg_maps, wp, n_wp, corridor: Corridor):
    """Re-solve with corridor inequalities on the control points (DAQP, Jacobi-scaled)."""
    import daqp

    n_seg, nc, _ = seg_maps.shape
    n_free = int(np.count_nonzero(free))
    free_pos = -np.ones(free.size, dtype=int)
    free_pos[free] = np.arange(n_free)
    # control point q of segment i = Σ_v E[q, v] z[var_v]; split into free part and constant
    rows, lo, hi = [], [], []

    def point_row(i: int, q: int, weights: np.ndarray):
        """Row on the stacked scaled free variables [y_N, y_E, y_D] and the constant term."""
        g = np.zeros(3 * n_free)
        const = 0.0
        for col, var in enumerate(seg_vars[i]):
            e = seg_maps[i, q, col]
            if e == 0.0:
                continue
            if free[var]:
                for ax in range(3):
                    g[ax * n_free + free_pos[var]] += weights[ax] * e * dscale[free_pos[var]]
            else:
                const += e * float(weights @ z0[var])
        return g, const

    if corridor.half_width_m is not None:
        w = np.broadcast_to(np.asarray(corridor.half_width_m, dtype=float), (n_seg,))
        if not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise ConfigError("corridor half_width_m must be positive and finite")
        for i in range(n_seg):
            a, b = wp[i], wp[(i + 1) % n_wp]
            u = (b - a) / np.linalg.norm(b - a)
            for nvec in _chord_frame(u):
                off = float(nvec @ a)
                for q in range(1, nc - 1):  # end points are waypoints, on the chord
                    g, const = point_row(i, q, nvec)
                    rows.append(g)
                    lo.append(off - w[i] - const)
                    hi.append(off + w[i] - const)
    if corridor.down_min_m is not None or corridor.down_max_m is not None:
        dmin = -np.inf if corridor.down_min_m is None else float(corridor.down_min_m)
        dmax = np.inf if corridor.down_max_m is None else float(corridor.down_max_m)
        if not dmin < dmax:
            raise ConfigError("corridor down_min_m must be below down_max_m")
        if np.any(wp[:, 2] < dmin) or np.any(wp[:, 2] > dmax):
            raise InfeasibleError("a waypoint lies outside the corridor's down bounds")
        e_down = np.array([0.0, 0.0, 1.0])
        for i in range(n_seg):
            for q in range(1, nc - 1):
                g, const = point_row(i, q, e_down)
                rows.append(g)
                lo.append(dmin - const)
                hi.append(dmax - const)
    G = np.ascontiguousarray(np.array(rows))
    # scaled problem: min ½ yᵀ Qs y − bᵀ y per axis, with the unconstrained optimum y0
    y0 = (z0[free] / dscale[:, None]).T.ravel()
    H3 = np.ascontiguousarray(scipy.linalg.block_diag(Qs, Qs, Qs))
    f3 = -(H3 @ y0)
    big = 1e30
    bu = np.ascontiguousarray(np.minimum(np.array(hi), big))
    bl = np.ascontiguousarray(np.maximum(np.array(lo), -big))
    y, _fval, flag, _info = daqp.solve(H3, np.ascontiguousarray(f3), G, bu, bl,
                                       np.zeros(bu.size, dtype=np.int32))
    if flag == -1:
        raise InfeasibleError("corridor constraints cannot be met through these waypoints")
    if flag < 0:
        raise SolverError(f"corridor QP failed (DAQP exit flag {flag})")
    z = z0.copy()
    z[free] = np.asarray(y).reshape(3, n_free).T * dscale[:, None]
    return z
