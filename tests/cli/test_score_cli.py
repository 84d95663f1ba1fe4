"""``fwctl score``: tables against hand-computed metrics, formats, sweeps, thresholds, errors,
real logs and plots."""

from __future__ import annotations

import csv
import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from fwctl.io import topics
from fwctl.io.mcap import ArtifactWriter
from fwctl.io.score_inputs import FAR_ORIGIN_M, ORIGIN_ALIGNED, ORIGIN_PLAN_UNKNOWN
from fwctl.io.sweep_index import SweepEntry, read_sweep_index, write_sweep_index

V_G = 20.0  # ground speed north, m/s
DT = 0.1
DURATION = 10.0
CROSS = 1.5  # the aircraft flies 1.5 m east of the reference line
ALPHA_STALL_DEG = 12.0


def write_sim(path: Path, *, va_err: float = 1.0, alpha_max_deg: float = 8.0,
              labels: dict | None = None, kind: str = "sim", with_reference: bool = True,
              wind_e: float = 4.0, chunk_size: int | None = None) -> Path:
    """A straight level flight north at 20 m/s, 1.5 m east of its reference, sampled at 10 Hz.

    Airspeed error alternates +va_err (even samples) and -va_err/2 (odd samples); alpha ramps
    linearly from 2 deg to ``alpha_max_deg``; beta is 1 deg; throttle 0.5; solves alternate
    2 ms and 4 ms.
    """
    t = np.round(np.arange(0.0, DURATION + 1e-9, DT), 10)
    n = t.size
    err = np.where(np.arange(n) % 2 == 0, va_err, -va_err / 2)
    alpha = np.radians(np.linspace(2.0, alpha_max_deg, n))
    meta = {"alpha_stall_rad": repr(math.radians(ALPHA_STALL_DEG))}
    if labels is not None:
        meta["labels"] = json.dumps(labels)
    chunking = {} if chunk_size is None else {"chunk_size": chunk_size}
    with ArtifactWriter(path, kind=kind, metadata=meta, **chunking) as w:
        for i in range(n):
            state = dict.fromkeys(topics.STATE_FIELDS, 0.0)
            state.update(north_m=V_G * t[i], east_m=CROSS, down_m=-100.0, vn_m_s=V_G, qw=1.0,
                         airspeed_m_s=22.0 + err[i], alpha_rad=alpha[i], beta_rad=math.radians(1.0))
            w.write_row(topics.STATE, topics.STATE_SCHEMA, topics.STATE_FIELDS,
                        [state[f] for f in topics.STATE_FIELDS], t[i])
            if with_reference:
                ref = dict.fromkeys(topics.REFERENCE_FIELDS, 0.0)
                ref.update(s_m=V_G * t[i], north_m=V_G * t[i], down_m=-100.0, vn_m_s=V_G, qw=1.0,
                           airspeed_m_s=22.0)
                w.write_row(topics.REFERENCE, topics.REFERENCE_SCHEMA, topics.REFERENCE_FIELDS,
                            [ref[f] for f in topics.REFERENCE_FIELDS], t[i])
            w.write_row(topics.INPUT, topics.INPUT_SCHEMA, topics.INPUT_FIELDS,
                        [0.5, 0.0, 0.0, 0.0], t[i])
            w.write_row(topics.WIND, topics.WIND_SCHEMA, topics.WIND_FIELDS,
                        [0.0, wind_e, 0.0, 0.0, wind_e, 0.0], t[i])
            if i % 10 == 0 and i < n - 1:  # 10 solves: five of 2 ms, five of 4 ms
                w.write_row(topics.SOLVER, topics.SOLVER_SCHEMA, topics.SOLVER_FIELDS,
                            [0.002 if (i // 10) % 2 == 0 else 0.004, 2, 10, 0, 1.0, 0.0, 0.0, 0.0],
                            t[i])
    return path


def expected_va_error(va_err: float) -> float:
    n = int(round(DURATION / DT)) + 1
    n_even = (n + 1) // 2
    return (n_even * va_err + (n - n_even) * va_err / 2) / n


# --- sim flights ----------------------------------------------------------------------------------

def test_single_sim_flight_table_matches_hand_computed_metrics(tmp_path, fwctl_cli, score_rows):
    path = write_sim(tmp_path / "level.mcap", va_err=1.0, labels={"wind_m_s": 4, "sampling": "time"})
    code, out, err = fwctl_cli("score", path)
    assert code == 0, err
    assert err == ""
    assert out.splitlines()[0].split() == ["metric", "level"]
    rows = score_rows(out)
    assert rows["wind_m_s"] == ["4"] and rows["sampling"] == ["time"]
    assert float(rows["duration [s]"][0]) == pytest.approx(10.0)
    assert float(rows["airspeed_error_mean [m/s]"][0]) == pytest.approx(expected_va_error(1.0), abs=5e-4)
    assert float(rows["airspeed_error_max [m/s]"][0]) == pytest.approx(1.0)
    assert float(rows["alpha_max [deg]"][0]) == pytest.approx(8.0)
    # alpha ramps 2 -> 8 deg over 10 s; near stall = alpha >= 12 - 3 deg: never
    assert float(rows["time_near_stall [s]"][0]) == 0.0
    assert float(rows["beta_max_abs [deg]"][0]) == pytest.approx(1.0)
    assert float(rows["position_rmse [m]"][0]) == pytest.approx(CROSS)
    assert float(rows["position_rmse_vertical [m]"][0]) == pytest.approx(0.0)
    assert float(rows["cross_track_max [m]"][0]) == pytest.approx(CROSS)
    assert float(rows["along_track_lag [m]"][0]) == pytest.approx(0.0, abs=1e-9)
    assert float(rows["throttle_integral [s]"][0]) == pytest.approx(0.5 * DURATION)
    assert float(rows["solver_time_median [ms]"][0]) == pytest.approx(3.0)
    assert float(rows["solver_time_p99 [ms]"][0]) == pytest.approx(4.0)


def test_window_and_stall_margin_options(tmp_path, fwctl_cli):
    path = write_sim(tmp_path / "level.mcap", alpha_max_deg=8.0)
    code, out, err = fwctl_cli("score", path, "--from", 2.0, "--to", 7.0, "--skip", 1.0,
                               "--stall-margin-deg", 5.0, "--format", "json")
    assert code == 0, err
    m = json.loads(out)["flights"][0]["metrics"]
    assert m["duration_s"]["value"] == pytest.approx(4.0)  # [3, 7] s
    assert m["alpha_max_deg"]["value"] == pytest.approx(2.0 + 6.0 * 0.7)  # alpha at t = 7 s
    # near stall: alpha >= 12 - 5 = 7 deg, reached at t = 25/3 s > 7 s: still zero in the window
    assert m["time_near_stall_s"]["value"] == 0.0
    code, out, _ = fwctl_cli("score", path, "--stall-margin-deg", 5.0, "--format", "json")
    m = json.loads(out)["flights"][0]["metrics"]
    assert m["time_near_stall_s"]["value"] == pytest.approx(10.0 - 25.0 / 3.0, abs=1e-9)


def test_two_flights_side_by_side_in_every_format(tmp_path, fwctl_cli, score_rows):
    a = write_sim(tmp_path / "with.mcap", va_err=0.4, labels={"wind_m_s": 6, "sampling": "wind-aware"})
    b = write_sim(tmp_path / "without.mcap", va_err=2.0, alpha_max_deg=11.0,
                  labels={"wind_m_s": 6, "sampling": "time"})
    code, out, err = fwctl_cli("score", a, b)
    assert code == 0, err
    assert out.splitlines()[0].split() == ["metric", "with", "without"]
    rows = score_rows(out)
    assert rows["sampling"] == ["wind-aware", "time"]
    assert [float(x) for x in rows["alpha_max [deg]"]] == pytest.approx([8.0, 11.0])
    assert "wind_m_s sampling" not in out  # no pivot unless asked for (not a sweep index)

    code, out, _ = fwctl_cli("score", a, b, "--format", "json")
    doc = json.loads(out)
    assert [f["name"] for f in doc["flights"]] == ["with", "without"]
    assert doc["flights"][1]["metrics"]["airspeed_error_mean_m_s"]["value"] == pytest.approx(
        expected_va_error(2.0))
    assert doc["flights"][0]["labels"] == {"wind_m_s": "6", "sampling": "wind-aware"}
    assert doc["thresholds"] == {"limits": {}, "failures": [], "passed": True}
    assert "pivot" not in doc

    code, out, _ = fwctl_cli("score", a, b, "--format", "csv")
    table = list(csv.DictReader(io.StringIO(out)))
    assert [r["name"] for r in table] == ["with", "without"]
    assert float(table[0]["position_rmse_m"]) == pytest.approx(CROSS)
    assert float(table[1]["alpha_max_deg"]) == pytest.approx(11.0)

    code, out, _ = fwctl_cli("score", a, b, "--format", "markdown")
    lines = out.strip().splitlines()
    assert lines[0].startswith("| metric | with | without |")
    assert set(lines[1]) <= set("|:-")
    cells = {ln.split("|")[1].strip(): [c.strip() for c in ln.split("|")[2:-1]] for ln in lines[2:]}
    assert [float(x) for x in cells["cross_track_max [m]"]] == pytest.approx([CROSS, CROSS])


def test_duplicate_stems_get_unique_names_and_plan_is_ignored_for_sims(tmp_path, fwctl_cli):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = write_sim(tmp_path / "a" / "flight.mcap")
    b = write_sim(tmp_path / "b" / "flight.mcap")
    plan = _plan(tmp_path / "plan.mcap")
    code, out, err = fwctl_cli("score", a, b, "--plan", plan)
    assert code == 0
    assert out.splitlines()[0].split() == ["metric", "flight", "flight-2"]
    assert err.splitlines() == [f"fwctl: warning: {p}: --plan {plan} not used: a sim flight holds its own reference"
                                for p in (a, b)]


def test_flight_without_reference_warns_and_loses_tracking_metrics(tmp_path, fwctl_cli):
    path = write_sim(tmp_path / "free.mcap", with_reference=False)
    code, out, err = fwctl_cli("score", path, "--format", "json")
    assert code == 0
    assert err == f"fwctl: warning: {path}: no /fwctl/reference topic: tracking metrics are not computed\n"
    m = json.loads(out)["flights"][0]["metrics"]
    assert "airspeed_error_mean_m_s" not in m and "position_rmse_m" not in m
    assert m["alpha_max_deg"]["value"] == pytest.approx(8.0)


# --- sweeps ---------------------------------------------------------------------------------------

WINDS = (2, 4, 6, 8, 10)


def _sweep(tmp_path: Path) -> Path:
    """5 winds x 2 strategies; errors grow with wind without wind-aware sampling. The (6 m/s,
    time) cell holds two seeds whose errors average to the same value as the formula."""
    entries = []
    for w in WINDS:
        for strategy, va_k, alpha_k in (("wind-aware", 0.1, 0.3), ("time", 0.5, 1.0)):
            seeds = (0, 1) if (w, strategy) == (6, "time") else (0,)
            for seed in seeds:
                spread = 0.0 if len(seeds) == 1 else (0.2 if seed == 0 else -0.2)
                sub = tmp_path / "runs" / f"wind_{w}" / strategy
                sub.mkdir(parents=True, exist_ok=True)
                path = write_sim(sub / f"seed{seed}.mcap", va_err=va_k * w + spread,
                                 alpha_max_deg=3.0 + alpha_k * w + spread, wind_e=float(w),
                                 labels={"wind_m_s": 999})  # the index's labels win
                entries.append(SweepEntry(path, {"wind_m_s": w, "sampling": strategy, "seed": seed}))
    return write_sweep_index(tmp_path / "runs" / "sweep.json", entries)


def test_sweep_index_round_trip(tmp_path):
    (tmp_path / "sweep").mkdir()
    a = write_sim(tmp_path / "sweep" / "x.mcap")
    outside = write_sim(tmp_path / "outside.mcap")
    index = write_sweep_index(tmp_path / "sweep" / "sweep.json", [
        SweepEntry(a, {"wind_m_s": 4.0, "sampling": "time"}),
        {"path": outside, "labels": {"wind_m_s": "2.5", "sampling": "wind-aware", "turb": True},
         "name": "out"},
    ])
    doc = json.loads(index.read_text())
    assert doc["kind"] == "fwctl.sweep" and doc["version"] == 2  # 2: case records, checksums, failed cases
    assert doc["flights"][0]["path"] == "x.mcap"  # below the index: relative
    assert doc["flights"][1]["path"] == str(outside.resolve())  # elsewhere: absolute
    assert doc["flights"][1]["labels"] == {"wind_m_s": 2.5, "sampling": "wind-aware", "turb": True}
    entries = read_sweep_index(index)
    assert entries[0].path == a.resolve() and entries[0].labels == {"wind_m_s": "4", "sampling": "time"}
    assert entries[1].labels == {"wind_m_s": "2.5", "sampling": "wind-aware", "turb": "true"}
    assert entries[1].name == "out" and entries[0].name is None
    doc["version"] = 1  # a version 1 index (before resumable sweeps) still reads
    index.write_text(json.dumps(doc))
    assert [e.name for e in read_sweep_index(index)] == [None, "out"]


def test_sweep_renders_one_pivot_table_in_seed_layout(tmp_path, fwctl_cli, score_rows):
    index = _sweep(tmp_path)
    code, out, err = fwctl_cli("score", index)
    assert code == 0, err
    flights_part, pivot_part = out.split("\n\n")
    header = flights_part.splitlines()[0].split()
    assert header[0] == "metric" and len(header) == 1 + 11
    assert "wind_6_time_seed0" in header and "wind_2_wind-aware_seed0" in header
    rows = score_rows(flights_part)
    assert "999" not in rows["wind_m_s"]

    lines = pivot_part.splitlines()
    assert lines[0].split() == ["wind-aware", "time"]  # column groups: with | without sampling
    assert lines[1].split() == ["wind_m_s", "airspeed_error_mean", "[m/s]", "alpha_max", "[deg]",
                                "airspeed_error_mean", "[m/s]", "alpha_max", "[deg]"]
    body = [ln.split() for ln in lines[3:3 + len(WINDS)]]
    assert [r[0] for r in body] == [str(w) for w in WINDS]
    for w, r in zip(WINDS, body):
        got = [float(x) for x in r[1:]]
        want = [expected_va_error(0.1 * w), 3.0 + 0.3 * w, expected_va_error(0.5 * w), 3.0 + 1.0 * w]
        assert got == pytest.approx(want, abs=6e-4)
    assert lines[-1] == "cells are means over 1, 2 flights (unequal)"  # one cell averages two seeds

    code, out, _ = fwctl_cli("score", index, "--format", "json")
    cells = {(c["wind_m_s"], c["sampling"], c["metric"]): c for c in json.loads(out)["pivot"]["cells"]}
    c = cells[("6", "time", "alpha_max_deg")]
    assert c["count"] == 2 and c["mean"] == pytest.approx(3.0 + 6.0)
    assert cells[("10", "wind-aware", "airspeed_error_mean_m_s")]["mean"] == pytest.approx(
        expected_va_error(1.0))

    code, out, _ = fwctl_cli("score", index, "--format", "csv")
    flights_csv, pivot_csv = out.split("\n\n")
    assert len(list(csv.DictReader(io.StringIO(flights_csv)))) == 11
    prow = list(csv.reader(io.StringIO(pivot_csv)))
    assert prow[0][0] == "wind_m_s" and prow[0][1] == "wind-aware: airspeed_error_mean [m/s]"
    assert [r[0] for r in prow[1:]] == [str(w) for w in WINDS]


def test_explicit_pivot_keys_and_missing_label(tmp_path, fwctl_cli, one_error_line):
    index = _sweep(tmp_path)
    code, out, err = fwctl_cli("score", index, "--pivot", "sampling", "wind_m_s", "--format", "json")
    assert code == 0, err
    piv = json.loads(out)["pivot"]
    assert piv["row_key"] == "sampling" and piv["col_key"] == "wind_m_s"
    code, out, err = fwctl_cli("score", index, "--pivot", "wind_m_s", "turbulence")
    assert code == 2
    one_error_line(err, "turbulence")


def test_sweep_without_the_default_pivot_labels_warns_and_still_scores(tmp_path, fwctl_cli):
    a = write_sim(tmp_path / "a.mcap", va_err=0.5)
    b = write_sim(tmp_path / "b.mcap", va_err=1.0)
    index = write_sweep_index(tmp_path / "seeds.json", [SweepEntry(a, {"seed": 1}),
                                                        SweepEntry(b, {"seed": 2})])
    code, out, err = fwctl_cli("score", index, "--format", "json")
    assert code == 0
    assert err == "fwctl: warning: no sweep pivot: flight 'a' has no label wind_m_s, sampling (its labels: seed)\n"
    doc = json.loads(out)
    assert "pivot" not in doc
    assert [f["labels"]["seed"] for f in doc["flights"]] == ["1", "2"]


# --- thresholds -----------------------------------------------------------------------------------

def test_thresholds_exit_3_listing_failures_and_0_when_met(tmp_path, fwctl_cli):
    good = write_sim(tmp_path / "good.mcap", va_err=0.2, alpha_max_deg=6.0)
    bad = write_sim(tmp_path / "bad.mcap", va_err=2.0, alpha_max_deg=14.0)
    code, out, err = fwctl_cli("score", good, bad, "--max-airspeed-error", 1.0,
                               "--max-alpha-deg", 10, "--max-cross-track", 2.0)
    assert code == 3
    assert out.splitlines()[0].split() == ["metric", "good", "bad"]  # the table is still printed
    lines = err.strip().splitlines()
    assert len(lines) == 2
    assert all(ln.startswith("fwctl: threshold: bad: ") for ln in lines)
    assert lines == [f"fwctl: threshold: bad: airspeed_error_mean_m_s = {expected_va_error(2.0):.3f} m/s exceeds 1 m/s",
                     "fwctl: threshold: bad: alpha_max_deg = 14.000 deg exceeds 10 deg"]

    code, out, err = fwctl_cli("score", good, "--max-airspeed-error", 1.0, "--max-alpha-deg", 10,
                               "--max-position-rmse", 1.6, "--max-solver-p99-ms", 5)
    assert code == 0 and err == ""

    code, out, err = fwctl_cli("score", good, "--max-position-rmse", 1.4, "--format", "json")
    assert code == 3
    th = json.loads(out)["thresholds"]
    assert th["passed"] is False and th["limits"] == {"position_rmse_m": 1.4}
    assert [f["flight"] for f in th["failures"]] == ["good"]


def test_threshold_on_a_metric_the_flight_lacks_fails(tmp_path, fwctl_cli):
    path = write_sim(tmp_path / "free.mcap", with_reference=False)
    code, _, err = fwctl_cli("score", path, "--max-airspeed-error", 5.0)
    assert code == 3
    assert "fwctl: threshold: free: airspeed_error_mean_m_s: not available" in err


# --- bad inputs -----------------------------------------------------------------------------------

def _foreign_mcap(path: Path) -> Path:
    from mcap.writer import Writer

    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="someone-else 1.0")
        w.finish()
    return path


def test_bad_inputs_give_one_line_and_exit_2(tmp_path, fwctl_cli, one_error_line):
    good = write_sim(tmp_path / "good.mcap")
    truncated = tmp_path / "cut.mcap"
    truncated.write_bytes(good.read_bytes()[:400])  # inside the first chunk: nothing to recover
    garbage = tmp_path / "noise.bin"
    garbage.write_bytes(np.random.default_rng(1).bytes(3000))
    plan = tmp_path / "plan.mcap"
    with ArtifactWriter(plan, kind="plan") as w:
        w.write_row(topics.PLAN_REFERENCE, topics.REFERENCE_SCHEMA, ("north_m", "east_m", "down_m"),
                    [0.0, 0.0, -100.0], 0.0)
    windonly = tmp_path / "windonly.mcap"
    with ArtifactWriter(windonly, kind="sim") as w:
        w.write_row(topics.WIND, topics.WIND_SCHEMA, topics.WIND_FIELDS, [0.0] * 6, 0.0)
    not_sweep = tmp_path / "other.json"
    not_sweep.write_text('{"kind": "something", "flights": []}')
    bad_entry = tmp_path / "sweep.json"
    bad_entry.write_text(json.dumps({"kind": "fwctl.sweep", "flights": [{"labels": {}}]}))
    lost = write_sweep_index(tmp_path / "lost.json", [SweepEntry(tmp_path / "gone.mcap", {"seed": 1})])
    cases = [
        (tmp_path / "missing.mcap", "file not found"),
        (_foreign_mcap(tmp_path / "foreign.mcap"), "not written by fwctl"),
        (truncated, "truncated"),
        (garbage, "unknown log format"),
        (plan, "plan artifact"),
        (windonly, "no /fwctl/state"),
        (not_sweep, "not an fwctl sweep index"),
        (bad_entry, "flights[0] has no 'path'"),
        (lost, "file not found"),
    ]
    for path, fragment in cases:
        code, out, err = fwctl_cli("score", good, path)
        assert code == 2, (path, err)
        assert out == ""
        one_error_line(err, str(path) if path is not lost else "gone.mcap", fragment)
    code, _, err = fwctl_cli("score", good, "--from", 50)
    assert code == 2
    one_error_line(err, "fewer than 2 samples")


@pytest.mark.parametrize("fraction", [0.9, 0.99])
def test_a_cut_flight_is_scored_up_to_its_last_complete_chunk(tmp_path, fwctl_cli, fraction):
    """A flight cut short (a copy interrupted, a killed run's .partial) is scored as far as it
    can be read, with one warning saying so and how much was kept: the recovery of
    read_artifact, which `sim --plan` and `sysid` use too, not a refusal."""
    from fwctl.io.mcap import TruncatedArtifactWarning, read_artifact

    good = write_sim(tmp_path / "good.mcap", chunk_size=2048)
    from mcap.reader import make_reader

    with open(good, "rb") as fh:
        last = make_reader(fh).get_summary().chunk_indexes[-1]
    data_end = last.chunk_start_offset + last.chunk_length  # the summary follows the chunks
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(good.read_bytes()[: int(data_end * fraction)])
    with pytest.warns(TruncatedArtifactWarning):
        kept = read_artifact(cut).table(topics.STATE)["t_s"]
    assert 0 < kept[-1] < DURATION
    code, out, err = fwctl_cli("score", cut, "--format", "json")
    assert code == 0, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        f"fwctl: warning: {cut}: truncated or damaged MCAP file ("), err
    assert re.search(r"recovered the \d+ complete chunks before the damage: \d+ messages, "
                     r"written up to t = [0-9.]+ s, [0-9.]+ of [0-9.]+ MB$", lines[0]), lines[0]
    duration = json.loads(out)["flights"][0]["metrics"]["duration_s"]["value"]
    assert duration == pytest.approx(kept[-1] - kept[0])


