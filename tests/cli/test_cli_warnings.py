"""Warnings reach the user as one line ``fwctl: warning: <file>: <message>`` on stderr, from every
command (not Python's ``path/to/module.py:123: LogWarning: ...`` with a source line)."""

from __future__ import annotations

import warnings

import numpy as np
from click.testing import CliRunner

from fwctl.cli.common import user_warnings
from fwctl.cli.main import cli
from fwctl.errors import FwctlWarning
from fwctl.io.ulog_writer import write_ulog


def _jumpy_ulog(path):
    """A fixed-wing ULog with attitude only, one timestamp stepping back (a reader warning)."""
    n = 50
    t = 1_000_000 + np.arange(n, dtype=np.uint64) * 4_000
    t[20] = t[10]
    write_ulog(path, {
        "vehicle_attitude": {"timestamp": t, "q": np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))},
        "vehicle_status": {"timestamp": t[:1], "vehicle_type": np.array([2], np.uint8),
                           "is_vtol": np.array([False])},
    })
    return path


def _expected(path) -> str:
    return f"fwctl: warning: {path}: attitude: dropped 1 samples whose timestamps were not increasing"


def test_sysid_reader_warning_is_one_line_naming_the_file(tmp_path):
    log = _jumpy_ulog(tmp_path / "jumpy.ulg")
    r = CliRunner().invoke(cli, ["sysid", str(log), "--base", "aerosonde", "-o", str(tmp_path / "x.toml")])
    lines = r.stderr.splitlines()
    assert _expected(log) in lines, r.stderr
    assert "LogWarning" not in r.stderr and ".py:" not in r.stderr
    # the log lacks what sysid needs: one error line after the warning, exit code 2
    assert r.exit_code == 2
    assert [ln for ln in lines if not ln.startswith("fwctl: warning: ")] == \
        [ln for ln in lines if ln.startswith("fwctl: error: ")]


def test_score_reader_warning_has_the_same_form(tmp_path):
    log = _jumpy_ulog(tmp_path / "jumpy.ulg")
    r = CliRunner().invoke(cli, ["score", str(log)])
    assert _expected(log) in r.stderr.splitlines(), r.stderr
    assert r.exit_code == 2


def test_user_warnings_formats_and_restores(capsys):
    before = warnings.showwarning
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        with user_warnings():
            assert warnings.showwarning is not before
            warnings.warn(FwctlWarning("half of it was read", path="a/b.ulg"))
            warnings.warn("plain", RuntimeWarning)
        assert warnings.showwarning is before
    assert capsys.readouterr().err.splitlines() == [
        "fwctl: warning: a/b.ulg: half of it was read", "fwctl: warning: RuntimeWarning: plain"]


def test_identification_caveats_are_warnings_on_stderr(tmp_path, synthetic_flight, perturbed_base):
    """What sysid has to say about a short flight (no repeated excitation periods, terms kept from
    the base) reaches stderr as warning lines naming the log; stdout keeps the result table."""
    from fwctl.aircraft import aircraft_to_toml, load_aircraft

    log = synthetic_flight("aerosonde", 30.0, 3).path
    base = tmp_path / "base.toml"
    base.write_text(aircraft_to_toml(perturbed_base(load_aircraft("aerosonde"))))
    r = CliRunner().invoke(cli, ["sysid", str(log), "--base", str(base), "-o", str(tmp_path / "i.toml")])
    assert r.exit_code == 0, r.stderr
    warned = r.stderr.splitlines()
    assert warned and all(ln.startswith(f"fwctl: warning: {log}: ") for ln in warned), r.stderr
    assert any("no repeated excitation periods" in ln for ln in warned)
    assert "warning" not in r.stdout
