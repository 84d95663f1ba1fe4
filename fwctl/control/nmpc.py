"""Multiple-shooting NMPC (seed "Finite-Horizon Optimal Control Problem"), solved to convergence.

Problem, with N shooting intervals of Δt = T/N, each integrated by ``rk4_substeps`` RK4 steps
of the one dynamics core (:mod:`fwctl.model.dynamics`):

    min  Σ_{k<N} ‖x_k − x_ref,k‖²_Q + ‖u_k − u_ref,k‖²_R + ‖x_N − x_ref,N‖²_{Q_N}
         + w_Va Σ_{k≥1} (max(0, V_a,k − V_max) + max(0, V_min − V_a,k))²
    s.t. x_0 = x̂,  x_{k+1} = F(x_k, u_k; wind, params),  u_min ≤ u_k ≤ u_max,
         |ω_k| ≤ ω_max (k ≥ 1).

The airspeed bound of seed Table I is a soft constraint on V_a (not per velocity component,
which would be infeasible) with a quadratic penalty, so the QP is never infeasible. The
rotation-matrix error is the column difference, a proper attitude error.

Solver: SQP, full steps near a solution, l1-merit backtracking far from one. Each iteration
evaluates one compiled function that linearises the N RK4 maps, condenses the QP onto the 4N
input increments (Δx = G Δu + a) in compiled C, then DAQP solves the dense QP. Convergence is
checked at the start of each iteration, as acados does: primal residual (dynamics gaps, rate
bounds) ≤ ``tol_primal`` and stationarity ‖∇_u L‖∞ ≤ ``tol_stationarity`` with the latest QP
multipliers. ``mode = "rti"`` does one QP per control step instead. Coefficients, wind and
weights are inputs of the compiled function, so one build serves every aircraft.

Hessian: Gauss–Newton, which converges only linearly when the reference is not a trajectory of
the model (the paper's wind-aware reference keeps the no-wind attitude, so the residuals stay
large: ~0.25 contraction per iteration was measured). ``hessian = "secant"`` (default) adds a
structured secant correction S of the condensed Hessian (Dennis–Gay–Welsch update with NL2SOL
sizing, as for large-residual least squares): from pairs of nearly feasible iterates it learns
the curvature of the dynamics that Gauss–Newton leaves out, and it is kept from step to step
(consecutive problems differ little). S only changes the step, never the convergence test, and
is dropped when the QP rejects H_GN + S. Far from a solution a Levenberg–Marquardt term μI
damps the steps (raised when the line search shortens a step, lowered after full steps, zero at
the start of every control step).
"""

from __future__ import annotations

import ctypes
import functools
import importlib.resources
import math
import time
from dataclasses import dataclass

import casadi as ca
import daqp
import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.codegen import compiled_named, compiled_source
from fwctl.control.config import NMPCConfig, substeps_for
from fwctl.model.airdata import air_data_expr
from fwctl.model.dynamics import NP, rk4_expr
from fwctl.model.layout import NU, NX, STATE
from fwctl.model.trim import fastest_mode_rate

STATUS_CONVERGED = 0
STATUS_MAX_ITER = 1
STATUS_RTI = 2
STATUS_QP_FAILED = 3
STATUS_TIME_LIMIT = 4  # the step's wall-time budget (NMPCConfig.max_solve_time_s) ran out
STATUS_NAMES = {STATUS_CONVERGED: "converged", STATUS_MAX_ITER: "max_iterations", STATUS_RTI: "rti",
                STATUS_QP_FAILED: "qp_failed", STATUS_TIME_LIMIT: "time_limit"}
_DAQP_EQUALITY = 5  # DAQP sense flags: ACTIVE | IMMUTABLE
_DAQP_SOFT = 8
_FULL_STEP_SMALL = 0.05  # input step (rad or throttle) below which the full step is always taken
# After a full step larger than this (rad or throttle) the KKT check is skipped and left to the
# next linearisation, which computes the same measures: such iterates were never converged in
# the measured runs (convergence came with steps of ~1e-6), so the check would only cost time.
# Correctness does not depend on this value, only speed.
_SKIP_CHECK_ABOVE = 1e-4
# Secant pairs come only from iterates whose dynamics gaps are below this (m, m/s, rad/s): there
# the reduced gradient is the single-shooting gradient, so its change is curvature, not the
# closing of gaps (pairs from the first, gap-closing iterations made the updates harmful).
_SECANT_MAX_GAP = 1e-6
# Levenberg–Marquardt damping μI (absolute: input units) of the QP Hessian, raised by _MU_UP
# (from at least _MU_MIN) whenever the line search has to shorten a step and lowered by
# _MU_DOWN (to 0 below _MU_MIN) after checked full steps; every control step starts from 0. Far-off
# problems (the `time` reference in 8 m/s wind) make Gauss–Newton swing the throttle between its
# bounds; damping measured there (20 s): 248 instead of 333 of 2000 solves at the iteration cap,
# NMPC time 7.7 s instead of 10.9 s. It changes the steps only, never the convergence test.
# Damping kept from one control step to the next (and the secant correction dropped whenever a
# step was shortened) left a step that had needed it crawling at μ ~ 1e3–1e4 through the
# following ones, at steps of ~1e-4, to the iteration cap. Starting each control step undamped
# and keeping the correction, 20 s flights, solves at the cap out of 2000 (before → after):
# Aerosonde 150 m circle in 8 m/s wind, `time` 238 → 92, moderate turbulence 34 → 6; X8 `time`
# in 5 m/s 23 → 12; c172p 30° bank circle in 30 % wind and moderate turbulence 264 → 46;
# wind-aware and calm cases 0 → 0. Lowering μ also after the unchecked small steps, or a smaller
# _MU_MAX or _MU_UP, made every one of these worse.
_MU_MIN, _MU_MAX, _MU_UP, _MU_DOWN = 1.0, 1e4, 4.0, 2.0
_SIGMA0 = 100.0  # initial l1 merit weight on the dynamics gaps
_OMEGA = STATE.slice("omega")


