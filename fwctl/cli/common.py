"""Options, error and warning reporting shared by every subcommand (defined once here)."""

from __future__ import annotations

import contextlib
import json
import sys
import warnings
from collections.abc import Iterator

import click

from fwctl.errors import FwctlError, FwctlWarning


class FwctlGroup(click.Group):
    """A click group whose commands turn :class:`FwctlError` into one line and an exit code,
    and show warnings as one line each (:func:`user_warnings`)."""

    def invoke(self, ctx):
        with user_warnings():
            try:
                return super().invoke(ctx)
            except FwctlError as exc:
                click.echo(f"fwctl: error: {exc}", err=True)
                ctx.exit(exc.exit_code)


def warn_user(text: str) -> None:
    """Print ``fwctl: warning: <text>`` on stderr."""
    click.echo(f"fwctl: warning: {text}", err=True)


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file=None, line=None) -> None:
    """:func:`warnings.showwarning` for the CLI: ``<file>: <message>`` for a
    :class:`FwctlWarning`, ``<Category>: <message>`` for any other, never the source line."""
    if isinstance(message, FwctlWarning):
        warn_user(str(message))
    else:
        warn_user(f"{category.__name__}: {message}")


@contextlib.contextmanager
def user_warnings() -> Iterator[None]:
    """Inside the block, warnings issued with :func:`warnings.warn` reach the user as one line
    ``fwctl: warning: <file>: <message>`` on stderr (not Python's ``path.py:123: Category: ...``
    with the source line); the previous :func:`warnings.showwarning` is restored afterwards."""
    previous = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        yield
    finally:
        warnings.showwarning = previous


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


class FloatList(click.ParamType):
    """Numbers written "a,b,c" (commas or spaces): ``--excite-airspeeds 18,22,28``."""

    name = "V1,V2,..."

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        try:
            vals = tuple(float(v) for v in str(value).replace(",", " ").split())
        except ValueError:
            vals = ()
        if not vals:
            self.fail(f"expected numbers separated by commas, got {value!r}", param, ctx)
        return vals


def excitation_options(f):
    """The identification-manoeuvre options of commands that fly (``--excite``,
    ``--excite-amplitude``, ``--excite-airspeeds``); the names are those of
    :data:`fwctl.sim.excitation.MANOEUVRES`."""
    f = click.option("--excite-airspeeds", "excite_airspeeds", type=FloatList(), default=None,
                     help="Fly the manoeuvres at each of these trim airspeeds (m/s) in turn, in one flight: one "
                          "segment per airspeed, recorded in the flight (/log, metadata fwctl.excitation).")(f)
    f = click.option("--excite-amplitude", type=float, default=1.0, show_default=True,
                     help="Scale of the manoeuvre amplitudes (sized from the aircraft's control power).")(f)
    f = click.option("--excite", default="none", show_default=True, metavar="NAME[+NAME...]",
                     help="Identification manoeuvres added to the controller's commands: none, doublet, 3211, "
                          "multisine, throttle-steps, or sequence (each axis in turn: doublet, 3-2-1-1, "
                          "multisine; then throttle steps). Names joined by '+' are flown one after the other; "
                          "multisine alone is the multi-axis orthogonal multisine over the whole flight.")(f)
    return f


def emit(result: dict, fmt: str, text: str) -> None:
    """Print a result on stdout as text or JSON."""
    if fmt == "json":
        click.echo(json.dumps(result, indent=2, allow_nan=False, default=float))
    else:
        click.echo(text)


def progress_enabled() -> bool:
    return sys.stderr.isatty()


class _Bar:
    """A minimal progress bar on stderr (only when stderr is a terminal)."""

    def __init__(self, total: int, label: str):
        self.total = max(1, total)
        self.label = label
        self.enabled = progress_enabled()
        self._last = -1

    def __call__(self, done: int, total: int | None = None, note: str = "") -> None:
        """Show ``done`` of the total; ``note`` (e.g. counts and an ETA) follows the percentage and
        forces a redraw."""
        if not self.enabled:
            return
        pct = int(100 * done / self.total)
        if pct != self._last or note:
            self._last = pct
            n = pct // 4
            tail = f" {note}" if note else ""
            sys.stderr.write(f"\r{self.label} [{'#' * n}{'.' * (25 - n)}] {pct:3d}%{tail}\033[K")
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
