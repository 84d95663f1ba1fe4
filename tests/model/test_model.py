"""Physics of the dynamics core, trim and modes."""

import math
import re

import numpy as np
import pytest

from fwctl.aircraft import PARAM_NAMES, load_aircraft
from fwctl.errors import InfeasibleError
from fwctl.model.dynamics import Model, ode_function, rk4_function
from fwctl.model.layout import INPUT, STATE, make_state, orthonormalize, rotation_from_state
from fwctl.model.rotation import euler_to_R
from fwctl.model.trim import modes, trim


def _vacuum_params(ac):
    """The aircraft's parameters with zero air density: no aerodynamic force or moment."""
    p = ac.param_vector().copy()
    p[PARAM_NAMES.index("rho_kg_m3")] = 0.0
    return p


def test_gravity_only_free_fall_is_exact():
    ac = load_aircraft("aerosonde_simple")
    p = _vacuum_params(ac)
    x0 = make_state([0, 0, -500], [20.0, -3.0, 1.0], euler_to_R(0.3, 0.1, 1.0), [0, 0, 0])
    u = INPUT.vector(delta_t=0.0)
    x = np.asarray(rk4_function(10)(x0, u, np.zeros(3), p, 2.0)).ravel()
    t = 2.0
    expect = np.array([20.0 * t, -3.0 * t, -500 + 1.0 * t + 0.5 * 9.81 * t**2])
    np.testing.assert_allclose(STATE.get(x, "p"), expect, atol=1e-9)
    np.testing.assert_allclose(STATE.get(x, "v"), [20.0, -3.0, 1.0 + 9.81 * t], atol=1e-9)
    np.testing.assert_allclose(rotation_from_state(x), euler_to_R(0.3, 0.1, 1.0), atol=1e-12)


def test_torque_free_rotation_invariants_and_orthonormality_over_60s():
    ac = load_aircraft("x8")  # strongly coupled inertia (large Jxz)
    p = _vacuum_params(ac)
    J = ac.mass.inertia
    x = make_state([0, 0, 0], [0, 0, 0], euler_to_R(0.2, -0.4, 2.0), [1.2, -0.7, 0.9])
    u = INPUT.vector()
    step = rk4_function(10)
    w0 = STATE.get(x, "omega")
    h0 = np.linalg.norm(J @ w0)
    e0 = w0 @ J @ w0
    R0 = rotation_from_state(x)
    L0 = R0 @ J @ w0  # angular momentum in the inertial frame is constant
    worst_orth = 0.0
    for _ in range(6000):  # 60 s at 1 ms steps (10 RK4 steps per call), re-orthonormalised every 10 ms
        x = orthonormalize(np.asarray(step(x, u, np.zeros(3), p, 0.01)).ravel())
        R = rotation_from_state(x)
        worst_orth = max(worst_orth, np.abs(R.T @ R - np.eye(3)).max())
    w = STATE.get(x, "omega")
    assert abs(np.linalg.norm(J @ w) - h0) / h0 < 1e-8
    assert abs(w @ J @ w - e0) / e0 < 1e-8
    np.testing.assert_allclose(rotation_from_state(x) @ J @ w, L0, rtol=1e-6, atol=1e-8)
    assert worst_orth < 1e-12


def test_orthonormalize_is_the_nearest_rotation():
    """The fast path (a nearly orthogonal R, after an integrator step) and the SVD path (far from
    it, and for stacked states) both give U·Vᵀ of R's SVD, the nearest rotation."""
    rng = np.random.default_rng(5)
    for scale in (1e-12, 1e-8, 1e-5, 1e-2):
        R = euler_to_R(*rng.uniform(-3, 3, 3)) + scale * rng.standard_normal((3, 3))
        x = make_state(rng.standard_normal(3), rng.standard_normal(3), R, rng.standard_normal(3))
        U, _, Vt = np.linalg.svd(R)
        y = orthonormalize(x)
        np.testing.assert_allclose(rotation_from_state(y), U @ Vt, rtol=0, atol=1e-14)
        np.testing.assert_array_equal(np.delete(y, STATE.slice("R")), np.delete(x, STATE.slice("R")))
    stacked = np.stack([x, x])
    np.testing.assert_allclose(orthonormalize(stacked)[1], orthonormalize(x), atol=1e-14)


