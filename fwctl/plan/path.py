"""The flat-output path: a piecewise Bernstein curve in NED, evaluated in arc length.

Frames and units: positions are NED (x north, y east, z down) in metres. A path is a chain of
Bernstein segments p_i(τ), τ ∈ [0, 1], over a global parameter σ (metres of "parametric
duration"; segment i spans T_i of σ). σ is only approximately arc length; the path builds a
table s(σ) by Gauss–Legendre quadrature and evaluates everything a controller needs in arc
length s (m), with |dp/ds| = 1. Paths come from the minimum-derivative QP of
:func:`fwctl.plan.qp.plan_geometry` (see docs/planner.md).
"""

from __future__ import annotations

import math

import numpy as np

from fwctl.errors import ArtifactError, ConfigError, SolverError
from fwctl.plan.bernstein import BernsteinBasis
from fwctl.plan.budget import MAX_PATH_SAMPLES, sample_count

MAX_ORDER = 4  # highest derivative a path evaluates (snap); the flatness inversion needs it
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)
_ARC_SUBDIVISIONS = 8  # initial arc-length table pieces per segment (doubled until converged)
_ARC_MAX_SUBDIVISIONS = 512
_PATH_FORMAT = "fwctl.bernstein_path"
_PATH_FORMAT_VERSION = 1


