"""The NMPC with the from-jsbsim model of the c172p flies JSBSim's c172p (slow: 60 s flights).

A level circle of the radius of a 30° bank at cruise and a climbing spiral, in zero wind, in a
wind of 30 % of cruise (wind-triangle sampling) and in that wind with moderate Dryden turbulence:
position RMSE after the first 10 s below 3 m (6 m in turbulence), mean |V_a − V_ref| below 1 m/s
in steady air (in turbulence the gusts' own airspeed changes, about 2 m/s, are in that mean, and
the target is on position only), α never above stall − 2°. The metrics are fwctl score's, from
the written MCAP.
"""

import math

import pytest

from fwctl.aircraft import load_aircraft
from fwctl.io.flight_artifact import load_flight
from fwctl.plan.planner import make_plan
from fwctl.score.metrics import compute_metrics
from fwctl.sim.closed_loop import Scenario
from fwctl.sim.jsbsim_plant import JSBSimPlant
from fwctl.sim.runner import simulate

MODEL, PLANT = "c172p", "jsbsim:c172p"
HOME = (47.397742, 8.545594, 0.0)  # at sea level: the plans' 300 m is the files' conversion altitude
WINDS = {"calm": (0.0, None, 3.0), "wind30": (0.3, None, 3.0), "wind30_dryden": (0.3, "moderate", 6.0)}


def fly_case(tmp_path, aircraft, plant_spec, shape, wind_fraction, turbulence, *, duration_s=60.0, seed=0):
    """One flight of the done-when grid; returns the fwctl score metrics (after 10 s)."""
    V = aircraft.envelope.cruise_airspeed_m_s
    radius = V * V / (aircraft.environment.gravity_m_s2 * math.tan(math.radians(30.0)))
    opts = {"radius_m": radius}
    if shape == "spiral":
        opts.update(turns=2.0, climb_rate_m_s=2.0)
    plan = make_plan(aircraft, shape=shape, airspeed_m_s=V, altitude_m=300.0, shape_options=opts)
    scn = Scenario(duration_s=duration_s, wind_ned=(0.0, wind_fraction * V, 0.0), turbulence=turbulence,
                   sampling="wind-triangle", plant_dt_s=1.0 / 120.0, seed=seed)
    out = simulate(plan, scn, tmp_path / f"{shape}.mcap", home=HOME,
                   plant=JSBSimPlant(plant_spec, dt_s=scn.plant_dt_s, home_lla=HOME))
    m = compute_metrics(load_flight(out.path), skip_s=10.0)
    return out, {k: v.value for k, v in m.items()}


# The circle in steady air (calm and 30 % wind) is flown by the example's test with the same
# aircraft, circle, wind and limits (tests/test_examples.py::test_jsbsim_any_aircraft_and_the_sysid_chain,
# 20 s flights); here the circle in turbulence and the spiral in every wind, 60 s each.
CASES = [("circle", "wind30_dryden")] + [("spiral", wind) for wind in WINDS]


@pytest.mark.slow
@pytest.mark.parametrize(("shape", "wind"), CASES)
def test_nmpc_with_the_converted_model_flies_jsbsim(tmp_path, shape, wind):
    ac = load_aircraft(MODEL)
    fraction, turbulence, rmse_max = WINDS[wind]
    out, m = fly_case(tmp_path, ac, PLANT, shape, fraction, turbulence)
    assert not out.stats.interrupted and out.stats.steps == 6000
    assert m["position_rmse_m"] < rmse_max, m
    if turbulence is None:
        assert m["airspeed_error_mean_m_s"] < 1.0, m
    assert m["alpha_max_deg"] < ac.envelope.alpha_stall_deg - 2.0, m
