"""Options, error and warning reporting shared by every subcommand (defined once here)."""

from __future__ import annotations

import contextlib
import json
import logging
import os
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path

import click

from fwctl.errors import FwctlError, FwctlWarning, OutputError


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


def option_envvars(command: click.Command, prefix: str) -> None:
    """Name the environment variable of every option of ``command`` and its subcommands after the
    command path and the option's long flag: ``FWCTL_SIM_DURATION`` for ``fwctl sim --duration``,
    ``FWCTL_SCORE_FORMAT`` for ``fwctl score --format`` (click's automatic names would use the
    Python parameter name, ``..._FMT``). An option that names its own variable keeps it;
    ``--help`` and ``--version`` come from the command line only."""
    for param in command.params:
        if not isinstance(param, click.Option):
            continue
        if param.name in ("help", "version"):
            param.allow_from_autoenv = False
            continue
        flag = next((o for o in param.opts if o.startswith("--")), None)
        if param.envvar is None and flag is not None:
            param.envvar = f"{prefix}_{flag[2:].replace('-', '_').upper()}"
    if isinstance(command, click.Group):
        for name, sub in command.commands.items():
            option_envvars(sub, f"{prefix}_{name.replace('-', '_').upper()}")


def usage_error_line(exc: click.ClickException) -> str:
    """A click error (a bad option value, a missing argument, a usage mistake) as the text of one
    ``fwctl: error:`` line, like every other error: click's message and, for a usage error, where
    to find the command's help (instead of click's three-line usage block)."""
    text = "; ".join(ln.strip() for ln in exc.format_message().splitlines() if ln.strip())
    ctx = getattr(exc, "ctx", None)
    if isinstance(exc, click.UsageError) and ctx is not None:
        text += f" (see '{ctx.command_path} --help')"
    return text


def warn_user(text: str) -> None:
    """Print ``fwctl: warning: <text>`` on stderr."""
    click.echo(f"fwctl: warning: {text}", err=True)


_SUBJECTS: list[str] = []
"""The files the warnings of the running command are about (innermost last): see
:func:`warnings_about`."""


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file=None, line=None) -> None:
    """:func:`warnings.showwarning` for the CLI: ``<file>: <message>`` for a
    :class:`FwctlWarning`; ``<file>: <Category>: <message>`` for any other (numpy's
    RuntimeWarning, a library's UserWarning) raised while a command works on ``<file>``
    (:func:`warnings_about`), ``<Category>: <message>`` outside; never the source line."""
    if isinstance(message, FwctlWarning):
        warn_user(str(message))
    else:
        text = " ".join(str(message).split())  # one line, whatever the library wrote
        where = f"{_SUBJECTS[-1]}: " if _SUBJECTS else ""
        warn_user(f"{where}{category.__name__}: {text}")


@contextlib.contextmanager
def warnings_about(path: str | os.PathLike[str]) -> Iterator[None]:
    """Inside the block the command works on ``path`` (the log sysid fits, the plan sim reads):
    a warning that does not name its file itself is shown as ``fwctl: warning: <path>: ...``."""
    _SUBJECTS.append(str(path))
    try:
        yield
    finally:
        _SUBJECTS.pop()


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


def _writable_folder(folder: Path, path: Path, option: str) -> None:
    """``folder`` exists, is a folder and can be written in; else OutputError naming ``path``."""
    if not folder.exists():
        raise OutputError(f"cannot write {option}: folder {folder} does not exist", path=path)
    if not folder.is_dir():
        raise OutputError(f"cannot write {option}: {folder} is a file, not a folder", path=path)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write {option}: no permission to write in {folder}", path=path)


def check_output_file(path: str | os.PathLike[str] | None, option: str = "--output") -> None:
    """Before any work: the output file ``path`` of ``option`` can be written (it is not a
    folder, its folder exists and is writable). None (no output asked for) passes. Raises
    OutputError, one line naming the file, so a command fails at once instead of after the work."""
    if path is None:
        return
    p = Path(path)
    if p.is_dir():
        raise OutputError(f"cannot write {option}: it is a folder, not a file", path=p)
    if p.exists() and not os.access(p, os.W_OK):
        raise OutputError(f"cannot write {option}: the file is not writable", path=p)
    _writable_folder(p.parent if str(p.parent) else Path("."), p, option)


