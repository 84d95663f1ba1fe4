"""Score tables: formats, sweep pivot in the seed layout, thresholds."""

from __future__ import annotations

import csv
import io
import json

import pytest

from fwctl.errors import ConfigError
from fwctl.score.metrics import METRIC_INFO, Metric
from fwctl.score.table import (
    THRESHOLD_OPTIONS,
    check_thresholds,
    display_name,
    format_scores,
    pivot_sweep,
    thresholds_from_options,
)


def metrics(**values):
    return {k: Metric(v, METRIC_INFO[k][0], METRIC_INFO[k][1]) for k, v in values.items()}


ROWS = [
    ("with", {"sampling": "wind-aware", "wind_m_s": "6"},
     metrics(airspeed_error_mean_m_s=0.541, alpha_max_deg=6.839, position_rmse_m=2.25,
             solver_fallbacks=0.0)),
    ("without", {"sampling": "time", "wind_m_s": "6"},
     metrics(airspeed_error_mean_m_s=3.408, alpha_max_deg=11.016, solver_fallbacks=2.0)),
]


def test_text_table_side_by_side_with_units():
    text = format_scores(ROWS)
    lines = text.splitlines()
    assert lines[0].split() == ["metric", "with", "without"]
    assert set(lines[1]) <= {"-", " "}
    by_name = {ln.split("  ")[0].strip(): ln.split() for ln in lines[2:]}
    assert by_name["sampling"][-2:] == ["wind-aware", "time"]
    assert by_name["airspeed_error_mean [m/s]"][-2:] == ["0.541", "3.408"]
    assert by_name["alpha_max [deg]"][-2:] == ["6.839", "11.016"]
    assert by_name["position_rmse [m]"][-2:] == ["2.250", "-"]  # absent metric shown as '-'
    assert by_name["solver_fallbacks"][-2:] == ["0", "2"]
    # aligned: every value column ends at the same character position
    ends = {len(ln) for ln in lines[2:] if "airspeed" in ln or "alpha" in ln}
    assert len(ends) == 1


def test_json_csv_markdown_parse():
    data = json.loads(format_scores(ROWS, "json"))
    assert [d["name"] for d in data] == ["with", "without"]
    assert data[0]["metrics"]["alpha_max_deg"] == {
        "value": 6.839, "unit": "deg", "description": METRIC_INFO["alpha_max_deg"][1]}
    assert "position_rmse_m" not in data[1]["metrics"]
    assert data[1]["labels"]["sampling"] == "time"

    table = list(csv.DictReader(io.StringIO(format_scores(ROWS, "csv"))))
    assert table[1]["name"] == "without" and table[1]["sampling"] == "time"
    assert float(table[0]["airspeed_error_mean_m_s"]) == 0.541
    assert table[1]["position_rmse_m"] == ""

    md = format_scores(ROWS, "markdown", columns=["alpha_max_deg"]).splitlines()
    assert md[0] == "| metric | with | without |"
    assert md[1] == "|:---|---:|---:|"
    assert md[-1] == "| alpha_max [deg] | 6.839 | 11.016 |"
    assert all(ln.startswith("|") and ln.endswith("|") for ln in md)


def test_json_maps_nan_to_null_and_rejects_unknown_columns_and_formats():
    rows = [("x", {}, {"alpha_max_deg": Metric(float("nan"), "deg", "")})]
    assert json.loads(format_scores(rows, "json"))[0]["metrics"]["alpha_max_deg"]["value"] is None
    with pytest.raises(ConfigError, match="no_such_metric"):
        format_scores(ROWS, columns=["no_such_metric"])
    with pytest.raises(ConfigError, match="xml"):
        format_scores(ROWS, "xml")


def sweep_rows():
    """5 winds x 2 strategies x 2 directions; value = f(wind, strategy) +/- direction offset."""
    rows = []
    for w in (2, 4, 6, 8, 10):
        for sampling, slope in (("wind-aware", 0.05), ("time", 0.5)):
            for direction, delta in (("0", -0.1), ("90", +0.1)):
                rows.append((f"w{w}-{sampling}-{direction}",
                             {"wind_m_s": str(w), "sampling": sampling, "wind_dir_deg": direction},
                             metrics(airspeed_error_mean_m_s=slope * w + delta,
                                     alpha_max_deg=4.0 + slope * w * 2 + 10 * delta)))
    return rows[::-1]  # shuffled order must not matter