class BernsteinPath:
    """A piecewise Bernstein curve in NED (m), evaluated in σ or in arc length s (m).

    Parameters
    ----------
    control_points:
        Array (n_segments, degree + 1, 3) of NED control points, metres.
    durations:
        Parametric duration T_i (> 0) of each segment in σ units (metres).
    closed:
        The last segment ends where the first begins; s wraps modulo :attr:`length_m`.
    jumps:
        ``[(s_m, offset_ned), ...]`` piecewise-constant position offsets (see :meth:`with_jumps`).
    """

    def __init__(self, control_points, durations, *, closed: bool, jumps=()):
        ctrl = np.array(control_points, dtype=float)
        dur = np.array(durations, dtype=float).ravel()
        if ctrl.ndim != 3 or ctrl.shape[2] != 3 or ctrl.shape[1] < 2:
            raise ValueError(f"control points must have shape (segments, degree+1, 3), got {ctrl.shape}")
        if dur.shape != (ctrl.shape[0],) or not np.all(np.isfinite(dur)) or np.any(dur <= 0):
            raise ValueError("segment durations must be finite, positive, one per segment")
        if not np.all(np.isfinite(ctrl)):
            raise ValueError("control points must be finite")
        ctrl.setflags(write=False)
        dur.setflags(write=False)
        self._ctrl = ctrl
        self._dur = dur
        self.closed = bool(closed)
        self.degree = ctrl.shape[1] - 1
        self._basis = BernsteinBasis(self.degree)
        self._exps = np.arange(self.degree + 1)
        self._binoms = [np.array([math.comb(self.degree - r, k) for k in range(self.degree - r + 1)], float)
                        for r in range(self.degree + 1)]
        self._sigma_knots = np.concatenate(([0.0], np.cumsum(dur)))
        n_seg = ctrl.shape[0]
        # σ-derivative control points of every order, scaled by T_i^-r: list of (N, m-r+1, 3)
        self._dctrl = []
        for r in range(MAX_ORDER + 1):
            if r <= self.degree:
                d = self._basis.derivative_control_points(np.moveaxis(ctrl, 1, 0), r)
                d = np.moveaxis(d, 0, 1) / dur[:, None, None] ** r
            else:
                d = np.zeros((n_seg, 1, 3))
            self._dctrl.append(np.ascontiguousarray(d))
        self._build_arc_table()
        jl = []
        for s_j, off in jumps:
            off = np.asarray(off, dtype=float).reshape(3)
            s_j = float(s_j)
            if not (np.isfinite(s_j) and np.all(np.isfinite(off))):
                raise ConfigError(f"jump positions and offsets must be finite, got s = {s_j:g} m, offset "
                                  f"{tuple(float(v) for v in off)} m")
            if self.closed:
                s_j = s_j % self.length_m
            elif not 0.0 <= s_j <= self.length_m:
                raise ConfigError(f"jump at s = {s_j:g} m is outside the path [0, {self.length_m:g}] m")
            jl.append((s_j, off))
        jl.sort(key=lambda x: x[0])
        self._jumps = tuple(jl)
        self._jump_s = np.array([j[0] for j in jl], float)
        self._jump_cum = np.cumsum(np.array([j[1] for j in jl], float).reshape(-1, 3), axis=0)

    # --- basic properties ------------------------------------------------------------------------
    @property
    def control_points(self) -> np.ndarray:
        """(n_segments, degree+1, 3) NED control points, metres (read-only view)."""
        return self._ctrl

    @property
    def durations(self) -> np.ndarray:
        """Parametric duration of each segment (σ units, m), read-only."""
        return self._dur

    @property
    def n_segments(self) -> int:
        return self._ctrl.shape[0]

    @property
    def sigma_length(self) -> float:
        """Total parametric length Σ T_i (m of σ)."""
        return float(self._sigma_knots[-1])

    @property
    def length_m(self) -> float:
        """Arc length of the whole path, metres."""
        return float(self._s_table[-1])

    @property
    def joint_s(self) -> np.ndarray:
        """Arc length (m) at each segment boundary, length n_segments + 1 (first 0, last L)."""
        return self._s_table[self._joint_idx].copy()

    @property
    def jumps(self) -> tuple:
        """The injected ``(s_m, offset_ned)`` discontinuities, sorted by s."""
        return self._jumps

    # --- σ evaluation ----------------------------------------------------------------------------
    def _locate(self, sigma: np.ndarray):
        seg = np.searchsorted(self._sigma_knots, sigma, side="right") - 1
        seg = np.clip(seg, 0, self.n_segments - 1)
        tau = (sigma - self._sigma_knots[seg]) / self._dur[seg]
        return seg, tau

    def _eval_seg(self, seg: np.ndarray, tau: np.ndarray, orders) -> list[np.ndarray]:
        m = self.degree
        t = tau[:, None]
        powers_t = t ** self._exps
        powers_u = (1.0 - t) ** self._exps
        out = []
        for r in orders:
            if r > m:
                out.append(np.zeros((tau.size, 3)))
                continue
            n = m - r
            b = self._binoms[r] * powers_t[:, : n + 1] * powers_u[:, n::-1]
            out.append(np.einsum("pj,pjd->pd", b, self._dctrl[r][seg]))
        return out

    def wrap_sigma(self, sigma) -> np.ndarray:
        """σ wrapped into [0, σ_total) for closed paths, clipped to [0, σ_total] for open ones."""
        sig = np.asarray(sigma, dtype=float)
        if self.closed:
            return np.mod(sig, self.sigma_length)
        return np.clip(sig, 0.0, self.sigma_length)

    def eval_sigma(self, sigma, order: int = 0) -> tuple[np.ndarray, ...]:
        """(p, dp/dσ, …, dᵒʳᵈᵉʳp/dσᵒʳᵈᵉʳ) at parametric σ (NED m, m/mʳ); each σ.shape + (3,).

        σ wraps for closed paths and is clipped to the ends for open ones.
        """
        if not 0 <= order <= MAX_ORDER:
            raise ValueError(f"order must be in [0, {MAX_ORDER}], got {order}")
        sig = np.asarray(sigma, dtype=float)
        flat = self.wrap_sigma(sig.ravel())
        seg, tau = self._locate(flat)
        vals = self._eval_seg(seg, tau, range(order + 1))
        return tuple(v.reshape(sig.shape + (3,)) for v in vals)

    def _speed_sigma(self, sigma_flat: np.ndarray) -> np.ndarray:
        seg, tau = self._locate(sigma_flat)
        (v,) = self._eval_seg(seg, tau, (1,))
        return np.linalg.norm(v, axis=1)

    # --- arc length ------------------------------------------------------------------------------
    def _gl_pieces(self, seg: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        """σ grid (k+1) of segment seg and the GL arc length of each of its k pieces."""
        grid = self._sigma_knots[seg] + self._dur[seg] * np.arange(k + 1) / k
        a, b = grid[:-1], grid[1:]
        half = 0.5 * (b - a)
        tau = ((0.5 * (a + b))[:, None] + half[:, None] * _GL_NODES - self._sigma_knots[seg]) / self._dur[seg]
        (v,) = self._eval_seg(np.full(tau.size, seg), tau.ravel(), (1,))
        speed = np.linalg.norm(v, axis=1).reshape(tau.shape)
        if np.any(speed <= 1e-9 * max(1.0, float(np.max(speed)))):
            raise SolverError("planned path has a point of zero parametric speed (cusp)")
        return grid, half * (speed @ _GL_WEIGHTS)

    def _build_arc_table(self) -> None:
        """Per segment, halve the quadrature pieces until the segment length is converged to
        ~1e-14 relative (σ can be far from arc length where the path bulges between
        waypoints), then tabulate s at the piece boundaries."""
        grids, incs, segs, joint_idx = [], [], [], [0]
        for i in range(self.n_segments):
            k = _ARC_SUBDIVISIONS
            grid, inc = self._gl_pieces(i, k)
            while k < _ARC_MAX_SUBDIVISIONS:
                grid2, inc2 = self._gl_pieces(i, 2 * k)
                done = abs(inc2.sum() - inc.sum()) <= 1e-14 * inc2.sum()
                grid, inc, k = grid2, inc2, 2 * k
                if done:
                    break
            grids.append(grid[:-1])
            incs.append(inc)
            segs.append(np.full(k, i))
            joint_idx.append(joint_idx[-1] + k)
        grid = np.concatenate(grids + [self._sigma_knots[-1:]])
        self._sig_table = grid
        self._seg_table = np.concatenate(segs)
        self._s_table = np.concatenate(([0.0], np.cumsum(np.concatenate(incs))))
        self._joint_idx = np.array(joint_idx)
        # dσ/ds at table entries (for a Hermite initial guess of σ(s))
        seg_pt = np.append(self._seg_table, self.n_segments - 1)
        tau_pt = (grid - self._sigma_knots[seg_pt]) / self._dur[seg_pt]
        (vp,) = self._eval_seg(seg_pt, tau_pt, (1,))
        self._dsig_ds_table = 1.0 / np.linalg.norm(vp, axis=1)

    def _arc_from_table(self, idx: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """s(σ) for σ inside table interval idx (GL quadrature from the interval start)."""
        a = self._sig_table[idx]
        half = 0.5 * (sigma - a)
        nodes = (0.5 * (a + sigma))[:, None] + half[:, None] * _GL_NODES
        seg = self._seg_table[idx]
        tau = (nodes - self._sigma_knots[seg][:, None]) / self._dur[seg][:, None]
        (v,) = self._eval_seg(np.repeat(seg, _GL_NODES.size), tau.ravel(), (1,))
        speed = np.linalg.norm(v, axis=1).reshape(nodes.shape)
        return self._s_table[idx] + half * (speed @ _GL_WEIGHTS)

    def wrap_s(self, s) -> np.ndarray:
        """Arc length wrapped into [0, L) (closed) or clipped to [0, L] (open), metres."""
        s = np.asarray(s, dtype=float)
        if self.closed:
            return np.mod(s, self.length_m)
        return np.clip(s, 0.0, self.length_m)

    def s_of_sigma(self, sigma) -> np.ndarray:
        """Arc length s (m) at parametric σ (wrapped/clipped like :meth:`eval_sigma`)."""
        sig = np.asarray(sigma, dtype=float)
        flat = self.wrap_sigma(sig.ravel())
        idx = np.clip(np.searchsorted(self._sig_table, flat, side="right") - 1, 0, self._seg_table.size - 1)
        return self._arc_from_table(idx, flat).reshape(sig.shape)

    def sigma_of_s(self, s) -> np.ndarray:
        """Parametric σ at arc length s (m): Hermite guess from the table, then Newton steps
        on s(σ) − s = 0 with exact quadrature (converges to ~1e-12 m)."""
        s_arr = np.asarray(s, dtype=float)
        flat = self.wrap_s(s_arr.ravel())
        n_int = self._seg_table.size
        idx = np.clip(np.searchsorted(self._s_table, flat, side="right") - 1, 0, n_int - 1)
        s0, s1 = self._s_table[idx], self._s_table[idx + 1]
        g0, g1 = self._sig_table[idx], self._sig_table[idx + 1]
        h = s1 - s0
        u = (flat - s0) / h
        m0, m1 = self._dsig_ds_table[idx] * h, self._dsig_ds_table[idx + 1] * h
        u2, u3 = u * u, u * u * u
        sig = ((2 * u3 - 3 * u2 + 1) * g0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * g1
               + (u3 - u2) * m1)
        sig = np.clip(sig, g0, g1)
        tol = 1e-12 * max(1.0, self.length_m)
        for _ in range(6):
            err = self._arc_from_table(idx, sig) - flat
            sig = np.clip(sig - err / self._speed_sigma(sig), g0, g1)
            if np.max(np.abs(err), initial=0.0) < tol:
                break
        return sig.reshape(s_arr.shape)

    # --- arc-length evaluation -------------------------------------------------------------------
    def sigma_interpolant(self, spacing_m: float = 0.5, tol_m: float = 1e-9):
        """A fast σ(s) for s in [0, L]: the cubic Hermite interpolant of the exact inversion
        (with dσ/ds = 1/|dp/dσ|) on a grid of ``spacing_m`` and the segment joints, bisected
        where the midpoint error along the path exceeds ``tol_m`` (σ changes fast where the
        path bulges between waypoints); for controllers that evaluate a few points per step
        (pass it to :meth:`eval_s` as ``sigma_fn``)."""
        from scipy.interpolate import CubicHermiteSpline

        L = self.length_m
        n = max(4, sample_count(L, spacing_m, "arc-length table", MAX_PATH_SAMPLES))
        s = np.union1d(np.linspace(0.0, L, n + 1), np.clip(self.joint_s, 0.0, L))

        def exact(sq):
            sig = self.sigma_of_s(sq)
            if self.closed:  # s = L is σ_total, not its wrap 0
                sig = np.where(sq >= L, self.sigma_length, sig)
            return sig, 1.0 / self._speed_sigma(self.wrap_sigma(sig))

        sig, dsig = exact(s)
        knots = [(s, sig, dsig)]
        a, b = (s[:-1], sig[:-1], dsig[:-1]), (s[1:], sig[1:], dsig[1:])  # intervals to check
        for _ in range(20):
            h = b[0] - a[0]
            mid = 0.5 * (a[0] + b[0])
            sig_mid, dsig_mid = exact(mid)
            hermite = 0.5 * (a[1] + b[1]) + h * (a[2] - b[2]) / 8.0  # the interpolant at mid
            bad = np.abs(hermite - sig_mid) / dsig_mid > tol_m  # error in metres along the path
            if not bad.any():
                break
            m = (mid[bad], sig_mid[bad], dsig_mid[bad])
            knots.append(m)
            a, b = ([np.concatenate([x[bad], y]) for x, y in zip(a, m)],
                    [np.concatenate([y, x[bad]]) for x, y in zip(b, m)])
        s, sig, dsig = (np.concatenate(c) for c in zip(*knots))
        order = np.argsort(s)
        return CubicHermiteSpline(s[order], sig[order], dsig[order])

    def eval_s(self, s, order: int = 4, *, sigma_fn=None) -> tuple[np.ndarray, ...]:
        """(p, dp/ds, d²p/ds², d³p/ds³, d⁴p/ds⁴)[:order+1] at arc length s (m), NED.

        Units m, 1, 1/m, 1/m², 1/m³; each output has shape s.shape + (3,). |dp/ds| = 1 up to
        the arc-length inversion accuracy. The s-derivatives follow exactly from the
        σ-derivatives by the chain rule (Faà di Bruno with the inverse-function derivatives of
        s(σ)). Closed paths wrap s modulo :attr:`length_m`. Open paths continue beyond the
        ends along the end tangent (straight line; higher derivatives zero there). Positions
        include the offsets of :meth:`with_jumps`; derivatives do not. ``sigma_fn`` replaces
        the exact σ(s) inversion (e.g. :meth:`sigma_interpolant`; the points stay on the path).
        """
        if not 0 <= order <= MAX_ORDER:
            raise ValueError(f"order must be in [0, {MAX_ORDER}], got {order}")
        s_arr = np.asarray(s, dtype=float)
        raw = s_arr.ravel()
        flat = self.wrap_s(raw)
        sig = self.sigma_of_s(flat) if sigma_fn is None else self.wrap_sigma(sigma_fn(flat))
        seg, tau = self._locate(sig)
        need = max(order, 1)
        d = self._eval_seg(seg, tau, range(need + 1))
        v = d[1]
        g = np.linalg.norm(v, axis=1)
        sig1 = 1.0 / g
        out = [d[0].copy()]
        if order >= 1:
            out.append(v * sig1[:, None])
        if order >= 2:
            a = d[2]
            g1 = np.einsum("pd,pd->p", v, a) / g
            sig2 = -g1 * sig1**3
            out.append(a * (sig1**2)[:, None] + v * sig2[:, None])
        if order >= 3:
            j = d[3]
            g2 = (np.einsum("pd,pd->p", a, a) + np.einsum("pd,pd->p", v, j) - g1**2) / g
            sig3 = (3 * g1**2 - g * g2) * sig1**5
            out.append(j * (sig1**3)[:, None] + a * (3 * sig1 * sig2)[:, None] + v * sig3[:, None])
        if order >= 4:
            q = d[4]
            g3 = (3 * np.einsum("pd,pd->p", a, j) + np.einsum("pd,pd->p", v, q) - 3 * g1 * g2) / g
            sig4 = (-15 * g1**3 + 10 * g * g1 * g2 - g**2 * g3) * sig1**7
            out.append(q * (sig1**4)[:, None] + j * (6 * sig1**2 * sig2)[:, None]
                       + a * (3 * sig2**2 + 4 * sig1 * sig3)[:, None] + v * sig4[:, None])
        if not self.closed:
            beyond = raw - flat
            outside = beyond != 0.0
            if np.any(outside):
                t_dir = v[outside] * sig1[outside, None]
                out[0][outside] += beyond[outside, None] * t_dir
                for k in range(2, len(out)):
                    out[k][outside] = 0.0
        if self._jumps:
            cnt = np.searchsorted(self._jump_s, flat, side="right")
            has = cnt > 0
            out[0][has] += self._jump_cum[cnt[has] - 1]
        return tuple(o.reshape(s_arr.shape + (3,)) for o in out)

    def position(self, s) -> np.ndarray:
        """NED position (m) at arc length s (m), shape s.shape + (3,)."""
        return self.eval_s(s, 0)[0]

    def tangent(self, s) -> np.ndarray:
        """Unit tangent dp/ds (NED) at arc length s (m)."""
        return self.eval_s(s, 1)[1]

    def curvature(self, s) -> np.ndarray:
        """Curvature κ = |p' × p''| / |p'|³ (1/m) at arc length s (m)."""
        _, d1, d2 = self.eval_s(s, 2)
        c = np.cross(d1, d2)
        return np.linalg.norm(c, axis=-1) / np.linalg.norm(d1, axis=-1) ** 3

    def torsion(self, s) -> np.ndarray:
        """Torsion τ = (p' × p'')·p''' / |p' × p''|² (1/m) at s (m); 0 where κ vanishes.

        Sign convention is the right-handed Frenet frame in NED coordinates."""
        _, d1, d2, d3 = self.eval_s(s, 3)
        c = np.cross(d1, d2)
        c2 = np.einsum("...d,...d->...", c, c)
        num = np.einsum("...d,...d->...", c, d3)
        tiny = 1e-18 * np.maximum(1.0, np.einsum("...d,...d->...", d2, d2))
        return np.where(c2 > tiny, num / np.where(c2 > tiny, c2, 1.0), 0.0)

    def sample(self, spacing_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Evenly spaced ``(s, p)`` along the whole path (s in m, p NED m); ends included."""
        if not spacing_m > 0:
            raise ValueError("sample spacing must be positive")
        n = max(2, sample_count(self.length_m, spacing_m, "path samples", MAX_PATH_SAMPLES) + 1)
        s = np.linspace(0.0, self.length_m, n)
        return s, self.position(s)

    # --- projection ------------------------------------------------------------------------------
    def project(self, p_ned, s_guess, *, max_step_m: float | None = None, iterations: int = 30):
        """Arc length of the path point nearest to ``p_ned`` (NED m), by local Newton from s_guess.

        Solves (p(s) − x)·t(s) = 0 with f' = 1 + (p(s) − x)·p''(s); steps are limited to
        ``max_step_m`` (default a quarter of the shortest segment) and fall back to a gradient
        step where f' is not positive, so the result is the local minimum of the distance near
        s_guess. ``p_ned`` may be (3,) or (n, 3) with s_guess scalar or (n,). Open paths clamp
        to [0, L]; closed paths return s_guess plus the correction (not wrapped).
        """
        x = np.asarray(p_ned, dtype=float)
        single = x.ndim == 1
        x = np.atleast_2d(x)
        s = np.broadcast_to(np.asarray(s_guess, dtype=float), (x.shape[0],)).copy()
        if max_step_m is None:
            max_step_m = 0.25 * float(np.min(np.diff(self.joint_s)))
        for _ in range(iterations):
            p, d1, d2 = self.eval_s(s, 2)
            e = p - x
            f = np.einsum("pd,pd->p", e, d1)
            fp = np.einsum("pd,pd->p", d1, d1) + np.einsum("pd,pd->p", e, d2)
            step = np.where(fp > 0.1, -f / np.where(fp > 0.1, fp, 1.0), -f)
            step = np.clip(step, -max_step_m, max_step_m)
            s_new = s + step
            if not self.closed:
                s_new = np.clip(s_new, 0.0, self.length_m)
            done = np.max(np.abs(s_new - s)) < 1e-10 * max(1.0, self.length_m)
            s = s_new
            if done:
                break
        return float(s[0]) if single else s

    # --- robustness experiments ------------------------------------------------------------------
    def with_jumps(self, jumps) -> "BernsteinPath":
        """A copy whose positions jump by ``offset_ned`` (m, NED) at each arc length ``s_m``.

        ``jumps`` is a list of ``(s_m, offset_ned (3,))``. For s past a jump the offsets are
        summed (piecewise-constant); derivatives, tangent, curvature and length are unchanged.
        This models the "infeasible reference" experiment of the seed paper, where
        discontinuities are injected into the prescribed motion so that the reference cannot be
        tracked while satisfying the dynamics. On a closed path the accumulated offset drops
        back at s = 0 (one more jump there unless the offsets sum to zero).
        """
        return BernsteinPath(self._ctrl, self._dur, closed=self.closed,
                             jumps=list(self._jumps) + [(float(sj), o) for sj, o in jumps])

    # --- serialisation ---------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-safe description (flat lists of floats) that :meth:`from_dict` restores exactly."""
        return {
            "format": _PATH_FORMAT,
            "version": _PATH_FORMAT_VERSION,
            "frame": "ned",
            "degree": int(self.degree),
            "n_segments": int(self.n_segments),
            "closed": bool(self.closed),
            "durations_m": [float(x) for x in self._dur],
            "control_points_ned_m": [float(x) for x in self._ctrl.ravel()],
            "jump_s_m": [float(j[0]) for j in self._jumps],
            "jump_offsets_ned_m": [float(x) for j in self._jumps for x in j[1]],
            "length_m": self.length_m,
        }

    @classmethod
    def from_dict(cls, data: dict) -> "BernsteinPath":
        """Inverse of :meth:`to_dict`; raises ArtifactError on a foreign or malformed dict."""
        try:
            if data.get("format") != _PATH_FORMAT or data.get("version") != _PATH_FORMAT_VERSION:
                raise ArtifactError(f"not a {_PATH_FORMAT} v{_PATH_FORMAT_VERSION} description")
            deg, n = int(data["degree"]), int(data["n_segments"])
            ctrl = np.array(data["control_points_ned_m"], dtype=float).reshape(n, deg + 1, 3)
            offs = np.array(data["jump_offsets_ned_m"], dtype=float).reshape(-1, 3)
            js = [float(x) for x in data["jump_s_m"]]
            if len(js) != offs.shape[0]:
                raise ArtifactError("jump_s_m and jump_offsets_ned_m differ in length")
            return cls(ctrl, data["durations_m"], closed=bool(data["closed"]), jumps=list(zip(js, offs)))
        except (KeyError, TypeError, ValueError) as exc:
            raise ArtifactError(f"malformed {_PATH_FORMAT} description: {exc}") from exc

    def __repr__(self) -> str:
        return (f"BernsteinPath(n_segments={self.n_segments}, degree={self.degree}, "
                f"closed={self.closed}, length_m={self.length_m:.3f})")
