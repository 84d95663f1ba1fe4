"""Trim (steady level, climbing and coordinated turning flight) and the classical linear modes.

Trim is posed in wind axes. For airspeed V_a, air-relative flight-path angle γ and turn radius r
(in the air mass; + right, ``None`` straight) the unknowns are (α, β, μ, δt, δe, δa, δr), μ being
the wind-axis bank. Equations: the three force equations (the non-gravitational specific force
plus gravity equals the centripetal acceleration of the turn), the three moment equations
(ω̇ = 0), and coordination — zero total lateral force in wind axes (docs/model.md, "Trim"). Then
tan μ = V_a² cos²γ... reduces to tan μ = V²/(g r) in level flight. An aircraft without a rudder
(δr fixed at 0) has one unknown less and drops the coordination equation (β follows).

Residuals are reported in SI (force N, moment N m). A trim whose throttle or deflections fall
outside the aircraft's limits is *infeasible*: :class:`TrimResult` lists the violations and
:meth:`TrimResult.require_feasible` raises :class:`~fwctl.errors.InfeasibleError`.

Modes: linearisation in minimal coordinates (u, v, w air-relative body velocity, p, q, r,
roll φ, pitch θ — heading and position are neutral and left out), because the redundant
directions of the 9-element rotation state produce spurious eigenvalues.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from fwctl.aircraft import Aircraft
from fwctl.errors import InfeasibleError, SolverError
from fwctl.model.dynamics import NP, ParamSymbols, forces_moments_expr, inertia_expr
from fwctl.model.layout import INPUT, STATE, make_state, rotation_from_state
from fwctl.model.rotation import R_to_euler, body_to_wind_expr, rx, ry


@functools.lru_cache(maxsize=None)
def _trim_functions():
    """Residual r(z; Va, gamma, turn_rate, params) and pieces, as CasADi Functions."""
    z = ca.SX.sym("z", 7)
    Va, gamma, psidot = ca.SX.sym("Va"), ca.SX.sym("gamma"), ca.SX.sym("psidot")
    p = ca.SX.sym("params", NP)
    P = ParamSymbols(p)
    alpha, beta, mu = z[0], z[1], z[2]
    u = z[3:7]
    R_w2n = ca.mtimes(ry(gamma), rx(mu))
    R = ca.mtimes(R_w2n, body_to_wind_expr(alpha, beta))
    va_n = ca.mtimes(R_w2n, ca.vertcat(Va, 0, 0))
    om_n = ca.vertcat(0, 0, psidot)
    om_b = ca.mtimes(R.T, om_n)
    zero3 = ca.DM.zeros(3)
    f_b, m_b, _ = forces_moments_expr(R, va_n, om_b, u, zero3, P)
    J, _ = inertia_expr(P)
    g = P.gravity_m_s2
    f_n = ca.mtimes(R, f_b)
    force_res = f_n + ca.vertcat(0, 0, g * P.mass_kg) - P.mass_kg * ca.cross(om_n, va_n)
    moment_res = -ca.cross(om_b, ca.mtimes(J, om_b)) + m_b
    lateral = ca.dot(R_w2n[:, 1], f_n)
    res = ca.vertcat(force_res, moment_res, lateral, beta)
    args = [z, Va, gamma, psidot, p]
    names = ["z", "airspeed", "gamma", "turn_rate", "params"]
    F = ca.Function("trim_residual", args, [res, ca.jacobian(res, z)], names, ["residual", "jacobian"])
    S = ca.Function("trim_state", args, [R, va_n, om_b], names, ["R", "v_air", "omega_body"])
    return F, S


@dataclass(frozen=True)
class TrimResult:
    """A steady-flight trim. Angles in rad; ``x`` and ``u`` use the named layouts."""

    airspeed_m_s: float
    climb_rate_m_s: float
    turn_radius_m: float | None
    alpha: float
    beta: float
    bank_mu: float
    euler: np.ndarray  # roll, pitch, yaw (rad) of the body
    x: np.ndarray  # state at the origin, heading north (p = 0)
    u: np.ndarray
    turn_rate_rad_s: float
    force_residual_N: float
    moment_residual_N_m: float
    iterations: int
    violations: tuple[str, ...] = field(default=())

    @property
    def feasible(self) -> bool:
        return not self.violations

    def require_feasible(self) -> TrimResult:
        if self.violations:
            raise InfeasibleError("trim infeasible: " + "; ".join(self.violations))
        return self

    def as_dict(self) -> dict:
        d = {
            "airspeed_m_s": self.airspeed_m_s, "climb_rate_m_s": self.climb_rate_m_s,
            "turn_radius_m": self.turn_radius_m, "alpha_deg": math.degrees(self.alpha),
            "beta_deg": math.degrees(self.beta), "bank_mu_deg": math.degrees(self.bank_mu),
            "roll_deg": math.degrees(self.euler[0]), "pitch_deg": math.degrees(self.euler[1]),
            "delta_t": float(self.u[INPUT.index("delta_t")]),
            "delta_e_deg": math.degrees(self.u[INPUT.index("delta_e")]),
            "delta_a_deg": math.degrees(self.u[INPUT.index("delta_a")]),
            "delta_r_deg": math.degrees(self.u[INPUT.index("delta_r")]),
            "turn_rate_deg_s": math.degrees(self.turn_rate_rad_s),
            "force_residual_N": self.force_residual_N, "moment_residual_N_m": self.moment_residual_N_m,
            "iterations": self.iterations, "feasible": self.feasible, "violations": list(self.violations),
        }
        return d


def _limit_violations(aircraft: Aircraft, u: np.ndarray, *, alpha: float, bank_mu: float) -> list[str]:
    """What a trim with inputs ``u`` (input layout), angle of attack ``alpha`` and wind-axis bank
    ``bank_mu`` (rad) exceeds: actuator limits, stall angle, bank limit (one message each)."""
    violations = []
    lo, hi = aircraft.input_lower, aircraft.input_upper
    labels = {"delta_t": "throttle", "delta_e": "elevator", "delta_a": "aileron", "delta_r": "rudder"}
    for name, lab in labels.items():
        if name == "delta_r" and not aircraft.has_rudder:
            continue
        i = INPUT.index(name)
        unit, k = ("", 1.0) if name == "delta_t" else (" deg", 180 / math.pi)
        if u[i] > hi[i] + 1e-9:
            violations.append(f"{lab} {u[i] * k:.3f}{unit} above its limit {hi[i] * k:.3f}{unit}")
        if u[i] < lo[i] - 1e-9:
            violations.append(f"{lab} {u[i] * k:.3f}{unit} below its limit {lo[i] * k:.3f}{unit}")
    if alpha > aircraft.alpha_stall_rad:
        violations.append(f"alpha {math.degrees(alpha):.2f} deg above stall {aircraft.envelope.alpha_stall_deg} deg")
    if abs(bank_mu) > math.radians(aircraft.envelope.bank_max_deg):
        violations.append(f"bank {math.degrees(bank_mu):.2f} deg beyond bank_max {aircraft.envelope.bank_max_deg} deg")
    return violations


def trim(aircraft: Aircraft, airspeed_m_s: float, *, climb_rate_m_s: float = 0.0,
         turn_radius_m: float | None = None, coordination: str = "lateral_force", tol: float = 1e-10,
         max_iter: int = 60) -> TrimResult:
    """Steady trim at airspeed V_a (m/s), climb rate (m/s, + up) and turn radius (m, + right turn).

    ``coordination``: ``"lateral_force"`` (default, docs/model.md: zero total lateral force in wind
    axes) or ``"zero_sideslip"`` (β = 0, as the NMPC benchmark anchor trims).

    Raises :class:`InfeasibleError` for requests no trim can meet (climb rate ≥ airspeed) and
    :class:`SolverError` when Newton does not converge; a converged trim outside the actuator
    limits is returned with ``violations`` filled in.
    """
    if airspeed_m_s <= 0:
        raise InfeasibleError(f"airspeed must be positive, got {airspeed_m_s} m/s")
    if abs(climb_rate_m_s) >= airspeed_m_s:
        raise InfeasibleError(f"climb rate {climb_rate_m_s} m/s is not below the airspeed {airspeed_m_s} m/s")
    if turn_radius_m is not None and abs(turn_radius_m) < 1e-6:
        raise InfeasibleError("turn radius must be non-zero (use none for straight flight)")
    F, S = _trim_functions()
    params = aircraft.param_vector()
    gamma = math.asin(climb_rate_m_s / airspeed_m_s)
    psidot = 0.0 if turn_radius_m is None else airspeed_m_s * math.cos(gamma) / turn_radius_m
    g = aircraft.environment.gravity_m_s2
    mu0 = math.atan2(airspeed_m_s * psidot * math.cos(gamma), g)
    z = np.array([0.05, 0.0, mu0, 0.5, 0.0, 0.0, 0.0])
    free = np.arange(7) if aircraft.has_rudder else np.array([0, 1, 2, 3, 4, 5])
    if coordination not in ("lateral_force", "zero_sideslip"):
        raise ValueError(f"unknown coordination {coordination!r}")
    if not aircraft.has_rudder:
        rows = np.arange(6)
    else:
        rows = np.r_[np.arange(6), 6 if coordination == "lateral_force" else 7]
    scale = np.r_[np.full(3, 1.0 / aircraft.mass.mass_kg), np.full(3, 1.0), 1.0 / aircraft.mass.mass_kg, 1.0][rows]
    it = 0
    res = None
    for it in range(1, max_iter + 1):
        r, Jm = F(z, airspeed_m_s, gamma, psidot, params)
        r = np.asarray(r).ravel()[rows]
        Jm = np.asarray(Jm)[np.ix_(rows, free)]
        res = np.abs(r * scale).max()
        if res < tol:
            break
        try:
            dz = np.linalg.solve(Jm * scale[:, None], -r * scale)
        except np.linalg.LinAlgError:
            dz = np.linalg.lstsq(Jm * scale[:, None], -r * scale, rcond=None)[0]
        # damped step: limit the angle changes to 0.2 rad per iteration
        lim = np.max(np.abs(dz[:3])) / 0.2
        dz = dz / max(1.0, lim)
        z[free] += dz
    r, _ = F(z, airspeed_m_s, gamma, psidot, params)
    r = np.asarray(r).ravel()
    if not np.all(np.isfinite(z)) or np.abs(r[rows] * scale).max() > 1e-7:
        raise SolverError(
            f"trim did not converge for {aircraft.name} at {airspeed_m_s} m/s "
            f"(climb {climb_rate_m_s} m/s, radius {turn_radius_m}); residual {np.abs(r[rows]).max():.3g}")
    R, va_n, om_b = (np.asarray(v) for v in S(z, airspeed_m_s, gamma, psidot, params))
    om_b = om_b.ravel()
    u = INPUT.vector(delta_t=z[3], delta_e=z[4], delta_a=z[5], delta_r=z[6])
    x = make_state(np.zeros(3), va_n.ravel(), R, om_b)
    violations = _limit_violations(aircraft, u, alpha=float(z[0]), bank_mu=float(z[2]))
    return TrimResult(
        airspeed_m_s=float(airspeed_m_s), climb_rate_m_s=float(climb_rate_m_s), turn_radius_m=turn_radius_m,
        alpha=float(z[0]), beta=float(z[1]), bank_mu=float(z[2]), euler=R_to_euler(R), x=x, u=u,
        turn_rate_rad_s=float(psidot), force_residual_N=float(np.abs(r[0:3]).max()),
        moment_residual_N_m=float(np.abs(r[3:6]).max()), iterations=it, violations=tuple(violations))


# --------------------------------------------------------------------------------------------
# Linear modes
# --------------------------------------------------------------------------------------------
MINIMAL_STATES = ("u", "v", "w", "p", "q", "r", "roll", "pitch")
_LONGITUDINAL = tuple(MINIMAL_STATES.index(n) for n in ("u", "w", "q", "pitch"))


@functools.lru_cache(maxsize=None)
def _minimal_ode():
    """ż = f(z, u; params) in minimal coordinates z = (u, v, w, p, q, r, φ, θ), zero wind, ψ = 0."""
    zs = ca.SX.sym("z", 8)
    us = ca.SX.sym("u", 4)
    p = ca.SX.sym("params", NP)
    P = ParamSymbols(p)
    vb, om, phi, th = zs[0:3], zs[3:6], zs[6], zs[7]
    R = ca.mtimes(ry(th), rx(phi))  # yaw = 0: the dynamics do not depend on heading
    v_n = ca.mtimes(R, vb)
    f_b, m_b, _ = forces_moments_expr(R, v_n, om, us, ca.DM.zeros(3), P)
    J, Jinv = inertia_expr(P)
    g_b = ca.mtimes(R.T, ca.vertcat(0, 0, P.gravity_m_s2))
    vdot = f_b / P.mass_kg + g_b - ca.cross(om, vb)
    wdot = ca.mtimes(Jinv, -ca.cross(om, ca.mtimes(J, om)) + m_b)
    phidot = om[0] + (om[1] * ca.sin(phi) + om[2] * ca.cos(phi)) * ca.tan(th)
    thdot = om[1] * ca.cos(phi) - om[2] * ca.sin(phi)
    zdot = ca.vertcat(vdot, wdot, phidot, thdot)
    return ca.Function("minimal_ode", [zs, us, p], [zdot, ca.jacobian(zdot, zs), ca.jacobian(zdot, us)],
                       ["z", "u", "params"], ["zdot", "A", "B"])


@dataclass(frozen=True)
class Mode:
    name: str
    eigenvalue: complex
    natural_frequency_rad_s: float
    damping_ratio: float
    time_constant_s: float | None  # for real modes: -1/λ (negative if divergent)
    stable: bool

    def as_dict(self) -> dict:
        return {"name": self.name, "real_1_s": self.eigenvalue.real, "imag_rad_s": abs(self.eigenvalue.imag),
                "natural_frequency_rad_s": self.natural_frequency_rad_s, "damping_ratio": self.damping_ratio,
                "time_constant_s": self.time_constant_s, "stable": self.stable}


def linearize(aircraft: Aircraft, tr: TrimResult) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) in minimal coordinates :data:`MINIMAL_STATES` about a *straight* trim."""
    R = rotation_from_state(tr.x)
    roll, pitch, _ = R_to_euler(R)
    vb = R.T @ STATE.get(tr.x, "v")
    om = STATE.get(tr.x, "omega")
    z0 = np.r_[vb, om, roll, pitch]
    _, A, B = _minimal_ode()(z0, tr.u, aircraft.param_vector())
    return np.asarray(A), np.asarray(B)


