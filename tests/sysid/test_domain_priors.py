"""fwctl sysid on identification flights of transient manoeuvres: the estimator's domain, priors
as pseudo-measurements, coloured-residual intervals and verdicts (issue 13)."""

import math

import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from sysid.data import load_identification_data
from sysid.identify import SysidOptions, identify
from sysid.regression import choose_domain, periodic_fraction
from sysid.synthetic import fly, transient_excitation


@pytest.fixture(scope="module")
def transient_flight(tmp_path_factory):
    """60 s of 3-2-1-1 and doublets on each surface (no multisine), light turbulence, sensor noise,
    the attitude hold banking left and right (slow trim changes)."""
    ac = load_aircraft("aerosonde")
    f = fly(ac, duration_s=60.0, seed=7, excitation=transient_excitation(ac, 60.0, amplitude_scale=1.5),
            bank_period_s=30.0)
    p = tmp_path_factory.mktemp("transient") / "transient.mcap"
    f.write_mcap(p)
    return ac, p


def test_auto_chooses_time_domain_for_transient_manoeuvres(transient_flight):
    ac, p = transient_flight
    data = load_identification_data(p, ac)
    choice = choose_domain(data, "auto")
    assert choice.domain == "time", choice
    assert choice.reason.startswith("no periodic excitation"), choice.reason
    assert choice.periodic_fraction < 0.5
    assert choose_domain(data, "time").domain == "time"
    forced = choose_domain(data, "frequency")
    assert forced.domain == "frequency" and "requested" in forced.reason


def test_auto_chooses_frequency_domain_for_a_periodic_multisine(synthetic_flight):
    flown = synthetic_flight("aerosonde", 90.0, seed=5, amplitude_scale=2.5)
    data = load_identification_data(flown.path, flown.aircraft)
    choice = choose_domain(data, "auto")
    assert choice.domain == "frequency", choice
    assert choice.periodic_fraction >= 0.75
    share, period = periodic_fraction(data)
    assert period == pytest.approx(30.0, abs=0.05)  # the default multisine's period
    assert "periodic multisine" in choice.reason


def test_periodic_fraction_ignores_slow_trim_changes(transient_flight):
    """A slow periodic trim change (a 20 s square wave on the aileron, as repeated banks command)
    is no excitation: with the transient manoeuvres on top the share stays low; a periodic
    multisine gives a share near 1."""
    ac, p = transient_flight
    data = load_identification_data(p, ac)
    t = data.t_s
    base = data.inputs.copy()
    data.inputs[:, 2] = np.convolve(np.sign(np.sin(2 * np.pi * t / 20.0)), np.ones(300) / 300, "same") * 0.05 \
        + base[:, 2]
    share, _ = periodic_fraction(data)
    assert share < 0.5, share
    data.inputs[:, 2] = sum(0.01 * np.sin(2 * np.pi * k * t / 10.0 + k * k) for k in range(2, 12))
    share, period = periodic_fraction(data)
    assert share > 0.9 and period == pytest.approx(10.0, abs=0.05), (share, period)


def test_band_limited_time_domain_reduces_the_turbulence_bias(transient_flight, perturbed_base):
    """The turbulence that the mean-wind estimate leaves in alpha and beta biases plain least
    squares toward zero; the slopes fitted above 0.3 Hz are closer to the truth (roll and yaw
    derivatives, measured on this flight), though on the small Aerosonde in light turbulence still
    far from it: the verdicts must say so (test_verdicts_*)."""
    ac, p = transient_flight
    base = perturbed_base(ac)
    plain = identify(p, base, SysidOptions(domain="time", highpass_hz=0.0))
    band = identify(p, base, SysidOptions(domain="time"))
    assert band.info["domain"] == "time" and band.info["highpass_hz"] == pytest.approx(0.3)
    err = {}
    for n in ("C_l_p", "C_l_delta_a", "C_Y_beta", "C_n_beta", "C_n_delta_r"):
        t = getattr(ac.aero, n)
        err[n] = (abs(plain.row(n).estimate - t) / abs(t), abs(band.row(n).estimate - t) / abs(t))
    assert sum(b for _, b in err.values()) < sum(a for a, _ in err.values()), err
    # measured on this flight: C_l_p −65 % → −31 %, C_l_delta_a −59 % → −27 %, C_n_beta −90 % → −6 %
    assert all(err[n][1] < 0.6 * err[n][0] for n in ("C_l_p", "C_l_delta_a", "C_n_beta")), err


