"""Closed-loop flights: tracking in calm air and in wind, the paper's sampling trend, robustness,
the rate-loop deployment, interruption and the CLI's errors. Metrics come from the written MCAP
through fwctl.score, so each test is a plan → sim → score round trip."""

import math

import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from fwctl.io.mcap import read_artifact
from fwctl.io import topics
from fwctl.plan.planner import make_plan
from fwctl.io.flight_artifact import load_flight
from fwctl.score.metrics import compute_metrics
from fwctl.sim.closed_loop import Scenario
from fwctl.sim.plant import perturbed_aircraft
from fwctl.sim.runner import simulate


def _fly(tmp_path, plan, name="f", skip_s=10.0, **scn):
    scn.setdefault("duration_s", 25.0)
    scn.setdefault("sensor_noise", False)
    plant = scn.pop("plant_aircraft", None)
    out = simulate(plan, Scenario(**scn), tmp_path / f"{name}.mcap", plant_aircraft=plant)
    m = compute_metrics(load_flight(out.path), skip_s=skip_s)
    return out, {k: v.value for k, v in m.items()}


def _straight(ac, V):
    return make_plan(ac, waypoints=np.array([[0.0, 0.0, -100.0], [600.0, 0.0, -100.0], [1500.0, 0.0, -100.0]]),
                     airspeed_m_s=V)


AIRCRAFT = [("aerosonde", 22.0), ("advanced_plane", 16.0), ("x8", 18.0)]


@pytest.mark.parametrize("name,V", AIRCRAFT)
def test_zero_wind_turn_tracks_within_1m(tmp_path, name, V):
    ac = load_aircraft(name)
    plan = make_plan(ac, shape="circle", airspeed_m_s=V, shape_options={"radius_m": 150.0})
    out, m = _fly(tmp_path, plan, sampling="time", initial_offset_ned=(0.0, 5.0, -3.0))
    assert out.stats.fallbacks == 0
    assert m["position_rmse_m"] < 1.0, m


@pytest.mark.slow
@pytest.mark.parametrize("name,V", AIRCRAFT)
def test_zero_wind_level_flight_tracks_within_1m(tmp_path, name, V):
    ac = load_aircraft(name)
    out, m = _fly(tmp_path, _straight(ac, V), sampling="time", initial_offset_ned=(0.0, 5.0, -3.0))
    assert m["position_rmse_m"] < 1.0, m


@pytest.mark.slow
@pytest.mark.parametrize("name,V", AIRCRAFT)
def test_zero_wind_spiral_tracks_within_2m(tmp_path, name, V):
    ac = load_aircraft(name)
    plan = make_plan(ac, shape="spiral", airspeed_m_s=V,
                     shape_options={"radius_m": 150.0, "turns": 2.0, "climb_rate_m_s": 1.0})
    out, m = _fly(tmp_path, plan, sampling="time", duration_s=30.0)
    assert m["position_rmse_m"] < 2.0, m


# 150 m circle in 8 m/s wind, mean airspeed error: wind-triangle < 0.5 m/s, wind-aware < 1.2 m/s
# (the paper's formula has a crosswind floor, docs/scoring.md), and 'time' (no sampling) at least
# 2 m/s worse than wind-aware's bound — the paper's trend. One flight per test (they run in parallel).
WIND_TREND_BOUNDS = {"wind-triangle": (None, 0.5), "wind-aware": (None, 1.2), "time": (1.2 + 2.0, None)}


@pytest.mark.slow
@pytest.mark.parametrize("sampling", list(WIND_TREND_BOUNDS))
@pytest.mark.parametrize("name,V", [("aerosonde", 22.0), ("x8", 18.0)])
def test_wind_sampling_trend_on_a_circle(tmp_path, name, V, sampling):
    ac = load_aircraft(name)
    plan = make_plan(ac, shape="circle", airspeed_m_s=V, shape_options={"radius_m": 150.0})
    out, m = _fly(tmp_path, plan, name=sampling, sampling=sampling, wind_ned=(0.0, 8.0, 0.0), duration_s=45.0,
                  skip_s=8.0)
    assert out.stats.fallbacks == 0
    lo, hi = WIND_TREND_BOUNDS[sampling]
    err = m["airspeed_error_mean_m_s"]
    if hi is not None:
        assert err < hi, (sampling, m)
    if lo is not None:
        assert err >= lo, (sampling, m)
    if sampling != "time":
        assert m["alpha_max_deg"] < ac.envelope.alpha_stall_deg - 3.0, m


def test_wind_triangle_in_constant_wind_fast(tmp_path, default_plan):
    plan = default_plan
    out, m = _fly(tmp_path, plan, sampling="wind-triangle", wind_ned=(0.0, 8.0, 0.0), duration_s=20.0)
    assert m["airspeed_error_mean_m_s"] < 0.5 and m["position_rmse_m"] < 1.0, m


