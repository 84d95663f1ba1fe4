import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from fwctl.errors import ConfigError
from fwctl.model.layout import INPUT
from fwctl.sim.excitation import (Doublet, Maneuver3211, Multisine, SampledExcitation, campaign_airspeeds,
                                  default_excitation, orthogonal_multisines)


def test_doublet_and_3211_shapes():
    d = Doublet("delta_e", 0.1, 1.0, 0.5)
    ie = INPUT.index("delta_e")
    assert d(0.9)[ie] == 0.0 and d(1.2)[ie] == 0.1 and d(1.7)[ie] == -0.1 and d(2.01)[ie] == 0.0
    m = Maneuver3211("delta_a", 0.2, 0.0, 1.0)
    ia = INPUT.index("delta_a")
    vals = [m(t)[ia] for t in (0.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5)]
    assert vals == [0.2, 0.2, -0.2, -0.2, 0.2, -0.2, 0.0]
    assert m(2.5)[ie] == 0.0


def test_composition_adds_channels():
    s = Doublet("delta_e", 0.1, 0.0, 1.0) + Maneuver3211("delta_r", 0.05, 0.0, 1.0) + Doublet("delta_e", 0.1, 0.0, 1.0)
    u = s(0.5)
    assert u[INPUT.index("delta_e")] == pytest.approx(0.2)
    assert u[INPUT.index("delta_r")] == pytest.approx(0.05)
    assert s.sample(np.array([0.5, 10.0])).shape == (2, 4)


def test_schroeder_multisine_low_peak_factor_and_zero_mean():
    f = tuple(k / 20.0 for k in range(2, 30))
    m = Multisine("delta_e", f, tuple([1.0] * len(f)), 0.0, 20.0)
    assert m.peak_factor < 1.8  # all-zero phases would give sqrt(2*K)/sqrt(2)... ≈ 5.3
    t = np.arange(0, 20.0, 0.01)
    x = np.array([m.value(s) for s in t])
    assert abs(x.mean()) < 1e-9 * len(f) + 1e-6


def test_orthogonal_multisines_are_orthogonal_and_scaled():
    sig = orthogonal_multisines({"delta_e": 0.05, "delta_a": 0.08, "delta_r": 0.03}, start_s=0.0, period_s=20.0)
    t = np.arange(0.0, 20.0, 0.01)
    u = sig.sample(t)
    e, a, r = (u[:, INPUT.index(c)] for c in ("delta_e", "delta_a", "delta_r"))
    assert np.max(np.abs(e)) == pytest.approx(0.05, rel=0.02)
    assert np.max(np.abs(a)) == pytest.approx(0.08, rel=0.02)
    corr = np.corrcoef([e, a, r])
    assert np.max(np.abs(corr - np.eye(3))) < 1e-6


def test_bad_channel_rejected():
    with pytest.raises(ConfigError):
        Doublet("elevator", 0.1, 0.0, 1.0)


def test_vectorised_sample_matches_calls():
    sig = (orthogonal_multisines({"delta_e": 0.05, "delta_a": 0.08}, start_s=1.0, period_s=10.0, repeats=2)
           + Maneuver3211("delta_r", 0.03, 2.0, 0.5) + Doublet("delta_e", 0.02, 5.0, 0.7))
    t = np.arange(0.0, 25.0, 0.013)
    assert np.allclose(sig.sample(t), np.array([sig(x) for x in t]), rtol=0, atol=1e-12)


def test_sampled_excitation_reproduces_the_signal_on_its_grid():
    sig = orthogonal_multisines({"delta_e": 0.05, "delta_a": 0.08}, start_s=1.0, period_s=10.0) \
        + Maneuver3211("delta_r", 0.03, 2.0, 0.5)
    dt, n = 0.01, 1500
    tab = sig.on_grid(dt, n)
    assert isinstance(tab, SampledExcitation) and tab.end_s == sig.end_s
    for k in (0, 1, 99, 150, 555, 1234, n - 1):
        assert np.allclose(tab(k * dt), sig(k * dt), rtol=0, atol=1e-12), k
    assert np.all(tab(n * dt) == 0.0) and np.all(tab(-1.0) == 0.0)
    assert np.any(tab(5.0) != 0.0)
    with pytest.raises(ConfigError):
        SampledExcitation(0.0, np.zeros((3, INPUT.size)), 1.0)


def test_default_excitation_excites_every_control_of_the_aircraft():
    ac = load_aircraft("aerosonde")
    t = np.arange(0.0, 120.0, 0.01)
    u = default_excitation(ac, 120.0).sample(t)
    for c in INPUT.element_names:
        assert np.ptp(u[:, INPUT.index(c)]) > 0.01, c
    assert np.all(u[t < 2.0] == 0.0)  # starts at 2 s
    # every deflection scales with amplitude_scale; peaks within the design limits (<= 8 deg elevator)
    u2 = default_excitation(ac, 120.0, amplitude_scale=2.0).sample(t)
    assert np.allclose(u2, 2.0 * u, rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(u[:, INPUT.index("delta_e")])) < np.radians(8.0) * (1 + 0.8 + 0.6)
    # a flying wing has no rudder: nothing on that channel
    x8 = load_aircraft("x8")
    assert np.all(default_excitation(x8, 120.0).sample(t)[:, INPUT.index("delta_r")] == 0.0)


def test_campaign_airspeeds_span_the_envelope():
    ac = load_aircraft("advanced_plane")
    env = ac.envelope
    for n in (3, 5):
        v = campaign_airspeeds(ac, n)
        assert len(v) == n and list(v) == sorted(v) and env.cruise_airspeed_m_s in v
        assert env.airspeed_min_m_s < v[0] and v[-1] < env.airspeed_max_m_s
    assert campaign_airspeeds(ac, 1) == (env.cruise_airspeed_m_s,)