def test_log_with_plan_errors(tmp_path, fwctl_cli, one_error_line):
    log = _fixed_wing_ulog(tmp_path / "fw.ulg")
    code, _, err = fwctl_cli("score", log, "--plan", tmp_path / "nope.mcap")
    assert code == 2
    one_error_line(err, "nope.mcap", "plan file not found")
    sim = write_sim(tmp_path / "sim.mcap")
    code, _, err = fwctl_cli("score", log, "--plan", sim)
    assert code == 2
    one_error_line(err, "sim.mcap", "not a plan: no /plan/reference")


# --- real logs (synthetic fixed-wing ULog + plan) -----------------------------------------------

ORIGIN = (47.397742, 8.545594, 488.0)


def _fixed_wing_ulog(path: Path) -> Path:
    """A PX4 fixed-wing ULog: 20 m/s north at 100 m for 10 s, 2 m east of the line east = 0,
    true airspeed 21 m/s, no wind topic."""
    from fwctl.io.ulog_writer import write_ulog

    n = 501
    t_us = 5_000_000 + np.arange(n, dtype=np.uint64) * 20_000  # 50 Hz
    ts = np.arange(n) * 0.02
    write_ulog(path, {
        "vehicle_attitude": {"timestamp": t_us, "q": np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))},
        "vehicle_local_position": {
            "timestamp": t_us, "x": V_G * ts, "y": np.full(n, 2.0), "z": np.full(n, -100.0),
            "vx": np.full(n, V_G), "vy": np.zeros(n), "vz": np.zeros(n),
            "ref_lat": np.full(n, ORIGIN[0]), "ref_lon": np.full(n, ORIGIN[1]),
            "ref_alt": np.full(n, ORIGIN[2])},
        "airspeed_validated": {"timestamp": t_us, "true_airspeed_m_s": np.full(n, 21.0),
                               "indicated_airspeed_m_s": np.full(n, 20.0)},
        "vehicle_status": {"timestamp": t_us[::50], "vehicle_type": np.full(len(t_us[::50]), 2, np.uint8),
                           "is_vtol": np.zeros(len(t_us[::50]), bool)},
    })
    return path


