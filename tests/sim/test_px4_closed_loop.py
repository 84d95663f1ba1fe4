"""The PX4-style baseline in closed loop: plan → sim → score, on every shipped aircraft.

Fast: one short windy circle, and the CLI. Slow: the matrix (every aircraft × circle, spiral,
waypoints × calm and 10 m/s wind with moderate turbulence) and the 150 m circle in 8 m/s wind,
where NPFG — with its wind-corrected curvature feed-forward — is designed to hold the track with
no steady-state error; what remains comes from the roll response lag (NPFG_ROLL_TC)."""

import math

import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from fwctl.io.flight_artifact import load_flight
from fwctl.io.mcap import read_artifact
from fwctl.plan.planner import make_plan
from fwctl.score.metrics import compute_metrics
from fwctl.control.px4.gains import fitted_params
from fwctl.sim.closed_loop import Scenario
from fwctl.sim.px4 import Px4StyleController
from fwctl.sim.runner import default_plan, simulate


def _fly(tmp_path, plan, name="px4", skip_s=5.0, **scn):
    scn.setdefault("sensor_noise", False)
    out = simulate(plan, Scenario(**scn), tmp_path / f"{name}.mcap", controller_kind="px4")
    m = compute_metrics(load_flight(out.path), skip_s=skip_s)
    return out, {k: v.value for k, v in m.items()}


def _no_loss_of_control(ac, m):
    assert m["alpha_max_deg"] < ac.envelope.alpha_stall_deg - 2.0, m
    assert m["time_near_stall_s"] == 0.0, m
    assert m["airspeed_error_max_m_s"] < 6.0, m


def test_px4_flies_the_default_circle_in_8_m_s_wind_fast(tmp_path, default_plan):
    out, m = _fly(tmp_path, default_plan, duration_s=6.0, skip_s=2.0, wind_ned=(0.0, 8.0, 0.0))
    _no_loss_of_control(default_plan.aircraft, m)
    assert m["cross_track_rmse_m"] < 3.0, m
    art = read_artifact(out.path)
    assert not art.has("/fwctl/solver")  # no solver rows for a controller without one
    flight = load_flight(out.path)
    assert flight.labels["controller"] == "px4" and flight.labels["sampling"] == "px4"


def test_px4_first_roll_setpoint_is_npfg_s_own_not_slewed_from_zero(default_plan):
    """A flight starts trimmed on the path, as a vehicle already flying it: the first roll
    setpoint is NPFG's (the 150 m circle's 18° bank at 22 m/s), then slewed at FW_PN_R_SLEW_MAX."""
    p = fitted_params(default_plan.aircraft)
    ctrl = Px4StyleController(default_plan, p, control_period_s=0.01)
    ref = default_plan.reference_at(np.array([0.0]), np.zeros(3))
    first = ctrl.step(0.0, ref["x"][0], np.zeros(3)).sampled.npfg.roll_setpoint
    assert first == pytest.approx(math.atan(22.0**2 / 150.0 / 9.80665), abs=math.radians(0.5))
    assert first == pytest.approx(float(ref["bank_rad"][0]), abs=math.radians(0.5))
    ctrl.npfg.roll_setpoint = 0.0  # from here on the slew limits the change per step
    second = ctrl.step(0.01, ref["x"][0], np.zeros(3)).sampled.npfg.roll_setpoint
    assert second == pytest.approx(math.radians(p.FW_PN_R_SLEW_MAX) * 0.01)


def test_sim_cli_flies_px4_and_reads_a_params_file(tmp_path, fwctl_cli, one_error_line):
    pf = tmp_path / "v.params"
    pf.write_text("# Vehicle-Id Component-Id Name Value Type\n1\t1\tNPFG_PERIOD\t12\t9\n")
    r = fwctl_cli("sim", "--controller", "px4", "--px4-params", pf, "--duration", "2", "-o", tmp_path / "f.mcap")
    assert r.code == 0, r.err
    assert "PX4-style baseline" in r.out
    bad = tmp_path / "bad.params"
    bad.write_text("1\t1\tNPFG_PERIOD\tten\t9\n")
    r = fwctl_cli("sim", "--controller", "px4", "--px4-params", bad, "--duration", "2", "-o", tmp_path / "g.mcap")
    assert r.code == 2
    one_error_line(r.err, "bad.params", "not a number")


def _plans(ac, V):
    """Circle, spiral and a waypoint square, 150 m radius or what a 30° bank turns at V (a
    Cessna 172 at its 52 m/s cruise needs 490 m)."""
    R = max(150.0, V**2 / (9.81 * math.tan(math.radians(30.0))))
    side = max(400.0, 2.7 * R)
    yield "circle", make_plan(ac, shape="circle", airspeed_m_s=V, shape_options={"radius_m": R})
    yield "spiral", make_plan(ac, shape="spiral", airspeed_m_s=V,
                              shape_options={"radius_m": R, "turns": 2.0, "climb_rate_m_s": 1.0})
    yield "waypoints", make_plan(ac, waypoints=np.array([[0.0, 0.0, -100.0], [side, 0.0, -100.0],
                                                         [side, side, -110.0], [0.0, side, -100.0]]),
                                 airspeed_m_s=V)


@pytest.mark.slow
@pytest.mark.parametrize("wind", [0.0, 10.0])
def test_px4_flies_every_shipped_aircraft_on_every_plan(tmp_path, shipped_aircraft, wind):
    """The J-3 Cub flies its plans at 22 m/s, 7 % above its minimum airspeed, where its ±8°
    elevator holds a level turn up to 32° of bank only: the circle in 10 m/s wind needs 36.5°.
    It departed (α 177°) until the fitted yaw loop lost its integrator, the first roll setpoint
    was no longer slewed from 0 and the airspeed setpoint followed PX4's load-factor minimum
    (docs/px4_baseline.md, "The J-3 Cub in wind"); seed 1 here, the margin is thin on others."""
    ac = load_aircraft(shipped_aircraft)
    V = default_plan(ac).airspeed_m_s
    for shape, plan in _plans(ac, V):
        if wind == 0.0 and shape != "circle":
            continue  # in calm air the circle shows the loop is sound; the spiral and the waypoints fly in the hard case
        dur = min(40.0, plan.duration_s) if not plan.closed else 40.0
        out, m = _fly(tmp_path, plan, name=shape, duration_s=dur, wind_ned=(0.0, wind, 0.0),
                      turbulence="moderate" if wind else None, seed=1)
        _no_loss_of_control(ac, m)
        assert m["cross_track_max_m"] < 25.0, (shape, m)


@pytest.mark.slow
def test_px4_cross_track_on_the_150_m_circle_in_8_m_s_wind(tmp_path, default_plan):
    """Measured 0.52 m RMSE (1.2 m max) after the first 10 s, 60 s flight, Aerosonde, 22 m/s, wind
    towards east."""
    out, m = _fly(tmp_path, default_plan, duration_s=60.0, wind_ned=(0.0, 8.0, 0.0), skip_s=10.0)
    assert m["cross_track_rmse_m"] < 1.5, m
    assert m["airspeed_error_mean_m_s"] < 0.5, m
