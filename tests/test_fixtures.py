"""The shared fixtures of conftest.py check what they claim (they are used by many modules)."""

from __future__ import annotations

import pytest


def test_shared_log_skips_when_the_log_is_absent(shared_log):
    with pytest.raises(pytest.skip.Exception, match="shared log no-such-log.ulg not available"):
        shared_log("no-such-log.ulg")


def test_one_error_line_accepts_warnings_and_exactly_one_error(one_error_line):
    err = "fwctl: warning: a.ulg: dropped 2 samples\nfwctl: error: a.ulg: multicopter log\n"
    assert one_error_line(err, "a.ulg", "multicopter") == "fwctl: error: a.ulg: multicopter log"
    for bad in ("fwctl: error: a\nfwctl: error: b\n",  # two errors
                "fwctl: warning: x\n",  # none
                "Traceback (most recent call last):\nfwctl: error: a\n",  # a traceback
                "some other line\nfwctl: error: a\n"):  # a line that is neither
        with pytest.raises(AssertionError):
            one_error_line(bad)
    with pytest.raises(AssertionError):
        one_error_line(err, "not in the line")


def test_fwctl_cli_returns_code_and_both_streams(fwctl_cli):
    result = fwctl_cli("plan", "--waypoints", "/nonexistent/wp.toml")
    code, out, err = result
    assert (code, out) == (2, "") and err == result.err
    assert err == "fwctl: error: /nonexistent/wp.toml: waypoint file not found\n"


def test_score_rows_parses_the_metric_table(score_rows):
    text = ("preamble line\n"
            "metric                        a        b\n"
            "-------------------------  -----  -------\n"
            "sampling                   time  wind-aware\n"
            "airspeed_error_mean [m/s]  0.808    1.644\n"
            "\n"
            "after the blank line  1  2\n")
    assert score_rows(text) == {"sampling": ["time", "wind-aware"], "airspeed_error_mean [m/s]": ["0.808", "1.644"]}


def test_assert_png_rejects_other_and_short_files(tmp_path, assert_png):
    png = tmp_path / "a.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(2000))
    assert_png(png)
    with pytest.raises(AssertionError):
        assert_png(png, min_bytes=5000)
    other = tmp_path / "b.png"
    other.write_bytes(b"GIF89a" + bytes(2000))
    with pytest.raises(AssertionError):
        assert_png(other)
    with pytest.raises(AssertionError):
        assert_png(tmp_path / "missing.png")


def test_default_plan_is_the_built_in_mission(default_plan):
    assert default_plan.aircraft.name == "aerosonde"
    assert default_plan.airspeed_m_s == 22.0 and default_plan.closed
    assert default_plan.length_m == pytest.approx(2 * 3.141592653589793 * 150.0, rel=1e-6)
