"""Bad inputs the hostile-input campaign (tests/campaign/run_campaign.py) found slipping through:
each is now one error line naming the file or the value, exit code 2, and nothing written."""

from __future__ import annotations

import pytest


@pytest.mark.parametrize("name", ["wp.toml", "wp.csv", "mission.plan"])
def test_a_waypoint_file_that_is_not_text_is_refused(tmp_path, fwctl_cli, one_error_line, name):
    path = tmp_path / name
    path.write_bytes(b"\xe6\xb1\x00\xff" * 64)  # not UTF-8 (a UnicodeDecodeError traceback before)
    out = tmp_path / "p.mcap"
    code, stdout, err = fwctl_cli("plan", "--waypoints", path, "-o", out)
    assert code == 2 and stdout == ""
    one_error_line(err, str(path), "not a text file")
    assert not out.exists()


def test_a_non_finite_jump_is_refused(tmp_path, fwctl_cli, one_error_line):
    out = tmp_path / "p.mcap"
    code, _, err = fwctl_cli("plan", "--shape", "circle", "--jump", "nan", "0", "0", "0", "-o", out)
    assert code == 2  # a ValueError traceback before
    one_error_line(err, "jump positions and offsets must be finite")
    assert not out.exists()


def test_a_nan_plant_step_is_refused(tmp_path, fwctl_cli, one_error_line):
    out = tmp_path / "f.mcap"
    code, _, err = fwctl_cli("sim", "--duration", "1", "--plant-dt", "nan", "-o", out)
    assert code == 2  # 'cannot convert float NaN to integer' traceback before
    one_error_line(err, "plant step", "nan")
    assert not out.exists()


def test_a_sweep_refuses_a_damaged_plan_by_its_own_name_and_creates_nothing(tmp_path, fwctl_cli, one_error_line):
    plan = tmp_path / "bad.mcap"
    plan.write_bytes(b"\x89MCAP0\r\n")
    outdir = tmp_path / "sw"
    code, _, err = fwctl_cli("sweep", "--plan", plan, "--duration", "1", "--winds", "4", "--sampling", "time",
                             "--directions", "1", "--jobs", "1", "-o", outdir)
    # before: every case failed (exit 1) with the error of a temporary copy, /tmp/fwctl-sweep-*/plan.mcap
    assert code == 2
    one_error_line(err, str(plan))
    assert not outdir.exists()


def test_a_sweep_with_an_unknown_aircraft_creates_no_folder(tmp_path, fwctl_cli, one_error_line):
    outdir = tmp_path / "sw"
    code, _, err = fwctl_cli("sweep", "--aircraft", "nosuchplane", "--duration", "1", "--winds", "4",
                             "--sampling", "time", "--directions", "1", "-o", outdir)
    assert code == 2
    one_error_line(err, "nosuchplane")
    assert not outdir.exists()


def test_a_sweep_of_a_billion_directions_is_refused_at_once(tmp_path, fwctl_cli, one_error_line):
    code, _, err = fwctl_cli("sweep", "--directions", "1000000000", "--winds", "4", "--sampling", "time",
                             "--duration", "1", "-o", tmp_path / "sw")
    assert code == 2  # before: the case list grew to gigabytes of memory
    one_error_line(err, "1e+09 cases", "wind directions")
    assert not (tmp_path / "sw").exists()


@pytest.mark.parametrize("args, fragments", [
    # each of these was accepted with exit 0: the value ignored (a perturbation below 0 or NaN flew
    # the unperturbed plant, --jobs -2 one worker) or spread as NaN (a NaN stall margin, amplitude)
    (["plan", "--shape", "circle", "--heading", "inf"], ["'--heading'", "finite"]),
    (["sim", "--duration", "1", "--perturb", "nan"], ["'--perturb'", "finite"]),
    (["sim", "--duration", "1", "--perturb", "-1"], ["'--perturb'", "at least 0"]),
    (["sim", "--duration", "1", "--excite", "doublet", "--excite-amplitude", "nan"], ["'--excite-amplitude'"]),
    (["score", "x.mcap", "--stall-margin-deg", "nan"], ["'--stall-margin-deg'", "finite"]),
    (["sweep", "--jobs", "-2", "--duration", "1"], ["'--jobs'", "-2"]),
], ids=["heading-inf", "perturb-nan", "perturb-negative", "excite-amplitude-nan", "stall-margin-nan", "jobs-negative"])
def test_non_finite_or_negative_option_values_are_refused(tmp_path, fwctl_cli, one_error_line, args, fragments):
    code, out, err = fwctl_cli(*args, "-o" if args[0] != "score" else "--plot", tmp_path / "out")
    assert code == 2 and out == ""
    one_error_line(err, *fragments)
    assert not (tmp_path / "out").exists()


