"""Identification from synthetic flights (sysid.synthetic) and from the real logs when present."""

import math

import numpy as np
import pytest

from fwctl.aircraft import aircraft_to_toml, load_aircraft
from fwctl.errors import LogError
from fwctl.io.px4_export import export_px4_ulog
from fwctl.model.trim import trim
from fwctl.sim.sensors import SensorModel
from fwctl.sim.excitation import default_excitation
from sysid.identify import SysidOptions, identify
from sysid.synthetic import fly, fly_campaign

PRIMARY = ("C_L_alpha", "C_L_delta_e", "C_m_alpha", "C_m_q", "C_m_delta_e", "C_Y_beta", "C_l_beta", "C_l_p",
           "C_l_delta_a", "C_n_beta", "C_n_r", "C_n_delta_r", "C_D_0")


def _quiet_sensors():
    return SensorModel(0, gyro_noise=0, accel_noise=0, airspeed_noise=0, attitude_noise=0, position_noise=0,
                       velocity_noise=0, gyro_bias=0, gyro_bias_walk=0, accel_bias=0, accel_bias_walk=0)


def _errors(result, truth):
    out = {}
    for n in PRIMARY:
        r = result.row(n)
        t = getattr(truth.aero, n)
        out[n] = (abs(r.estimate - t) / abs(t), (r.high_2sigma - r.low_2sigma) / 2 / abs(t) if r.identified
                  else math.inf, r.identified)
    return out


@pytest.fixture(scope="module")
def noisy_flight(synthetic_flight):
    flown = synthetic_flight("aerosonde", 90.0, seed=5, amplitude_scale=2.5)
    return flown.aircraft, flown.flight, flown.path


def test_perturbed_base_is_wrong_in_every_coefficient(perturbed_base):
    from fwctl.aircraft import AERO_COEFFICIENTS

    ac = load_aircraft("aerosonde")
    base = perturbed_base(ac)
    nonzero = [k for k in AERO_COEFFICIENTS if k.startswith("C_") and getattr(ac.aero, k) != 0]
    assert set(PRIMARY) <= set(nonzero)
    for k in nonzero:
        assert getattr(base.aero, k) == pytest.approx(1.2 * getattr(ac.aero, k), rel=1e-12), k
    assert base.mass == ac.mass and base.geometry == ac.geometry and base.name == ac.name


def test_noise_free_still_air_recovers_every_primary_derivative(tmp_path, perturbed_base):
    ac = load_aircraft("aerosonde")
    f = fly(ac, duration_s=60.0, turbulence=None, sensors=_quiet_sensors(), seed=1)
    f.write_mcap(tmp_path / "q.mcap")
    res = identify(tmp_path / "q.mcap", perturbed_base(ac))
    for n, (err, _, ident) in _errors(res, ac).items():
        assert ident, n
        assert err < 0.01, (n, err)


def test_identification_flight_is_flown_through_the_aircraft_actuators():
    """sysid.synthetic flies fwctl sim's plant and actuators: a slow surface rate limit in the
    aircraft file bounds the recorded surface rates (the default excitation's 3-2-1-1 steps ask
    for far more)."""
    import dataclasses

    ac = load_aircraft("aerosonde")
    slow = dataclasses.replace(ac, actuators=dataclasses.replace(ac.actuators, surface_rate_max_deg_s=20.0))
    for craft, bound_deg_s in ((ac, None), (slow, 20.0)):
        f = fly(craft, duration_s=16.0, turbulence=None, sensors=_quiet_sensors(), seed=1,
                excitation=default_excitation(craft, 16.0, amplitude_scale=2.5))
        rate = np.degrees(np.abs(np.diff(f.u[:, 1:], axis=0))) * f.rate_hz
        if bound_deg_s is None:
            assert rate.max() > 60.0  # what the manoeuvres ask for without a tight limit
        else:
            assert rate.max() <= bound_deg_s * (1 + 1e-9), rate.max()


def test_noisy_turbulent_flight_lateral_directional(noisy_flight, perturbed_base):
    """Measured on this 90 s flight (light Dryden, default sensor noise, mean-wind estimate): the
    lateral-directional primaries land within 10 % (C_n_beta 8.2 % measured); the longitudinal ones do not (see the slow
    test for the full-length numbers)."""
    ac, f, p = noisy_flight
    res = identify(p, perturbed_base(ac))
    assert res.info["domain"] == "frequency"
    errs = _errors(res, ac)
    for n in ("C_Y_beta", "C_l_beta", "C_l_p", "C_l_delta_a", "C_n_beta", "C_n_delta_r"):
        err, half_width, ident = errs[n]
        assert ident and err < 0.10, (n, err)
        assert half_width < 0.15, (n, half_width)
    # truth must lie inside (or very near) the reported 2σ interval for the identified lateral terms
    for n in ("C_l_p", "C_l_delta_a", "C_n_delta_r"):
        r = res.row(n)
        t = getattr(ac.aero, n)
        assert r.low_2sigma - 0.03 * abs(t) <= t <= r.high_2sigma + 0.03 * abs(t), n


