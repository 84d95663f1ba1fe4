"""Wind models and wind estimates of fwctl.sim.environment."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwctl.errors import ConfigError
from fwctl.sim.environment import (
    CompositeWind,
    ConstantWind,
    DrydenTurbulence,
    OneMinusCosineGust,
    RANDOM_STREAMS,
    WindEstimator,
    random_stream,
    wind_from_speed_direction,
)

P0 = np.zeros(3)


def _run_dryden(turb: DrydenTurbulence, n: int, dt: float, airspeed: float) -> np.ndarray:
    out = np.empty((n, 3))
    for k in range(n):
        out[k] = turb.gust_body()
        turb.step(dt, airspeed)
    return out


def _autocorr(x: np.ndarray, max_lag: int) -> np.ndarray:
    x = x - x.mean()
    n = x.size
    f = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[: max_lag + 1]
    acf /= np.arange(n, n - max_lag - 1, -1)
    return acf / acf[0]


# Both runs cover 200 km of flown distance (1000 L_u), so the standard deviation of a component
# is estimated to about 2 %; the same distance at two step sizes checks dt-independence.
AIRSPEED = 200.0
RUNS = {1e-3: 1_000_000, 1e-2: 100_000}


@pytest.fixture(scope="module", params=sorted(RUNS))
def dryden_run(request):
    dt = request.param
    turb = DrydenTurbulence("light", seed=7)
    return dt, _run_dryden(turb, RUNS[dt], dt, AIRSPEED)


def test_dryden_std_matches_sigma_for_dt(dryden_run):
    dt, g = dryden_run
    std = g.std(axis=0)
    assert std == pytest.approx([1.06, 1.06, 0.7], rel=0.10)


def test_dryden_zero_mean(dryden_run):
    _, g = dryden_run
    # std of the mean over 1000 correlation lengths is ~0.05 m/s for u
    assert np.all(np.abs(g.mean(axis=0)) < 0.2)


def test_dryden_autocorrelation_time_scale(dryden_run):
    dt, g = dryden_run
    lag_u = int(round(200.0 / (AIRSPEED * dt)))  # L_u / V_a in samples
    acf_u = _autocorr(g[:, 0], 2 * lag_u)
    # longitudinal: exp(-V tau / L) -> e^-1 at tau = L/V
    assert acf_u[lag_u] == pytest.approx(math.exp(-1.0), abs=0.08)
    crossing = np.argmax(acf_u < math.exp(-1.0))
    assert crossing == pytest.approx(lag_u, rel=0.2)
    # vertical (transverse form): exp(-x)(1 - x/2), x = V tau / L_w: e^-1/2 at x = 1, 0 at x = 2
    lag_w = int(round(50.0 / (AIRSPEED * dt)))
    acf_w = _autocorr(g[:, 2], 2 * lag_w)
    assert acf_w[lag_w] == pytest.approx(0.5 * math.exp(-1.0), abs=0.05)
    assert acf_w[2 * lag_w] == pytest.approx(0.0, abs=0.05)


def test_dryden_moderate_std_at_realistic_airspeed():
    turb = DrydenTurbulence("moderate", seed=3)
    g = _run_dryden(turb, 100_000, 0.01, 25.0)  # 25 km = 500 L_w
    assert g[:, 2].std() == pytest.approx(1.4, rel=0.10)


def test_dryden_transverse_discretisation_preserves_stationary_covariance():
    # exact discretisation: F P F^T + Q = P for the stationary P, for tiny and large steps
    P = np.array([[0.5, 0.25], [0.25, 0.25]])
    for h in (1e-7, 1e-4, 0.01, 0.3, 2.0):
        _, e, hh, l11, l21, l22 = DrydenTurbulence._second_order(h)
        F = e * np.array([[1.0, 0.0], [hh, 1.0]])
        L = np.array([[l11, 0.0], [l21, l22]])
        np.testing.assert_allclose(F @ P @ F.T + L @ L.T, P, rtol=1e-9, atol=1e-15)


def test_dryden_reproducible_and_seed_dependent():
    a = _run_dryden(DrydenTurbulence("light", seed=11), 500, 0.01, 20.0)
    b = _run_dryden(DrydenTurbulence("light", seed=11), 500, 0.01, 20.0)
    c = _run_dryden(DrydenTurbulence("light", seed=12), 500, 0.01, 20.0)
    d = _run_dryden(DrydenTurbulence("light", seed=np.random.default_rng(11)), 500, 0.01, 20.0)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, d)
    assert np.max(np.abs(a - c)) > 0.1


def test_dryden_frames_and_airspeed_bookkeeping():
    turb = DrydenTurbulence("light", seed=5)
    ug, vg, wg = turb.gust_body()
    np.testing.assert_allclose(turb.wind_ned(0.0, P0, 20.0), [ug, vg, wg])
    # yawed 90 deg right: body x points east, body y points south
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(turb.wind_ned(0.0, P0, 20.0, R), [-vg, ug, wg])
    # step() uses the airspeed seen by wind_ned; zero airspeed freezes the field
    turb.wind_ned(0.0, P0, 0.0)
    turb.step(0.01)
    assert turb.gust_body() == (ug, vg, wg)
    turb.step(0.01, 20.0)
    assert turb.gust_body() != (ug, vg, wg)


def test_dryden_calm_start_and_errors():
    turb = DrydenTurbulence((1.0, 1.0, 1.0), lengths=(100.0, 100.0, 30.0), stationary_start=False)
    assert turb.gust_body() == (0.0, 0.0, 0.0)
    with pytest.raises(ConfigError, match="airspeed"):
        turb.step(0.01)
    with pytest.raises(ConfigError, match="intensity"):
        DrydenTurbulence("severe-ish")
    with pytest.raises(ConfigError, match="lengths"):
        DrydenTurbulence("light", lengths=(200.0, 0.0, 50.0))


def test_one_minus_cosine_peak_and_timing():
    amp = np.array([0.0, 3.0, -2.0])
    gust = OneMinusCosineGust(start_s=5.0, duration_s=2.0, amplitude_ned=amp)
    np.testing.assert_allclose(gust.wind_ned(6.0, P0, 20.0), amp, rtol=0, atol=1e-15)
    np.testing.assert_allclose(gust.wind_ned(5.5, P0, 20.0), amp / 2, atol=1e-15)
    for t in (0.0, 4.999, 5.0, 7.0, 7.5):
        np.testing.assert_array_equal(gust.wind_ned(t, P0, 20.0), np.zeros(3))
    t = np.linspace(4.0, 8.0, 4001)
    e = np.array([gust.wind_ned(x, P0, 20.0)[1] for x in t])
    assert t[np.argmax(e)] == pytest.approx(6.0, abs=1e-12)
    assert e.max() == pytest.approx(3.0, abs=1e-12)
    assert np.all(e >= 0.0)
    with pytest.raises(ConfigError):
        OneMinusCosineGust(0.0, 0.0, amp)


def test_constant_wind_and_direction_helper():
    w = ConstantWind([3.0, -4.0, 0.5])
    out = w.wind_ned(12.0, np.array([1.0, 2.0, -100.0]), 20.0)
    np.testing.assert_array_equal(out, [3.0, -4.0, 0.5])
    out[0] = 99.0  # callers may mutate what they get
    w.step(0.01)
    np.testing.assert_array_equal(w.wind_ned(13.0, P0, 20.0), [3.0, -4.0, 0.5])
    np.testing.assert_allclose(wind_from_speed_direction(5.0, 90.0), [0.0, 5.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(wind_from_speed_direction(5.0, 0.0), [5.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(wind_from_speed_direction(5.0, 180.0), [-5.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(wind_from_speed_direction(5.0, 270.0), [0.0, -5.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(wind_from_speed_direction(2.0, 45.0, down=1.0),
                               [math.sqrt(2.0), math.sqrt(2.0), 1.0], atol=1e-12)
    with pytest.raises(ConfigError):
        wind_from_speed_direction(-1.0, 0.0)


def test_composite_sums_and_steps_members():
    turb = DrydenTurbulence("light", seed=2)
    gust = OneMinusCosineGust(1.0, 2.0, [0.0, 0.0, 4.0])
    comp = CompositeWind([ConstantWind([5.0, 0.0, 0.0]), turb, gust])
    g0 = np.array(turb.gust_body())
    np.testing.assert_allclose(comp.wind_ned(2.0, P0, 20.0), g0 + [5.0, 0.0, 4.0])
    comp.step(0.01)
    assert not np.allclose(turb.gust_body(), g0)
    np.testing.assert_allclose(comp.wind_ned(0.0, P0, 20.0), np.array(turb.gust_body()) + [5.0, 0.0, 0.0])
    with pytest.raises(ConfigError):
        CompositeWind([object()])


# --- wind estimates ------------------------------------------------------------------------------

def test_truth_estimate_is_a_copy():
    w = np.array([1.0, 2.0, 3.0])
    est = WindEstimator.truth().estimate(0.0, w, 0.01)
    np.testing.assert_array_equal(est, w)
    est[0] = 0.0
    assert w[0] == 1.0


@pytest.mark.parametrize("dt", [0.001, 0.01])
def test_lagged_reaches_63_percent_at_tau(dt):
    tau = 2.0
    est = WindEstimator.lagged(tau)
    assert np.all(est.estimate(0.0, np.zeros(3), dt) == 0.0)  # starts converged on its input
    target = np.array([4.0, -2.0, 1.0])
    n = int(round(tau / dt))
    for k in range(1, n + 1):
        y = est.estimate(k * dt, target, dt)
    np.testing.assert_allclose(y, (1.0 - math.exp(-1.0)) * target, rtol=1e-9)
    for k in range(n):  # and converges
        y = est.estimate(0.0, target, dt)
    np.testing.assert_allclose(y, (1.0 - math.exp(-2.0)) * target, rtol=1e-9)


def test_lagged_initial_value_and_reset():
    est = WindEstimator.lagged(1.0, initial_ned=[0.0, 0.0, 0.0])
    y = est.estimate(0.0, np.array([10.0, 0.0, 0.0]), 1.0)
    assert y[0] == pytest.approx(10.0 * (1.0 - math.exp(-1.0)))
    est.reset()
    y = est.estimate(0.0, np.array([10.0, 0.0, 0.0]), 0.5)
    assert y[0] == pytest.approx(10.0 * (1.0 - math.exp(-0.5)))


def test_horizontal_zeroes_down_and_composes_with_lag():
    w = np.array([3.0, 4.0, 2.5])
    np.testing.assert_array_equal(WindEstimator.horizontal().estimate(0.0, w, 0.01), [3.0, 4.0, 0.0])
    est = WindEstimator.horizontal() + WindEstimator.lagged(1.0)
    assert est.kinds == ("horizontal", "lagged")
    est.estimate(0.0, np.zeros(3), 0.01)
    for _ in range(100):
        y = est.estimate(0.0, w, 0.01)
    np.testing.assert_allclose(y, (1.0 - math.exp(-1.0)) * np.array([3.0, 4.0, 0.0]), rtol=1e-9)
    assert y[2] == 0.0


def test_noisy_estimate_statistics_and_reproducibility():
    w = np.array([5.0, -1.0, 0.0])
    est = WindEstimator.noisy(0.5, seed=4)
    e = np.array([est.estimate(0.0, w, 0.01) for _ in range(20000)]) - w
    assert e.std(axis=0) == pytest.approx([0.5, 0.5, 0.5], rel=0.03)
    assert np.all(np.abs(e.mean(axis=0)) < 0.02)
    e2 = np.array([WindEstimator.noisy(0.5, seed=4).estimate(0.0, w, 0.01) for _ in range(1)]) - w
    np.testing.assert_array_equal(e2[0], e[0])
    # correlated (Gauss-Markov) error: same sigma, lag-one correlation exp(-dt/tau)
    gm = WindEstimator.noisy([0.3, 0.3, 0.0], seed=9, tau_s=0.5)
    e = np.array([gm.estimate(0.0, w, 0.01) for _ in range(100000)]) - w
    assert e[:, 0].std() == pytest.approx(0.3, rel=0.1)
    assert np.all(e[:, 2] == 0.0)
    rho = np.corrcoef(e[:-1, 0], e[1:, 0])[0, 1]
    assert rho == pytest.approx(math.exp(-0.02), abs=0.005)


def test_parse_spec():
    est = WindEstimator.parse("horizontal + lagged(2.5) + noisy(0.2, 3)", seed=1)
    assert est.kinds == ("horizontal", "lagged", "noisy")
    assert WindEstimator.parse("truth").kinds == ()
    assert "lagged(2.5)" in repr(est)
    for bad in ("", "laggy(2)", "lagged", "lagged(x)", "noisy(1,2,3)", "lagged(2"):
        with pytest.raises(ConfigError):
            WindEstimator.parse(bad)
    with pytest.raises(ConfigError):
        WindEstimator.lagged(-1.0)


def test_random_streams_are_spawned_children_reproducible_and_distinct():
    draws = {name: random_stream(7, name).standard_normal(4) for name in RANDOM_STREAMS}
    for i, name in enumerate(RANDOM_STREAMS):
        np.testing.assert_array_equal(draws[name], random_stream(7, name).standard_normal(4))
        child = np.random.SeedSequence(7).spawn(len(RANDOM_STREAMS))[i]
        np.testing.assert_array_equal(draws[name], np.random.default_rng(child).standard_normal(4))
    names = list(draws)
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            assert np.max(np.abs(draws[names[a]] - draws[names[b]])) > 1e-3, (names[a], names[b])
    # neighbouring seeds share no stream (with seed + 1 per stream, seed 7's wind estimate was seed 8's turbulence)
    assert not np.allclose(random_stream(7, "wind_estimate").standard_normal(4),
                           random_stream(8, "turbulence").standard_normal(4))
    # a campaign's child sequence spawns the same way
    seq = np.random.SeedSequence(11).spawn(3)[2]
    np.testing.assert_array_equal(random_stream(seq, "sensors").standard_normal(3),
                                  np.random.default_rng(seq.spawn(4)[3]).standard_normal(3))
    with pytest.raises(ConfigError, match="stream"):
        random_stream(0, "gusts")


@pytest.mark.parametrize("make", [
    lambda: ConstantWind([3.0, -2.0, 0.5]),
    lambda: DrydenTurbulence("moderate", seed=4),
    lambda: OneMinusCosineGust(0.013, 0.02, [0.0, 4.0, 1.0]),
    lambda: CompositeWind([ConstantWind([0.0, 8.0, 0.0]), DrydenTurbulence("light", seed=9),
                           OneMinusCosineGust(0.05, 0.1, [2.0, 0.0, 0.0])]),
])
def test_fill_gives_what_stepping_gives(make):
    """A whole control period's wind at once (fill_wind, what the built-in plant uses) is the
    wind_ned-then-step sequence, period after period, including a changing airspeed and attitude."""
    from fwctl.model.rotation import euler_to_R
    from fwctl.sim.environment import fill_wind

    a, b = make(), make()
    dt, n = 0.001, 10
    block = np.empty((3, n))
    for k in range(30):
        t0, va, R = k * n * dt, 20.0 + 0.3 * k, euler_to_R(0.02 * k, -0.01 * k, 0.1 * k)
        stepped = np.empty((3, n))
        for i in range(n):
            stepped[:, i] = a.wind_ned(t0 + i * dt, P0, va, R)
            a.step(dt)
        fill_wind(b, t0, P0, va, R, dt, block)
        np.testing.assert_allclose(block, stepped, rtol=0, atol=1e-13)


def test_fill_wind_samples_a_model_without_fill_step_by_step():
    class Ramp:  # a user's wind model: only the protocol's two methods
        def __init__(self):
            self.t = 0.0

        def wind_ned(self, t_s, p_ned, airspeed_m_s, R=None):
            return np.array([self.t, 2.0 * t_s, 0.0])

        def step(self, dt_s):
            self.t += dt_s

    from fwctl.sim.environment import fill_wind

    out = fill_wind(Ramp(), 1.0, P0, 20.0, None, 0.5, np.empty((3, 3)))
    np.testing.assert_allclose(out, [[0.0, 0.5, 1.0], [2.0, 3.0, 4.0], [0.0, 0.0, 0.0]])
