"""JSBSim as the plant block: time keeping against the control period, the trim at the start of
the plan, fwctl's wind in JSBSim's atmosphere, and `fwctl sim` / `fwctl sweep` with
`--plant jsbsim:MODEL` (same topics, labels, ULog export, interruption and one-line errors as
the built-in plant). The long closed-loop flights are in test_jsbsim_flights.py (slow)."""

import json
import math

import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from fwctl.errors import ConfigError, InfeasibleError
from fwctl.io import topics
from fwctl.io.mcap import read_artifact
from fwctl.model.layout import INPUT, STATE, make_state, rotation_from_state
from fwctl.model.rotation import R_to_euler, euler_to_R
from fwctl.sim.actuators import ActuatorModel
from fwctl.sim.closed_loop import ClosedLoop, Scenario
from fwctl.sim.jsbsim_plant import JSBSimPlant, trim_conditions
from fwctl.sim.runner import simulate

V_CUB = 22.0  # m/s: the built-in mission's airspeed, flown by the Piper J3 Cub of jsbsim's bundle


@pytest.fixture(scope="module")
def actuators():
    return ActuatorModel.for_aircraft(load_aircraft("aerosonde"))


def _level(V, altitude_m=100.0, bank_rad=0.0):
    """A state heading north at ``V`` m/s; with a bank, the body rates of the coordinated turn."""
    R = euler_to_R(bank_rad, 0.0, 0.0)
    turn_rate = 9.81 * math.tan(bank_rad) / V
    return make_state(np.array([0.0, 0.0, -altitude_m]), np.array([V, 0.0, 0.0]), R, R.T @ np.array([0, 0, turn_rate]))


def _fly_held(plant, actuators, u, periods, wind=(0.0, 0.0, 0.0), period_s=0.01):
    """Hold ``u`` for ``periods`` control periods; per period the JSBSim steps run and the wind
    offsets asked for."""
    steps, offsets = [], []

    def wind_fn(offset):
        offsets.append(offset)
        return np.asarray(wind, dtype=float)

    for _ in range(periods):
        before = len(offsets)
        plant.step(actuators, u, period_s, wind_fn)
        steps.append(len(offsets) - before)
    return steps, offsets


def test_jsbsim_steps_ending_in_the_period_and_the_straight_trim_holds(actuators):
    plant = JSBSimPlant("jsbsim:J3Cub")
    x0 = _level(V_CUB)
    u = plant.place(x0, np.array([0.5, 0.0, 0.0, 0.0]), np.zeros(3))
    assert plant.trim["method"] == "fwctl" and plant.trim["turn_rate_deg_s"] == 0.0
    assert 0.0 < u[INPUT.index("delta_t")] < 1.0
    np.testing.assert_allclose(STATE.get(plant.x, "p"), STATE.get(x0, "p"), atol=1e-6)
    steps, offsets = _fly_held(plant, actuators, u, 100)
    # 1/120 s against 10 ms: one step per period, two every fifth; JSBSim is never ahead of the
    # loop and at most one of its steps behind
    assert steps == [1, 1, 1, 1, 2] * 20 and sum(steps) == 120
    k = np.arange(120)
    periods = np.repeat(np.arange(100), steps)
    np.testing.assert_allclose(offsets, k / 120.0 - periods * 0.01, atol=1e-9)
    first = np.concatenate([[0], np.cumsum(steps)[:-1]])  # each period's first step began at or before it
    assert all(-1 / 120 < offsets[i] <= 1e-12 for i in first) and max(offsets) < 0.01
    # the trim holds: 1 s later the same airspeed, altitude and heading
    assert plant.measure(u, np.zeros(3)).airspeed_m_s == pytest.approx(V_CUB, abs=0.02)
    assert STATE.get(plant.x, "p")[2] == pytest.approx(-100.0, abs=0.05)
    assert STATE.get(plant.x, "p")[0] == pytest.approx(V_CUB, abs=0.05)
    plant = JSBSimPlant("jsbsim:J3Cub", dt_s=1 / 200)
    plant.place(x0, u, np.zeros(3))
    assert _fly_held(plant, actuators, u, 10)[0] == [2] * 10  # a step dividing the period: exact


def test_turn_trim_at_the_plan_bank_and_trimmed_inputs_come_back_as_commands(actuators):
    bank = math.radians(30.0)
    x0 = _level(V_CUB, bank_rad=bank)
    cond = trim_conditions(x0, np.zeros(3))
    assert cond["turn_rate_rad_s"] == pytest.approx(9.81 * math.tan(bank) / V_CUB, rel=1e-9)
    plant = JSBSimPlant("jsbsim:J3Cub")
    u = plant.place(x0, np.array([0.5, 0.0, 0.0, 0.0]), np.zeros(3))
    assert plant.trim["turn_rate_deg_s"] == pytest.approx(math.degrees(cond["turn_rate_rad_s"]))
    _fly_held(plant, actuators, u, 300)  # 3 s holding the trimmed inputs as fwctl commands
    roll = R_to_euler(rotation_from_state(plant.x))[0]
    assert math.degrees(roll) == pytest.approx(30.0, abs=1.0)
    assert plant.measure(u, np.zeros(3)).airspeed_m_s == pytest.approx(V_CUB, abs=0.3)
    assert STATE.get(plant.x, "p")[2] == pytest.approx(-100.0, abs=1.0)
    # heading changed at the turn rate of the trim
    psi = R_to_euler(rotation_from_state(plant.x))[2]
    assert psi == pytest.approx(3.0 * cond["turn_rate_rad_s"], rel=0.05)