@pytest.mark.slow
def test_injected_discontinuities_are_recovered(tmp_path):
    ac = load_aircraft("aerosonde")
    jumps = [(150.0, (0.0, 20.0, 0.0)), (400.0, (15.0, -15.0, -8.0))]
    plan = make_plan(ac, shape="circle", airspeed_m_s=22.0, shape_options={"radius_m": 150.0}, jumps=jumps)
    out, _ = _fly(tmp_path, plan, sampling="time", duration_s=45.0)
    assert out.stats.fallbacks == 0
    fl = load_flight(out.path)
    assert np.nanmax(fl.alpha_rad) < ac.alpha_stall_rad - math.radians(2.0)
    t_last = 400.0 / 22.0
    # on a closed path the offsets end when s wraps (a third jump), which the 2 s horizon previews
    t_wrap = plan.length_m / 22.0
    err = np.linalg.norm(fl.position_ned - fl.ref_position_ned, axis=1)
    window = (fl.t_s > t_last + 15.0) & (fl.t_s < t_wrap - 2.0)
    assert window.sum() > 300
    assert np.all(err[window] < 5.0)
    assert err[(fl.t_s > t_last) & (fl.t_s < t_last + 1.0)].max() > 10.0  # the jump really happened


@pytest.mark.slow
def test_perturbed_plant_stays_within_5m(tmp_path, default_plan):
    ac = load_aircraft("aerosonde")
    plan = default_plan
    for seed in (1, 2):
        truth = perturbed_aircraft(ac, scale=0.2, seed=seed)
        out, m = _fly(tmp_path, plan, name=f"p{seed}", sampling="wind-triangle", plant_aircraft=truth,
                      wind_ned=(0.0, 5.0, 0.0))
        assert m["position_rmse_m"] < 5.0, m
        assert m["alpha_max_deg"] < ac.envelope.alpha_stall_deg - 3.0, m


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["circle", "straight"])
def test_rate_loop_deployment_tracks_within_3m(tmp_path, shape, default_plan):
    ac = load_aircraft("aerosonde")
    plan = default_plan if shape == "circle" else _straight(ac, 22.0)
    out, m = _fly(tmp_path, plan, sampling="time", actuation="rates")
    assert m["position_rmse_m"] < 3.0, m


def test_interrupted_flight_leaves_a_valid_mcap(tmp_path, default_plan):
    plan = default_plan

    def stop(done, total):
        if done == 120:
            raise KeyboardInterrupt

    out = simulate(plan, Scenario(duration_s=30.0, sensor_noise=False), tmp_path / "cut.mcap", progress=stop)
    assert out.stats.interrupted and out.stats.steps == 120
    art = read_artifact(out.path)
    assert art.table(topics.STATE)["t_s"].size == 120
    assert not (tmp_path / "cut.mcap.partial").exists()


def test_too_strong_wind_is_refused(tmp_path, default_plan):
    from fwctl.errors import InfeasibleError

    plan = default_plan
    with pytest.raises(InfeasibleError, match=r"wind 25.0 m/s is not weaker than the reference airspeed 22 m/s"):
        simulate(plan, Scenario(duration_s=5.0, wind_ned=(0.0, 25.0, 0.0)), tmp_path / "x.mcap")
    assert not (tmp_path / "x.mcap").exists()


def test_cli_errors_are_one_line_exit_2(tmp_path, fwctl_cli, one_error_line):
    bad = tmp_path / "plan.mcap"
    bad.write_text("not an mcap")
    r = fwctl_cli("sim", "--plan", bad, "-o", tmp_path / "o.mcap")
    assert r.code == 2 and len(r.err.strip().splitlines()) == 1
    assert one_error_line(r.err) == f"fwctl: error: {bad}: not an MCAP file"
    r = fwctl_cli("sim", "--aircraft", "nosuchplane", "-o", tmp_path / "o.mcap")
    assert r.code == 2 and len(r.err.strip().splitlines()) == 1
    assert one_error_line(r.err).startswith("fwctl: error: unknown aircraft 'nosuchplane' (known: ")
    assert not (tmp_path / "o.mcap").exists()


@pytest.mark.slow
@pytest.mark.parametrize("name,V", [("aerosonde", 22.0), ("advanced_plane", 16.0)])
def test_identified_model_flies_the_true_aircraft(tmp_path, name, V):
    """sysid → aircraft TOML → loaded back → the NMPC with the identified model flies the true plant."""
    from fwctl.aircraft import aircraft_to_toml
    from sysid.identify import identify
    from sysid.synthetic import default_excitation, fly

    truth = load_aircraft(name)
    f = fly(truth, duration_s=150.0, seed=4, excitation=default_excitation(truth, 150.0, amplitude_scale=2.5))
    f.write_mcap(tmp_path / "id.mcap")
    ident_path = tmp_path / "identified.toml"
    ident_path.write_text(aircraft_to_toml(identify(tmp_path / "id.mcap", truth).aircraft))
    model = load_aircraft(ident_path)
    assert model.aero != truth.aero
    plan = make_plan(model, shape="circle", airspeed_m_s=V, shape_options={"radius_m": 150.0})
    out, m = _fly(tmp_path, plan, sampling="time", plant_aircraft=truth, initial_offset_ned=(0.0, 5.0, -3.0))
    assert out.stats.fallbacks == 0
    assert m["position_rmse_m"] < 1.0, m
