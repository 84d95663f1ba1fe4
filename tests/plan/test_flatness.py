"""Coordinated-flight dynamic inversion: level-turn checks against trim, model consistency of
every sample, kinematic consistency (R, ω) and open-loop replay of the nominal inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from fwctl.model.dynamics import Model
from fwctl.model.layout import STATE, rotation_from_state
from fwctl.model.rotation import rotation_angle, skew
from fwctl.model.trim import trim
from fwctl.plan.flatness import FlatInversion
from fwctl.plan.planner import make_plan
from fwctl.plan.plan import reference_at
from fwctl.plan.shapes import SHAPES

# cruise airspeed (m/s) and a turn radius (m) each aircraft flies well inside its bank limit
CASES = {"aerosonde": (25.0, 150.0), "x8": (18.0, 100.0), "advanced_plane": (16.0, 80.0)}


@pytest.fixture(scope="module")
def aircraft():
    return {name: load_aircraft(name) for name in CASES}


def _circle_jets(V, r, n=11):
    """Right-hand (clockwise from above) level circle starting north-bound at the origin."""
    w = V / r
    ph = w * np.linspace(0.0, 2.0, n)
    z = np.zeros(n)
    p = np.c_[r * np.sin(ph), r * (1 - np.cos(ph)), z - 100.0]
    v = np.c_[V * np.cos(ph), V * np.sin(ph), z]
    a = np.c_[-V * w * np.sin(ph), V * w * np.cos(ph), z]
    j = np.c_[-V * w**2 * np.cos(ph), -V * w**2 * np.sin(ph), z]
    q = np.c_[V * w**3 * np.sin(ph), -V * w**3 * np.cos(ph), z]
    return p, v, a, j, q


@pytest.mark.parametrize("name", ["aerosonde", "advanced_plane"])
def test_level_circle_bank_and_trim(aircraft, name):
    ac = aircraft[name]
    V, r = CASES[name]
    g = ac.environment.gravity_m_s2
    tr = trim(ac, V, turn_radius_m=r)
    plan = make_plan(ac, shape="circle", airspeed_m_s=V, shape_options={"radius_m": r})
    tab = plan.sample()
    mu = math.atan(V**2 / (g * r))
    assert np.max(np.abs(tab["bank_rad"] - mu)) < 1e-4
    for field, k in (("delta_t", 0), ("delta_e_rad", 1)):
        assert np.max(np.abs(tab[field] - tr.u[k])) < 1e-4
        assert np.ptp(tab[field]) < 1e-4
    assert np.max(np.abs(tab["alpha_rad"] - tr.alpha)) < 1e-4
    # the Euler roll differs from μ when α, β ≠ 0 (docs/planner.md): it is not what we compare
    # runtime inversion on analytic jets (Taylor side jets) agrees as well
    inv = FlatInversion(ac)
    out = inv.invert_converged(*_circle_jets(V, r))
    assert np.max(np.abs(out.bank - mu)) < 1e-4
    assert np.max(np.abs(out.u[:, 0] - tr.u[0])) < 1e-4
    assert np.max(np.abs(out.u[:, 1] - tr.u[1])) < 1e-4
    np.testing.assert_allclose(out.omega, np.broadcast_to(tr.x[STATE.slice("omega")], out.omega.shape), atol=1e-5)


def test_no_rudder_circle_matches_trim_and_keeps_rudder_zero(aircraft):
    ac = aircraft["x8"]
    V, r = CASES["x8"]
    tr = trim(ac, V, turn_radius_m=r)
    plan = make_plan(ac, shape="circle", airspeed_m_s=V, shape_options={"radius_m": r})
    tab = plan.sample()
    assert np.all(tab["delta_r_rad"] == 0.0)
    for field, k in (("delta_t", 0), ("delta_e_rad", 1), ("delta_a_rad", 2)):
        assert np.max(np.abs(tab[field] - tr.u[k])) < 1e-4
    assert np.max(np.abs(tab["beta_rad"] - tr.beta)) < 1e-4
    assert np.max(np.abs(tab["bank_rad"] - tr.bank_mu)) < 1e-4
    # without coordination the bank is not atan(V²/gr) (β ≠ 0 carries side force)
    assert abs(tr.bank_mu - math.atan(V**2 / (ac.environment.gravity_m_s2 * r))) > 1e-3


def _consistency_and_replay(ac, plan):
    model = Model(ac)
    tab = plan.sample()
    X, U, t = tab["x"], tab["u"], tab["t_s"]
    worst = 0.0
    for k in range(X.shape[0]):
        xd = model.xdot(X[k], U[k])
        R = rotation_from_state(X[k])
        om = X[k, STATE.slice("omega")]
        own = np.r_[X[k, STATE.slice("v")], tab["a_m_s2"][k], (R @ skew(om)).T.ravel(), tab["omega_dot_rad_s2"][k]]
        worst = max(worst, float(np.linalg.norm(xd - own) / np.linalg.norm(own)))
    errors = []
    h, horizon = 0.01, 2.0
    for k0 in (0, len(t) // 3, (2 * len(t)) // 3):
        x = X[k0].copy()
        tt = t[k0]
        for _ in range(int(round(horizon / h))):
            u = np.array([np.interp(tt + h / 2, t, U[:, c]) for c in range(4)])
            x = model.step(x, u, h=h, steps=1)
            tt += h
        xr = np.array([np.interp(tt, t, X[:, c]) for c in range(X.shape[1])])
        dp = float(np.linalg.norm(x[STATE.slice("p")] - xr[STATE.slice("p")]))
        da = float(np.degrees(rotation_angle(rotation_from_state(x), rotation_from_state(xr))))
        errors.append((dp, da))
    return worst, errors


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("name", list(CASES))
def test_consistency_and_open_loop_replay(aircraft, name, shape):
    ac = aircraft[name]
    V, r = CASES[name]
    plan = make_plan(ac, shape=shape, airspeed_m_s=V, shape_options={"radius_m": r})
    assert plan.feasibility.feasible, plan.feasibility.summary()
    worst, errors = _consistency_and_replay(ac, plan)
    assert worst <= 1e-6
    for dp, da in errors:
        assert dp < 2.0 and da < 2.0, errors


@pytest.mark.parametrize("name", ["aerosonde", "x8"])
def test_attitude_and_rates_are_time_derivatives_along_the_plan(aircraft, name):
    """Ṙ = R S(ω) and ω̇ agree with finite differences of the planned R and ω in time."""
    ac = aircraft[name]
    V, r = CASES[name]
    plan = make_plan(ac, shape="figure8", airspeed_m_s=V, shape_options={"radius_m": r}, spacing_m=1.0)
    tab = plan.sample()
    t, X = tab["t_s"], tab["x"]
    dt = t[1] - t[0]
    R = rotation_from_state(X)
    om = X[:, STATE.slice("omega")]
    Rdot_fd = (R[2:] - R[:-2]) / (2 * dt)
    Rdot = R[1:-1] @ np.array([skew(w) for w in om[1:-1]])
    scale_R = np.max(np.linalg.norm(Rdot, axis=(1, 2)))
    assert np.max(np.linalg.norm(Rdot_fd - Rdot, axis=(1, 2))) < 1e-3 * scale_R
    omdot_fd = (om[2:] - om[:-2]) / (2 * dt)
    omdot = tab["omega_dot_rad_s2"][1:-1]
    scale_w = np.max(np.linalg.norm(omdot, axis=1))
    assert scale_w > 1e-3  # the figure eight does change the rates
    assert np.max(np.linalg.norm(omdot_fd - omdot, axis=1)) < 2e-3 * scale_w + 1e-5


def test_reference_at_matches_dense_sample_and_warm_start(aircraft):
    ac = aircraft["aerosonde"]
    V, r = CASES["aerosonde"]
    plan = make_plan(ac, shape="racetrack", airspeed_m_s=V, shape_options={"radius_m": r})
    tab = plan.sample()
    idx = np.arange(100, 100 + 11 * 5, 5)
    s = tab["s_m"][idx]
    cold = reference_at(plan, s, (0.0, 0.0, 0.0), sampling="time")
    for f in ("delta_t", "delta_e_rad", "delta_a_rad", "delta_r_rad", "alpha_rad", "bank_rad"):
        assert np.max(np.abs(cold[f] - tab[f][idx])) < 2e-4, f
    np.testing.assert_allclose(cold["north_m"], tab["north_m"][idx], atol=1e-9)
    # warm start from the previous call converges to the same solution
    warm = reference_at(plan, s, (0.0, 0.0, 0.0), sampling="time", guess=cold["sample"])
    assert np.max(np.abs(warm["u"] - cold["u"])) < 1e-8


def test_wind_triangle_sampling_keeps_the_airspeed(aircraft):
    ac = aircraft["aerosonde"]
    V, r = CASES["aerosonde"]
    plan = make_plan(ac, shape="circle", airspeed_m_s=V, shape_options={"radius_m": r})
    s = np.linspace(0.0, plan.length_m, 11, endpoint=False)
    w = np.array([6.0, -3.0, 0.0])
    tri = reference_at(plan, s, w, sampling="wind-triangle")
    assert np.max(np.abs(tri["airspeed_m_s"] - V)) < 1e-9
    t = plan.path.tangent(s)
    w_par = t @ w
    w_perp2 = w @ w - w_par**2
    np.testing.assert_allclose(tri["ground_speed_m_s"], w_par + np.sqrt(V**2 - w_perp2), rtol=1e-10)
    # the time sampling keeps the ground speed; the airspeed vector is v - w
    tim = reference_at(plan, s, w, sampling="time")
    v = np.c_[tim["vn_m_s"], tim["ve_m_s"], tim["vd_m_s"]]
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), V, rtol=1e-9)
    np.testing.assert_allclose(tim["airspeed_m_s"], np.linalg.norm(v - w, axis=1), rtol=1e-12)
    # a tailwind needs more bank than a headwind on the same circle
    k_tail, k_head = int(np.argmax(w_par)), int(np.argmin(w_par))
    assert abs(tri["bank_rad"][k_tail]) > abs(tri["bank_rad"][k_head]) + math.radians(3)
    assert np.all(tri["converged"])


@pytest.mark.parametrize("name, tol_deg", [("aerosonde", 0.01), ("x8", 0.5)])
def test_sliding_horizon_warm_inversion_tracks_the_plan(aircraft, name, tol_deg):
    """The 100 Hz use: an 11-node horizon slides along the plan, each call one warm Newton pass
    from the previous call's solution; it stays converged and on the dense reference. With a
    rudder the local ±h stencil and the dense collocation agree to ~1e-3 deg; without one the
    sideslip follows lateral zero dynamics that the local stencil treats quasi-statically, so
    β and μ differ by ~0.2 deg on this figure eight."""
    ac = aircraft[name]
    V, r = CASES[name]
    plan = make_plan(ac, shape="figure8", airspeed_m_s=V, shape_options={"radius_m": r}, spacing_m=1.0)
    tab = plan.sample()
    guess = None
    worst = 0.0
    for step in range(40):
        s = 100.0 + V * 0.01 * step + np.arange(11) * V * 0.1
        ref = reference_at(plan, s, (0.0, 0.0, 0.0), sampling="time", guess=guess)
        guess = ref["sample"]
        assert np.all(ref["converged"])
        for f in ("delta_e_rad", "delta_a_rad", "delta_r_rad", "alpha_rad", "beta_rad", "bank_rad"):
            worst = max(worst, float(np.max(np.abs(ref[f] - np.interp(s, tab["s_m"], tab[f])))))
    assert worst < math.radians(tol_deg)


def test_parameter_symbols_are_read_by_name():
    import casadi as ca

    from fwctl.aircraft import PARAM_NAMES
    from fwctl.model.dynamics import NP, ParamSymbols

    ac = load_aircraft("aerosonde")
    vec = ac.param_vector()
    P = ParamSymbols(ca.DM(vec))
    assert float(P.mass_kg) == ac.mass.mass_kg and NP == len(PARAM_NAMES) == vec.size
    for k, name in enumerate(PARAM_NAMES):
        assert float(getattr(P, name)) == vec[k]


def test_long_inversions_run_in_blocks_of_one_compiled_size(aircraft, tmp_path, monkeypatch):
    """A dense sample of any length reuses the library compiled for NODE_BLOCK nodes (a cold
    `fwctl plan` of a new length compiled a new one, ~3 s each); node by node the blocked call
    gives what CasADi's own evaluation of all n nodes at once gives."""
    from fwctl.plan import flatness

    monkeypatch.setenv("FWCTL_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(flatness, "_PACKED", {})
    ac = aircraft["aerosonde"]
    fast, exact = FlatInversion(ac), FlatInversion(ac, jit=False)
    rng = np.random.default_rng(2)
    for n in (17, 64, 150):  # one padded block, one whole block, two whole and one padded
        p, v, acc, j, q = _circle_jets(22.0, 150.0, n)
        jet = np.hstack([v, acc, j, q])
        z = fast.z_trim + 0.01 * rng.standard_normal((n, 7))
        rates = 0.01 * rng.standard_normal((n, 6))
        a, b = fast.residuals(p, jet, np.zeros(3), z, rates), exact.residuals(p, jet, np.zeros(3), z, rates)
        for x, y in zip(a[1:], b[1:]):  # residuals and both Jacobians, node by node
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(a[0].omega, b[0].omega, rtol=0, atol=1e-12)
    libs = sorted(x.name for x in tmp_path.glob("*.so"))
    assert len(libs) == 1 and f"_packed_{flatness.NODE_BLOCK}_" in libs[0], libs