def test_ulog_path_matches_mcap_path(noisy_flight, tmp_path, perturbed_base):
    ac, f, p = noisy_flight
    a = identify(p, perturbed_base(ac))
    out = tmp_path / "f.ulg"
    export_px4_ulog(p, ac, out)
    b = identify(out, perturbed_base(ac))
    for ra, rb in zip(a.table, b.table):
        assert ra.identified == rb.identified, ra.name
        if ra.identified:
            assert rb.estimate == pytest.approx(ra.estimate, rel=1e-3, abs=1e-6), ra.name


def test_identified_aircraft_loads_and_trims(noisy_flight, tmp_path, perturbed_base):
    ac, f, p = noisy_flight
    res = identify(p, perturbed_base(ac), SysidOptions(output_error=True))
    assert res.info["output_error"]["rms_after_rad_s"] <= res.info["output_error"]["rms_before_rad_s"]
    path = tmp_path / "id.toml"
    path.write_text(aircraft_to_toml(res.aircraft))
    back = load_aircraft(path)
    assert back.provenance.base_aircraft == "aerosonde"
    assert back.provenance.source_log == str(p)
    assert set(back.provenance.r_squared) == {"C_L", "C_D", "C_Y", "C_l", "C_m", "C_n"}
    assert back.aero.C_l_p == pytest.approx(res.row("C_l_p").estimate)
    tr = trim(back, 25.0)
    assert tr.feasible and abs(math.degrees(tr.alpha)) < 10


def test_undetermined_terms_are_estimated_with_their_prior_and_flagged(noisy_flight, perturbed_base):
    """A term the data do not determine is estimated with its base value as a prior
    pseudo-measurement: flagged (not identified, a reason, a warning), its estimate mostly the
    prior's (nearer the prior than the data alone say), the data's share of its information below
    one half."""
    ac, f, p = noisy_flight
    base = perturbed_base(ac)
    res = identify(p, base)
    kept = [r for r in res.table if not r.identified]
    assert kept, "some weak terms (e.g. C_L_q) must be flagged"
    for r in kept:
        assert r.reason and r.data_share < 0.5 and r.verdict in ("prior-dominated", "fixed"), r
        assert r.base == getattr(base.aero, r.name)
        est = next(q for g in res.fits.values() for q in g.parameters if q.name == r.name)
        if est.in_fit:
            assert abs(r.estimate - r.base) < abs(est.data_estimate - r.base), (r, est)
        else:
            assert r.estimate == r.base
        assert getattr(res.aircraft.aero, r.name) == pytest.approx(r.estimate)
        assert any(r.name in w for w in res.warnings)