@functools.lru_cache(maxsize=None)
def _node_function(substeps: int) -> ca.Function:
    """One shooting interval: x_next and its Jacobians, (SX)."""
    x, u, w, p = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("wind", 3), ca.SX.sym("params", NP)
    h = ca.SX.sym("h")
    xn = rk4_expr(x, u, w, p, h / substeps, substeps)
    return ca.Function("fwctl_nmpc_node", [x, u, w, p, h], [xn, ca.jacobian(xn, x), ca.jacobian(xn, u)],
                       ["x", "u", "wind", "params", "h"], ["x_next", "A", "B"])


@functools.lru_cache(maxsize=None)
def _node_adjoint_function(substeps: int) -> ca.Function:
    """One shooting interval: x_next and the vector–Jacobian products Aᵀλ, Bᵀλ (reverse mode)."""
    x, u, w, p = ca.SX.sym("x", NX), ca.SX.sym("u", NU), ca.SX.sym("wind", 3), ca.SX.sym("params", NP)
    h, lam = ca.SX.sym("h"), ca.SX.sym("lam", NX)
    xn = rk4_expr(x, u, w, p, h / substeps, substeps)
    gx, gu = ca.gradient(ca.dot(lam, xn), x), ca.gradient(ca.dot(lam, xn), u)
    return ca.Function("fwctl_nmpc_node_adj", [x, u, w, p, h, lam], [xn, gx, gu],
                       ["x", "u", "wind", "params", "h", "lam"], ["x_next", "At_lam", "Bt_lam"])


@functools.lru_cache(maxsize=None)
def _airspeed_function() -> ca.Function:
    x, w = ca.SX.sym("x", NX), ca.SX.sym("wind", 3)
    v = x[STATE.slice("v")]
    R = ca.reshape(x[STATE.slice("R")], 3, 3)
    Va, _, _, _ = air_data_expr(R, v, w)
    return ca.Function("fwctl_nmpc_va", [x, w], [Va, ca.jacobian(Va, x)], ["x", "wind"],
                       ["airspeed", "airspeed_gradient"])


@functools.lru_cache(maxsize=None)
def linearization_function(N: int, substeps: int) -> ca.Function:
    """The per-iteration model work of the SQP as one Function: the N shooting maps and their
    Jacobians, the dynamics gaps, and the airspeed (value and gradient) at nodes 1..N.
    Condensing happens in the hand-written ``condense.c`` (:class:`_CondenseKernel`; NumPy
    without a compiler): measured faster than the same recursion in CasADi-generated C, whose
    dense products are plain loops."""
    X = ca.MX.sym("X", NX, N + 1)
    U = ca.MX.sym("U", NU, N)
    w = ca.MX.sym("wind", 3)
    p = ca.MX.sym("params", NP)
    h = ca.MX.sym("h")
    nodes = _node_function(substeps).map(N, "serial")(x=X[:, :N], u=U, wind=w, params=p, h=h)
    Xn, A_all, B_all = nodes["x_next"], nodes["A"], nodes["B"]
    va = _airspeed_function().map(N, "serial")(x=X[:, 1:], wind=w)
    Va, dVa = va["airspeed"], va["airspeed_gradient"]
    gaps = Xn - X[:, 1:]
    norms = ca.vertcat(ca.mmax(ca.fabs(gaps)), ca.sum1(ca.sum2(ca.fabs(gaps))))
    return ca.Function(
        f"fwctl_nmpc_lin_N{N}_s{substeps}", [X, U, w, p, h],
        [ca.densify(v) for v in (A_all, B_all, gaps, norms, Va, dVa)],
        ["X", "U", "wind", "params", "h"], ["A", "B", "gaps", "gap_norms", "airspeed", "airspeed_gradient"])


