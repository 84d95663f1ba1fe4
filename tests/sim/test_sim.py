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
from fwctl.model.layout import INPUT, STATE, rotation_from_state
from fwctl.model.rotation import R_to_euler
from fwctl.model.trim import trim
from fwctl.sim.closed_loop import ClosedLoop, Scenario
from fwctl.sim.excitation import Doublet, default_excitation
from fwctl.sim.stabilizer import AttitudeHoldStabilizer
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
def test_identified_model_flies_the_true_aircraft(tmp_path, name, V, perturbed_base):
    """sysid → aircraft TOML → loaded back → the NMPC with the identified model flies the true plant."""
    from fwctl.aircraft import aircraft_to_toml
    from sysid.identify import identify
    from sysid.synthetic import fly

    truth = load_aircraft(name)
    f = fly(truth, duration_s=150.0, seed=4, excitation=default_excitation(truth, 150.0, amplitude_scale=2.5))
    f.write_mcap(tmp_path / "id.mcap")
    ident_path = tmp_path / "identified.toml"
    ident_path.write_text(aircraft_to_toml(identify(tmp_path / "id.mcap", perturbed_base(truth)).aircraft))
    model = load_aircraft(ident_path)
    assert model.aero != truth.aero
    plan = make_plan(model, shape="circle", airspeed_m_s=V, shape_options={"radius_m": 150.0})
    out, m = _fly(tmp_path, plan, sampling="time", plant_aircraft=truth, initial_offset_ned=(0.0, 5.0, -3.0))
    assert out.stats.fallbacks == 0
    assert m["position_rmse_m"] < 1.0, m


class _Rows:
    """A recorder keeping what the closed loop hands it."""

    def __init__(self):
        self.rows = []

    def record(self, **kw):
        self.rows.append(kw)

    def log(self, t, text):
        raise AssertionError(f"unexpected log at {t}: {text}")


def test_stabilizer_signs_follow_the_conventions():
    ac = load_aircraft("aerosonde")
    tr = trim(ac, 22.0)
    stab = AttitudeHoldStabilizer(ac, tr, bank_deg=0.0)
    base = stab.step(0.0, tr.x, np.zeros(3)).u
    np.testing.assert_allclose(base, tr.u, atol=1e-9)  # at trim: the trim input
    x = tr.x.copy()
    x[STATE.slice("omega")] = (0.0, 0.2, 0.0)  # pitching up -> trailing edge down (+δe)
    assert stab.step(0.0, x, np.zeros(3)).u[INPUT.index("delta_e")] > base[INPUT.index("delta_e")]
    x = tr.x.copy()
    x[STATE.slice("omega")] = (0.3, 0.0, 0.0)  # rolling right -> left aileron command (−δa)
    assert stab.step(0.0, x, np.zeros(3)).u[INPUT.index("delta_a")] < base[INPUT.index("delta_a")]
    # a tail wind of 2 m/s is 2 m/s less airspeed: more throttle
    v = STATE.get(tr.x, "v")
    wind = 2.0 * v / np.linalg.norm(v)
    assert stab.step(0.0, tr.x, wind).u[INPUT.index("delta_t")] == pytest.approx(
        base[INPUT.index("delta_t")] + stab.gains.k_v * 2.0, rel=1e-6)


def test_closed_loop_flies_the_stabilizer_with_excitation_on_its_commands():
    """The same block diagram as fwctl sim with the identification autopilot: from trim, an
    elevator doublet on the commands, then back to trim attitude and airspeed while the roll
    follows the bank reference."""
    ac = load_aircraft("aerosonde")
    tr = trim(ac, 22.0)
    stab = AttitudeHoldStabilizer(ac, tr, bank_deg=10.0, bank_period_s=40.0)
    exc = Doublet("delta_e", 0.05, 2.0, 0.5)
    rec = _Rows()
    loop = ClosedLoop(Scenario(duration_s=30.0, sensor_noise=False), ac, stab, nominal_airspeed_m_s=22.0,
                      excitation=exc, recorder=rec)
    loop.start(tr.x, tr.u)
    stats = loop.fly()
    assert stats.steps == 3000 == len(rec.rows) and stats.solve_times_s == []
    t = np.array([r["t"] for r in rec.rows])
    np.testing.assert_allclose(t, np.arange(3000) * 0.01)
    ie = INPUT.index("delta_e")
    u_cmd = np.array([r["u_cmd"] for r in rec.rows])
    u_app = np.array([r["u_applied"] for r in rec.rows])
    # the doublet steps the commands (+0.05 at 2 s, −0.1 at 2.5 s); the applied surface follows
    # through the actuator lag (τ = 20 ms: 39 % of a step after one 10 ms period)
    assert u_cmd[200, ie] - u_cmd[199, ie] == pytest.approx(0.05, abs=0.005)
    assert u_cmd[250, ie] - u_cmd[249, ie] == pytest.approx(-0.1, abs=0.01)
    assert 0.3 * 0.05 < u_app[201, ie] - u_app[200, ie] < 0.5 * 0.05
    eul = np.array([R_to_euler(rotation_from_state(r["x"])) for r in rec.rows])
    va = np.array([r["meas"].airspeed_m_s for r in rec.rows])
    pitch_dev = np.degrees(np.abs(eul[:, 1] - tr.euler[1]))
    assert pitch_dev[(t > 2.0) & (t < 4.0)].max() > 1.0  # the doublet moved the nose
    late = t > 20.0
    phi_ref = np.array([stab.roll_reference(s) for s in t])
    assert np.degrees(np.abs(eul[late, 0] - phi_ref[late])).max() < 3.0
    assert pitch_dev[late].max() < 2.0
    assert np.abs(va[late] - 22.0).max() < 1.0


