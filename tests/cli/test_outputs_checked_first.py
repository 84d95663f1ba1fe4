"""Every command that writes files checks its outputs before the work: an output in a missing
folder, a folder given as a file or a file given as a folder is one error line, exit 2, and the
work (a fit, a flight, a plan) never starts."""

from __future__ import annotations

import pytest


def test_sysid_into_a_missing_folder_fails_before_fitting(tmp_path, fwctl_cli, one_error_line,
                                                          fixture_log, monkeypatch):
    import sysid.identify

    def no_fit(*args, **kwargs):
        raise AssertionError("sysid started fitting before checking its output")

    monkeypatch.setattr(sysid.identify, "identify", no_fit)
    out = tmp_path / "no" / "such" / "dir" / "y.toml"
    log = fixture_log("px4_fmuv4pro_quad_appended.ulg")
    code, stdout, err = fwctl_cli("sysid", log, "--base", "aerosonde", "-o", out)
    assert code == 2 and stdout == ""
    one_error_line(err, str(out), "cannot write --output: folder", "does not exist")
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    for option, target in (("--report", tmp_path / "missing" / "r.mcap"), ("--plot", a_file)):
        code, _, err = fwctl_cli("sysid", log, "--base", "aerosonde", "-o", tmp_path / "y.toml",
                                 option, target)
        assert code == 2
        one_error_line(err, str(target), option)
    assert not (tmp_path / "y.toml").exists()


@pytest.mark.parametrize("args, option", [
    (["plan", "--shape", "circle", "-o", "{missing}/p.mcap"], "--output"),
    (["sim", "--duration", "1", "-o", "{missing}/f.mcap"], "--output"),
    (["sim", "--duration", "1", "-o", "{tmp}/f.mcap", "--ulog", "{missing}/f.ulg"], "--ulog"),
    (["score", "{tmp}/x.mcap", "--plot", "{file}/plots"], "--plot"),
    (["sweep", "--duration", "1", "-o", "{file}"], "--outdir"),
])
def test_commands_check_outputs_before_the_work(tmp_path, fwctl_cli, one_error_line, args, option,
                                                monkeypatch):
    import fwctl.plan.planner
    import fwctl.sim.runner
    import fwctl.sim.sweep

    def no_work(*a, **k):
        raise AssertionError("the command started its work before checking its outputs")

    # the commands import the library when they run: the library's functions are replaced
    for module, name in ((fwctl.plan.planner, "make_plan"), (fwctl.sim.runner, "simulate"),
                         (fwctl.sim.sweep, "run_sweep")):
        monkeypatch.setattr(module, name, no_work)
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    argv = [x.format(missing=tmp_path / "missing", tmp=tmp_path, file=a_file) for x in args]
    code, out, err = fwctl_cli(*argv)
    assert code == 2 and out == "", err
    one_error_line(err, f"cannot write {option}")