def _plan(path: Path, origin=None) -> Path:
    tp = np.arange(0.0, 12.0, 0.05)
    meta = {} if origin is None else {"origin": json.dumps(list(origin))}
    with ArtifactWriter(path, kind="plan", metadata=meta) as w:
        fields = ("s_m", "north_m", "east_m", "down_m", "airspeed_m_s")
        for t in tp:
            w.write_row(topics.PLAN_REFERENCE, topics.REFERENCE_SCHEMA, fields,
                        [V_G * t, V_G * t, 0.0, -100.0, 20.0], float(t))
    return path


def test_real_log_against_a_plan_names_alignment_and_origin(tmp_path, fwctl_cli, score_rows):
    log = _fixed_wing_ulog(tmp_path / "fw.ulg")
    # The plan's origin lies 10 m north of the EKF origin (as logged: float32 in this writer),
    # so the plan moves 10 m north in the log frame. WGS-84 meridian radius of curvature:
    from fwctl.io.logs import read_log

    lat0, lon0, alt0 = read_log(log).origin
    a, e2 = 6378137.0, 6.69437999014e-3
    meridian = a * (1 - e2) / (1 - e2 * math.sin(math.radians(lat0)) ** 2) ** 1.5
    north_10 = (lat0 + math.degrees(10.0 / meridian), lon0, alt0)
    plan = _plan(tmp_path / "plan.mcap", origin=north_10)
    code, out, err = fwctl_cli("score", log, "--plan", plan, "--format", "json")
    assert code == 0, err
    f = json.loads(out)["flights"][0]
    assert f["labels"]["alignment"] == "time" and f["labels"]["origin"] == ORIGIN_ALIGNED
    m = f["metrics"]
    assert m["airspeed_error_mean_m_s"]["value"] == pytest.approx(1.0, abs=1e-5)
    assert m["position_rmse_horizontal_m"]["value"] == pytest.approx(math.hypot(10.0, 2.0), abs=1e-3)
    # the shifted path begins 10 m north of the aircraft's first position
    assert m["cross_track_max_m"]["value"] == pytest.approx(math.hypot(10.0, 2.0), abs=1e-3)

    plan_plain = _plan(tmp_path / "plain.mcap")
    code, out, err = fwctl_cli("score", log, "--plan", plan_plain, "--align", "nearest-path-point")
    assert code == 0, err
    rows = score_rows(out)
    assert rows["alignment"] == ["nearest-path-point"] and rows["origin"] == [ORIGIN_PLAN_UNKNOWN]
    # nearest plan point: 2 m east, at most half a plan step (0.5 m) along the path
    assert 2.0 - 1e-3 <= float(rows["position_error_max [m]"][0]) <= math.hypot(2.0, 0.5) + 1e-3

    far = _plan(tmp_path / "far.mcap", origin=(-35.36, 149.17, 580.0))
    code, out, err = fwctl_cli("score", log, "--plan", far)
    assert code == 0
    # a plan of Canberra against a log of Zurich: warned, naming both origins and the distance
    m = re.fullmatch(rf"fwctl: warning: {re.escape(str(log))}: the plan's origin \(-35.360000 deg, 149.170000 deg, "
                     r"580.0 m\) lies ([\d.]+) km from the log's EKF origin \(47.397743 deg, 8.545594 deg, 488.0 m\): "
                     r"is this the plan of this flight\?", err.strip())
    assert m, err
    assert float(m.group(1)) > FAR_ORIGIN_M / 1e3  # why it warns
    assert abs(float(m.group(1)) - 16_520.0) < 80.0  # Zurich - Canberra, great circle (geodesic 16 513 km)