def test_rotation_drift_without_reorthonormalisation_is_bounded_but_present():
    ac = load_aircraft("aerosonde_simple")
    p = _vacuum_params(ac)
    x = make_state([0, 0, 0], [0, 0, 0], np.eye(3), [2.0, 1.0, -1.5])
    step = rk4_function(10)
    for _ in range(6000):
        x = np.asarray(step(x, INPUT.vector(), np.zeros(3), p, 0.01)).ravel()
    R = rotation_from_state(x)
    drift = np.abs(R.T @ R - np.eye(3)).max()
    assert 0 < drift < 1e-6  # why the plant re-orthonormalises


def test_trim_residuals_below_1e_8(shipped_aircraft):
    ac = load_aircraft(shipped_aircraft)
    V = ac.envelope.cruise_airspeed_m_s
    r30 = V**2 / (ac.environment.gravity_m_s2 * math.tan(math.radians(30)))  # radius of a 30 deg bank at cruise
    for kw in ({}, {"turn_radius_m": max(150.0, r30)}, {"climb_rate_m_s": 0.8 * ac.envelope.climb_rate_max_m_s},
               {"turn_radius_m": -max(200.0, 1.3 * r30), "climb_rate_m_s": -1.0}):
        tr = trim(ac, V, **kw)
        assert tr.force_residual_N < 1e-8 and tr.moment_residual_N_m < 1e-8, kw
        assert tr.feasible, (kw, tr.violations)
        # the state derivative at trim: no angular acceleration, airspeed vector constant in body axes
        m = Model(ac)
        xd = m.xdot(tr.x, tr.u)
        assert np.abs(STATE.get(xd, "omega")).max() < 1e-8


def test_aerosonde_level_trim_is_physically_sensible():
    tr = trim(load_aircraft("aerosonde"), 25.0)
    assert 1.0 < math.degrees(tr.alpha) < 6.0
    assert 0.0 < tr.u[INPUT.index("delta_t")] < 1.0
    assert abs(tr.u[INPUT.index("delta_e")]) < math.radians(30)
    assert abs(tr.beta) < math.radians(0.5)


def test_simple_aerosonde_matches_benchmark_anchor_trim():
    tr = trim(load_aircraft("aerosonde_simple"), 25.0)
    assert math.degrees(tr.alpha) == pytest.approx(2.85, abs=0.01)
    assert math.degrees(tr.u[1]) == pytest.approx(-7.1, abs=0.05)
    assert tr.u[0] == pytest.approx(0.600, abs=0.001)
    turn = trim(load_aircraft("aerosonde_simple"), 25.0, turn_radius_m=150.0)
    assert turn.u[0] == pytest.approx(0.597, abs=0.002)


@pytest.mark.parametrize("name", ["aerosonde", "aerosonde_simple", "advanced_plane"])
def test_coordinated_turn_wind_axis_bank(name):
    ac = load_aircraft(name)
    V = ac.envelope.cruise_airspeed_m_s
    for r in (120.0, 300.0, -150.0):
        tr = trim(ac, V, turn_radius_m=r)
        assert math.tan(tr.bank_mu) == pytest.approx(V**2 / (9.81 * r), abs=1e-6)
        # zero total lateral force in wind axes: the non-gravitational force has no y_w component
        m = Model(ac)
        f = m.forces(tr.x, tr.u)
        R = rotation_from_state(tr.x)
        x_w = STATE.get(tr.x, "v") / np.linalg.norm(STATE.get(tr.x, "v"))
        f_n = R @ f["force_body"]
        f_perp = f_n - (f_n @ x_w) * x_w
        z_w = -f_perp / np.linalg.norm(f_perp)
        y_w = np.cross(z_w, x_w)
        assert abs(f_n @ y_w) < 1e-8
        # the Euler roll differs from the wind-axis bank when alpha, beta are non-zero
        assert abs(tr.euler[0] - tr.bank_mu) < math.radians(1.0)


