"""The NMPC: converged solutions agree with a general NLP solver, bounds hold, options parse."""

import dataclasses

import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from fwctl.control.config import NMPCConfig, load_config
from fwctl.control.nmpc import NMPC, STATUS_CONVERGED, STATUS_RTI, STATUS_TIME_LIMIT, Horizon
from fwctl.control.reference import SteadyTrimReference
from fwctl.errors import ConfigError
from fwctl.model.dynamics import rk4_function
from fwctl.model.layout import INPUT, STATE
from fwctl.model.trim import linearize, trim


@pytest.fixture(scope="module")
def anchor():
    ac = load_aircraft("aerosonde_simple")
    mpc = NMPC(ac, NMPCConfig(rk4_substeps=2))
    wind = np.array([5.0, 0.0, 0.0])
    ref = SteadyTrimReference(ac, 25.0, turn_radius_m=150.0, wind_ned=wind)
    return ac, mpc, ref, wind


def _ipopt_solution(ac, mpc, x0, hz, wind):
    """The same NLP solved by IPOPT (exact Hessian) with CasADi's generic interface."""
    import casadi as ca

    N, dt, n = mpc.N, mpc.dt, mpc.substeps
    F = rk4_function(n)
    p = ac.param_vector()
    cfg = mpc.config.weights
    q, r = cfg.state_diag(), cfg.input_diag()
    qN = cfg.terminal_factor * q
    X = ca.MX.sym("X", 18, N + 1)
    U = ca.MX.sym("U", 4, N)
    f = 0
    g = [X[:, 0] - x0]
    for k in range(N):
        ex = X[:, k] - hz.x_ref[k]
        eu = U[:, k] - hz.u_ref[k]
        f += ca.dot(q * ex, ex) + ca.dot(r * eu, eu)
        g.append(F(X[:, k], U[:, k], wind, p, dt) - X[:, k + 1])
    eN = X[:, N] - hz.x_ref[N]
    f += ca.dot(qN * eN, eN)
    w = ca.vertcat(ca.vec(X), ca.vec(U))
    solver = ca.nlpsol("s", "ipopt", {"x": w, "f": f, "g": ca.vertcat(*g)},
                       {"ipopt": {"print_level": 0, "tol": 1e-10}, "print_time": False})
    lbx = np.full(w.shape[0], -np.inf)
    ubx = np.full(w.shape[0], np.inf)
    nx = 18 * (N + 1)
    for k in range(1, N + 1):
        lbx[18 * k + 15:18 * k + 18] = -ac.envelope.body_rate_max_rad_s
        ubx[18 * k + 15:18 * k + 18] = ac.envelope.body_rate_max_rad_s
    lbx[nx:] = np.tile(ac.input_lower, N)
    ubx[nx:] = np.tile(ac.input_upper, N)
    w0 = np.concatenate([hz.x_ref.T.ravel(order="F"), hz.u_ref.T.ravel(order="F")])
    sol = solver(x0=w0, lbx=lbx, ubx=ubx, lbg=0, ubg=0)
    wopt = np.asarray(sol["x"]).ravel()
    return wopt[nx:].reshape(N, 4), wopt[:nx].reshape(N + 1, 18)


def test_converged_solution_matches_ipopt(anchor):
    ac, mpc, ref, wind = anchor
    hz = ref.horizon(0.0, mpc.N, mpc.dt)
    x0 = hz.x_ref[0].copy()
    x0[STATE.slice("p")] += [0.0, 10.0, -5.0]
    mpc.reset()
    res = mpc.step(x0, hz, wind)
    assert res.status == STATUS_CONVERGED and not res.fallback
    assert res.primal_residual <= 1e-6 and res.stationarity <= 1e-4
    u_ip, x_ip = _ipopt_solution(ac, mpc, x0, hz, wind)
    np.testing.assert_allclose(res.predicted_inputs, u_ip, atol=2e-4)
    np.testing.assert_allclose(res.predicted_states[:, 0:3], x_ip[:, 0:3], atol=2e-3)
    assert np.all(res.predicted_inputs >= ac.input_lower - 1e-9)
    assert np.all(res.predicted_inputs <= ac.input_upper + 1e-9)