# Identification campaign: the default excitation (2.5x) flown at each of several trim airspeeds
# (sysid.synthetic.fly_campaign: 3 × 300 s for the Aerosonde, 5 × 600 s for the light and slow
# advanced_plane whose lift and pitch responses are weaker against the gusts: with 5 × 300 s its
# C_m_alpha was +5.3 % ± 6.8 %), light Dryden, default sensor noise, mean-wind estimate, seed 11,
# identified together against a base file whose aerodynamic coefficients are all 20 % off.
CAMPAIGN_AIRSPEEDS = {"aerosonde": 3, "advanced_plane": 5}
CAMPAIGN_DURATION_S = {"aerosonde": 300.0, "advanced_plane": 600.0}
# Primaries that meet the target (error < 5 %, 2σ half-width < 10 %), and for the others
# the bounds that they do meet, with the measured values in the comments.
TARGET_MET = {
    "aerosonde": ("C_L_alpha", "C_m_alpha", "C_m_q", "C_m_delta_e", "C_Y_beta", "C_l_beta", "C_l_p",
                  "C_l_delta_a", "C_n_beta", "C_n_r", "C_n_delta_r", "C_D_0"),
    "advanced_plane": ("C_L_alpha", "C_m_alpha", "C_m_q", "C_m_delta_e", "C_Y_beta", "C_l_beta", "C_l_p",
                       "C_l_delta_a", "C_n_beta", "C_n_r", "C_n_delta_r", "C_D_0"),
}
# name -> (error bound, 2σ half-width bound) of the primaries that miss the target (within 5 %,
# 2σ within 10 %); each must still be identified, its 2σ interval must contain the truth (the
# miss is reported honestly), and error and half-width stay below the bounds measured here.
# C_L_delta_e: at the elevator lines δe moves together with q̂ (and α), so it shares the
# uncertainty of C_L_q, which the turbulent α leaves at ±15–50 % (with the true wind the same data
# gives ±1.6–6 %); the half-width varies by realisation between about ±15 % and ±26 %.
# Measured (seed 11) with the former stand-alone synthetic plant: aerosonde +1.8 % ± 21.9 %,
# advanced_plane +3.0 % ± 14.6 % (bounds then 3 %/25 % and 4 %/16 %); flown by fwctl sim's closed
# loop (its actuators, 1 kHz plant, SeedSequence streams): aerosonde +3.7 % ± 18.5 %,
# advanced_plane −6.2 % ± 25.5 % (the same plant with the former seed scheme: aerosonde
# −8.2 % ± 16.8 %). The bounds follow the measurement on the plant fwctl sim flies.
TARGET_NOT_MET = {
    "aerosonde": {"C_L_delta_e": (0.05, 0.20)},
    "advanced_plane": {"C_L_delta_e": (0.07, 0.27)},
}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["aerosonde", "advanced_plane"])
def test_full_target_primary_within_5_percent(name, tmp_path, perturbed_base):
    ac = load_aircraft(name)
    paths = []
    for i, f in enumerate(fly_campaign(ac, duration_s=CAMPAIGN_DURATION_S[name], n_airspeeds=CAMPAIGN_AIRSPEEDS[name],
                                       seed=11)):
        paths.append(tmp_path / f"f{i}.mcap")
        f.write_mcap(paths[-1])
    res = identify(paths, perturbed_base(ac))
    assert res.info["periods"] >= 9 * CAMPAIGN_AIRSPEEDS[name]
    errs = _errors(res, ac)
    assert set(TARGET_MET[name]) | set(TARGET_NOT_MET[name]) == set(PRIMARY)
    bad = {n: errs[n] for n in TARGET_MET[name] if not (errs[n][2] and errs[n][0] < 0.05 and errs[n][1] < 0.10)}
    assert not bad, bad
    for n, (err_bound, width_bound) in TARGET_NOT_MET[name].items():
        err, half_width, ident = errs[n]
        assert ident and err <= half_width, (n, err, half_width)  # the truth inside the 2σ interval
        assert err < err_bound and half_width < width_bound, (n, err, half_width)


@pytest.mark.slow
def test_two_sigma_intervals_cover_the_truth_over_seeds(tmp_path, perturbed_base):
    """Repeated trials (4 seeds, 150 s, light turbulence): the reported 2σ intervals of the
    primaries must contain the true value in at least 85 % of the cases (nominal 95 %)."""
    ac = load_aircraft("aerosonde")
    inside, total = 0, 0
    misses = []
    for seed in (21, 22, 23, 24):
        f = fly(ac, duration_s=150.0, seed=seed, excitation=default_excitation(ac, 150.0, amplitude_scale=2.5))
        f.write_mcap(tmp_path / f"f{seed}.mcap")
        res = identify(tmp_path / f"f{seed}.mcap", perturbed_base(ac))
        assert res.info["periods"] >= 4
        for n in PRIMARY:
            r = res.row(n)
            if not r.identified:
                continue
            t = getattr(ac.aero, n)
            total += 1
            if r.low_2sigma <= t <= r.high_2sigma:
                inside += 1
            else:
                misses.append((seed, n, r.estimate, r.low_2sigma, r.high_2sigma, t))
    assert total >= 40
    assert inside >= 0.85 * total, misses


def test_quadplane_telemetry_gives_coarse_table(shared_log):
    res = identify(shared_log("fw_quadplane_sitl_ap310.tlog"), load_aircraft("aerosonde"))
    assert len(res.table) >= 25
    assert res.data.rate_hz < 20
    assert any(w.startswith(f"coarse: data at {res.data.rate_hz:.1f} Hz (telemetry rate)") for w in res.warnings)
    assert all(np.isfinite(r.estimate) for r in res.table)


@pytest.mark.parametrize("name", ["px4_sitl_events.ulg", "ap_copter_apm2013.tlog", "px4_quad_corrupt_msgid.ulg"])
def test_multicopter_and_corrupt_logs_refused_cleanly(name, shared_log):
    path = shared_log(name)
    with pytest.raises(LogError) as info:
        identify(path, load_aircraft("aerosonde"))
    assert str(info.value) == (f"{path}: multicopter log: fwctl sysid identifies fixed-wing aerodynamics and this "
                               "vehicle never flew as a fixed wing")