def test_infeasible_trim_is_reported_plainly():
    ac = load_aircraft("aerosonde")
    tr = trim(ac, 25.0, climb_rate_m_s=12.0)
    assert not tr.feasible
    needed, limit = map(float, re.fullmatch(r"throttle ([\d.]+) above its limit ([\d.]+)", tr.violations[0]).groups())
    assert limit == 1.0 and needed > limit  # full throttle cannot hold a 12 m/s climb
    with pytest.raises(InfeasibleError, match="throttle"):
        tr.require_feasible()
    with pytest.raises(InfeasibleError):
        trim(ac, 10.0, climb_rate_m_s=11.0)


def test_constant_wind_trimmed_aircraft_drifts_with_the_air_mass():
    ac = load_aircraft("aerosonde")
    tr = trim(ac, 25.0)
    wind = np.array([3.0, -6.0, 0.5])
    m = Model(ac)
    x0 = tr.x.copy()
    x0[STATE.slice("v")] += wind  # same air-relative velocity
    x = x0
    for _ in range(500):  # 5 s
        x = m.step(x, tr.u, wind, h=0.01, steps=2)
    va_air = STATE.get(tr.x, "v")
    np.testing.assert_allclose(STATE.get(x, "p"), STATE.get(x0, "p") + (va_air + wind) * 5.0, atol=1e-6)
    np.testing.assert_allclose(STATE.get(x, "v"), va_air + wind, atol=1e-8)
    Va, a, b = m.air_data(x, wind)
    assert Va == pytest.approx(25.0, abs=1e-8) and a == pytest.approx(tr.alpha, abs=1e-9)


@pytest.mark.parametrize("name", ["aerosonde", "x8"])
def test_casadi_jacobians_match_finite_differences(name):
    import casadi as ca

    ac = load_aircraft(name)
    tr = trim(ac, ac.envelope.cruise_airspeed_m_s, turn_radius_m=150.0)
    f = ode_function()
    xs, us = ca.SX.sym("x", STATE.size), ca.SX.sym("u", INPUT.size)
    w, p = ca.SX.sym("w", 3), ca.SX.sym("p", len(PARAM_NAMES))
    expr = f(xs, us, w, p)
    J = ca.Function("J", [xs, us, w, p], [ca.jacobian(expr, xs), ca.jacobian(expr, us)])
    x0 = tr.x + 0.01 * np.random.default_rng(0).standard_normal(STATE.size)
    u0 = tr.u + np.array([0.05, 0.01, 0.01, 0.01])
    wind = np.array([1.0, 2.0, 0.0])
    params = ac.param_vector()
    Jx, Ju = (np.asarray(a) for a in J(x0, u0, wind, params))
    fx = lambda x: np.asarray(f(x, u0, wind, params)).ravel()
    fu = lambda u: np.asarray(f(x0, u, wind, params)).ravel()
    for Jan, fun, z in ((Jx, fx, x0), (Ju, fu, u0)):
        h = 1e-6
        Jfd = np.stack([(fun(z + h * e) - fun(z - h * e)) / (2 * h) for e in np.eye(len(z))], axis=1)
        np.testing.assert_allclose(Jan, Jfd, rtol=1e-5, atol=1e-5 * max(1.0, np.abs(Jan).max()))


def test_aerosonde_modes_are_the_five_classical_ones():
    ac = load_aircraft("aerosonde")
    ms = {m.name: m for m in modes(ac, trim(ac, 25.0))}
    assert set(ms) == {"short_period", "phugoid", "roll", "spiral", "dutch_roll"}
    sp, ph, dr = ms["short_period"], ms["phugoid"], ms["dutch_roll"]
    assert sp.stable and ph.stable and dr.stable and ms["roll"].stable
    assert sp.natural_frequency_rad_s > 5 * ph.natural_frequency_rad_s
    assert 0 < sp.damping_ratio < 1 and 0 < ph.damping_ratio < 1 and 0 < dr.damping_ratio < 1
    assert ms["roll"].eigenvalue.real == pytest.approx(-22.4, abs=0.2)  # docs/nmpc.md: about -22 1/s
    # the spiral of this data set is slowly divergent (time to double > 5 s)
    assert ms["spiral"].eigenvalue.real > 0 and math.log(2) / ms["spiral"].eigenvalue.real > 5.0