def test_warm_started_closed_loop_converges_every_step(anchor):
    ac, mpc, ref, wind = anchor
    plant = rk4_function(5)
    p = ac.param_vector()
    x = ref.state(0.0)
    x[STATE.slice("p")] += [0.0, 10.0, -5.0]
    mpc.reset()
    iters = []
    for k in range(300):
        res = mpc.step(x, ref.horizon(0.01 * k, mpc.N, mpc.dt), wind)
        assert res.status == STATUS_CONVERGED
        iters.append(res.sqp_iterations)
        x = np.asarray(plant(x, res.u, wind, p, 0.01)).ravel()
    # after the transient the shifted warm start needs few iterations
    assert np.mean(iters[-100:]) < 3.0
    err = np.linalg.norm(x[0:3] - ref.state(3.0)[0:3])
    assert err < 3.0  # the 11 m initial offset is mostly removed within 3 s


def test_rti_mode_does_one_qp(anchor):
    ac, _, ref, wind = anchor
    rti = NMPC(ac, NMPCConfig(rk4_substeps=2, mode="rti"))
    hz = ref.horizon(0.0, rti.N, rti.dt)
    res = rti.step(hz.x_ref[0], hz, wind)
    assert res.status == STATUS_RTI and res.sqp_iterations == 1


def test_a_spent_time_budget_returns_the_latest_iterate_and_says_so(anchor):
    """max_solve_time_s (fwctl fly's deadline): from an 11 m offset the SQP needs several
    iterations; with a budget that is spent at once the step stops after its first QP step and
    says so, and that iterate is the first iterate of the unbudgeted solve."""
    ac, mpc, ref, wind = anchor
    x = ref.state(0.0)
    x[STATE.slice("p")] += [0.0, 10.0, -5.0]
    hz = ref.horizon(0.0, mpc.N, mpc.dt)
    mpc.reset()
    full = mpc.step(x, hz, wind)
    assert full.status == STATUS_CONVERGED and full.sqp_iterations >= 3
    one_qp = NMPC(ac, dataclasses.replace(mpc.config, max_sqp_iterations=1))
    first = one_qp.step(x, hz, wind)
    budgeted = NMPC(ac, dataclasses.replace(mpc.config, max_solve_time_s=1e-9))
    res = budgeted.step(x, hz, wind)
    assert res.status == STATUS_TIME_LIMIT and res.sqp_iterations == 1 and not res.fallback
    assert res.u == pytest.approx(first.u, abs=1e-12)
    assert np.all(res.u >= budgeted.u_lo) and np.all(res.u <= budgeted.u_hi)


def test_rate_bounds_are_respected_under_a_large_jump(anchor):
    ac, mpc, ref, wind = anchor
    hz = ref.horizon(0.0, mpc.N, mpc.dt)
    x0 = hz.x_ref[0].copy()
    x0[STATE.slice("p")] += [0.0, 80.0, 0.0]  # far off the reference: aggressive manoeuvre
    mpc.reset()
    res = mpc.step(x0, Horizon(hz.x_ref, hz.u_ref, discontinuity=True), wind)
    assert not res.fallback
    om = res.predicted_states[1:, STATE.slice("omega")]
    assert np.abs(om).max() <= ac.envelope.body_rate_max_rad_s + 1e-5


def _closed_loop_peak_rate(ac, ref, wind, steps=100):
    """1 s of the benchmark's closed loop (offset (0, 10, -5) m, 100 Hz) flown by a fresh NMPC for
    ``ac``: the status of every solve and the largest |ω| component of the predicted nodes
    1..N (rad/s; node 0 is the measurement, not a decision variable)."""
    mpc = NMPC(ac, NMPCConfig(rk4_substeps=2))
    plant = rk4_function(5)
    p = ac.param_vector()
    x = ref.state(0.0)
    x[STATE.slice("p")] += [0.0, 10.0, -5.0]
    statuses, peak = [], 0.0
    for k in range(steps):
        res = mpc.step(x, ref.horizon(0.01 * k, mpc.N, mpc.dt), wind)
        statuses.append(res.status)
        peak = max(peak, float(np.abs(res.predicted_states[1:, STATE.slice("omega")]).max()))
        x = np.asarray(plant(x, res.u, wind, p, 0.01)).ravel()
    return statuses, peak, mpc.config.tol_primal


