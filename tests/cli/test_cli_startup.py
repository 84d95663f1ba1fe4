"""The command line starts light: its help, its tab completion and the options of every command.

Not timed (benchmarks/bench_startup.py measures the start-up): what is checked is what makes it
slow, the libraries a help or a completion imports.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys

import click
import pytest

from fwctl.cli import common
from fwctl.cli.main import cli

HEAVY = ("casadi", "scipy", "matplotlib", "pymavlink", "jsbsim", "mcap", "numpy")

SCORE_NEEDS_NONE_OF = ("casadi", "scipy", "matplotlib", "pymavlink", "jsbsim", "mcap", "fwctl.aircraft",
                       "fwctl.io.flight_artifact", "fwctl.io.foxglove", "fwctl.io.log_types", "fwctl.io.sweep_index")
"""What ``fwctl score FLIGHT.mcap`` has no use for: the solver, SciPy (the KD-tree is for long
queries only), plotting (``--plot``), the mcap package (fwctl reads the records itself; its writer
is the recorder's), the aircraft files, the flight writer and the Foxglove builders, the log
readers and the sweep index."""

_PROBE = """
import json, sys
from fwctl.cli.main import main
modules = json.loads(sys.argv[1])
code = main(sys.argv[2:])
print(json.dumps({"code": code, "loaded": [m for m in modules if m in sys.modules]}), file=sys.stderr)
"""


def _probe(*args: str, env: dict[str, str] | None = None, modules: tuple[str, ...] = HEAVY) -> tuple[dict, str]:
    """Run ``fwctl ARGS`` in a fresh interpreter; (its exit code and which of ``modules`` it
    imported, its stdout)."""
    proc = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(modules), *args], capture_output=True,
                          text=True, timeout=120, env={**os.environ, **(env or {})})
    last = proc.stderr.strip().splitlines()[-1]
    return json.loads(last), proc.stdout


@pytest.mark.parametrize("args", [["--help"], ["score", "--help"], ["sim", "--help"], ["sweep", "--help"],
                                  ["aircraft", "--help"], ["sysid", "--help"]])
def test_help_imports_no_heavy_library(args):
    info, out = _probe(*args)
    assert info["code"] == 0 and "Usage: fwctl" in out
    assert info["loaded"] == [], f"fwctl {' '.join(args)} imported {info['loaded']}"


def test_completion_imports_no_heavy_library():
    info, out = _probe(env={"_FWCTL_COMPLETE": "bash_complete", "COMP_WORDS": "fwctl sim --sa", "COMP_CWORD": "2"})
    assert info["code"] == 0
    assert "plain,--sampling" in out.splitlines()
    assert info["loaded"] == []


@pytest.mark.parametrize("args", [["aircraft", "list"], ["aircraft", "show", "--aircraft", "x8"]])
def test_finding_and_showing_aircraft_imports_no_heavy_library(args):
    info, out = _probe(*args)
    assert info["code"] == 0 and ("aerosonde" in out or "x8" in out)
    assert info["loaded"] == []


def test_scoring_a_sim_flight_imports_only_what_it_reads_and_scores(nmpc_flight):
    """The start-up of ``fwctl score FLIGHT.mcap`` (benchmarks/bench_startup.py times it): NumPy,
    fwctl's MCAP reader and the metrics, none of :data:`SCORE_NEEDS_NONE_OF`."""
    _, flight = nmpc_flight
    info, out = _probe("score", str(flight), modules=(*SCORE_NEEDS_NONE_OF, "numpy", "fwctl.score.metrics"))
    assert info["code"] == 0 and "airspeed_error_mean" in out
    unneeded = [m for m in info["loaded"] if m in SCORE_NEEDS_NONE_OF]
    assert unneeded == [], f"fwctl score {flight.name} imported {unneeded}"
    assert info["loaded"] == ["numpy", "fwctl.score.metrics"]  # the probe sees what scoring imports


def _commands(command: click.Command, path: tuple[str, ...] = ("fwctl",)):
    yield path, command
    if isinstance(command, click.Group):
        for name, sub in command.commands.items():
            yield from _commands(sub, path + (name,))


def test_every_option_of_every_command_has_a_help_text():
    missing = [f"{' '.join(path)} {'/'.join(p.opts)}" for path, cmd in _commands(cli) for p in cmd.params
               if isinstance(p, click.Option) and not (p.help or "").strip()]
    assert missing == []
    assert len(list(_commands(cli))) >= 14  # the walk reaches the subcommands of groups


def test_aircraft_list_is_in_the_top_level_help(fwctl_cli):
    code, out, _ = fwctl_cli("--help")
    assert code == 0 and "aircraft list" in out


def test_options_come_from_the_environment(fwctl_cli, monkeypatch):
    monkeypatch.setenv("FWCTL_AIRCRAFT_SHOW_FORMAT", "json")
    monkeypatch.setenv("FWCTL_AIRCRAFT_SHOW_AIRCRAFT", "x8")
    code, out, _ = fwctl_cli("aircraft", "show")
    assert code == 0 and json.loads(out)["name"] == "x8"
    code, out, _ = fwctl_cli("aircraft", "show", "--aircraft", "aerosonde")  # the command line wins
    assert code == 0 and json.loads(out)["name"] == "aerosonde"
    names = {p.name: p.envvar for p in cli.commands["sim"].params}
    assert names["duration"] == "FWCTL_SIM_DURATION" and names["plan_file"] == "FWCTL_SIM_PLAN"
    assert names["fmt"] == "FWCTL_SIM_FORMAT"


def test_sim_wind_help_states_the_builtin_missions_wind(fwctl_cli):
    from fwctl.sim.defaults import DEFAULT_WIND_NED

    code, out, _ = fwctl_cli("sim", "--help")
    text = " ".join(out.split())
    assert code == 0
    assert f"[default: {common.ned_text(DEFAULT_WIND_NED)} for the built-in mission" in text
    assert "[default: 0,0,0]" not in text


def test_verbose_shows_the_library_log_and_quiet_hides_progress(fwctl_cli, monkeypatch):
    code, out, err = fwctl_cli("aircraft", "show", "--format", "json")
    assert code == 0 and "debug" not in err
    code, out, err = fwctl_cli("-vv", "aircraft", "show", "--format", "json")
    assert code == 0 and json.loads(out)["name"] == "aerosonde"  # results stay alone on stdout
    assert "fwctl: debug: fwctl.aircraft: aircraft aerosonde: reading" in err
    assert logging.getLogger("fwctl").level == logging.DEBUG
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    code, _, _ = fwctl_cli("-q", "aircraft", "list")
    assert code == 0 and common.is_quiet() and not common.progress_enabled()
    assert logging.getLogger("fwctl").level == logging.WARNING
    code, _, err = fwctl_cli("-q", "-v", "aircraft", "list")
    assert code == 2 and "not both" in err
    fwctl_cli("aircraft", "list")
    assert not common.is_quiet()


def test_quiet_hides_informational_lines_not_results(fwctl_cli, capsys):
    code, out, _ = fwctl_cli("-q", "aircraft", "list")
    assert code == 0 and "aerosonde" in out  # results as ever
    common.say("wrote 7 figures")  # the command's informational lines: hidden under -q
    assert capsys.readouterr().err == ""
    fwctl_cli("aircraft", "list")
    common.say("wrote 7 figures")
    assert capsys.readouterr().err == "fwctl: wrote 7 figures\n"