def _penalty_terms(X, Va, dVa, vb, N):
    over = Va - vb[1]
    under = vb[0] - Va
    r_va = (ca.fmax(over, 0) + ca.fmax(under, 0)).T  # N x 1
    sgn = (ca.sign(ca.fmax(over, 0)) - ca.sign(ca.fmax(under, 0))).T  # +1 above, -1 below, 0 inside
    return r_va, sgn


@functools.lru_cache(maxsize=None)
def kkt_check_function(N: int, substeps: int) -> ca.Function:
    """Convergence measures at an iterate without Jacobians: dynamics gaps, cost and the
    stationarity ‖∇_u L‖∞ with the multipliers of the last QP, by one adjoint sweep."""
    X = ca.MX.sym("X", NX, N + 1)
    U = ca.MX.sym("U", NU, N)
    Xr = ca.MX.sym("Xr", NX, N + 1)
    Ur = ca.MX.sym("Ur", NU, N)
    w = ca.MX.sym("wind", 3)
    p = ca.MX.sym("params", NP)
    h = ca.MX.sym("h")
    qd, rd, qnd = ca.MX.sym("q", NX), ca.MX.sym("r", NU), ca.MX.sym("qN", NX)
    vb, wva = ca.MX.sym("va_bounds", 2), ca.MX.sym("w_va")
    mu = ca.MX.sym("mu", NU * N + 3 * N)  # QP multipliers: input boxes, then rate bounds (node-major)
    adj = _node_adjoint_function(substeps)
    va = _airspeed_function().map(N, "serial")(x=X[:, 1:], wind=w)
    Va, dVa = va["airspeed"], va["airspeed_gradient"]
    r_va, sgn = _penalty_terms(X, Va, dVa, vb, N)
    om = STATE.slice("omega")
    nU = NU * N
    gx = []  # ∇_{x_k} of cost + rate-bound term, k = 1..N
    for k in range(1, N + 1):
        qk = qnd if k == N else qd
        gk = 2 * qk * (X[:, k] - Xr[:, k]) + 2 * wva * r_va[k - 1] * sgn[k - 1] * dVa[:, (k - 1) * NX:k * NX].T
        e = ca.MX(NX, 1)
        e[om.start:om.stop] = mu[nU + 3 * (k - 1):nU + 3 * k]
        gx.append(gk + e)
    lam = gx[N - 1]
    stat = []
    gaps = []
    for k in range(N - 1, -1, -1):
        node = adj(x=X[:, k], u=U[:, k], wind=w, params=p, h=h, lam=lam)
        xn, ax, bu = node["x_next"], node["At_lam"], node["Bt_lam"]
        gaps.append(xn - X[:, k + 1])
        stat.append(2 * rd * (U[:, k] - Ur[:, k]) + bu + mu[k * NU:(k + 1) * NU])
        if k > 0:
            lam = gx[k - 1] + ax
    ex = ca.vec(X[:, 1:] - Xr[:, 1:])
    eu = ca.vec(U - Ur)
    e0 = X[:, 0] - Xr[:, 0]
    qbar = ca.vertcat(ca.repmat(qd, N - 1, 1), qnd)
    rbar = ca.repmat(rd, N, 1)
    cost = ca.dot(qbar * ex, ex) + ca.dot(rbar * eu, eu) + wva * ca.dot(r_va, r_va) + ca.dot(qd * e0, e0)
    gap_all = ca.vertcat(*gaps)
    gap_inf = ca.mmax(ca.fabs(gap_all))
    gap_l1 = ca.sum1(ca.fabs(gap_all))
    stat_inf = ca.mmax(ca.fabs(ca.vertcat(*stat)))
    om_inf = ca.mmax(ca.fabs(X[om.start:om.stop, 1:]))
    return ca.Function(
        f"fwctl_nmpc_kkt_N{N}_s{substeps}",
        [X, U, Xr, Ur, w, p, h, qd, rd, qnd, vb, wva, mu],
        [ca.densify(v) for v in (gap_inf, stat_inf, cost, om_inf, gap_l1, ca.mmax(ca.fabs(lam)))],
        ["X", "U", "Xr", "Ur", "wind", "params", "h", "q", "r", "qN", "va_bounds", "w_va", "mu"],
        ["gap_inf", "stationarity", "cost", "omega_inf", "gap_l1", "multiplier_inf"])


def rk4_substeps(aircraft: Aircraft, config: NMPCConfig) -> int:
    """RK4 sub-steps per shooting interval: the config's number, or "auto" from the fastest
    linear mode over the aircraft's speed range (cruise to 90 % of the maximum airspeed)."""
    if config.rk4_substeps != "auto":
        return int(config.rk4_substeps)
    env = aircraft.envelope
    speeds = [v for v in (env.cruise_airspeed_m_s, 0.9 * env.airspeed_max_m_s) if v > 0]
    rate = max(fastest_mode_rate(aircraft, v) for v in speeds)
    return substeps_for(rate, config.dt_s)


