"""``fwctl plan``."""

from __future__ import annotations

import click


@click.command("plan", context_settings={"ignore_unknown_options": True})
@click.argument("args", nargs=-1, type=click.UNPROCESSED)
def plan_command(args) -> None:
    """Not available yet in this version of fwctl."""
    raise click.ClickException("'fwctl plan' is not available yet in this version")
