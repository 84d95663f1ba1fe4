"""The ``fwctl`` click group and its subcommands (the entry point is :func:`fwctl.cli.main.main`)."""

from __future__ import annotations

import click

from fwctl import __version__
from fwctl.cli.aircraft import aircraft_group
from fwctl.cli.common import FwctlGroup
from fwctl.cli.fly import fly_command, sitl_command
from fwctl.cli.plan import plan_command
from fwctl.cli.score import score_command
from fwctl.cli.sim import sim_command
from fwctl.cli.sweep import sweep_command
from fwctl.cli.sysid import sysid_command

@click.group(cls=FwctlGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="fwctl")
def cli() -> None:
    """Fixed-wing UAV autonomy from the command line.

    \b
    fwctl sysid   fit aerodynamic coefficients from a flight log -> aircraft TOML
    fwctl plan    flatness-based reference trajectory            -> plan.mcap
    fwctl sim     NMPC closed loop in wind                       -> flight.mcap
    fwctl score   metrics, comparison tables and plots of flights
    fwctl sweep   fly a grid of winds x sampling strategies        -> sweep.json
    fwctl fly     the NMPC flies a PX4 vehicle over MAVLink          -> flight.mcap
    fwctl sitl    a MAVLink test vehicle (not an autopilot) for fly
    fwctl aircraft show|trim|modes   inspect an aircraft file

    Frames: NED inertial, FRD body; SI units; wind is the velocity of the air mass
    ("towards", NED).
    """


cli.add_command(aircraft_group)
cli.add_command(plan_command)
cli.add_command(sim_command)
cli.add_command(score_command)
cli.add_command(sysid_command)
cli.add_command(sweep_command)
cli.add_command(fly_command)
cli.add_command(sitl_command)
