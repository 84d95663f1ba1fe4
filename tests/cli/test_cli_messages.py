"""Every message of the command line is one line: usage errors as 'fwctl: error:', warnings
that do not name their file themselves shown with the file the command works on, parameters
blamed by their own name, no library internals."""

from __future__ import annotations

import warnings

import pytest


@pytest.mark.parametrize("args, fragments", [
    (["plan", "--shape", "circle", "-o", "{dir}"], ["'--output'", "is a directory", "fwctl plan --help"]),
    (["plan", "--shape", "circle", "--wind", "1,2"], ["'--wind'", "expected three numbers", "fwctl plan --help"]),
    (["sim", "--sampling", "foo"], ["'--sampling'", "'foo' is not one of", "fwctl sim --help"]),
    (["sysid"], ["Missing argument 'LOG'", "fwctl sysid --help"]),
])
def test_usage_errors_are_one_line(tmp_path, fwctl_cli, one_error_line, args, fragments):
    code, out, err = fwctl_cli(*[a.format(dir=tmp_path) for a in args])
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1, err
    one_error_line(err, *fragments)


def test_a_non_finite_altitude_is_blamed_not_the_waypoints(fwctl_cli, one_error_line):
    code, _, err = fwctl_cli("plan", "--shape", "circle", "--altitude", "nan")
    assert code == 2
    line = one_error_line(err, "altitude_m must be a finite number")
    assert "waypoint" not in line


def test_an_absurd_initial_offset_is_refused_before_flying(tmp_path, fwctl_cli, one_error_line):
    code, _, err = fwctl_cli("sim", "--initial-offset", "1e6", "0", "0", "--duration", "1",
                             "-o", tmp_path / "f.mcap")
    assert code == 2
    assert "RuntimeWarning" not in err and "overflow" not in err
    one_error_line(err, "initial offset 1e+06 m", "more than 1000 m")
    assert list(tmp_path.iterdir()) == []


def test_other_warnings_name_the_file_the_command_works_on(tmp_path, fwctl_cli, fixture_log,
                                                          monkeypatch):
    """A RuntimeWarning (numpy) raised while sysid fits a log or sim reads its plan is one line
    naming that file, like the readers' own warnings."""
    import fwctl.io.plan_artifact
    import sysid.identify
    from fwctl.errors import LogError

    def fit(log, *args, **kwargs):
        warnings.warn("overflow encountered in matmul\n  x = a @ b", RuntimeWarning)
        raise LogError("nothing to fit", path=log)

    def plan(path):
        warnings.warn("invalid value encountered in divide", RuntimeWarning)
        raise LogError("not a plan", path=path)

    monkeypatch.setattr(sysid.identify, "identify", fit)
    monkeypatch.setattr(fwctl.io.plan_artifact, "read_plan", plan)  # the command imports it when it runs
    log = fixture_log("px4_fmuv4pro_quad_appended.ulg")
    code, _, err = fwctl_cli("sysid", log, "--base", "aerosonde", "-o", tmp_path / "y.toml")
    assert code == 2
    assert err.splitlines()[0] == (f"fwctl: warning: {log}: RuntimeWarning: overflow encountered "
                                   "in matmul x = a @ b")
    plan_file = tmp_path / "p.mcap"
    code, _, err = fwctl_cli("sim", "--plan", plan_file, "-o", tmp_path / "f.mcap")
    assert code == 2
    assert err.splitlines()[0] == (f"fwctl: warning: {plan_file}: RuntimeWarning: invalid value "
                                   "encountered in divide")


def test_log_reader_errors_are_in_words(tmp_path):
    """What a log library raises becomes the problem in words, naming the file."""
    import struct

    from fwctl.io.log_types import describe_read_error

    try:
        struct.unpack("<Q", b"\x00" * 3)
    except struct.error as exc:
        text = describe_read_error(exc)
    assert text == "the file ends inside a record, or a record's length is damaged"
    assert "unpack" not in describe_read_error(MemoryError())
