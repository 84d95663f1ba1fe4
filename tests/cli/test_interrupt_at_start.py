"""Ctrl-C or SIGTERM while fwctl is still starting (importing numpy, casadi and the commands: a
second or more on a loaded machine) ends it with ``fwctl: interrupted`` and exit code 130, not a
traceback of the interrupted import (found by the hostile-input campaign, tests/campaign)."""

from __future__ import annotations

import builtins


def test_an_interrupt_while_the_commands_are_imported_is_one_line(monkeypatch, capsys):
    import fwctl.cli.main as entry

    real_import = builtins.__import__

    def interrupted(name, *args, **kwargs):
        if name == "fwctl.cli.commands":
            raise KeyboardInterrupt
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", interrupted)
    assert entry.main(["--version"]) == 130
    assert capsys.readouterr().err == "fwctl: interrupted\n"


def test_the_group_is_still_reachable_from_the_entry_module():
    from fwctl.cli.main import cli

    assert {"plan", "sim", "score", "sysid", "sweep", "fly", "sitl", "aircraft"} <= set(cli.commands)