def test_real_log_without_setpoints_or_plan_says_what_is_missing(tmp_path, fwctl_cli, one_error_line):
    log = _fixed_wing_ulog(tmp_path / "fw.ulg")
    code, out, err = fwctl_cli("score", log)
    assert code == 2 and out == ""
    one_error_line(err, "fw.ulg", "setpoints", "no plan")


MULTICOPTER_REFUSED = "multicopter ULog: fwctl score scores fixed-wing flight (give a fixed-wing or VTOL log)"


def test_shared_fixed_wing_tlog_scores_its_fixed_wing_segment(fwctl_cli, shared_log):
    """ArduPlane QuadPlane SITL telemetry: scored against its own airspeed target over its one
    fixed-wing segment (41.3 s to 123.8 s of the log; 4 Hz samples)."""
    path = shared_log("fw_quadplane_sitl_ap310.tlog")
    code, out, err = fwctl_cli("score", path, "--format", "json")
    assert code == 0, err
    f = json.loads(out)["flights"][0]
    assert f["labels"]["alignment"] == "log-setpoints"
    assert f["metrics"]["duration_s"]["value"] == pytest.approx(123.794 - 41.278, abs=0.5)
    # its timestamp glitches are reported as warnings, one line each, and nothing else
    lines = err.splitlines()
    assert lines and all(ln.startswith(f"fwctl: warning: {path}: ") for ln in lines), err
    assert sum("timestamps were not increasing" in ln for ln in lines) >= 5


