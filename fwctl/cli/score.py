"""``fwctl score``."""

from __future__ import annotations

import click


@click.command("score", context_settings={"ignore_unknown_options": True})
@click.argument("args", nargs=-1, type=click.UNPROCESSED)
def score_command(args) -> None:
    """Not available yet in this version of fwctl."""
    raise click.ClickException("'fwctl score' is not available yet in this version")