def test_a_plant_step_too_small_to_build_is_refused(tmp_path, fwctl_cli, one_error_line):
    code, _, err = fwctl_cli("sim", "--duration", "1", "--plant-dt", "1e-12", "-o", tmp_path / "f.mcap")
    assert code == 2  # a std::bad_alloc traceback before: one function of 1e10 plant steps
    one_error_line(err, "plant step of 1e-12 s", "1000 steps per control period")
    assert not (tmp_path / "f.mcap").exists()


@pytest.mark.parametrize("text, fragment", [
    ("max_sqp_iterations = 0\n", "'max_sqp_iterations' must be a positive integer"),  # flew with 0 iterations
    ("horizon_steps = 100000000\n", "'horizon_steps' must be an integer from 2 to"),  # grew without bound
    ("horizon_s = nan\n", "'horizon_s' must be a positive number"),
    ("tol_primal = -1.0\n", "'tol_primal' must be a positive number"),
], ids=["iterations-zero", "horizon-huge", "horizon-nan", "tolerance-negative"])
def test_an_nmpc_config_with_absurd_options_is_refused(tmp_path, fwctl_cli, one_error_line, text, fragment):
    config = tmp_path / "nmpc.toml"
    config.write_text(text, encoding="utf-8")
    code, _, err = fwctl_cli("sim", "--config", config, "--duration", "1", "-o", tmp_path / "f.mcap")
    assert code == 2
    one_error_line(err, str(config), fragment)
    assert not (tmp_path / "f.mcap").exists()


@pytest.mark.parametrize("args", [["aircraft", "modes", "--airspeed", "nan"],
                                  ["aircraft", "trim", "--climb-rate", "nan"],
                                  ["aircraft", "trim", "--airspeed", "inf"]])
def test_trim_and_modes_refuse_a_non_finite_flight_condition(fwctl_cli, one_error_line, args):
    code, _, err = fwctl_cli(*args)
    assert code == 2  # 'trim did not converge ... at nan m/s' before: the option unnamed
    one_error_line(err, f"'{args[2]}'", "finite")


@pytest.mark.parametrize("command", ["sim", "sweep"])
def test_a_flight_longer_than_six_hours_is_refused_before_it_flies(tmp_path, fwctl_cli, one_error_line, command):
    out = tmp_path / ("f.mcap" if command == "sim" else "sw")
    extra = ("--winds", "2", "--directions", "1") if command == "sweep" else ()
    code, _, err = fwctl_cli(command, "--duration", "1e12", *extra, "-o", out)
    assert code == 2  # flew until killed before
    one_error_line(err, "duration 1e+12 s", "21600 s")
    assert not out.exists()


def test_a_gust_at_the_airspeed_is_refused_naming_it(tmp_path, fwctl_cli, one_error_line):
    out = tmp_path / "f.mcap"
    code, _, err = fwctl_cli("sim", "--duration", "2", "--gust", "0", "1", "1e9", "0", "0", "-o", out)
    assert code == 2  # "plant state became non-finite" after flying, naming nothing, before
    one_error_line(err, "gust at 0 s", "1e+09 m/s", "airspeed 22 m/s")
    assert not out.exists()


def test_a_pattern_too_large_names_its_size(tmp_path, fwctl_cli, one_error_line):
    out = tmp_path / "p.mcap"
    code, _, err = fwctl_cli("plan", "--shape", "racetrack", "--length", "1e12", "-o", out)
    assert code == 2
    one_error_line(err, "a racetrack of length 1e+12 m", "path segments")
    assert not out.exists()