def modes(aircraft: Aircraft, tr: TrimResult) -> list[Mode]:
    """The five classical modes (short period, phugoid, roll, spiral, Dutch roll) at a straight trim."""
    if tr.turn_radius_m is not None:
        raise InfeasibleError("classical modes are defined about straight (non-turning) trim")
    A, _ = linearize(aircraft, tr)
    lam, V = np.linalg.eig(A)
    # participation: share of the eigenvector in longitudinal states (velocities scaled by V_a)
    scale = np.r_[np.full(3, 1.0 / tr.airspeed_m_s), np.ones(5)]
    W = np.abs(V * scale[:, None])
    lon_share = W[list(_LONGITUDINAL)].sum(0) / W.sum(0)
    out: list[Mode] = []

    def mk(name, l):
        wn = abs(l)
        zeta = -l.real / wn if wn > 0 else 1.0
        tc = None if abs(l.imag) > 1e-9 else (-1.0 / l.real if l.real != 0 else math.inf)
        return Mode(name, complex(l), float(wn), float(zeta), tc, bool(l.real < 0))

    cplx = [i for i in range(len(lam)) if lam[i].imag > 1e-6]
    real = [i for i in range(len(lam)) if abs(lam[i].imag) <= 1e-6]
    lon_c = sorted([i for i in cplx if lon_share[i] >= 0.5], key=lambda i: -abs(lam[i]))
    lat_c = sorted([i for i in cplx if lon_share[i] < 0.5], key=lambda i: -abs(lam[i]))
    lat_r = sorted([i for i in real if lon_share[i] < 0.5], key=lambda i: -abs(lam[i]))
    if len(lon_c) >= 2:
        out.append(mk("short_period", lam[lon_c[0]]))
        out.append(mk("phugoid", lam[lon_c[-1]]))
    if len(lat_r) >= 2:
        out.append(mk("roll", lam[lat_r[0]]))
        out.append(mk("spiral", lam[lat_r[-1]]))
    if lat_c:
        out.append(mk("dutch_roll", lam[lat_c[0]]))
    names = {m.name for m in out}
    missing = {"short_period", "phugoid", "roll", "spiral", "dutch_roll"} - names
    if missing:
        raise SolverError(f"could not identify modes {sorted(missing)} from eigenvalues {np.round(lam, 4).tolist()}")
    return out


def fastest_mode_rate(aircraft: Aircraft, airspeed_m_s: float) -> float:
    """max |λ| (1/s) of the linearised dynamics at a straight trim (for RK4 step selection)."""
    tr = trim(aircraft, airspeed_m_s)
    A, _ = linearize(aircraft, tr)
    return float(np.max(np.abs(np.linalg.eigvals(A))))
