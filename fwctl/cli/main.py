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

# The commands (and everything they import: numpy, casadi, click...) are imported by main(), after
# the signal handlers are in place, so that Ctrl-C or SIGTERM while fwctl is still starting ends it
# with one line and exit code 130 instead of a traceback of the import that was interrupted.


def __getattr__(name: str):
    """``fwctl.cli.main.cli`` and ``ENV_PREFIX``: the click group and its environment prefix
    (:mod:`fwctl.cli.commands`), imported on first use."""
    if name in ("cli", "ENV_PREFIX"):
        from fwctl.cli import commands

        return getattr(commands, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
        return _run(argv)
    except KeyboardInterrupt:  # while the commands were still being imported
        sys.stderr.write("fwctl: interrupted\n")
        return 130


def _run(argv: list[str] | None) -> int:
    import click

    from fwctl.cli.commands import cli
    from fwctl.cli.common import usage_error_line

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
