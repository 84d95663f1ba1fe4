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