_CONDENSE_C = importlib.resources.files("fwctl.control") / "condense.c"  # package data (pyproject.toml)


class _CondenseKernel:
    """ctypes front end of condense.c on persistent buffers (None when there is no compiler)."""

    def __init__(self, N: int, lin, kkt, qbar2, rbar2, q0, G, a):
        lib = compiled_source(_CONDENSE_C, optimize="-O3")
        self.lib = lib
        if lib is None:
            return
        nU = NU * N
        self.H = np.zeros((nU, nU))
        self.g = np.zeros(nU)
        self.g_red = np.zeros(nU)
        self.cost = np.zeros(1)
        self._keep = (qbar2, rbar2, q0)
        fn = lib.fwctl_condense
        fn.restype = None
        fn.argtypes = [ctypes.c_int] * 3 + [ctypes.c_void_p] * 16
        ptr = lambda arr: arr.ctypes.data  # noqa: E731
        # the linearisation's outputs and the iterate/reference buffers that step() keeps up to date
        self._args = (N, NX, NU, ptr(lin.output("A")), ptr(lin.output("B")), ptr(lin.output("gaps")),
                      ptr(lin.input("X")), ptr(kkt.input("Xr")), ptr(lin.input("U")), ptr(kkt.input("Ur")),
                      ptr(qbar2), ptr(rbar2), ptr(q0),
                      ptr(G), ptr(a), ptr(self.H), ptr(self.g), ptr(self.g_red), ptr(self.cost))
        self._fn = fn

    def __call__(self) -> None:
        self._fn(*self._args)


@dataclass
class Horizon:
    """Reference over the horizon: states (N+1, 18) and nominal inputs (N, 4), named layouts."""

    x_ref: np.ndarray
    u_ref: np.ndarray
    discontinuity: bool = False  # the reference jumped: re-initialise from it


@dataclass
class ControlResult:
    """Outcome of one NMPC step; ``u`` is what to apply (the fallback when the solve failed)."""

    u: np.ndarray
    status: int
    sqp_iterations: int
    qp_iterations: int
    solve_time_s: float
    cost: float
    primal_residual: float
    stationarity: float
    fallback: bool
    predicted_states: np.ndarray  # (N+1, 18)
    predicted_inputs: np.ndarray  # (N, 4)

    @property
    def status_name(self) -> str:
        return STATUS_NAMES[self.status]


@dataclass
class _Warm:
    X: np.ndarray  # (NX, N+1)
    U: np.ndarray  # (NU, N)
    lam: np.ndarray | None = None


@dataclass(slots=True)
class _Iterate:
    """The SQP's state within one :meth:`NMPC.step`: iterate (X, U) and QP multipliers ``lam``,
    the reference (Xr, Ur, column-major), the latest convergence measures (primal residual
    ``pr``, stationarity ``stat``, ``cost``), counters, and whether the secant correction is in
    use; ``previous`` = (U, reduced gradient, gap) of the last linearisation, for the update."""

    X: np.ndarray
    U: np.ndarray
    lam: np.ndarray | None
    Xr: np.ndarray
    Ur: np.ndarray
    rti: bool
    max_iter: int
    secant: bool
    status: int = STATUS_MAX_ITER
    qp_iters: int = 0
    sqp_iters: int = 0
    cost: float = math.nan
    pr: float = math.nan
    stat: float = math.nan
    failed: bool = False
    previous: tuple | None = None