def test_fwctl_wind_drives_jsbsim_atmosphere_and_is_what_the_record_sees(actuators):
    wind = np.array([0.0, 6.0, -0.5])
    x0 = _level(V_CUB)
    x0[STATE.slice("v")] += wind  # the plan's ground velocity in that wind
    plant = JSBSimPlant("jsbsim:J3Cub")
    u = plant.place(x0, np.array([0.5, 0.0, 0.0, 0.0]), wind)
    np.testing.assert_allclose(plant.wind_seen(np.zeros(3)), wind)  # the wind it was placed in
    _fly_held(plant, actuators, u, 50, wind=wind)
    np.testing.assert_allclose(plant.bridge.wind(), wind, atol=1e-9)  # JSBSim's total wind
    np.testing.assert_allclose(plant.wind_seen(np.zeros(3)), wind)
    m = plant.measure(u, wind)
    assert m.airspeed_m_s == pytest.approx(V_CUB, abs=0.05)  # trimmed for the airspeed, in the air mass
    np.testing.assert_allclose(STATE.get(plant.x, "v"), [V_CUB, 6.0, -0.5], atol=0.1)


def test_a_start_jsbsim_cannot_trim_is_one_line():
    with pytest.raises(InfeasibleError, match=r"^JSBSim J3Cub cannot be trimmed at 6 m/s.*at its limit.*"
                                              r"\(the start of the plan\)$"):
        JSBSimPlant("jsbsim:J3Cub").place(_level(6.0), np.zeros(4), np.zeros(3))


def test_loop_takes_a_plant_aircraft_or_a_plant_block_and_checks_the_built_in_step(default_plan):
    from fwctl.sim.stabilizer import AttitudeHoldStabilizer
    from fwctl.model.trim import trim

    ac = load_aircraft("aerosonde")
    stab = AttitudeHoldStabilizer(ac, trim(ac, 22.0))
    with pytest.raises(ConfigError, match="plant aircraft .* or a plant block, not both"):
        ClosedLoop(Scenario(duration_s=1.0), ac, stab, nominal_airspeed_m_s=22.0, plant_aircraft=ac,
                   plant=JSBSimPlant("jsbsim:J3Cub"))
    loop = ClosedLoop(Scenario(duration_s=1.0, plant_dt_s=1 / 120), ac, stab, nominal_airspeed_m_s=22.0)
    with pytest.raises(ConfigError, match="whole number of plant steps"):
        loop.start(trim(ac, 22.0).x, trim(ac, 22.0).u)


def _topics_of(path):
    return set(read_artifact(path).topics)


def test_cli_flight_on_jsbsim_has_the_built_in_topics_labels_and_ulog(tmp_path, fwctl_cli):
    """The built-in mission (Aerosonde NMPC) for 1.5 s on the J3 Cub: a plumbing check, not a
    tracking one (the controller's model is another aircraft)."""
    code, out, err = fwctl_cli("sim", "--plant", "jsbsim:J3Cub", "--duration", "1.5", "--wind", "0,3,0",
                               "--ulog", tmp_path / "j.ulg", "--format", "json", "-o", tmp_path / "j.mcap")
    assert code == 0, err
    res = json.loads(out)
    assert res["plant"]["kind"] == "jsbsim" and res["plant"]["name"] == "jsbsim:J3Cub"
    assert (tmp_path / "j.ulg").stat().st_size > 10_000
    code, _, err = fwctl_cli("sim", "--duration", "0.2", "-o", tmp_path / "b.mcap")
    assert code == 0, err
    assert _topics_of(tmp_path / "j.mcap") == _topics_of(tmp_path / "b.mcap")
    art = read_artifact(tmp_path / "j.mcap")
    run = art.metadata[topics.METADATA_RUN]
    labels = json.loads(run["labels"])
    import jsbsim

    assert labels["plant"] == "jsbsim:J3Cub" and labels["jsbsim_version"] == jsbsim.__version__
    assert run["plant_aircraft"] == "jsbsim:J3Cub" and json.loads(run["plant"])["dt_s"] == pytest.approx(1 / 120)
    assert json.loads(run["scenario"])["plant_dt_s"] == pytest.approx(1 / 120)
    wind = art.table(topics.WIND)
    np.testing.assert_allclose(np.column_stack([wind[f] for f in topics.WIND_TRUTH_FIELDS]),
                               np.tile([0.0, 3.0, 0.0], (150, 1)), atol=1e-12)
    assert art.table(topics.SENSORS)["t_s"].size == 150
    # the applied inputs are JSBSim's surface positions: the elevator within the FCS's range
    inp = art.table(topics.INPUT)
    assert np.all(np.isfinite(inp["delta_e_rad"])) and np.ptp(inp["delta_e_rad"]) > 0


