"""``fwctl sysid``."""

from __future__ import annotations

import click


@click.command("sysid", context_settings={"ignore_unknown_options": True})
@click.argument("args", nargs=-1, type=click.UNPROCESSED)
def sysid_command(args) -> None:
    """Not available yet in this version of fwctl."""
    raise click.ClickException("'fwctl sysid' is not available yet in this version")
