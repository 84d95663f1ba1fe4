"""The physical checks of an identification (sysid.checks)."""

import pytest

from fwctl.aircraft import load_aircraft
from sysid.checks import aircraft_problems, coefficient_problem


@pytest.mark.parametrize("name, estimate, base, needle", [
    ("C_D_0", -0.022, 0.03, "wrong sign"),  # the held-out fixed-wing log's values
    ("C_m_q", 83.0, -38.0, "pitch damping"),
    ("C_L_q", -349.0, 7.9, "wrong sign"),
    ("C_L_q", 349.0, 7.9, "above the plausible"),
    ("C_L_delta_e", -2.06, 0.13, "sign opposite to the base"),  # the QuadPlane log's
    ("C_l_delta_a", 12.0, 0.17, "above the plausible"),
    ("C_m_alpha", float("nan"), -2.7, "not finite"),
])
def test_unphysical_coefficients_are_named(name, estimate, base, needle):
    assert needle in coefficient_problem(name, estimate, base)


def test_physical_coefficients_pass():
    ac = load_aircraft("aerosonde")
    for name in ("C_D_0", "C_m_q", "C_L_q", "C_L_delta_e", "C_m_alpha", "C_l_p", "C_n_r", "C_n_beta"):
        v = getattr(ac.aero, name)
        assert coefficient_problem(name, v, v) == ""


def test_result_must_trim_and_have_stable_fast_modes():
    ac = load_aircraft("aerosonde")
    assert aircraft_problems(ac) == []
    (msg,) = aircraft_problems(ac.with_aero(C_m_q=60.0))
    assert "short period mode is unstable" in msg
    (msg,) = aircraft_problems(ac.with_aero(C_m_0=1.0))
    assert "trim" in msg