def test_active_rate_bound_holds_within_the_primal_tolerance(anchor):
    """The shipped 10 rad/s bound is never reached on the benchmark's transient (the unbounded
    peak is ≈ 2.3 rad/s, in roll), so the bound is lowered to 2 rad/s: then it is active (the
    predicted rates touch it) and holds on every predicted node within the primal tolerance of
    the converged solutions (the QP treats it as a soft constraint, the convergence test
    exactly)."""
    ac, _, ref, wind = anchor
    limit = 2.0
    statuses, free_peak, _ = _closed_loop_peak_rate(ac, ref, wind)
    assert all(s == STATUS_CONVERGED for s in statuses)
    assert free_peak > limit + 0.2  # without the lower bound the rates would exceed it
    bounded = dataclasses.replace(ac, envelope=dataclasses.replace(ac.envelope, body_rate_max_rad_s=limit))
    statuses, peak, tol = _closed_loop_peak_rate(bounded, ref, wind)
    assert all(s == STATUS_CONVERGED for s in statuses), statuses
    assert peak <= limit + tol
    assert peak >= limit - 1e-3  # active: the optimum sits on the bound


def test_rk4_substeps_follow_the_fastest_mode():
    """One 0.2 s RK4 step is unstable for the Aerosonde (docs/nmpc.md); the automatic choice is not."""
    for name, expect_min in (("aerosonde", 2), ("x8", 4), ("advanced_plane", 2)):
        ac = load_aircraft(name)
        tr = trim(ac, ac.envelope.cruise_airspeed_m_s)
        A, _ = linearize(ac, tr)
        lam = np.linalg.eigvals(A)
        from fwctl.control.nmpc import rk4_substeps

        n = rk4_substeps(ac, NMPCConfig())
        assert n >= expect_min

        def amplification(h):
            """|R(λh)| of RK4 for the continuous-time stable modes."""
            z = lam[lam.real < 0] * h
            return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24).max()

        assert amplification(0.2 / n) < 1.0  # every stable mode stays stable in the prediction model
        if name == "aerosonde":
            assert amplification(0.2) > 2.0  # the literal Δt = T/N step has a spurious unstable eigenvalue


def test_config_file_unknown_key_and_bad_values(tmp_path):
    p = tmp_path / "w.toml"
    p.write_text("horizon_steps = 10\n[weights]\nposition = 3.0\n")
    cfg = load_config(p)
    assert cfg.weights.position == 3.0 and cfg.weights.attitude == 20.0
    p.write_text("horizon_step = 10\n")
    with pytest.raises(ConfigError, match="unknown key 'horizon_step'"):
        load_config(p)
    p.write_text("[weights]\nposition = -1\n")
    with pytest.raises(ConfigError, match="weights.position"):
        load_config(p)
    p.write_text("mode = 'fast'\n")
    with pytest.raises(ConfigError, match="mode"):
        load_config(p)
    p.write_text("hessian = 'exact'\n")
    with pytest.raises(ConfigError, match="hessian"):
        load_config(p)
    p.write_text("hessian = 'gauss-newton'\n")
    assert load_config(p).hessian == "gauss-newton"
    p.write_text("max_solve_time_s = 0.004\n")
    assert load_config(p).max_solve_time_s == 0.004
    p.write_text("max_solve_time_s = inf\n")
    assert load_config(p).max_solve_time_s == float("inf")
    for bad in ("0", "-1", "nan"):
        p.write_text(f"max_solve_time_s = {bad}\n")
        with pytest.raises(ConfigError, match="max_solve_time_s"):
            load_config(p)


