"""``fwctl plan``: artifact contents, exact re-evaluation by read_plan, summary, --strict."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from fwctl.cli.main import main
from fwctl.errors import ArtifactError
from fwctl.io import foxglove, topics
from fwctl.io.mcap import ArtifactWriter, read_artifact
from fwctl.io.plan_artifact import read_plan
from fwctl.model.trim import trim


@pytest.fixture(scope="module")
def spiral_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "plan.mcap"
    rc = main(["plan", "--aircraft", "aerosonde", "--shape", "spiral", "--radius", "150", "--airspeed", "22",
               "--turns", "1", "-o", str(out), "--format", "json"])
    assert rc == 0
    return out


def test_artifact_holds_every_topic(spiral_file):
    art = read_artifact(spiral_file)
    assert art.kind == "plan"
    run = art.metadata[topics.METADATA_RUN]
    assert run["aircraft"] == "aerosonde" and run["fwctl_version"] and run["command_line"]
    ac = load_aircraft("aerosonde")
    assert art.attachments[topics.ATTACHMENT_AIRCRAFT] == Path(ac.path).read_bytes()
    for t in (topics.PLAN_GEOMETRY, topics.PLAN_FEASIBILITY, topics.PLAN_REFERENCE, topics.REFERENCE_PATH, topics.TF):
        assert art.has(t), t
    assert art.count(topics.PLAN_GEOMETRY) == 1 and art.count(topics.PLAN_FEASIBILITY) == 1
    (_, geo), = art.messages(topics.PLAN_GEOMETRY)
    assert geo["aircraft"] == "aerosonde" and geo["airspeed_m_s"] == 22.0
    assert geo["time_law"]["speed_m_s"] == 22.0 and geo["path"]["format"] == "fwctl.bernstein_path"
    table = art.table(topics.PLAN_REFERENCE)
    assert set(table) == set(topics.REFERENCE_FIELDS) | {"t_s"}
    ds = np.diff(table["s_m"])
    assert np.all(ds > 0) and np.max(ds) <= 2.0 + 1e-9
    np.testing.assert_allclose(np.diff(table["t_s"]), ds / 22.0, rtol=1e-9)
    assert art.topics[topics.REFERENCE_PATH] == "foxglove.PosesInFrame"
    (_, poses), = art.messages(topics.REFERENCE_PATH)
    assert poses["frame_id"] == foxglove.NED_FRAME and len(poses["poses"]) > 100
    (_, tf), = art.messages(topics.TF)
    assert tf == foxglove.frame_transform_world_ned(0.0)
    (_, feas), = art.messages(topics.PLAN_FEASIBILITY)
    assert feas["feasible"] is True and feas["violations"] == []


def test_read_plan_re_evaluates_exactly(spiral_file):
    plan = read_plan(spiral_file)
    art = read_artifact(spiral_file)
    table = art.table(topics.PLAN_REFERENCE)
    assert plan.aircraft.name == "aerosonde" and plan.airspeed_m_s == 22.0 and not plan.closed
    assert plan.feasibility.feasible
    # the geometry is restored exactly
    p = plan.path.position(table["s_m"])
    np.testing.assert_allclose(p, np.c_[table["north_m"], table["east_m"], table["down_m"]], atol=1e-9)
    # and the full reference re-evaluates to the stored one
    again = plan.sample()
    for f in ("qw", "qx", "p_rad_s", "alpha_rad", "delta_t", "delta_e_rad", "delta_a_rad", "delta_r_rad"):
        np.testing.assert_allclose(again[f], table[f], atol=1e-9, err_msg=f)
    ref = plan.reference_at(table["s_m"][10:21], sampling="time")
    np.testing.assert_allclose(ref["delta_e_rad"], table["delta_e_rad"][10:21], atol=2e-4)


def test_read_plan_refuses_other_artifacts(tmp_path):
    other = tmp_path / "flight.mcap"
    with ArtifactWriter(str(other), kind="sim") as wr:
        wr.write_row(topics.STATE, topics.STATE_SCHEMA, ("north_m",), [1.0], 0.0)
    with pytest.raises(ArtifactError, match="not an fwctl plan"):
        read_plan(other)
    with pytest.raises(ArtifactError):
        read_plan(tmp_path / "missing.mcap")


def test_summary_json(capsys):
    rc = main(["plan", "--aircraft", "aerosonde", "--shape", "circle", "--radius", "150", "--format", "json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["length_m"] == pytest.approx(2 * np.pi * 150, rel=1e-6)
    assert out["duration_s"] == pytest.approx(out["length_m"] / 25.0)
    assert out["max_bank_deg"] == pytest.approx(np.degrees(np.arctan(625 / (9.81 * 150))), abs=1e-3)
    assert out["max_load_factor"] == pytest.approx(1 / np.cos(np.arctan(625 / (9.81 * 150))), rel=1e-3)
    # the steady turn's angle of attack: the trim of the coordinated 150 m turn at 25 m/s
    turn = trim(load_aircraft("aerosonde"), 25.0, turn_radius_m=150.0)
    assert out["max_alpha_deg"] == pytest.approx(math.degrees(turn.alpha), abs=1e-3) and out["feasible"] is True


def test_strict_infeasible_exits_2_without_file(tmp_path, fwctl_cli, one_error_line):
    out = tmp_path / "bad.mcap"
    r = fwctl_cli("plan", "--shape", "circle", "--radius", "40", "--strict", "-o", out)
    assert r.code == 2 and r.out == ""
    line = one_error_line(r.err, "plan infeasible for aerosonde: ")
    assert len(r.err.strip().splitlines()) == 1
    # the worst bank of a 40 m circle at the default 25 m/s, its limit and the excess
    m = re.search(r"bank ([\d.]+) deg is above its limit ([\d.]+) deg by ([\d.]+) deg at s = ([\d.]+) m", line)
    assert m, line
    bank, limit, excess, s_m = map(float, m.groups())
    expected = math.degrees(math.atan(25.0**2 / (9.81 * 40.0)))
    assert bank == pytest.approx(expected, abs=0.01) and limit == 45.0
    assert excess == pytest.approx(expected - limit, abs=0.05)
    assert 0.0 <= s_m <= 2 * math.pi * 40.0
    assert line.endswith("(and 1 more)")  # the curvature ratio
    assert not out.exists() and not Path(f"{out}.partial").exists()
    # without --strict the same plan is written and reported as infeasible
    r = fwctl_cli("plan", "--shape", "circle", "--radius", "40", "-o", out)
    assert r.code == 0 and out.exists()
    assert "feasible    NO (2 violation(s))" in r.out
    assert read_plan(out).feasibility.feasible is False


def test_waypoint_file_and_jumps(tmp_path, capsys):
    wp = tmp_path / "wp.toml"
    wp.write_text("\n".join(
        ["closed = false"] + [f"[[waypoint]]\nnorth_m = {n}\neast_m = {e}\ndown_m = -100.0"
                              for n, e in ((0, 0), (400, 0), (700, 300), (700, 700))]))
    out = tmp_path / "wp.mcap"
    rc = main(["plan", "--waypoints", str(wp), "--jump", "200", "0", "10", "0", "-o", str(out), "--format", "json"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["feasible"] is False and any("position_jump" in v for v in summary["violations"])
    plan = read_plan(out)
    assert plan.path.jumps[0][0] == pytest.approx(200.0)
    np.testing.assert_allclose(plan.path.position(0.0), [0, 0, -100], atol=1e-9)
    np.testing.assert_allclose(plan.path.position(plan.length_m), [700, 710, -100], atol=1e-6)


def test_usage_errors(fwctl_cli, one_error_line):
    for args in ((), ("--shape", "circle", "--waypoints", "x.toml")):
        r = fwctl_cli("plan", *args)
        assert r.code == 2
        assert one_error_line(r.err) == ("fwctl: error: give exactly one of --shape or --waypoints "
                                         "(see 'fwctl plan --help')")
    r = fwctl_cli("plan", "--waypoints", "/nonexistent/wp.toml")
    assert r.code == 2
    assert one_error_line(r.err) == "fwctl: error: /nonexistent/wp.toml: waypoint file not found"


def test_one_plan_reader_serves_sim_and_score(spiral_file, tmp_path):
    from fwctl.io.plan_artifact import read_plan_artifact
    from fwctl.io.score_inputs import load_plan

    plan_file = read_plan_artifact(spiral_file)
    table = plan_file.reference()
    assert plan_file.plan().length_m == pytest.approx(table["s_m"][-1], abs=2.0)
    art = load_plan(spiral_file)
    assert art.kind == "plan" and set(art.table(topics.PLAN_REFERENCE)) == set(table)
    np.testing.assert_array_equal(art.table(topics.PLAN_REFERENCE)["north_m"], table["north_m"])
    # a plan artifact without reference rows: refused by the reader's check, for score too
    bare = tmp_path / "bare.mcap"
    with ArtifactWriter(str(bare), kind="plan") as wr:
        wr.write_message(topics.TF, "foxglove.FrameTransform", foxglove.frame_transform_world_ned(0.0), 0.0)
    with pytest.raises(ArtifactError, match="not a plan: no /plan/reference topic"):
        read_plan_artifact(bare).reference()
    with pytest.raises(ArtifactError, match="not a plan: no /plan/reference topic"):
        load_plan(bare)
    with pytest.raises(ArtifactError, match="not an fwctl plan"):
        read_plan_artifact(bare).plan()


@pytest.mark.parametrize("option, value, what", [("--wind", "30,0,0", "wind 30.0"), ("--wind-max", "25", "wind max 25.0")])
def test_wind_not_weaker_than_the_airspeed_is_refused_and_writes_nothing(tmp_path, fwctl_cli, one_error_line,
                                                                          option, value, what):
    out = tmp_path / "p.mcap"
    code, stdout, err = fwctl_cli("plan", "--shape", "circle", "--airspeed", "25", option, value, "-o", out)
    assert code == 2 and stdout == ""
    assert one_error_line(err) == (f"fwctl: error: {what} m/s is not weaker than the airspeed 25 m/s: "
                                   "the aircraft cannot make progress along the path")
    assert not out.exists() and list(tmp_path.iterdir()) == []