def test_fuse_with_prior_is_the_weighted_pseudo_measurement():
    from sysid.regression import fuse_with_prior

    # scalar: the inverse-variance weighted mean, the data's share of the information
    th, C, share = fuse_with_prior(np.array([1.0]), np.array([[0.25]]), np.array([3.0]), np.array([1.0]))
    assert th[0] == pytest.approx((1.0 / 0.25 + 3.0) / (1 / 0.25 + 1)) and C[0, 0] == pytest.approx(0.2)
    assert share[0] == pytest.approx(0.8)
    # a direction the data do not see (singular covariance): the prior alone holds it
    cov = np.array([[1e-4, 0.0], [0.0, 0.0]])
    th, C, share = fuse_with_prior(np.array([2.0, 99.0]), cov, np.array([0.0, 5.0]), np.array([1.0, 0.5]))
    assert th[1] == pytest.approx(5.0) and C[1, 1] == pytest.approx(0.25) and share[1] == pytest.approx(0.0)
    assert share[0] > 0.999 and th[0] == pytest.approx(2.0, rel=1e-3)


def test_fixed_terms_and_contradicted_priors(transient_flight):
    """--fix holds a coefficient at the given value; a prior far from what the data say is flagged."""
    ac, p = transient_flight
    wrong = ac.with_aero(C_l_p=3.0 * ac.aero.C_l_p, C_Y_p=0.4)
    res = identify(p, wrong, SysidOptions(fixed=(("C_Y_p", 0.0),)))
    r = res.row("C_Y_p")
    assert r.estimate == 0.0 and r.verdict == "fixed" and res.aircraft.aero.C_Y_p == 0.0
    lp = res.row("C_l_p")
    assert lp.prior_contradicted and lp.data_share > 0.9
    assert any(w.startswith("C_l_p: the prior") and "contradicted" in w for w in res.warnings)
    from fwctl.errors import ConfigError

    with pytest.raises(ConfigError):
        identify(p, wrong, SysidOptions(fixed=(("C_Q_x", 0.0),)))


def test_verdicts_and_first_line_say_untrustworthy(transient_flight, perturbed_base, tmp_path):
    """On 60 s of transient manoeuvres in light turbulence the small Aerosonde's longitudinal
    derivatives are far off (see test_band_limited_*): the identification must say it is not to
    be trusted — on the first line of its output, and by exit code 3 under --strict."""
    from click.testing import CliRunner

    from fwctl.aircraft import aircraft_to_toml
    from fwctl.cli.main import cli

    ac, p = transient_flight
    res = identify(p, perturbed_base(ac))
    assert not res.assessment.trustworthy
    assert res.assessment.headline.startswith("sysid: UNTRUSTWORTHY")
    verdicts = {r.name: r.verdict for r in res.table}
    assert set(verdicts.values()) <= {"trust", "coarse", "prior-dominated", "fixed"}
    # every primary more than 10 % off is not 'trust'
    for name in ("C_L_alpha", "C_m_alpha", "C_m_q", "C_l_p", "C_n_beta", "C_Y_beta"):
        t = getattr(ac.aero, name)
        if abs(res.row(name).estimate - t) > 0.10 * abs(t):
            assert verdicts[name] != "trust", (name, res.row(name))
    base = tmp_path / "base.toml"
    base.write_text(aircraft_to_toml(perturbed_base(ac)))
    out = tmp_path / "o.toml"
    r = CliRunner().invoke(cli, ["sysid", str(p), "--base", str(base), "-o", str(out)])
    assert r.exit_code == 0
    assert r.output.splitlines()[0].startswith(f"fwctl: warning: {p}: sysid: UNTRUSTWORTHY"), r.output[:300]
    assert out.exists()
    out2 = tmp_path / "o2.toml"
    r = CliRunner().invoke(cli, ["sysid", str(p), "--base", str(base), "-o", str(out2), "--strict"])
    assert r.exit_code == 3
    assert r.output.splitlines()[0].startswith(f"fwctl: error: {p}: sysid: UNTRUSTWORTHY"), r.output[:300]
    assert not out2.exists()


