"""fwctl's trim of a JSBSim FDM against JSBSim's own trim (FGTrim), and its turning and failing cases."""

import math

import numpy as np
import pytest

from fwctl.errors import InfeasibleError
from fwctl.jsbsim.fdm import open_fdm
from fwctl.jsbsim.model_files import resolve_model
from fwctl.jsbsim.trim import jsbsim_simple_trim, trim_jsbsim


@pytest.fixture(scope="module")
def c172p():
    return open_fdm(resolve_model("c172p"))


def test_straight_trim_agrees_with_jsbsims_own(c172p):
    ours = trim_jsbsim(c172p, 50.0)
    theirs = jsbsim_simple_trim(c172p, 50.0)
    assert abs(math.degrees(ours.alpha - theirs.alpha)) < 0.02
    assert abs(math.degrees(ours.u[1] - theirs.u[1])) < 0.02  # elevator, internal convention
    assert abs(ours.u[0] - theirs.u[0]) < 0.003
    assert np.abs(ours.accel_residual_m_s2).max() < 1e-5 and np.abs(ours.angular_residual_rad_s2).max() < 1e-6


def test_climbing_turn_is_steady_and_coordinated(c172p):
    V, rate, gamma = 50.0, math.radians(6.0), math.radians(3.0)
    tr = trim_jsbsim(c172p, V, turn_rate_rad_s=rate, flight_path_rad=gamma)
    # zero lateral force in wind axes: the wind-axis bank of a coordinated turn, tan mu = V cos(gamma) psidot / g
    g = c172p["accelerations/gravity-ft_sec2"] * 0.3048
    assert math.degrees(tr.bank_mu) == pytest.approx(math.degrees(math.atan(V * math.cos(gamma) * rate / g)), abs=0.3)
    assert tr.throttle > trim_jsbsim(c172p, V).throttle  # climbing and turning costs power
    assert np.abs(tr.accel_residual_m_s2).max() < 1e-5


def test_too_fast_is_a_one_line_infeasible_error(c172p):
    with pytest.raises(InfeasibleError) as err:
        trim_jsbsim(c172p, 120.0)
    msg = str(err.value)
    assert "cannot be trimmed at 120 m/s" in msg and "throttle at its limit" in msg and "\n" not in msg
