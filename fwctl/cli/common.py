"""Options and error handling shared by every subcommand (defined once here)."""

from __future__ import annotations

import functools
import json
import sys

import click

from fwctl.errors import FwctlError


class FwctlGroup(click.Group):
    """A click group whose commands turn :class:`FwctlError` into one line and an exit code."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except FwctlError as exc:
            click.echo(f"fwctl: error: {exc}", err=True)
            ctx.exit(exc.exit_code)


def aircraft_option(default: str | None = "aerosonde", help_extra: str = ""):
    return click.option(
        "--aircraft", "-a", "aircraft", default=default, show_default=default is not None,
        help="Aircraft: a file stem of aircraft_params/ (aerosonde, aerosonde_simple, advanced_plane, x8) "
             "or a path to a TOML file." + help_extra)


format_option = click.option(
    "--format", "fmt", type=click.Choice(["text", "json"]), default="text", show_default=True,
    help="Output format of the summary on stdout (json for machines).")

output_option = click.option(
    "--output", "-o", "output", type=click.Path(dir_okay=False), default=None,
    help="Output MCAP file.")


class Vector3(click.ParamType):
    """Three numbers written "N,E,D" (commas or spaces): ``--wind 8,0,0``."""

    name = "N,E,D"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        parts = str(value).replace(",", " ").split()
        try:
            vals = tuple(float(v) for v in parts)
        except ValueError:
            vals = ()
        if len(vals) != 3:
            self.fail(f"expected three numbers N,E,D, got {value!r}", param, ctx)
        return vals


def wind_option(name: str = "--wind", help_extra: str = ""):
    return click.option(
        name, "wind", type=Vector3(), default="0,0,0", show_default=True,
        help="Constant wind N,E,D in m/s: the velocity of the air mass (the direction it blows TOWARDS, "
             "as PX4 reports it, not the meteorological 'from')." + help_extra)


def emit(result: dict, fmt: str, text: str) -> None:
    """Print a result on stdout as text or JSON."""
    if fmt == "json":
        click.echo(json.dumps(result, indent=2, allow_nan=False, default=float))
    else:
        click.echo(text)


def progress_enabled() -> bool:
    return sys.stderr.isatty()


def handle_errors(fn):
    """Decorator for commands used outside the group (tests calling the function directly)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except FwctlError as exc:
            click.echo(f"fwctl: error: {exc}", err=True)
            sys.exit(exc.exit_code)

    return wrapper


class _Bar:
    """A minimal progress bar on stderr (only when stderr is a terminal)."""

    def __init__(self, total: int, label: str):
        self.total = max(1, total)
        self.label = label
        self.enabled = progress_enabled()
        self._last = -1

    def __call__(self, done: int, total: int | None = None) -> None:
        if not self.enabled:
            return
        pct = int(100 * done / self.total)
        if pct != self._last:
            self._last = pct
            n = pct // 4
            sys.stderr.write(f"\r{self.label} [{'#' * n}{'.' * (25 - n)}] {pct:3d}%")
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


class progress_bar:
    """``with progress_bar(n, "label") as bar: bar(done, total)``."""

    def __init__(self, total: int, label: str):
        self.bar = _Bar(total, label)

    def __enter__(self) -> _Bar:
        return self.bar

    def __exit__(self, *exc) -> None:
        self.bar.close()
