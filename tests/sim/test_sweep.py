"""``fwctl sweep``: the grid, resuming, failed cases, and the same flights on a Dask cluster."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fwctl.errors import ConfigError
from fwctl.io.sweep_index import read_sweep_index, read_sweep_record
from fwctl.sim.closed_loop import Scenario
from fwctl.sim.sweep import SweepGrid, run_sweep, sweep_cases

SHORT = Scenario(duration_s=1.0)


def _metrics(index: Path, fwctl_cli) -> dict:
    """Per case name, the score's metrics, except the solver's wall-clock times (which differ
    from run to run on any machine)."""
    res = fwctl_cli("score", str(index), "--format", "json")
    assert res.code == 0, res.err
    flights = json.loads(res.out)["flights"]
    return {f["name"]: {k: v["value"] for k, v in f["metrics"].items() if not k.startswith("solver_time")}
            for f in flights}


def test_grid_nests_every_axis_and_names_only_what_varies():
    grid = SweepGrid(winds_m_s=(2.0, 4.0), samplings=("time",), directions=2, seeds=(0, 1),
                     turbulence=("none", "light"), plants=("builtin", "perturbed:0.2"))
    cases = grid.cases()
    assert len(cases) == 2 * 1 * 2 * 2 * 2 * 2
    names = [c.name for c in cases]
    assert len(set(names)) == len(names)
    assert "w2_d0_time_s0" in names and "w4_d180_time_s1_turb-light_perturbed-0.2" in names
    assert sweep_cases([2], ["time"], 1, [0])[0].name == "w2_d0_time_s0"  # the seed's table keeps its names


@pytest.mark.parametrize("kwargs, words", [
    ({"winds_m_s": (2.0,), "samplings": ("timely",)}, "unknown sampling 'timely'"),
    ({"winds_m_s": (-1.0,), "samplings": ("time",)}, "non-negative"),
    ({"winds_m_s": (2.0,), "samplings": ("time",), "plants": ("perturbed:1.5",)}, "scale must be"),
    ({"winds_m_s": (2.0,), "samplings": ("time",), "controllers": ("pid",)}, "unknown controller"),
    ({"winds_m_s": (2.0,), "samplings": ("time",), "directions": 0}, "direction"),
])
def test_bad_grids_are_one_line_errors(kwargs, words):
    with pytest.raises(ConfigError, match=words):
        SweepGrid(**kwargs)


def test_sweep_file_unknown_key_names_the_file(tmp_path):
    f = tmp_path / "grid.toml"
    f.write_text('[grid]\nwinds_m_s = [2, 4]\nsamplings = ["time"]\nseed = [0]\n')
    with pytest.raises(ConfigError) as err:
        SweepGrid.from_toml(f)
    assert str(err.value).startswith(str(f)) and "unknown key(s) seed" in str(err.value)
    f.write_text('[grid]\nwinds_m_s = [2, 4]\nsamplings = ["time"]\nturbulence = ["none", "light"]\n')
    assert len(SweepGrid.from_toml(f, directions=1).cases()) == 4


def test_resume_skips_finished_cases_and_reflies_missing_or_damaged_ones(tmp_path):
    cases = sweep_cases([2.0, 4.0], ["wind-triangle"], 1, [0])
    out = tmp_path / "sw"
    first = run_sweep(out, cases=cases, base=SHORT, jobs=1)
    assert (first.flown, first.skipped, first.failed) == (2, 0, {})
    again = run_sweep(out, cases=cases, base=SHORT, jobs=1)
    assert (again.flown, again.skipped) == (0, 2)
    damaged = out / f"{cases[1].name}.mcap"
    damaged.write_bytes(damaged.read_bytes()[:-10])  # checksum no longer matches
    (out / f"{cases[0].name}.mcap").unlink()
    third = run_sweep(out, cases=cases, base=SHORT, jobs=1)
    assert (third.flown, third.skipped) == (2, 0)
    # a longer flight is another case: nothing of the 1 s sweep is reused for it
    longer = run_sweep(out, cases=cases[:1], base=Scenario(duration_s=1.2), jobs=1)
    assert (longer.flown, longer.skipped) == (1, 0)


def test_a_failing_case_is_recorded_and_does_not_stop_the_sweep(tmp_path, fwctl_cli):
    out = tmp_path / "sw"
    res = fwctl_cli("sweep", "--winds", "2 40", "--sampling", "wind-triangle", "--directions", "1",
                    "--duration", "1", "--workers", "1", "-o", str(out))
    assert res.code == 1, res.err
    assert "flew 1 flights" in res.out and "1 failed" in res.out
    assert "failed: w40_d0_wind-triangle_s0:" in res.out and "airspeed" in res.out
    records = {r["name"]: r for r in read_sweep_record(out / "sweep.json")}
    assert "error" in records["w40_d0_wind-triangle_s0"] and "path" not in records["w40_d0_wind-triangle_s0"]
    with pytest.warns(UserWarning, match="1 case"):
        entries = read_sweep_index(out / "sweep.json")
    assert [e.name for e in entries] == ["w2_d0_wind-triangle_s0"]
    scored = fwctl_cli("score", str(out / "sweep.json"))
    assert scored.code == 0 and "1 case(s) of the sweep failed" in scored.err


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask(*args: str, **kw) -> subprocess.Popen:
    exe = Path(sys.executable).parent / "dask"
    return subprocess.Popen([str(exe), *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True, **kw)


@pytest.mark.slow
def test_dask_cluster_with_a_killed_worker_gives_the_local_flights(tmp_path, fwctl_cli, fwctl_env):
    pytest.importorskip("distributed")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    args = ("--winds", "2 6 10", "--sampling", "wind-triangle", "--sampling", "wind-aware", "--directions", "2",
            "--duration", "1.5")
    procs = [_dask("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard", env=fwctl_env)]
    try:
        time.sleep(2.0)
        workers = [_dask("worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                         "--local-directory", str(tmp_path / f"w{i}"), env=fwctl_env) for i in range(2)]
        procs += workers
        out = tmp_path / "cluster"
        sweep = subprocess.Popen([sys.executable, "-m", "fwctl.cli.main", "sweep", *args, "--scheduler", address,
                                  "-o", str(out), "--format", "json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 env=fwctl_env)
        # kill one worker once the first flights are back
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and sweep.poll() is None:
            if (out / "sweep.json").exists() and len(read_sweep_record(out / "sweep.json")) >= 2:
                os.killpg(workers[0].pid, signal.SIGKILL)
                break
            time.sleep(0.2)
        stdout, stderr = sweep.communicate(timeout=300)
        assert sweep.returncode == 0, stderr
        summary = json.loads(stdout)
        assert (summary["flown"], summary["failed"]) == (12, {})
        # each worker built its solver once, for its first case, and reused it for the others
        assert summary["controllers_built"] == len(summary["workers"]) == 2
        assert workers[0].poll() is not None  # the worker really died mid-sweep
        again = fwctl_cli("sweep", *args, "--scheduler", address, "-o", str(out))
        assert again.code == 0 and "nothing to do: all 12 cases are already done" in again.out
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
    local = fwctl_cli("sweep", *args, "--workers", "2", "-o", str(tmp_path / "local"))
    assert local.code == 0, local.err
    a, b = _metrics(out / "sweep.json", fwctl_cli), _metrics(tmp_path / "local" / "sweep.json", fwctl_cli)
    assert sorted(a) == sorted(b) and len(a) == 12
    for name in a:
        assert a[name] == b[name], name
