"""Dynamic inversion of a flat-output (position) trajectory under coordinated flight.

Given, per node, the time derivatives of the NED position (p m, v m/s, a m/s², jerk m/s³,
snap m/s⁴) and a constant wind w (NED, m/s, the velocity of the air mass, "towards"), this
module returns the full NMPC reference state (p, v, R body(FRD)-to-NED, ω body rad/s), ω̇ and the
nominal inputs (δt, δe rad, δa rad, δr rad), using the aerodynamic model of the one dynamics core
(:func:`fwctl.model.dynamics.forces_moments_expr`; no second copy of the aero model).

Kinematics (docs/planner.md): v_a = v − w, x_w = v_a/V_a; the required non-gravitational specific force
is f = a − g e3 (NED); f⊥ = f − (f·x_w) x_w; the coordinated wind frame has z_w = −f⊥/|f⊥| and
y_w = z_w × x_w. The wind-axis bank μ is the roll of that frame about x_w relative to the
vertical plane through x_w (R_w = Rz(χ) Ry(γ) Rx(μ)). The body attitude is R = R_w · C_wb(α, β),
C_wb being the body-to-wind matrix of :func:`fwctl.model.rotation.body_to_wind_expr` (the same
conventions as the turn trim, which this inversion reproduces on a level circle).

Unknowns per node, solved TOGETHER by Newton: z = (α, β, Δμ, δt, δe, δa, δr). Equations (7):
the force balance in wind axes, R_wᵀ(R f_B/m − f) = 0 (m/s², 3), the moment balance
J⁻¹(m_B − ω × Jω) − ω̇ = 0 (rad/s², 3), and one closing equation: with a rudder Δμ = 0
(coordination: zero total lateral force in wind axes, so the wind frame is the one built from
f⊥ and β, δr absorb the side force), without a rudder (``rudder_max_deg = 0``) δr = 0 and the
wind frame may roll by Δμ about x_w (β follows from the moment balance).

Body rates need the time derivatives of the attitude: ω_B = vee(Rᵀ Ṙ) and ω̇_B, obtained by
exact symbolic differentiation of R(t) = R_w(v(t), a(t)) Rx(Δμ(t)) C_wb(α(t), β(t)) along the
local Taylor jet of the flat outputs (v, a, j, snap) and of the angles y = (α, β, Δμ) with rates
(ẏ, ÿ). The inversion is therefore a DAE in y, and ẏ, ÿ come from one of two consistent schemes:

* isolated nodes (:meth:`FlatInversion.invert`, e.g. an NMPC horizon): the inversion is also
  solved at t = ±h (h = :data:`RATE_STEP_S`; the caller's exact side jets, or the jet moved by
  Taylor with zero crackle), ẏ and ÿ follow by central differences, the three solves are
  repeated with those rates (``passes``) and the centre is solved with the final rates;
* a dense sample along a path (:func:`fwctl.plan.dense.invert_dense`): collocation, with the
  rates as finite differences of the solution along s and all nodes solved together
  (:meth:`FlatInversion.residuals` gives the per-node Jacobians).

Each scheme is one CasADi SX Function mapped over the nodes with a fixed number of Newton
iterations, warm-started from a guess (a previous :class:`ReferenceSample`) or from the straight
trim, and called through one packed buffer; with ``jit=True`` it is compiled to C. It is cheap
enough to re-run at every control step with the current wind (see benchmarks/bench_plan.py).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.errors import SolverError
from fwctl.model.dynamics import NP, ParamSymbols, forces_moments_expr, inertia_expr
from fwctl.model.layout import STATE, make_state, rotation_to_block
from fwctl.model.rotation import R_to_quat, R_to_roll, body_to_wind_expr, rx
from fwctl.model.trim import trim

Z_NAMES = ("alpha", "beta", "delta_mu", "delta_t", "delta_e", "delta_a", "delta_r")
NZ = len(Z_NAMES)
N_ANGLES = 3  # α, β, Δμ: the unknowns whose time derivatives enter ω and ω̇
JET_SIZE = 12  # v, a, j, snap (NED, 3 each)
RATE_STEP_S = 0.1  # s, half-width of the central-difference stencil for ẏ, ÿ
CONVERGED_TOL = 1e-9  # residual (m/s², rad/s²) below which a node counts as converged


def _vee(S):
    return ca.vertcat(S[2, 1], S[0, 2], S[1, 0])


def wind_frame_expr(v_air, f):
    """Coordinated wind frame (3x3, columns x_w, y_w, z_w in NED) from the air-relative
    velocity v_a (NED m/s) and the non-gravitational specific force f (NED m/s²)."""
    xw = v_air / ca.norm_2(v_air)
    fperp = f - ca.dot(f, xw) * xw
    zw = -fperp / ca.norm_2(fperp)
    yw = ca.cross(zw, xw)
    return ca.horzcat(xw, yw, zw)


def _attitude_jet(y, ydot, yddot, jet, wind, g):
    """R, ω_B, ω̇_B, R_w (coordinated, before Δμ) at t = 0 by exact differentiation in t."""
    t = ca.SX.sym("t")
    v, a, j, snap = jet[0:3], jet[3:6], jet[6:9], jet[9:12]
    vt = v + a * t + j * t**2 / 2
    at = a + j * t + snap * t**2 / 2
    yt = y + ydot * t + yddot * t**2 / 2
    e3 = ca.vertcat(0, 0, 1)
    Rw_t = wind_frame_expr(vt - wind, at - g * e3)
    R_t = ca.mtimes(ca.mtimes(Rw_t, rx(yt[2])), body_to_wind_expr(yt[0], yt[1]))
    Rvec = ca.vec(R_t)
    Rdot = ca.reshape(ca.jacobian(Rvec, t), 3, 3)
    om_t = _vee(ca.mtimes(R_t.T, Rdot))
    omdot_t = ca.jacobian(om_t, t)
    subs = [ca.substitute(e, t, 0) for e in (R_t, om_t, omdot_t, ca.mtimes(Rw_t, rx(yt[2])))]
    return subs


@functools.lru_cache(maxsize=None)
def residual_function() -> ca.Function:
    """``flat_residual(z, rates, jet, wind, params, has_rudder) -> (r, dr_dz, R, omega, omega_dot, R_w)``.

    r (7): force balance in wind axes (m/s², 3), moment balance (rad/s², 3), closing equation
    (Δμ with a rudder, δr without). ``rates`` = (ẏ, ÿ) of y = (α, β, Δμ).
    """
    z = ca.SX.sym("z", NZ)
    rates = ca.SX.sym("rates", 2 * N_ANGLES)
    jet = ca.SX.sym("jet", JET_SIZE)
    wind = ca.SX.sym("wind", 3)
    params = ca.SX.sym("params", NP)
    hr = ca.SX.sym("has_rudder")
    P = ParamSymbols(params)
    g = P.gravity_m_s2
    y = z[0:N_ANGLES]
    u = z[N_ANGLES:NZ]
    R, om, omdot, Rw = _attitude_jet(y, rates[0:3], rates[3:6], jet, wind, g)
    f_b, m_b, _ = forces_moments_expr(R, jet[0:3], om, u, wind, P)
    J, Jinv = inertia_expr(P)
    f_req = jet[3:6] - g * ca.vertcat(0, 0, 1)
    force_res = ca.mtimes(Rw.T, ca.mtimes(R, f_b) / P.mass_kg - f_req)
    moment_res = ca.mtimes(Jinv, m_b - ca.cross(om, ca.mtimes(J, om))) - omdot
    close = hr * z[2] + (1 - hr) * z[6]
    r = ca.vertcat(force_res, moment_res, close)
    return ca.Function("flat_residual", [z, rates, jet, wind, params, hr],
                       [r, ca.jacobian(r, z), R, om, omdot, Rw, ca.jacobian(r, rates)],
                       ["z", "rates", "jet", "wind", "params", "has_rudder"],
                       ["residual", "jacobian", "R", "omega", "omega_dot", "R_wind", "jacobian_rates"],
                       {"cse": True})


@functools.lru_cache(maxsize=None)
def newton_function(iterations: int) -> ca.Function:
    """One node, rates given: ``flat_newton(z0, rates, jet, wind, params, has_rudder) -> (z, R,
    omega, omega_dot, R_wind, residual)`` after ``iterations`` Newton steps (used along a dense
    sample, where the angle rates come from differentiating the solution along the path)."""
    F = residual_function()
    z0 = ca.SX.sym("z0", NZ)
    rates = ca.SX.sym("rates", 2 * N_ANGLES)
    jet = ca.SX.sym("jet", JET_SIZE)
    wind = ca.SX.sym("wind", 3)
    params = ca.SX.sym("params", NP)
    hr = ca.SX.sym("has_rudder")
    def at(zk):
        return F(z=zk, rates=rates, jet=jet, wind=wind, params=params, has_rudder=hr)

    z = z0
    for _ in range(iterations):
        res = at(z)
        z = z - ca.solve(res["jacobian"], res["residual"])
    res = at(z)
    return ca.Function(f"flat_newton_{iterations}", [z0, rates, jet, wind, params, hr],
                       [z, res["R"], res["omega"], res["omega_dot"], res["R_wind"], ca.norm_inf(res["residual"])],
                       ["z0", "rates", "jet", "wind", "params", "has_rudder"],
                       ["z", "R", "omega", "omega_dot", "R_wind", "residual"], {"cse": True})


@functools.lru_cache(maxsize=None)
def _shift_matrix(h: float) -> np.ndarray:
    """(12, 12) Taylor shift of a flat jet (v, a, j, snap) by h seconds (crackle = 0)."""
    I3 = np.eye(3)
    T = np.zeros((JET_SIZE, JET_SIZE))
    coeff = [[1.0, h, h**2 / 2, h**3 / 6], [0.0, 1.0, h, h**2 / 2], [0.0, 0.0, 1.0, h], [0.0, 0.0, 0.0, 1.0]]
    for r in range(4):
        for c in range(4):
            T[3 * r:3 * r + 3, 3 * c:3 * c + 3] = coeff[r][c] * I3
    return T


def shift_jet(jet: np.ndarray, h: float) -> np.ndarray:
    """Flat jets (n, 12) = (v, a, j, snap) moved by h seconds by Taylor extrapolation (crackle 0)."""
    return np.asarray(jet, dtype=float) @ _shift_matrix(float(h)).T


@functools.lru_cache(maxsize=None)
def inversion_function(iterations: int, passes: int = 2) -> ca.Function:
    """One node: ``flat_invert(z0, jet, jet_minus, jet_plus, wind, params, has_rudder) -> (z,
    rates, R, omega, omega_dot, R_wind, residual)``.

    ``jet_minus``/``jet_plus`` are the flat jets at t ∓ h (h = :data:`RATE_STEP_S`);
    ``iterations`` Newton steps per solve, ``passes`` rate-refinement passes of the ±h stencil
    (see the module docstring); residual is the max-norm of the final residual.
    """
    F = residual_function()
    z0 = ca.SX.sym("z0", NZ)
    jet = ca.SX.sym("jet", JET_SIZE)
    jet_m = ca.SX.sym("jet_minus", JET_SIZE)
    jet_p = ca.SX.sym("jet_plus", JET_SIZE)
    wind = ca.SX.sym("wind", 3)
    params = ca.SX.sym("params", NP)
    hr = ca.SX.sym("has_rudder")
    h = RATE_STEP_S

    def at(zs, rates, jt):
        return F(z=zs, rates=rates, jet=jt, wind=wind, params=params, has_rudder=hr)

    def solve(zs, rates, jt, n):
        for _ in range(n):
            res = at(zs, rates, jt)
            zs = zs - ca.solve(res["jacobian"], res["residual"])
        return zs

    jets = (jet_m, jet, jet_p)
    rates = ca.DM.zeros(2 * N_ANGLES)
    zc = [z0, z0, z0]
    for _ in range(passes):
        zc = [solve(zc[k], rates, jets[k], iterations) for k in range(3)]
        ym, y0, yp = (zk[0:N_ANGLES] for zk in zc)
        rates = ca.vertcat((yp - ym) / (2 * h), (yp - 2 * y0 + ym) / h**2)
    z = solve(zc[1], rates, jet, iterations)
    res = at(z, rates, jet)
    return ca.Function(f"flat_invert_{iterations}_{passes}", [z0, jet, jet_m, jet_p, wind, params, hr],
                       [z, rates, res["R"], res["omega"], res["omega_dot"], res["R_wind"],
                        ca.norm_inf(res["residual"])],
                       ["z0", "jet", "jet_minus", "jet_plus", "wind", "params", "has_rudder"],
                       ["z", "rates", "R", "omega", "omega_dot", "R_wind", "residual"], {"cse": True})


# =================================================================================================
@dataclass(frozen=True)
class ReferenceSample:
    """Inverted reference at n nodes (arrays with leading dimension n; SI units, NED/FRD).

    ``R`` (n,3,3) body-to-NED, ``quat`` (n,4) w-first, ``omega``/``omega_dot`` body rad/s and
    rad/s², ``u`` (n,4) in :data:`fwctl.model.layout.INPUT` order, ``alpha``/``beta``/``bank``
    (wind-axis bank μ) rad, ``airspeed`` m/s, ``z`` (n,7) the Newton unknowns
    (:data:`Z_NAMES`), ``rates`` (n,6) (α̇, β̇, Δμ̇, α̈, β̈, Δμ̈), ``residual`` (n,) the final
    residual (max of m/s² and rad/s²), ``converged`` (n,) bool.
    """

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    R: np.ndarray
    quat: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray
    u: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    bank: np.ndarray
    airspeed: np.ndarray
    z: np.ndarray
    rates: np.ndarray
    residual: np.ndarray
    converged: np.ndarray

    def __len__(self) -> int:
        return int(self.p.shape[0])

    @property
    def x(self) -> np.ndarray:
        """States (n, 18) in :data:`fwctl.model.layout.STATE` order."""
        out = np.empty((len(self), STATE.size))
        out[:, STATE.slice("p")] = self.p
        out[:, STATE.slice("v")] = self.v
        out[:, STATE.slice("R")] = rotation_to_block(self.R)
        out[:, STATE.slice("omega")] = self.omega
        return out

    def state(self, k: int) -> np.ndarray:
        return make_state(self.p[k], self.v[k], self.R[k], self.omega[k])


class _PackedCall:
    """``build()`` (a Function of one node) mapped over n nodes behind ONE packed input and ONE
    packed output vector, called through a CasADi buffer on persistent NumPy arrays: CasADi's
    per-argument NumPy conversion costs more than a 10-node inversion itself.

    ``node_inputs``: rows per node of each node-wise input (filled node-major); the last two
    inputs of ``fn`` are the parameter vector and has_rudder, shared by all nodes. Outputs are
    returned as arrays (n, rows) or (n, rows, cols) for outputs with ``cols`` > 1 per node.
    """

    def __init__(self, build: Callable[[], ca.Function], identity: str, n: int, node_inputs: tuple[int, ...],
                 compile_c: bool = False):
        self.n = n
        self.node_inputs = node_inputs

        def packed() -> ca.Function:
            fn = build()
            M = fn.map(n, "serial")
            X = ca.MX.sym("packed", n * sum(node_inputs) + NP + 1)
            args, i = [], 0
            for k in node_inputs:
                args.append(ca.reshape(X[i:i + k * n], k, n))
                i += k * n
            args += [X[i:i + NP], X[i + NP]]
            outs = M(*args)
            shapes = [(fn.name_out(k), fn.size1_out(k), fn.size2_out(k)) for k in range(fn.n_out())]
            F = ca.Function(f"{fn.name()}_packed_{n}", [X], [ca.vertcat(*[ca.vec(ca.densify(o)) for o in outs])],
                            ["packed_inputs"], ["packed_outputs"])
            self._shapes = shapes
            return F

        if compile_c:
            # compiled once per machine and cached on disk (fwctl.codegen); a cached library is
            # loaded without building the Function
            from fwctl.codegen import compiled_named

            direct, info = compiled_named(f"{identity}_packed_{n}", packed,
                                          extra=lambda F: {"out_shapes": self._shapes})
            self.out_shapes = [tuple(x) for x in info["interface"].extra["out_shapes"]]
            self.xin = direct.input("packed_inputs")[:, 0]
            self.xout = direct.output("packed_outputs")[:, 0]
            self._eval = direct.evaluate
        else:
            F = packed()
            self.out_shapes = self._shapes
            i_in, i_out = F.index_in("packed_inputs"), F.index_out("packed_outputs")
            self.xin = np.zeros(F.nnz_in(i_in))
            self.xout = np.zeros(F.nnz_out(i_out))
            self._buf, self._eval = F.buffer()
            self._buf.set_arg(i_in, memoryview(self.xin))
            self._buf.set_res(i_out, memoryview(self.xout))
            self._fn = F  # the Function the buffer evaluates, kept alive with it

    def __call__(self, blocks, params: np.ndarray, has_rudder: float) -> dict[str, np.ndarray]:
        n, i = self.n, 0
        for block, k in zip(blocks, self.node_inputs):
            self.xin[i:i + k * n] = np.asarray(block, dtype=float).reshape(-1)
            i += k * n
        self.xin[i:i + NP] = params
        self.xin[i + NP] = has_rudder
        self._eval()
        out, i = {}, 0
        for name, rows, cols in self.out_shapes:
            k = rows * cols
            chunk = self.xout[i:i + k * n]
            out[name] = (chunk.reshape(n, rows).copy() if cols == 1
                         else chunk.reshape(n, cols, rows).transpose(0, 2, 1).copy())
            i += k * n
        return out


class _BlockedCall:
    """A :class:`_PackedCall` of ``block`` nodes applied to n nodes, ``block`` at a time (the last
    block padded with copies of the last node, whose results are dropped): every node is solved
    on its own, so the results are those of an n-node call, and a sample of any length reuses
    the one library compiled for ``block`` nodes instead of compiling one per length."""

    def __init__(self, pc: _PackedCall, n: int):
        self.pc, self.n = pc, n

    def __call__(self, blocks, params: np.ndarray, has_rudder: float) -> dict[str, np.ndarray]:
        n, b = self.n, self.pc.n
        arrays = [np.asarray(x, dtype=float).reshape(n, -1) for x in blocks]
        parts: list[dict[str, np.ndarray]] = []
        for i in range(0, n, b):
            chunk = [a[i:i + b] for a in arrays]
            m = chunk[0].shape[0]
            if m < b:
                chunk = [np.concatenate([c, np.repeat(c[-1:], b - m, axis=0)]) for c in chunk]
            out = self.pc(chunk, params, has_rudder)
            parts.append({k: v[:m] for k, v in out.items()})
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


_PACKED: dict[tuple[str, tuple, int, bool], _PackedCall] = {}

EXACT_NODES_MAX = 16
"""Compiled calls of up to this many nodes (the controller's horizon) get a library of their own
size; longer ones (a plan's dense sample, any length) run :data:`NODE_BLOCK` nodes at a time."""
NODE_BLOCK = 64


def _packed_call(builder: Callable[..., ca.Function], args: tuple, n: int, node_inputs: tuple[int, ...],
                 jit: bool) -> _PackedCall | _BlockedCall:
    """Process-wide cache of packed, mapped (and optionally compiled) Functions of
    ``builder(*args)``; a compiled call of more than :data:`EXACT_NODES_MAX` nodes is blocked
    (:class:`_BlockedCall`)."""
    if jit and n > EXACT_NODES_MAX and n != NODE_BLOCK:
        return _BlockedCall(_packed_call(builder, args, NODE_BLOCK, node_inputs, jit), n)
    key = (builder.__name__, args, n, jit)
    pc = _PACKED.get(key)
    if pc is None:
        identity = "_".join([f"flat_{builder.__name__}", *map(str, args)])
        pc = _PackedCall(functools.partial(builder, *args), identity, n, node_inputs, compile_c=jit)
        _PACKED[key] = pc
    return pc


class FlatInversion:
    """Coordinated-flight inversion for one aircraft, vectorised over nodes.

    ``invert`` solves every node with a fixed number of Newton iterations, warm-started from
    ``guess`` (a previous :class:`ReferenceSample` of the same length: the fast path, ``warm``
    = (iterations, passes), default one Newton step per solve and one stencil pass) or from
    the straight trim (``cold`` = (iterations, passes), default (6, 2)).

    ``jit=True`` (default) compiles the Functions to C with the system compiler once per machine
    (a few seconds per Function, then cached on disk by :mod:`fwctl.codegen`) — what a
    100 Hz controller needs; without it (or without a compiler) the same Functions run in
    CasADi's SX virtual machine (~10-25x slower).
    """

    def __init__(self, aircraft: Aircraft, *, warm: tuple[int, int] = (1, 1), cold: tuple[int, int] = (6, 2),
                 jit: bool = True, trim_airspeed_m_s: float | None = None):
        self.aircraft = aircraft
        self.params = aircraft.param_vector()
        self.has_rudder = 1.0 if aircraft.has_rudder else 0.0
        self.warm = (int(warm[0]), int(warm[1]))
        self.cold = (int(cold[0]), int(cold[1]))
        self.jit = bool(jit)
        va = trim_airspeed_m_s or aircraft.envelope.cruise_airspeed_m_s or 0.5 * (
            aircraft.envelope.airspeed_min_m_s + aircraft.envelope.airspeed_max_m_s)
        tr = trim(aircraft, va)
        self.z_trim = np.array([tr.alpha, tr.beta, 0.0, *tr.u])

    def _sample(self, p, jet, w, out: dict, rates=None) -> ReferenceSample:
        z = out["z"] if "z" in out else out["_z"]
        R = out["R"]
        res = out["residual"].ravel()
        return ReferenceSample(
            p=p.copy(), v=jet[:, 0:3].copy(), a=jet[:, 3:6].copy(), R=R, quat=R_to_quat(R),
            omega=out["omega"], omega_dot=out["omega_dot"], u=z[:, N_ANGLES:NZ].copy(),
            alpha=z[:, 0].copy(), beta=z[:, 1].copy(), bank=R_to_roll(out["R_wind"]),
            airspeed=np.linalg.norm(jet[:, 0:3] - w, axis=1), z=z,
            rates=out["rates"] if rates is None else np.array(rates, dtype=float), residual=res,
            converged=np.isfinite(res) & (res < CONVERGED_TOL))

    def invert(self, p, v, a, j, snap, wind=(0.0, 0.0, 0.0), guess: ReferenceSample | None = None, *,
               side_jets: tuple[np.ndarray, np.ndarray] | None = None,
               mode: tuple[int, int] | None = None) -> ReferenceSample:
        """Invert n nodes: p, v, a, j, snap are (n, 3) NED time derivatives of position
        (m, m/s, m/s², m/s³, m/s⁴); ``wind`` (3,) or (n, 3) NED m/s (air-mass velocity).

        ``side_jets`` optionally gives the exact flat jets (n, 12) at t − h and t + h (h =
        :data:`RATE_STEP_S`); otherwise they are extrapolated by Taylor with zero crackle.
        """
        p = np.atleast_2d(np.asarray(p, dtype=float))
        n = p.shape[0]
        jet = np.hstack([np.asarray(x, dtype=float).reshape(n, 3) for x in (v, a, j, snap)])
        if side_jets is None:
            jm, jp = shift_jet(jet, -RATE_STEP_S), shift_jet(jet, RATE_STEP_S)
        else:
            jm, jp = (np.asarray(x, dtype=float).reshape(n, JET_SIZE) for x in side_jets)
        w = np.broadcast_to(np.asarray(wind, dtype=float).reshape(-1, 3), (n, 3))
        if guess is not None and len(guess) == n:
            z0 = guess.z
            mode = self.warm if mode is None else mode
        else:
            z0 = np.broadcast_to(self.z_trim, (n, NZ))
            mode = self.cold if mode is None else mode
        pc = _packed_call(inversion_function, tuple(mode), n, (NZ, JET_SIZE, JET_SIZE, JET_SIZE, 3), self.jit)
        out = pc((z0, jet, jm, jp, w), self.params, self.has_rudder)
        return self._sample(p, jet, w, out)

    def invert_converged(self, p, v, a, j, snap, wind=(0.0, 0.0, 0.0), *, side_jets=None,
                         max_rounds: int = 4, raise_on_failure: bool = True) -> ReferenceSample:
        """Cold :meth:`invert`, repeated warm-started with the cold iteration count until every
        node converged (residual < :data:`CONVERGED_TOL`). Unconverged nodes after
        ``max_rounds`` raise SolverError naming the worst node (or are returned flagged)."""
        out = self.invert(p, v, a, j, snap, wind, side_jets=side_jets)
        for _ in range(max_rounds):
            if np.all(out.converged):
                return out
            out = self.invert(p, v, a, j, snap, wind, out, side_jets=side_jets, mode=self.cold)
        if raise_on_failure and not np.all(out.converged):
            k = int(np.argmax(np.where(np.isfinite(out.residual), out.residual, np.inf)))
            raise SolverError(f"flatness inversion did not converge for {self.aircraft.name} at node {k} "
                              f"(residual {out.residual[k]:.3g}); the trajectory is far outside the envelope")
        return out


    def solve_with_rates(self, p, jet, wind, rates, z0=None, *, iterations: int = 6) -> ReferenceSample:
        """Newton at n nodes with the angle rates (n, 6) given (ẏ, ÿ of α, β, Δμ): the building
        block of the dense-sample solve in :mod:`fwctl.plan.dense`. ``jet`` (n, 12)."""
        p = np.atleast_2d(np.asarray(p, dtype=float))
        n = p.shape[0]
        jet = np.asarray(jet, dtype=float).reshape(n, JET_SIZE)
        w = np.broadcast_to(np.asarray(wind, dtype=float).reshape(-1, 3), (n, 3))
        z0 = np.broadcast_to(self.z_trim, (n, NZ)) if z0 is None else np.asarray(z0, dtype=float)
        pc = _packed_call(newton_function, (int(iterations),), n, (NZ, 2 * N_ANGLES, JET_SIZE, 3), self.jit)
        out = pc((z0, rates, jet, w), self.params, self.has_rudder)
        return self._sample(p, jet, w, out, rates)

    def residuals(self, p, jet, wind, z, rates) -> tuple[ReferenceSample, np.ndarray, np.ndarray, np.ndarray]:
        """Residuals at n nodes for given unknowns z (n, 7) and angle rates (n, 6):
        (sample, r (n, 7), ∂r/∂z (n, 7, 7), ∂r/∂rates (n, 7, 6)) — for global solves along a
        dense sample (:func:`fwctl.plan.dense.invert_dense`)."""
        p = np.atleast_2d(np.asarray(p, dtype=float))
        n = p.shape[0]
        jet = np.asarray(jet, dtype=float).reshape(n, JET_SIZE)
        w = np.broadcast_to(np.asarray(wind, dtype=float).reshape(-1, 3), (n, 3))
        z = np.asarray(z, dtype=float).reshape(n, NZ)
        pc = _packed_call(residual_function, (), n, (NZ, 2 * N_ANGLES, JET_SIZE, 3), self.jit)
        out = pc((z, rates, jet, w), self.params, self.has_rudder)
        r = out["residual"]
        out["_z"] = z.copy()
        out["residual"] = np.max(np.abs(r), axis=1)
        return self._sample(p, jet, w, out, rates), r, out["jacobian"], out["jacobian_rates"]


__all__ = ["FlatInversion", "ReferenceSample", "Z_NAMES", "residual_function", "inversion_function",
           "wind_frame_expr", "shift_jet"]