@pytest.mark.parametrize("args,fragments", [
    (("--plant", "jsbsim:nosuchplane"), ("no JSBSim aircraft named 'nosuchplane' bundled with jsbsim",)),
    (("--plant", "c172p"), ("--plant wants builtin or jsbsim:MODEL",)),
    (("--plant", "jsbsim:c172p", "--plant-aircraft", "x8"), ("cannot be combined with --plant-aircraft",)),
    (("--plant", "jsbsim:c172p", "--perturb", "0.1"), ("cannot be combined with --perturb",)),
])
def test_cli_plant_errors_are_one_line_exit_2_and_write_nothing(tmp_path, fwctl_cli, one_error_line, args,
                                                                fragments):
    code, out, err = fwctl_cli("sim", *args, "--duration", "1", "-o", tmp_path / "o.mcap")
    assert code == 2 and out == ""
    one_error_line(err, *fragments)
    assert list(tmp_path.iterdir()) == []


def test_cli_broken_jsbsim_file_is_one_line_in_sim_and_sweep(tmp_path, fwctl_cli, one_error_line):
    bad = tmp_path / "aircraft" / "brick" / "brick.xml"
    bad.parent.mkdir(parents=True)
    bad.write_text("<fdm_config name='brick'><metrics><wingarea unit='FT2'>oops</fdm_config>")
    code, out, err = fwctl_cli("sim", "--plant", f"jsbsim:{bad}", "--duration", "1", "-o", tmp_path / "o.mcap")
    assert code == 2 and out == ""
    one_error_line(err, str(bad), "not a loadable JSBSim aircraft")
    code, out, err = fwctl_cli("sweep", "--plant", "jsbsim:nosuchplane", "--winds", "2", "--directions", "1",
                               "--duration", "1", "-o", tmp_path / "sw")
    assert code == 2
    one_error_line(err, "no JSBSim aircraft named 'nosuchplane'")
    assert not (tmp_path / "o.mcap").exists() and not (tmp_path / "sw").exists()


def test_interrupted_jsbsim_flight_leaves_a_valid_mcap(tmp_path, default_plan):
    def stop(done, total):
        if done == 60:
            raise KeyboardInterrupt

    out = simulate(default_plan, Scenario(duration_s=30.0, plant_dt_s=1 / 120, sensor_noise=False),
                   tmp_path / "cut.mcap", progress=stop, plant=JSBSimPlant("jsbsim:J3Cub"))
    assert out.stats.interrupted and out.stats.steps == 60
    art = read_artifact(out.path)
    assert art.table(topics.STATE)["t_s"].size == 60
    assert not (tmp_path / "cut.mcap.partial").exists()


def test_sweep_flies_the_jsbsim_plant_and_labels_it(tmp_path):
    from fwctl.io.sweep_index import read_sweep_index
    from fwctl.sim.sweep import SweepGrid, run_sweep

    cases = SweepGrid(winds_m_s=(3.0,), samplings=("wind-triangle",), directions=1, plants=("jsbsim:J3Cub",)).cases()
    outcome = run_sweep(tmp_path, cases=cases, base=Scenario(duration_s=0.5), jobs=1)
    assert outcome.failed == {}
    entries = read_sweep_index(outcome.index)
    assert len(entries) == 1
    run = read_artifact(entries[0].path).metadata[topics.METADATA_RUN]
    assert json.loads(run["labels"])["plant"] == "jsbsim:J3Cub"
    assert json.loads(run["scenario"])["plant_dt_s"] == pytest.approx(1 / 120)  # JSBSim's own step by default


@pytest.mark.slow
def test_sigterm_mid_jsbsim_flight_leaves_a_complete_scorable_mcap(tmp_path, fwctl_env):
    """As for the built-in plant (test_sim.py): SIGTERM is Ctrl-C, exit 130, a complete MCAP."""
    import signal
    import subprocess
    import time

    out_file = tmp_path / "term.mcap"
    partial = tmp_path / "term.mcap.partial"
    proc = subprocess.Popen(["fwctl", "sim", "--plant", "jsbsim:J3Cub", "--duration", "600", "-o", str(out_file)],
                            env=fwctl_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120.0
    while time.monotonic() < deadline and not (partial.exists() and partial.stat().st_size > 500_000):  # ~1 s of flight past the plan
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "(INTERRUPTED)" in out.splitlines()[0] and "jsbsim:J3Cub" in out.splitlines()[0]
    assert "Traceback" not in err
    assert out_file.exists() and not partial.exists()
    score = subprocess.run(["fwctl", "score", str(out_file), "--format", "json"], env=fwctl_env,
                           capture_output=True, text=True)
    assert score.returncode == 0, score.stderr
    flown = json.loads(score.stdout)["flights"][0]["metrics"]["duration_s"]["value"]
    assert 0.2 < flown < 600.0
