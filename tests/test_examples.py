"""The examples/ folder must not rot: run every example's run.sh in its QUICK=1 form.

Each test runs ``examples/<name>/run.sh`` with ``QUICK=1`` and ``OUT=tmp_path`` (fwctl and the
Python of this interpreter first on PATH), checks exit code 0 and the expected outputs: MCAP
files readable as fwctl artifacts of the right kind, non-empty PNGs, the printed tables.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fwctl.io.mcap import read_artifact

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SHARED_LOGS = ROOT.parent / "shared" / "data" / "logs"
LAYOUT_TOPICS = ("/reference/path", "/aircraft/path", "/aircraft/pose", "/nmpc/horizon",
                 "/fwctl/state.airspeed_m_s", "/fwctl/reference.airspeed_m_s", "/fwctl/state.alpha_rad")


def run_example(name: str, out: Path, timeout_s: float = 400.0, **env: str) -> subprocess.CompletedProcess:
    bin_dir = str(Path(sys.executable).parent)
    full_env = {**os.environ, "PATH": bin_dir + os.pathsep + os.environ.get("PATH", ""),
                "QUICK": "1", "OUT": str(out), "PYTHON": sys.executable, **env}
    proc = subprocess.run(["bash", str(EXAMPLES / name / "run.sh")], cwd=EXAMPLES / name, env=full_env,
                          capture_output=True, text=True, timeout=timeout_s)
    assert proc.returncode == 0, f"{name}/run.sh exited {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


def assert_png(path: Path) -> None:
    assert path.is_file(), path
    data = path.read_bytes()
    assert len(data) > 1000 and data[:8] == b"\x89PNG\r\n\x1a\n", path


def assert_artifact(path: Path, kind: str, topics: tuple[str, ...]) -> None:
    art = read_artifact(path)
    assert art.kind == kind
    assert not art.truncated
    for topic in topics:
        assert art.count(topic) > 0, f"{path}: no {topic}"


def test_every_example_has_its_files():
    names = sorted(p.name for p in EXAMPLES.iterdir() if p.is_dir())
    assert names == ["infeasible_reference", "paper_wind_sweep", "quickstart", "real_log_scoring",
                     "sysid_to_flight"]
    for name in names:
        script = (EXAMPLES / name / "run.sh").read_text()
        assert script.startswith("#!/usr/bin/env bash") and "set -euo pipefail" in script, name
        assert "${OUT:-./out}" in script and "QUICK" in script, name
        readme = (EXAMPLES / name / "README.md").read_text()
        assert "QUICK=1" in readme and "./run.sh" in readme, name
        layout = EXAMPLES / name / "foxglove_layout.json"
        if layout.exists():
            text = layout.read_text()
            json.loads(text)
            for topic in LAYOUT_TOPICS:
                assert topic in text, (name, topic)
            assert '"ned"' in text


def test_quickstart(tmp_path):
    proc = run_example("quickstart", tmp_path)
    assert_artifact(tmp_path / "plan.mcap", "plan", ("/plan/reference", "/reference/path"))
    assert_artifact(tmp_path / "flight.mcap", "sim",
                    ("/fwctl/state", "/fwctl/reference", "/aircraft/pose", "/nmpc/horizon"))
    for png in ("path_3d.png", "airspeed.png", "alpha.png", "inputs.png", "solver_time.png"):
        assert_png(tmp_path / "plots" / png)
    assert "airspeed_error_mean [m/s]" in proc.stdout and "position_rmse [m]" in proc.stdout
    json.loads((tmp_path / "foxglove_layout.json").read_text())


def test_paper_wind_sweep(tmp_path):
    proc = run_example("paper_wind_sweep", tmp_path)
    index = json.loads((tmp_path / "sweep" / "sweep.json").read_text())
    assert index  # the sweep index lists the flights
    table = (tmp_path / "table.txt").read_text()
    assert table.strip() in proc.stdout
    header = table.splitlines()[0]
    assert "wind-aware" in header and "time" in header and "wind-triangle" in header
    rows = {line.split()[0]: line.split()[1:] for line in table.splitlines()[3:] if line[:1].isdigit()}
    assert set(rows) == {"2", "10"}
    for cells in rows.values():
        assert len(cells) == 6 and all(float(c) >= 0 for c in cells)
    # even the short form shows the trend of the airspeed error: without sampling it grows with
    # the wind and exceeds the wind-triangle error (columns: wind-aware, wind-triangle, time)
    assert float(rows["10"][4]) > float(rows["2"][4]) > float(rows["2"][2])
    assert_png(tmp_path / "airspeed_tracking.png")
    for sampling in ("time", "wind-aware", "wind-triangle"):
        assert_artifact(tmp_path / "sweep" / f"w10_d0_{sampling}_s0.mcap", "sim", ("/fwctl/state",))
    assert "PASS" in (tmp_path / "checks.txt").read_text()


def test_infeasible_reference(tmp_path):
    proc = run_example("infeasible_reference", tmp_path)
    assert "position_jump" in (tmp_path / "plan.txt").read_text()
    assert_artifact(tmp_path / "flight.mcap", "sim", ("/fwctl/state", "/fwctl/reference"))
    assert_png(tmp_path / "recovery.png")
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("jump ")]
    assert lines, proc.stdout
    assert "back within 2 m" in lines[0]  # the first jump is flown through and rejoined


def test_sysid_to_flight(tmp_path):
    run_example("sysid_to_flight", tmp_path)
    assert (tmp_path / "flight.ulg").stat().st_size > 10_000
    assert "[provenance]" in (tmp_path / "identified.toml").read_text()
    assert_artifact(tmp_path / "flight_identified_model.mcap", "sim", ("/fwctl/state",))
    assert_artifact(tmp_path / "flight_true_model.mcap", "sim", ("/fwctl/state",))
    true = json.loads((tmp_path / "score_true_model.json").read_text())
    ident = json.loads((tmp_path / "score_identified_model.json").read_text())
    r_true = true["flights"][0]["metrics"]["position_rmse_m"]["value"]
    r_ident = ident["flights"][0]["metrics"]["position_rmse_m"]["value"]
    assert ident["thresholds"]["passed"] and r_ident <= 1.5 * r_true
    assert "PASS" in (tmp_path / "check.txt").read_text()


def test_real_log_scoring(tmp_path):
    run_example("real_log_scoring", tmp_path, SHARED_LOGS=str(SHARED_LOGS))
    assert (tmp_path / "sim_px4.ulg").stat().st_size > 10_000
    score = (tmp_path / "sim_px4_score.txt").read_text()
    assert "cross_track_rmse [m]" in score
    assert_png(tmp_path / "sim_px4_plots" / "path_3d.png")
    if not (SHARED_LOGS / "fw_quadplane_sitl_ap310.tlog").is_file():
        pytest.skip(f"shared logs not present at {SHARED_LOGS}")
    no_plan = (tmp_path / "ap310_no_plan.txt").read_text()  # its own airspeed target only
    assert "log-setpoints" in no_plan and "airspeed_error_mean [m/s]" in no_plan and "position_rmse" not in no_plan
    assert "nearest-path-point" in (tmp_path / "ap310_score.txt").read_text()
    assert_png(tmp_path / "ap310_plots" / "path_3d.png")


def test_real_log_scoring_with_a_user_log(tmp_path):
    """LOG=... PLAN=...: the user's own log path (here a ULog this test makes)."""
    bin_dir = Path(sys.executable).parent
    env = {**os.environ, "PATH": str(bin_dir) + os.pathsep + os.environ.get("PATH", "")}
    subprocess.run(["fwctl", "plan", "--shape", "circle", "-o", str(tmp_path / "plan.mcap")],
                   env=env, check=True, capture_output=True)
    subprocess.run(["fwctl", "sim", "--plan", str(tmp_path / "plan.mcap"), "--duration", "8",
                    "--ulog", str(tmp_path / "mine.ulg"), "-o", str(tmp_path / "mine.mcap")],
                   env=env, check=True, capture_output=True)
    out = tmp_path / "out"
    proc = run_example("real_log_scoring", out, LOG=str(tmp_path / "mine.ulg"), PLAN=str(tmp_path / "plan.mcap"))
    assert "nearest-path-point" in proc.stdout and (out / "mine.txt").is_file()
    assert_png(out / "mine" / "path_3d.png")