def test_residual_autocorrelation_covariance_widens_for_coloured_residuals():
    from sysid.regression import residual_autocorrelation_covariance

    rng = np.random.default_rng(0)
    n = 4000
    x = np.convolve(rng.standard_normal(n), np.ones(50) / 50, "same")
    X = np.column_stack([np.ones(n), x])
    white = rng.standard_normal(n)
    coloured = np.convolve(rng.standard_normal(n), np.ones(50) / np.sqrt(50), "same")
    for e, lo, hi in ((white, 0.7, 1.4), (coloured, 10.0, 1e9)):
        mk = residual_autocorrelation_covariance(X, e, 400)
        plain = float(e @ e) / n * np.linalg.inv(X.T @ X)
        ratio = mk[1, 1] / plain[1, 1]
        assert lo < ratio < hi, ratio


def test_residual_check_names_the_term_a_model_lacks(transient_flight):
    """The residual check on the flight's own samples: a residual made of an unmodelled throttle
    term (+ white noise) is flagged as throttle structure in that group only; a white residual is
    not flagged and has a one-sample correlation time; a negligible residual is never flagged."""
    from types import SimpleNamespace

    from sysid.residuals import residual_report

    ac, p = transient_flight
    data = load_identification_data(p, ac)
    rng = np.random.default_rng(3)
    n = len(data)
    measured = rng.standard_normal(n)  # unit variance: the residuals below are 5-10 % of it
    throttle = data.inputs[:, 0] - data.inputs[:, 0].mean()
    thr = 0.2 * throttle / throttle.std() + 0.1 * rng.standard_normal(n)
    fits = {"C_m": SimpleNamespace(residual=thr, measured=measured),
            "C_l": SimpleNamespace(residual=0.3 * rng.standard_normal(n), measured=measured),
            "C_n": SimpleNamespace(residual=0.01 * throttle / throttle.std(), measured=measured)}
    rep = residual_report(fits, data, {})
    assert rep["C_m"].flags[0] == "throttle" and rep["C_m"].shares["throttle"] > 0.6
    assert "propulsive" in rep["C_m"].warning() and rep["C_m"].warning().startswith("C_m:")
    assert rep["C_l"].flags == () and rep["C_l"].warning() is None
    assert rep["C_l"].correlation_time_s == pytest.approx(1.0 / data.rate_hz)
    assert rep["C_n"].flags == ()  # all throttle, but 0.01 % of the measured variance


def test_residual_check_raises_no_false_alarm_on_a_model_with_the_right_structure(transient_flight):
    """fwctl's own aircraft flown by fwctl's own model in light turbulence: every group's
    structure is the fitted one, so the check reports every group and flags none (the gusts' α
    and β errors correlate with α̇ and α·β, but below the flagging share)."""
    ac, p = transient_flight
    res = identify(p, ac, SysidOptions(domain="time"))
    rep = res.info["residuals"]
    assert set(rep) == {"C_L", "C_D", "C_Y", "C_l", "C_m", "C_n"}
    assert all(r["flags"] == [] for r in rep.values()), {g: (r["unexplained_share"], r["shares"]) for g, r in rep.items()}
    assert not any("the model is too simple" in w for w in res.warnings)