class NMPC:
    """The controller block: ``result = nmpc.step(x_measured, horizon, wind_estimate)``."""

    def __init__(self, aircraft: Aircraft, config: NMPCConfig | None = None, *, control_period_s: float = 0.01):
        self.aircraft = aircraft
        self.config = config or NMPCConfig()
        cfg = self.config
        self.N = cfg.horizon_steps
        self.dt = cfg.dt_s
        self.control_period_s = control_period_s
        self.substeps = rk4_substeps(aircraft, cfg)
        t0 = time.perf_counter()
        N, s = self.N, self.substeps
        self._lin, info_lin = compiled_named(f"fwctl_nmpc_lin_N{N}_s{s}", lambda: linearization_function(N, s),
                                             optimize="-O2")
        self._kkt, info_kkt = compiled_named(f"fwctl_nmpc_kkt_N{N}_s{s}", lambda: kkt_check_function(N, s))
        self.build_info = {"compiled": info_lin["compiled"], "cached": info_lin["cached"] and info_kkt["cached"],
                           "libraries": [info_lin["library"], info_kkt["library"]],
                           "build_time_s": time.perf_counter() - t0, "rk4_substeps": self.substeps}
        wts = cfg.weights
        q = wts.state_diag()
        r = wts.input_diag()
        va_bounds = np.array([aircraft.envelope.airspeed_min_m_s, aircraft.envelope.airspeed_max_m_s])
        # constant inputs of the compiled functions
        lin, k = self._lin, self._kkt
        lin.set("params", aircraft.param_vector())
        lin.set("h", self.dt)
        k.set("params", aircraft.param_vector())
        k.set("h", self.dt)
        k.set("q", q)
        k.set("r", r)
        k.set("qN", wts.terminal_factor * q)
        k.set("va_bounds", va_bounds)
        k.set("w_va", wts.airspeed_penalty)
        # the buffers step() writes and reads every iteration, resolved by name once
        self._lin_X, self._lin_U, self._lin_wind = (lin.input(n) for n in ("X", "U", "wind"))
        self._lin_out = tuple(lin.output(n) for n in ("A", "B", "gaps", "gap_norms", "airspeed",
                                                      "airspeed_gradient"))
        self._kkt_X, self._kkt_U, self._kkt_mu = (k.input(n) for n in ("X", "U", "mu"))
        self._kkt_Xr, self._kkt_Ur, self._kkt_wind = (k.input(n) for n in ("Xr", "Ur", "wind"))
        self._kkt_out = tuple(k.output(n) for n in ("gap_inf", "stationarity", "cost", "omega_inf", "gap_l1",
                                                    "multiplier_inf"))
        N = self.N
        self._q0 = q
        self._qbar = np.concatenate([np.tile(q, N - 1), wts.terminal_factor * q])
        self._rbar = np.tile(r, N)
        self._qbar2 = 2.0 * self._qbar
        self._rbar2 = 2.0 * self._rbar
        self._va_bounds = va_bounds
        self._w_va = wts.airspeed_penalty
        self.u_lo = aircraft.input_lower
        self.u_hi = aircraft.input_upper
        self.omega_max = aircraft.envelope.body_rate_max_rad_s
        N = self.N
        om = STATE.slice("omega")
        self._om_rows = np.array([(k * NX) + i for k in range(N) for i in range(om.start, om.stop)])
        box_eq = np.tile(self.u_hi - self.u_lo <= 0, N)
        # rate bounds are soft in the QP (DAQP's soft constraints), so a far-off linearisation
        # can never make the QP infeasible; the primal residual still checks them exactly
        # DAQP keeps its active set in this array between solves (the QP warm start)
        self._sense0 = np.concatenate([np.where(box_eq, _DAQP_EQUALITY, 0),
                                       np.full(len(self._om_rows), _DAQP_SOFT)]).astype(np.int32)
        self._sense = self._sense0.copy()
        self._lo_flat = np.tile(self.u_lo, N)
        self._hi_flat = np.tile(self.u_hi, N)
        self._G3 = np.zeros((N, NX, NU * N))
        self._G = self._G3.reshape(N * NX, NU * N)  # a view: rows of node k+1 are G3[k]
        self._a2 = np.zeros((N, NX))
        self._a = self._a2.reshape(N * NX)
        self._kernel = _CondenseKernel(N, self._lin, self._kkt, self._qbar2, self._rbar2, self._q0, self._G, self._a)
        self._warm: _Warm | None = None
        self._S = np.zeros((NU * N, NU * N))  # secant correction of the Gauss-Newton Hessian
        self._sigma = _SIGMA0
        self._mu = 0.0  # Levenberg–Marquardt damping (see _MU_MIN)
        self.failures = 0
        self.backtracks = 0  # line-search step halvings (diagnostics)

    def _condense(self, X, U, Xr, Ur):
        """Linearise at (X, U) and condense onto ΔU: Δx_{1..N} = G ΔU + a.

        Returns H, g (QP in ΔU), the reduced gradient without gaps (for stationarity), G, a,
        the cost and the gaps' inf- and l1-norms."""
        self._lin_X[...] = X
        self._lin_U[...] = U
        self._lin.evaluate()
        A_all, B_all, gaps, norms, Va, dVa = self._lin_out
        N, nU = self.N, NU * self.N
        G, a = self._G, self._a
        if self._kernel.lib is not None:
            self._kernel()  # condense.c: G, a, H, g, g_red, cost
            k = self._kernel
            H, g, g_red, cost = k.H.copy(), k.g.copy(), k.g_red.copy(), float(k.cost[0])
        else:
            # Δx_{k+1} = A_k Δx_k + B_k Δu_k + d_k  →  Δx_{1..N} = G ΔU + a
            G3, a2 = self._G3, self._a2
            for k in range(N):
                Ak = A_all[:, k * NX:(k + 1) * NX]
                if k > 0:
                    np.matmul(Ak, G3[k - 1, :, :k * NU], out=G3[k, :, :k * NU])
                    np.matmul(Ak, a2[k - 1], out=a2[k])
                    a2[k] += gaps[:, k]
                else:
                    a2[0] = gaps[:, 0]
                G3[k, :, k * NU:(k + 1) * NU] = B_all[:, k * NU:(k + 1) * NU]
            ex = (X[:, 1:] - Xr[:, 1:]).ravel(order="F")
            eu = (U - Ur).ravel(order="F")
            e0 = X[:, 0] - Xr[:, 0]
            QG = self._qbar2[:, None] * G  # factor 2 of the Gauss-Newton Hessian folded into the weights
            H = G.T @ QG
            H.flat[:: nU + 1] += self._rbar2
            g_red = QG.T @ ex + self._rbar2 * eu
            g = g_red + QG.T @ a
            cost = float(ex @ (self._qbar * ex) + eu @ (self._rbar * eu) + e0 @ (self._q0 * e0))
        va = Va[0]
        over = va - self._va_bounds[1]
        under = self._va_bounds[0] - va
        if over.max() > 0.0 or under.max() > 0.0:  # soft airspeed bound active: its GN terms
            over = np.maximum(over, 0.0)
            under = np.maximum(under, 0.0)
            r_va = over + under
            sgn = np.sign(over) - np.sign(under)
            J = np.zeros((N, N * NX))
            for k in np.nonzero(r_va)[0]:
                J[k, k * NX:(k + 1) * NX] = sgn[k] * dVa[0, k * NX:(k + 1) * NX]
            JG = J @ G
            w2 = 2.0 * self._w_va
            H += w2 * (JG.T @ JG)
            g_red = g_red + w2 * (JG.T @ r_va)
            g = g + w2 * (JG.T @ (r_va + J @ a))
            cost += self._w_va * float(r_va @ r_va)
        return H, g, g_red, G, a, cost, float(norms[0, 0]), float(norms[1, 0])

    def _secant_update(self, s, y, H_gn) -> None:
        """Structured secant (Dennis–Gay–Welsch, NL2SOL sizing) update of the correction S so
        that (H_GN + S) s = y: the curvature the Gauss-Newton model leaves out."""
        ys = float(y @ s)
        ns, ny = float(np.linalg.norm(s)), float(np.linalg.norm(y))
        if ns == 0.0 or ys <= 1e-8 * ns * ny:
            return
        S = self._S
        y_sharp = y - H_gn @ s
        Ss = S @ s
        sSs = float(s @ Ss)
        if sSs != 0.0:
            tau = min(1.0, abs(float(s @ y_sharp)) / abs(sSs))
            S *= tau
            Ss *= tau
        w = y_sharp - Ss
        ws = float(w @ s)
        S += (np.outer(w, y) + np.outer(y, w)) / ys - (ws / ys**2) * np.outer(y, y)

    def _forget_secant(self) -> bool:
        """Drop the secant correction (it is learnt again from later steps); returns False, the
        step's new ``secant`` flag."""
        self._S[:] = 0.0
        return False

    # ---- warm start -----------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget everything learnt from earlier steps: the next step starts from the sampled
        reference, with the QP's active set, the merit weight, the secant correction and the
        damping as a new controller has them (so a reset controller solves as a new one)."""
        self._warm = None
        self._sense[:] = self._sense0
        self._S[:] = 0.0
        self._sigma = _SIGMA0
        self._mu = 0.0

    def _initial_guess(self, x0: np.ndarray, hz: Horizon) -> _Warm:
        if self._warm is None or hz.discontinuity:
            X = np.array(hz.x_ref.T, order="F")
            U = np.clip(hz.u_ref.T, self.u_lo[:, None], self.u_hi[:, None])
            lam = None
        else:
            s = self.control_period_s / self.dt
            Xp, Up = self._warm.X, self._warm.U
            X = np.empty_like(Xp)
            U = np.empty_like(Up)
            X[:, :-1] = (1 - s) * Xp[:, :-1] + s * Xp[:, 1:]
            X[:, -1] = Xp[:, -1] + s * (Xp[:, -1] - Xp[:, -2])
            U[:, :-1] = (1 - s) * Up[:, :-1] + s * Up[:, 1:]
            U[:, -1] = Up[:, -1]
            lam = self._warm.lam
        X[:, 0] = x0
        return _Warm(X, U, lam)

    def _check(self, X, U, lam) -> tuple[float, float, float, float, float]:
        """(primal residual, stationarity, cost, ‖gaps‖₁, ‖λ_dyn‖∞) at an iterate, with the QP
        multipliers ``lam``."""
        self._kkt_X[...] = X
        self._kkt_U[...] = U
        self._kkt_mu[:, 0] = lam
        self._kkt.evaluate()
        gap, stat, cost, om, l1, lam_inf = (float(o[0, 0]) for o in self._kkt_out)
        return max(gap, om - self.omega_max), stat, cost, l1, lam_inf

    # ---- the step -------------------------------------------------------------------------------
    def step(self, x0, horizon: Horizon, wind) -> ControlResult:
        """One control step from the measured state ``x0`` (18,) for the reference ``horizon``
        and the wind estimate ``wind`` (3,) NED m/s: the SQP of the module docstring, started
        from the shifted previous solution and run to convergence (``mode = "sqp"``), or one QP
        (``"rti"``). Each iteration: linearise and condense, apply the secant correction, test
        convergence, solve the QP, then take the step (unchecked when it is small, else by
        line search) and adapt the damping. With a wall-time budget
        (``max_solve_time_s``) no iteration starts after it has run out: the step returns the
        latest iterate with status ``time_limit`` (at least one QP step is always taken)."""
        t_start = time.perf_counter()
        x0 = np.asarray(x0, dtype=float)
        it = self._begin(x0, horizon, wind)
        deadline = t_start + self.config.max_solve_time_s  # no iteration starts after it
        for _ in range(it.max_iter):
            if it.sqp_iters and time.perf_counter() >= deadline:
                it.status = STATUS_TIME_LIMIT
                break
            H, g, red, G, a, cost_lin, gap_inf, gap_l1 = self._condense(it.X, it.U, it.Xr, it.Ur)
            H_gn = H
            if it.secant:
                H = self._with_secant(it, H, red, gap_inf)
            om = it.X[_OMEGA, 1:].ravel(order="F")
            C = G[self._om_rows]
            if self._converged_at_linearisation(it, red, C, om, gap_inf, cost_lin):
                break
            du = self._solve_qp(it, H, H_gn, g, C, om, a)
            if du is None:
                break
            dU = du.reshape(self.N, NU).T
            dX = (G @ du + a).reshape(self.N, NX).T
            du_inf = float(np.max(np.abs(du)))
            if not it.rti and _SKIP_CHECK_ABOVE < du_inf < _FULL_STEP_SMALL:
                # a full step that is always accepted and too large for the new iterate to be
                # converged: skip the merit/KKT evaluation; the next linearisation checks it
                X = it.X.copy()
                X[:, 1:] += dX
                it.X, it.U = X, it.U + dU
                continue
            alpha = self._line_search(it, dX, dU, du_inf, cost_lin + self._sigma * gap_l1)
            self._adapt_to_step(it, alpha)
            if it.rti:
                it.status = STATUS_RTI
                break
            if it.pr <= self.config.tol_primal and it.stat <= self.config.tol_stationarity:
                it.status = STATUS_CONVERGED
                break
        return self._finish(it, x0, horizon, t_start)

    def _begin(self, x0: np.ndarray, horizon: Horizon, wind) -> _Iterate:
        """The step's starting iterate (warm start), with the reference and wind in the buffers."""
        cfg = self.config
        warm = self._initial_guess(x0, horizon)
        Xr = np.asfortranarray(horizon.x_ref.T)
        Ur = np.asfortranarray(horizon.u_ref.T)
        self._lin_wind[:, 0] = wind
        self._kkt_Xr[...] = Xr
        self._kkt_Ur[...] = Ur
        self._kkt_wind[:, 0] = wind
        rti = cfg.mode == "rti"
        self._mu = 0.0  # every control step starts undamped (see _MU_MIN)
        return _Iterate(X=warm.X, U=warm.U, lam=warm.lam, Xr=Xr, Ur=Ur, rti=rti,
                        max_iter=1 if rti else cfg.max_sqp_iterations,
                        secant=cfg.hessian == "secant" and not rti)

    def _with_secant(self, it: _Iterate, H: np.ndarray, red: np.ndarray, gap_inf: float) -> np.ndarray:
        """Learn from the previous iterate (when nearly feasible) and return H_GN + S."""
        u_now = it.U.ravel(order="F").copy()
        prev = it.previous
        if prev is not None and prev[2] < _SECANT_MAX_GAP:
            self._secant_update(u_now - prev[0], red - prev[1], H)
        it.previous = (u_now, red, gap_inf)
        return H + self._S

    def _converged_at_linearisation(self, it: _Iterate, red, C, om, gap_inf: float, cost_lin: float) -> bool:
        """The convergence test at the start of an iteration, with the last QP's multipliers
        (never in RTI mode, and not before a first QP): sets the status when converged."""
        if it.lam is None or it.rti:
            return False
        nU = NU * self.N
        lam = it.lam
        it.pr = max(gap_inf, float(np.max(np.abs(om))) - self.omega_max)
        it.stat = float(np.max(np.abs(red + lam[:nU] + C.T @ lam[nU:])))
        if it.pr <= self.config.tol_primal and it.stat <= self.config.tol_stationarity:
            it.status = STATUS_CONVERGED
            it.cost = cost_lin
            return True
        return False

    def _solve_qp(self, it: _Iterate, H, H_gn, g, C, om, a) -> np.ndarray | None:
        """The damped QP in ΔU (input boxes, soft rate bounds), warm-started from the last
        multipliers; retried without the secant correction when DAQP rejects H_GN + S. Returns
        ΔU, or None after a failure (status set)."""
        cfg = self.config
        damping = self._mu * np.eye(NU * self.N) if self._mu > 0.0 else None
        if damping is not None:
            H = H + damping
        a_om = a[self._om_rows]
        u_flat = it.U.ravel(order="F")
        bu = np.concatenate([self._hi_flat - u_flat, self.omega_max - om - a_om])
        bl = np.concatenate([self._lo_flat - u_flat, -self.omega_max - om - a_om])
        kw = {} if it.lam is None else {"dual_start": it.lam}  # warm active set: the last multipliers
        du, _, exitflag, info = daqp.solve(H, g, C, bu, bl, self._sense, iter_limit=cfg.qp_max_iterations, **kw)
        it.qp_iters += int(info["iterations"])
        it.sqp_iters += 1
        if exitflag < 0 and it.secant and np.any(self._S):  # H_GN + S not positive definite
            it.secant = self._forget_secant()
            H = H_gn if damping is None else H_gn + damping
            du, _, exitflag, info = daqp.solve(H, g, C, bu, bl, self._sense, iter_limit=cfg.qp_max_iterations, **kw)
        if exitflag < 0 or not np.all(np.isfinite(du)):
            it.failed = True
            it.status = STATUS_QP_FAILED
            return None
        it.lam = np.asarray(info["lam"], dtype=float)
        return du

    def _line_search(self, it: _Iterate, dX, dU, du_inf: float, phi0: float) -> float:
        """Globalisation: backtracking on the l1 merit cost + σ‖gaps‖₁ from ``phi0``. Near a
        solution the full step is always taken (the iterates are those of a full-step SQP).
        Moves the iterate, records its convergence measures; returns the step length."""
        alpha = 1.0
        for _ in range(10):
            Xt = it.X.copy()
            Xt[:, 1:] += alpha * dX
            Ut = it.U + alpha * dU
            it.pr, it.stat, it.cost, l1, lam_inf = self._check(Xt, Ut, it.lam)
            phi = it.cost + self._sigma * l1
            small = alpha * du_inf < _FULL_STEP_SMALL
            if math.isfinite(phi) and (phi <= phi0 + 1e-9 * abs(phi0) or small):
                break
            alpha *= 0.5
            self.backtracks += 1
        it.X, it.U = Xt, Ut
        self._sigma = max(self._sigma, 2.0 * lam_inf) if math.isfinite(lam_inf) else self._sigma
        return alpha

    def _adapt_to_step(self, it: _Iterate, alpha: float) -> None:
        """After a checked step: raise the damping (and scale the multipliers) when the line
        search shortened it, lower the damping after a full step."""
        if alpha < 1.0:
            self._mu = min(_MU_MAX, max(self._mu * _MU_UP, _MU_MIN))
            it.lam = it.lam * alpha  # the multipliers of a shortened step are not those of the QP
        elif self._mu > 0.0:  # a checked full step (not the unchecked small ones)
            self._mu = 0.0 if self._mu <= _MU_MIN else self._mu / _MU_DOWN

    def _finish(self, it: _Iterate, x0: np.ndarray, horizon: Horizon, t_start: float) -> ControlResult:
        """The result of the step; after a failure the shifted previous solution (or the
        reference) stands in for the solution and is kept as the next warm start."""
        X, U = it.X, it.U
        fallback = it.failed or not (np.all(np.isfinite(X)) and np.all(np.isfinite(U)))
        if fallback:
            self.failures += 1
            if self._warm is not None:
                shifted = self._initial_guess(x0, Horizon(horizon.x_ref, horizon.u_ref))
                X, U = shifted.X, shifted.U  # the shifted previous solution
                self._warm = _Warm(X, U, None)
            else:
                X = np.array(horizon.x_ref.T, order="F")
                X[:, 0] = x0
                U = np.clip(horizon.u_ref.T, self.u_lo[:, None], self.u_hi[:, None])
        else:
            self._warm = _Warm(X, U, it.lam)
        u0 = np.clip(U[:, 0], self.u_lo, self.u_hi)
        return ControlResult(u=u0, status=it.status, sqp_iterations=it.sqp_iters, qp_iterations=it.qp_iters,
                             solve_time_s=time.perf_counter() - t_start, cost=it.cost, primal_residual=it.pr,
                             stationarity=it.stat, fallback=fallback, predicted_states=X.T.copy(),
                             predicted_inputs=U.T.copy())