@pytest.mark.parametrize("duration", ["1e-9", "0.01", "0.0999"])
def test_a_too_short_flight_is_refused_before_it_replaces_an_existing_file(tmp_path, fwctl_cli, one_error_line,
                                                                             duration):
    keep = tmp_path / "keep.mcap"
    keep.write_bytes(b"an earlier flight, not to be lost")
    code, out, err = fwctl_cli("sim", "--duration", duration, "-o", keep)
    assert code == 2 and out == ""
    assert one_error_line(err) == (f"fwctl: error: duration {float(duration):g} s is shorter than 10 control periods "
                                   "(0.1 s): too short a flight to record and score")
    assert keep.read_bytes() == b"an earlier flight, not to be lost"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.mcap"]  # no .partial left either


def test_the_shortest_flight_allowed_writes_and_scores(tmp_path, fwctl_cli):
    out_file = tmp_path / "short.mcap"
    code, _, err = fwctl_cli("sim", "--duration", "0.1", "--format", "json", "-o", out_file)
    assert code == 0, err
    code, out, err = fwctl_cli("score", out_file, "--format", "json")
    assert code == 0, err
    import json
    assert json.loads(out)["flights"][0]["metrics"]["duration_s"]["value"] > 0


def test_interrupted_before_the_first_step_writes_nothing_and_keeps_the_old_file(tmp_path, default_plan):
    """An interrupt before anything was flown leaves no file and no .partial: an existing
    flight at the output path stays as it was."""
    from fwctl.control.nmpc import NMPC

    class Interrupted(NMPC):
        def step(self, *args, **kwargs):
            raise KeyboardInterrupt

    keep = tmp_path / "keep.mcap"
    keep.write_bytes(b"an earlier flight")
    mpc = Interrupted(default_plan.aircraft)
    with pytest.raises(KeyboardInterrupt):
        simulate(default_plan, Scenario(duration_s=5.0, sensor_noise=False), keep, controller=mpc)
    assert keep.read_bytes() == b"an earlier flight"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.mcap"]


def test_sigterm_mid_flight_leaves_a_complete_scorable_mcap(tmp_path, fwctl_env):
    """SIGTERM (a scheduler or a container stop) ends `fwctl sim` as Ctrl-C does: exit 130 and
    a complete MCAP of what was flown, which `fwctl score` reads."""
    import json
    import signal
    import subprocess
    import time

    out_file = tmp_path / "term.mcap"
    partial = tmp_path / "term.mcap.partial"
    proc = subprocess.Popen(["fwctl", "sim", "--duration", "600", "-o", str(out_file)], env=fwctl_env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120.0
    while time.monotonic() < deadline and not (partial.exists() and partial.stat().st_size > 2_000_000):
        time.sleep(0.2)  # some seconds of flight written (the plan alone is ~0.3 MB)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "(INTERRUPTED)" in out.splitlines()[0] and "Traceback" not in err
    assert out_file.exists() and not partial.exists()
    score = subprocess.run(["fwctl", "score", str(out_file), "--format", "json"], env=fwctl_env,
                           capture_output=True, text=True)
    assert score.returncode == 0, score.stderr
    flown = json.loads(score.stdout)["flights"][0]["metrics"]["duration_s"]["value"]
    assert 5.0 < flown < 600.0


def test_the_built_in_mission_is_feasible_for_every_shipped_aircraft(shipped_aircraft):
    """The default a user runs first must be flyable: a 150 m circle at 22 m/s, or at cruise widened
    to a 30° bank (the Cessna 172 at 52.5 m/s: 487 m; at 150 m it would need 62°)."""
    from fwctl.sim.runner import default_plan

    ac = load_aircraft(shipped_aircraft)
    plan = default_plan(ac)
    assert plan.feasibility.feasible, plan.feasibility
    V = plan.airspeed_m_s
    radius = float(1.0 / np.max(plan.path.curvature(np.linspace(0.0, plan.path.length_m, 50))))
    bank = math.degrees(math.atan(V**2 / (ac.environment.gravity_m_s2 * radius)))
    assert bank <= 30.0 + 0.1 and radius >= 150.0 - 0.1, (radius, bank)