def check_output_dir(path: str | os.PathLike[str] | None, option: str) -> None:
    """Before any work: the output folder ``path`` of ``option`` is a folder that can be written
    in, or can be created (its nearest existing parent is a writable folder). None passes.
    Raises OutputError naming the folder."""
    if path is None:
        return
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise OutputError(f"cannot write {option}: it is a file, not a folder", path=p)
        _writable_folder(p, p, option)
        return
    parent = p.absolute().parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    _writable_folder(parent, p, option)


def aircraft_option(default: str | None = "aerosonde", help_extra: str = ""):
    return click.option(
        "--aircraft", "-a", "aircraft", default=default, show_default=default is not None,
        help="Aircraft: a name on the aircraft search path ('fwctl aircraft list' shows them) or a path to "
             "a TOML file." + help_extra)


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


CALM = (0.0, 0.0, 0.0)
"""No wind: the default of ``--wind`` unless a command says otherwise."""


def ned_text(v) -> str:
    """A vector as the command line writes it: ``0,8,0``."""
    return ",".join(f"{float(x):g}" for x in v)


def wind_option(name: str = "--wind", help_extra: str = "", default: tuple[float, float, float] | None = CALM):
    """The wind option. ``default=None``: the command decides the wind when the option is not
    given (it receives None) and ``help_extra`` says what it decides."""
    return click.option(
        name, "wind", type=Vector3(), default=None if default is None else ned_text(default),
        show_default=default is not None,
        help="Constant wind N,E,D in m/s: the velocity of the air mass (the direction it blows TOWARDS, "
             "as PX4 reports it, not the meteorological 'from')." + help_extra)


SAMPLING_HELP = ("time (the reference advances with time, no sampling), wind-aware (the paper's sampling) or "
                 "wind-triangle (exact, with the crab angle)")
"""What each reference sampling strategy is (the names: :data:`fwctl.plan.choices.SAMPLINGS`)."""

TURBULENCE_HELP = "Dryden turbulence (MIL-F-8785C low altitude)"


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


LIBRARY_LOGGERS = ("fwctl", "sysid")
"""The loggers of the library; :func:`set_verbosity` shows their records on stderr."""

_VERBOSITY = {"quiet": False}


class _StderrLog(logging.Handler):
    """A library log record as one line on stderr, like the CLI's own lines: ``fwctl: info: ...``
    (the stream is looked up at each record, so a test's captured stderr receives it)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            where = f"{record.name}: " if record.levelno <= logging.DEBUG else ""
            click.echo(f"fwctl: {record.levelname.lower()}: {where}{self.format(record)}", err=True)
        except Exception:  # noqa: BLE001 - logging must never break a command
            self.handleError(record)


def verbosity_level(verbose: int, quiet: bool) -> int:
    """The logging level of the library on stderr: warnings and errors by default and with -q,
    the progress log (INFO) with -v, everything (DEBUG) with -vv."""
    if quiet:
        return logging.WARNING
    return {0: logging.WARNING, 1: logging.INFO}.get(verbose, logging.DEBUG)


def set_verbosity(verbose: int = 0, quiet: bool = False) -> None:
    """What the command says on stderr besides its warnings and errors (``fwctl -q``/``-v``):
    -q hides progress bars and informational lines (:func:`say`), -v/-vv show the library's log
    records at INFO/DEBUG. Results on stdout are never affected."""
    if quiet and verbose:
        raise click.UsageError("give -q/--quiet or -v/--verbose, not both")
    _VERBOSITY["quiet"] = quiet
    level = verbosity_level(verbose, quiet)
    for name in LIBRARY_LOGGERS:
        log = logging.getLogger(name)
        if not any(isinstance(h, _StderrLog) for h in log.handlers):
            log.addHandler(_StderrLog())
        log.setLevel(level)


def is_quiet() -> bool:
    return _VERBOSITY["quiet"]


def say(text: str) -> None:
    """An informational line on stderr (``fwctl: <text>``), hidden by -q."""
    if not is_quiet():
        click.echo(f"fwctl: {text}", err=True)


def verbosity_options(f):
    """``-q/--quiet`` and ``-v/--verbose`` (repeatable), given once, before the command:
    ``fwctl -q sim ...``."""
    f = click.option("--verbose", "-v", "verbose", count=True,
                     help="Show the library's progress log on stderr (-vv: debug detail).")(f)
    f = click.option("--quiet", "-q", "quiet", is_flag=True,
                     help="Only results, warnings and errors: no progress bars or informational lines on "
                          "stderr.")(f)
    return f


def progress_enabled() -> bool:
    """Progress bars are drawn when stderr is a terminal and -q was not given."""
    return sys.stderr.isatty() and not is_quiet()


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