def test_pivot_layout_and_means():
    piv = pivot_sweep(sweep_rows())
    assert piv.rows == ("2", "4", "6", "8", "10")  # numeric order, not "10" < "2"
    assert set(piv.cols) == {"wind-aware", "time"}
    for w in (2, 4, 6, 8, 10):
        assert piv.mean[(str(w), "wind-aware", "airspeed_error_mean_m_s")] == pytest.approx(0.05 * w)
        assert piv.mean[(str(w), "time", "alpha_max_deg")] == pytest.approx(4.0 + w)
        assert piv.count[(str(w), "time", "alpha_max_deg")] == 2

    text = piv.format("text").splitlines()
    assert "wind-aware" in text[0] and "time" in text[0]
    header = text[1].split()
    assert header[0] == "wind_m_s"
    assert header.count("[m/s]") == 2 and header.count("[deg]") == 2
    body = [ln.split() for ln in text[3:8]]
    assert [b[0] for b in body] == ["2", "4", "6", "8", "10"]
    col_time = piv.cols.index("time")
    row10 = body[-1]
    assert float(row10[1 + 2 * col_time]) == pytest.approx(5.0)
    assert float(row10[2 + 2 * col_time]) == pytest.approx(14.0)
    assert text[-1] == "each cell: mean over 2 flights"

    md = piv.format("markdown").splitlines()
    assert md[0].count("|") == 6 and "time: alpha_max [deg]" in md[0]
    assert len([ln for ln in md if ln.startswith("| ")]) == 6  # header + 5 winds
    assert md[1] == "|:---|---:|---:|---:|---:|"
    cells = json.loads(piv.format("json"))["cells"]
    assert len(cells) == 5 * 2 * 2
    assert pivot_sweep(sweep_rows(), col_order=("wind-aware", "time")).cols == ("wind-aware", "time")
    assert pivot_sweep(sweep_rows(), col_order=("time",)).cols == ("time", "wind-aware")


def test_pivot_needs_labels():
    with pytest.raises(ConfigError, match="with.*sampling|wind_m_s"):
        pivot_sweep([("with", {"sampling": "x"}, {})])


def test_thresholds():
    m = ROWS[0][2]
    assert check_thresholds(m, {"airspeed_error_mean_m_s": 1.0, "alpha_max_deg": 7.0}) == []
    fails = check_thresholds(m, {"airspeed_error_mean_m_s": 0.5, "alpha_max_deg": 7.0,
                                 "solver_time_p99_ms": 10.0})
    assert len(fails) == 2
    assert fails[0] == "airspeed_error_mean_m_s = 0.541 m/s exceeds 0.5 m/s"
    assert "solver_time_p99_ms" in fails[1] and "not available" in fails[1]
    assert check_thresholds({"alpha_max_deg": float("nan")}, {"alpha_max_deg": 1.0})[0].endswith("(threshold 1 deg)")
    with pytest.raises(ConfigError, match="bogus"):
        check_thresholds(m, {"bogus": 1.0})


def test_threshold_options_map_to_metrics():
    assert THRESHOLD_OPTIONS["max-alpha-deg"].metric == "alpha_max_deg"
    assert THRESHOLD_OPTIONS["max-airspeed-error"] == ("airspeed_error_mean_m_s", "m/s",
                                                       THRESHOLD_OPTIONS["max-airspeed-error"].help)
    for opt in THRESHOLD_OPTIONS.values():
        assert opt.metric in METRIC_INFO and METRIC_INFO[opt.metric][0] == opt.unit
    got = thresholds_from_options({"--max-alpha-deg": 12, "max_solver_p99_ms": 8.0, "max-beta-deg": None})
    assert got == {"alpha_max_deg": 12.0, "solver_time_p99_ms": 8.0}
    with pytest.raises(ConfigError, match="--max-fun"):
        thresholds_from_options({"max-fun": 1})


def test_display_name_strips_only_matching_suffix():
    assert display_name("airspeed_error_mean_m_s", "m/s") == "airspeed_error_mean [m/s]"
    assert display_name("solver_time_p99_ms", "ms") == "solver_time_p99 [ms]"
    assert display_name("throttle_integral_s", "s") == "throttle_integral [s]"
    assert display_name("sqp_iterations_mean", "-") == "sqp_iterations_mean"
