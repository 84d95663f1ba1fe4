"""The one dynamics core: the seed's 6-DOF fixed-wing model as CasADi Functions.

Every consumer — the plant, the NMPC, the planner's consistency check, trim and sysid — calls
the Functions built here. Their inputs are named:

* ``x`` (18): state, see :mod:`fwctl.model.layout` (p NED m, v NED m/s, R columns, ω body rad/s)
* ``u`` (4): δt [0,1], δe, δa, δr (rad, Beard & McLain signs)
* ``wind`` (3): velocity of the air mass, NED, m/s (constant over a call)
* ``params`` (73): :meth:`fwctl.aircraft.Aircraft.param_vector`, ordered as
  :data:`fwctl.aircraft.PARAM_NAMES` — coefficients, mass properties and the propulsion model
  are parameters, never constants, so one (compiled) build serves every aircraft file.

Equations (docs/model.md; seed eqs. dyn_model/forces_body/moments_body):
ṗ = v (the seed's ṗ = R v is a typo), v̇ = R f_B / m + [0, 0, g], Ṙ = R S(ω),
J ω̇ = −ω × J ω + m_B. Air-relative velocity v_a = v − w, body components (u_r, v_r, w_r) = Rᵀ v_a,
α = atan2(w_r, u_r), β = asin(v_r / V_a). **V_a is clipped from below at 1 m/s** inside the
model (:data:`fwctl.model.airdata.V_A_MIN`) so that α, β and the rate normalisation stay finite.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from fwctl.aircraft import PARAM_NAMES, POLYNOMIAL_THRUST_KEYS, Aircraft
from fwctl.model.airdata import air_data_expr
from fwctl.model.layout import NU, NW, NX, STATE
from fwctl.model.rotation import skew

NP = len(PARAM_NAMES)
_SIGN_EPS = 1e-3  # smooth sign(α) = α / sqrt(α² + ε²) in the stall blend


class ParamSymbols:
    """The aircraft parameter vector addressed by name: ``ParamSymbols(p).mass_kg`` is the
    element of ``p`` named ``mass_kg`` in :data:`fwctl.aircraft.PARAM_NAMES` (units in the
    name). ``p`` is a CasADi vector (SX or MX symbol, or DM) of length :data:`NP`; the elements
    are CasADi expressions, so the aerodynamic and mass models below read their coefficients by
    name and stay symbolic in them (one build serves every aircraft). Used by every module that
    builds expressions from the parameter vector (trim, flatness inversion, identification).
    """

    def __init__(self, vec):
        self._vec = vec
        self._idx = {n: i for i, n in enumerate(PARAM_NAMES)}

    def __getattr__(self, name):
        return self._vec[self._idx[name]]


def propulsion_expr(dt, Va, P: ParamSymbols):
    """Thrust (N, body x) and propeller torque (N m, about body x) for both propulsion models."""
    t_linear = dt * P.max_thrust_N
    # Beard & McLain 2nd ed. DC motor + propeller; denominators guarded so that the unused
    # branch stays finite for aircraft with the linear model.
    D = ca.fmax(P.prop_diameter_m, 1e-3)
    Rm = ca.fmax(P.resistance_ohm, 1e-6)
    rho = P.rho_kg_m3
    v_in = dt * P.max_voltage_V
    a = ca.fmax(rho * D**5 * P.C_Q0 / (2 * np.pi) ** 2, 1e-12)
    b = rho * D**4 * P.C_Q1 * Va / (2 * np.pi) + P.KQ_N_m_A * P.KV_V_s_rad / Rm
    c = rho * D**3 * P.C_Q2 * Va**2 - P.KQ_N_m_A * v_in / Rm + P.KQ_N_m_A * P.no_load_current_A
    omega_p = (-b + ca.sqrt(ca.fmax(b**2 - 4 * a * c, 0.0))) / (2 * a)
    omega_p = ca.fmax(omega_p, 1e-3)
    J_adv = 2 * np.pi * Va / (omega_p * D)
    C_T = P.C_T2 * J_adv**2 + P.C_T1 * J_adv + P.C_T0
    C_Q = P.C_Q2 * J_adv**2 + P.C_Q1 * J_adv + P.C_Q0
    n = omega_p / (2 * np.pi)
    t_motor = rho * n**2 * D**4 * C_T
    q_motor = rho * n**2 * D**5 * C_Q
    # polynomial fit T = sum k_ij dt^i Va^j (POLYNOMIAL_THRUST_KEYS, j-major)
    k = [getattr(P, name) for name in POLYNOMIAL_THRUST_KEYS]
    t_poly = sum(k[3 * j + i] * dt**i * Va**j for j in range(3) for i in range(3))
    use_motor = P.prop_is_motor > 0.5
    t_other = ca.if_else(P.prop_is_polynomial > 0.5, t_poly, t_linear)
    thrust = ca.if_else(use_motor, t_motor, t_other)
    torque = ca.if_else(use_motor, q_motor * P.prop_torque_on_roll, 0.0)
    return thrust, torque


def coefficients_expr(alpha, beta, Va, omega, u, P: ParamSymbols):
    """Beard & McLain build-up: (C_L, C_D, C_Y, C_l, C_m, C_n)."""
    b, c = P.span_m, P.chord_m
    ph = b * omega[0] / (2 * Va)
    qh = c * omega[1] / (2 * Va)
    rh = b * omega[2] / (2 * Va)
    de, da, dr = u[1], u[2], u[3]
    cl_lin = P.C_L_0 + P.C_L_alpha * alpha
    # stall blend sigma(alpha) (Beard & McLain eq. 4.10), active only if the file asks for it
    M, a0 = P.stall_blend_rate, P.stall_alpha0_rad
    e1 = ca.exp(-M * (alpha - a0))
    e2 = ca.exp(M * (alpha + a0))
    sigma = (1 + e1 + e2) / ((1 + e1) * (1 + e2)) * P.stall_enabled
    sgn = alpha / ca.sqrt(alpha**2 + _SIGN_EPS**2)
    cl_alpha = (1 - sigma) * cl_lin + sigma * 2 * sgn * ca.sin(alpha) ** 2 * ca.cos(alpha)
    CL = cl_alpha + P.C_L_q * qh + P.C_L_delta_e * de
    CD = (P.C_D_0 + P.C_D_alpha * alpha + P.C_D_alpha2 * alpha**2 + P.C_D_beta * beta
          + P.C_D_beta2 * beta**2 + P.C_D_q * qh + P.C_D_delta_e * de + P.C_D_delta_e2 * de**2
          + P.induced_drag_k * cl_lin**2)
    CY = P.C_Y_0 + P.C_Y_beta * beta + P.C_Y_p * ph + P.C_Y_r * rh + P.C_Y_delta_a * da + P.C_Y_delta_r * dr
    Cl = P.C_l_0 + P.C_l_beta * beta + P.C_l_p * ph + P.C_l_r * rh + P.C_l_delta_a * da + P.C_l_delta_r * dr
    Cm = P.C_m_0 + P.C_m_alpha * alpha + P.C_m_q * qh + P.C_m_delta_e * de
    Cn = P.C_n_0 + P.C_n_beta * beta + P.C_n_p * ph + P.C_n_r * rh + P.C_n_delta_a * da + P.C_n_delta_r * dr
    return CL, CD, CY, Cl, Cm, Cn


def forces_moments_expr(R, v, omega, u, wind, P: ParamSymbols):
    """Body-frame force f_B (N) and moment m_B (N m) plus a breakdown dict (all SX)."""
    Va, alpha, beta, va_b = air_data_expr(R, v, wind)
    CL, CD, CY, Cl, Cm, Cn = coefficients_expr(alpha, beta, Va, omega, u, P)
    thrust, torque = propulsion_expr(u[0], Va, P)
    qbar = 0.5 * P.rho_kg_m3 * Va**2
    S, b, c = P.wing_area_m2, P.span_m, P.chord_m
    ca_, sa_ = ca.cos(alpha), ca.sin(alpha)
    f_aero = qbar * S * ca.vertcat(-CD * ca_ + CL * sa_, CY, -CD * sa_ - CL * ca_)
    f_b = f_aero + ca.vertcat(thrust, 0, 0)
    m_b = qbar * S * ca.vertcat(b * Cl, c * Cm, b * Cn) - ca.vertcat(torque, 0, 0)
    extra = dict(Va=Va, alpha=alpha, beta=beta, va_body=va_b, qbar=qbar, thrust=thrust, prop_torque=torque,
                 CL=CL, CD=CD, CY=CY, Cl=Cl, Cm=Cm, Cn=Cn, f_aero=f_aero)
    return f_b, m_b, extra


def inertia_expr(P: ParamSymbols):
    J = ca.vertcat(ca.horzcat(P.Jx_kg_m2, 0, -P.Jxz_kg_m2),
                   ca.horzcat(0, P.Jy_kg_m2, 0),
                   ca.horzcat(-P.Jxz_kg_m2, 0, P.Jz_kg_m2))
    gam = P.Jx_kg_m2 * P.Jz_kg_m2 - P.Jxz_kg_m2**2
    Jinv = ca.vertcat(ca.horzcat(P.Jz_kg_m2 / gam, 0, P.Jxz_kg_m2 / gam),
                      ca.horzcat(0, 1 / P.Jy_kg_m2, 0),
                      ca.horzcat(P.Jxz_kg_m2 / gam, 0, P.Jx_kg_m2 / gam))
    return J, Jinv


def split_state(x):
    v = x[STATE.slice("v")]
    R = ca.reshape(x[STATE.slice("R")], 3, 3)  # column-major: columns r_x, r_y, r_z
    omega = x[STATE.slice("omega")]
    return v, R, omega


def ode_expr(x, u, wind, params):
    P = ParamSymbols(params)
    v, R, omega = split_state(x)
    f_b, m_b, _ = forces_moments_expr(R, v, omega, u, wind, P)
    J, Jinv = inertia_expr(P)
    pdot = v
    vdot = ca.mtimes(R, f_b) / P.mass_kg + ca.vertcat(0, 0, P.gravity_m_s2)
    Rdot = ca.mtimes(R, skew(omega))
    wdot = ca.mtimes(Jinv, -ca.cross(omega, ca.mtimes(J, omega)) + m_b)
    return ca.vertcat(pdot, vdot, ca.reshape(Rdot, 9, 1), wdot)


def _symbols(sym=ca.SX):
    return sym.sym("x", NX), sym.sym("u", NU), sym.sym("wind", NW), sym.sym("params", NP)


@functools.lru_cache(maxsize=None)
def ode_function() -> ca.Function:
    """``fwctl_ode(x, u, wind, params) -> xdot``."""
    x, u, w, p = _symbols()
    return ca.Function("fwctl_ode", [x, u, w, p], [ode_expr(x, u, w, p)],
                       ["x", "u", "wind", "params"], ["xdot"])


def rk4_expr(x, u, w, p, h, steps: int):
    f = ode_function()
    for _ in range(steps):
        k1 = f(x, u, w, p)
        k2 = f(x + h / 2 * k1, u, w, p)
        k3 = f(x + h / 2 * k2, u, w, p)
        k4 = f(x + h * k3, u, w, p)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@functools.lru_cache(maxsize=None)
def rk4_function(steps: int = 1) -> ca.Function:
    """``fwctl_rk4(x, u, wind, params, h) -> x_next``: ``steps`` RK4 steps of size h/steps each."""
    x, u, w, p = _symbols()
    h = ca.SX.sym("h")
    xn = rk4_expr(x, u, w, p, h / steps, steps)
    return ca.Function(f"fwctl_rk4_{steps}", [x, u, w, p, h], [xn],
                       ["x", "u", "wind", "params", "h"], ["x_next"])


@functools.lru_cache(maxsize=None)
def forces_function() -> ca.Function:
    """Forces/moments breakdown: ``fwctl_forces(x, u, wind, params) -> (force_body, moment_body,
    specific_force_body, omega_dot, airspeed, alpha, beta, thrust, coefficients[CL CD CY Cl Cm Cn])``."""
    x, u, w, p = _symbols()
    P = ParamSymbols(p)
    v, R, omega = split_state(x)
    f_b, m_b, ex = forces_moments_expr(R, v, omega, u, w, P)
    J, Jinv = inertia_expr(P)
    wdot = ca.mtimes(Jinv, -ca.cross(omega, ca.mtimes(J, omega)) + m_b)
    coeffs = ca.vertcat(ex["CL"], ex["CD"], ex["CY"], ex["Cl"], ex["Cm"], ex["Cn"])
    return ca.Function(
        "fwctl_forces", [x, u, w, p],
        [f_b, m_b, f_b / P.mass_kg, wdot, ex["Va"], ex["alpha"], ex["beta"], ex["thrust"], coeffs],
        ["x", "u", "wind", "params"],
        ["force_body", "moment_body", "specific_force_body", "omega_dot", "airspeed", "alpha", "beta",
         "thrust", "coefficients"])


@functools.lru_cache(maxsize=None)
def air_data_function() -> ca.Function:
    """``fwctl_air_data(x, wind) -> (airspeed, alpha, beta)`` (airspeed clipped at ``V_A_MIN``)."""
    x, _, w, _ = _symbols()
    v, R, _ = split_state(x)
    Va, alpha, beta, _ = air_data_expr(R, v, w)
    return ca.Function("fwctl_air_data", [x, w], [Va, alpha, beta], ["x", "wind"], ["airspeed", "alpha", "beta"])


COEFFICIENT_NAMES = ("C_L", "C_D", "C_Y", "C_l", "C_m", "C_n")


class Model:
    """Numeric front end of the dynamics core for one aircraft (NumPy in, NumPy out)."""

    def __init__(self, aircraft: Aircraft):
        self.aircraft = aircraft
        self.params = aircraft.param_vector()
        self._ode = ode_function()
        self._forces = forces_function()
        self._air = air_data_function()

    def xdot(self, x, u, wind=(0.0, 0.0, 0.0)) -> np.ndarray:
        """State derivative (same layout as x)."""
        return np.asarray(self._ode(x, u, wind, self.params)).ravel()

    def step(self, x, u, wind=(0.0, 0.0, 0.0), h: float = 0.01, steps: int = 1) -> np.ndarray:
        """``steps`` RK4 steps covering ``h`` seconds (no re-orthonormalisation)."""
        return np.asarray(rk4_function(steps)(x, u, wind, self.params, h)).ravel()

    def air_data(self, x, wind=(0.0, 0.0, 0.0)) -> tuple[float, float, float]:
        """(V_a m/s, α rad, β rad)."""
        va, a, b = self._air(x, wind)
        return float(va), float(a), float(b)

    def forces(self, x, u, wind=(0.0, 0.0, 0.0)) -> dict[str, np.ndarray | float]:
        """Forces/moments breakdown as a dict (body frame, SI)."""
        out = self._forces(x=x, u=u, wind=wind, params=self.params)
        d = {k: np.asarray(v).ravel() for k, v in out.items()}
        for k in ("airspeed", "alpha", "beta", "thrust"):
            d[k] = float(d[k][0])
        d["coefficients"] = dict(zip(COEFFICIENT_NAMES, d["coefficients"].tolist()))
        return d
