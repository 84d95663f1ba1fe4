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
    assert choice.periodic_fraction >= 0.5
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