def test_no_rudder_aircraft_keeps_rudder_at_zero():
    ac = load_aircraft("x8")
    mpc = NMPC(ac, NMPCConfig())
    ref = SteadyTrimReference(ac, 18.0, turn_radius_m=120.0)
    hz = ref.horizon(0.0, mpc.N, mpc.dt)
    x0 = hz.x_ref[0].copy()
    x0[STATE.slice("p")] += [0.0, 5.0, 0.0]
    res = mpc.step(x0, hz, np.zeros(3))
    assert res.status == STATUS_CONVERGED
    assert np.all(res.predicted_inputs[:, INPUT.index("delta_r")] == 0.0)


def test_secant_hessian_reaches_the_same_solutions_in_fewer_iterations(default_plan):
    """On the paper's wind-aware reference (the no-wind attitude kept in 8 m/s wind, so the
    residuals stay large) Gauss-Newton converges linearly; the secant correction changes only
    the steps: the same converged solutions, step after step, in fewer SQP iterations."""
    from fwctl.control.sampling import ReferenceSampler
    from fwctl.sim.runner import DEFAULT_WIND_NED

    ac = load_aircraft("aerosonde")
    plan = default_plan
    wind = np.asarray(DEFAULT_WIND_NED, dtype=float)
    gn = NMPC(ac, NMPCConfig(hessian="gauss-newton"))
    sec = NMPC(ac, NMPCConfig(hessian="secant"))
    sampler = ReferenceSampler(plan, "wind-aware", horizon_steps=gn.N, dt_s=gn.dt)
    plant = rk4_function(5)
    p = ac.param_vector()
    sampled = sampler.horizon(0.0, None, wind, advance_s=0.0)
    x = sampled.horizon.x_ref[0].copy()
    it_gn, it_sec = [], []
    for k in range(150):
        hz = sampler.horizon(0.01 * k, x, wind, advance_s=0.01).horizon
        a, b = gn.step(x, hz, wind), sec.step(x, hz, wind)
        assert a.status == STATUS_CONVERGED and b.status == STATUS_CONVERGED, k
        np.testing.assert_allclose(b.predicted_inputs, a.predicted_inputs, atol=1e-3)
        it_gn.append(a.sqp_iterations)
        it_sec.append(b.sqp_iterations)
        x = np.asarray(plant(x, a.u, wind, p, 0.01)).ravel()
    assert np.mean(it_sec[50:]) < 0.8 * np.mean(it_gn[50:]), (np.mean(it_sec[50:]), np.mean(it_gn[50:]))


def test_compiled_functions_are_addressed_by_name():
    from fwctl.codegen import compiled_direct
    from fwctl.control.nmpc import linearization_function

    fn = linearization_function(2, 1)
    direct, _ = compiled_direct(fn)
    assert direct.input("params") is direct.inp[fn.index_in("params")]
    assert direct.output("airspeed") is direct.out[fn.index_out("airspeed")]
    direct.set("h", 0.2)
    assert direct.inp[fn.index_in("h")][0, 0] == 0.2
    with pytest.raises(KeyError, match="no input 'p'.*params"):
        direct.input("p")
    with pytest.raises(KeyError, match="no output 'jacobian'"):
        direct.output("jacobian")


def test_a_reset_controller_solves_as_a_new_one(anchor):
    """reset() forgets the active set, merit weight, secant and damping too: after a jump that
    activates bounds, a reset controller repeats a fresh controller's solves exactly."""
    ac, mpc, ref, wind = anchor
    plant = rk4_function(5)
    p = ac.param_vector()

    def fly(ctrl, steps):
        x = ref.state(0.0)
        x[STATE.slice("p")] += [0.0, 10.0, -5.0]
        out = []
        for k in range(steps):
            res = ctrl.step(x, ref.horizon(0.01 * k, ctrl.N, ctrl.dt), wind)
            out.append((res.sqp_iterations, res.qp_iterations, res.u.copy()))
            x = np.asarray(plant(x, res.u, wind, p, 0.01)).ravel()
        return out

    fly(mpc, 60)  # leave state behind
    mpc.reset()
    again = fly(mpc, 40)
    fresh = fly(NMPC(ac, NMPCConfig(rk4_substeps=2)), 40)
    assert [a[:2] for a in again] == [f[:2] for f in fresh]
    assert max(np.max(np.abs(a[2] - f[2])) for a, f in zip(again, fresh)) < 1e-12