def test_shared_multicopter_ulog_is_refused(fwctl_cli, one_error_line, shared_log):
    path = shared_log("px4_sitl_events.ulg")
    code, out, err = fwctl_cli("score", path)
    assert code == 2 and out == ""
    assert one_error_line(err) == f"fwctl: error: {path}: {MULTICOPTER_REFUSED}"


def test_shared_corrupt_ulog_gives_warnings_and_no_traceback(fwctl_cli, one_error_line, shared_log):
    path = shared_log("px4_quad_corrupt_msgid.ulg")
    code, out, err = fwctl_cli("score", path)
    assert code == 2 and out == ""  # readable in part, but a quadrotor
    assert one_error_line(err) == f"fwctl: error: {path}: {MULTICOPTER_REFUSED}"
    warnings = [ln for ln in err.splitlines() if ln.startswith("fwctl: warning:")]
    assert f"fwctl: warning: {path}: file corruption detected; unreadable messages were skipped" in warnings


# --- plots ----------------------------------------------------------------------------------------

def test_plot_writes_pngs_per_flight_and_a_comparison(tmp_path, fwctl_cli, assert_png):
    a = write_sim(tmp_path / "with.mcap", va_err=0.3)
    b = write_sim(tmp_path / "without.mcap", va_err=2.0)
    out_dir = tmp_path / "plots"
    code, _, err = fwctl_cli("score", a, b, "--plot", out_dir)
    assert code == 0, err
    expected = {"path_3d.png", "airspeed.png", "alpha.png", "attitude.png", "body_rates.png", "inputs.png",
                "solver_time.png"}
    for name in ("with", "without"):
        files = {p.name for p in (out_dir / name).iterdir()}
        assert files == expected
    assert_png(out_dir / "airspeed_comparison.png")
    assert "wrote 15 figures" in err

    single = tmp_path / "single"
    code, _, err = fwctl_cli("score", a, "--plot", single)
    assert code == 0
    assert {p.name for p in single.iterdir()} == expected


def test_committed_multicopter_ulog_is_refused(fwctl_cli, one_error_line, fixture_log):
    path = fixture_log("px4_fmuv4pro_quad_appended.ulg")
    code, out, err = fwctl_cli("score", path)
    assert code == 2 and out == ""
    assert one_error_line(err) == f"fwctl: error: {path}: {MULTICOPTER_REFUSED}"


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_threshold_is_an_error_not_a_pass(tmp_path, fwctl_cli, one_error_line, value):
    path = write_sim(tmp_path / "f.mcap", va_err=0.2, alpha_max_deg=6.0)
    code, out, err = fwctl_cli("score", path, "--max-alpha-deg", value)
    assert code == 2 and out == ""
    assert one_error_line(err) == f"fwctl: error: --max-alpha-deg must be a finite number, got {float(value)}"
