"""The ``fwctl`` command: a thin click front end over the library.

Every subcommand parses options, calls one library function, writes its artifact and prints a
summary (results on stdout, progress and logs on stderr). Errors meant for the user
(:class:`fwctl.errors.FwctlError`) become one line on stderr and a non-zero exit code, never a
traceback.
"""

from __future__ import annotations

import signal
import sys
import threading

import click

from fwctl import __version__
from fwctl.cli.aircraft import aircraft_group
from fwctl.cli.common import FwctlGroup, option_envvars, set_verbosity, usage_error_line, verbosity_options
from fwctl.cli.fly import fly_command, sitl_command
from fwctl.cli.plan import plan_command
from fwctl.cli.score import score_command
from fwctl.cli.sim import sim_command
from fwctl.cli.sweep import sweep_command
from fwctl.cli.sysid import sysid_command


ENV_PREFIX = "FWCTL"
"""Every option can also be given as an environment variable FWCTL_<COMMAND>_<OPTION>
(``FWCTL_SIM_DURATION=5``, ``FWCTL_AIRCRAFT_SHOW_FORMAT=json``); the command line wins. The
names follow the options' long flags (:func:`fwctl.cli.common.option_envvars`)."""


@click.group(cls=FwctlGroup, context_settings={"help_option_names": ["-h", "--help"],
                                               "auto_envvar_prefix": ENV_PREFIX})
@click.version_option(__version__, prog_name="fwctl")
@verbosity_options
def cli(verbose: int, quiet: bool) -> None:
    """Fixed-wing UAV autonomy from the command line.

    \b
    fwctl sysid   fit aerodynamic coefficients from a flight log -> aircraft TOML
    fwctl plan    flatness-based reference trajectory            -> plan.mcap
    fwctl sim     NMPC closed loop in wind                       -> flight.mcap
    fwctl score   metrics, comparison tables and plots of flights
    fwctl sweep   fly a grid of winds x sampling strategies        -> sweep.json
    fwctl fly     the NMPC flies a PX4 vehicle over MAVLink          -> flight.mcap
    fwctl sitl    a MAVLink test vehicle (not an autopilot) for fly
    fwctl aircraft list|show|trim|modes|from-jsbsim   find, inspect and convert aircraft files

    \b
    Results go to stdout; progress, warnings and errors to stderr (-q: no progress).
    Any option can come from the environment: FWCTL_<COMMAND>_<OPTION>, e.g.
    FWCTL_SIM_DURATION=5 fwctl sim (the command line wins).
    Frames: NED inertial, FRD body; SI units; wind is the velocity of the air mass
    ("towards", NED).
    """
    set_verbosity(verbose, quiet)


cli.add_command(aircraft_group)
cli.add_command(plan_command)
cli.add_command(sim_command)
cli.add_command(score_command)
cli.add_command(sysid_command)
cli.add_command(sweep_command)
cli.add_command(fly_command)
cli.add_command(sitl_command)
option_envvars(cli, ENV_PREFIX)


def _terminate_as_interrupt(signum: int, frame) -> None:
    """SIGTERM (a scheduler, a container stop, a CI timeout) ends a command the way Ctrl-C does:
    through whatever SIGINT handler is in force (the MCAP writer's deferral while it writes a
    record), so a long simulation still leaves a valid MCAP of what it flew."""
    handler = signal.getsignal(signal.SIGINT)
    if callable(handler):
        handler(signum, frame)
    else:
        raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    """Console-script entry point; returns the exit code."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    try:
        rv = cli.main(args=argv, prog_name="fwctl", standalone_mode=False)
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.ClickException as exc:
        click.echo(f"fwctl: error: {usage_error_line(exc)}", err=True)
        return exc.exit_code
    except click.exceptions.Abort:
        click.echo("fwctl: interrupted", err=True)
        return 130
    except KeyboardInterrupt:
        click.echo("fwctl: interrupted", err=True)
        return 130
    except SystemExit as exc:  # click may raise it for --help in some versions
        return int(exc.code or 0)
    return rv if isinstance(rv, int) else 0


if __name__ == "__main__":
    sys.exit(main())
