"""Errors that fwctl reports to a user as one line (the CLI prints them, never a traceback).

Library code raises these; only :mod:`fwctl.cli` turns them into messages and exit codes.
"""

from __future__ import annotations

from pathlib import Path


class _FileMessage:
    """A message about a file: ``path`` (or None) and ``message``; ``str()`` is
    ``"<path>: <message>"``, or just the message when no file is known."""

    def __init__(self, message: str, *, path: str | Path | None = None):
        self.path = None if path is None else str(path)
        self.message = message
        super().__init__(f"{self.path}: {message}" if self.path else message)


class FwctlError(_FileMessage, Exception):
    """Base class of every error meant for the user. ``str(err)`` is the one-line message."""

    exit_code = 2


class AircraftFileError(FwctlError):
    """An aircraft TOML file is missing, malformed or physically invalid."""


class ConfigError(FwctlError):
    """A configuration file (weights, scenario, waypoints) is invalid."""


class ArtifactError(FwctlError):
    """An MCAP artifact is truncated, foreign or lacks what the caller needs."""


class LogError(FwctlError):
    """A flight log cannot be read, or lacks the topics a command needs."""


class InfeasibleError(FwctlError):
    """A requested flight condition or trajectory is outside the aircraft's envelope."""


class SolverError(FwctlError):
    """A numerical solve (trim, QP, NLP) failed in a way the caller cannot recover from."""


class FwctlWarning(_FileMessage, UserWarning):
    """Base class of every warning meant for the user: a file was read only in part, or a value
    had to be assumed. Library code issues it with :func:`warnings.warn`; the CLI shows it as
    one line ``fwctl: warning: <file>: <message>``. ``str(w)`` is ``"<file>: <message>"`` (just
    the message when no file is known)."""


class OutputError(FwctlError):
    """An output cannot be written where it was asked for (its folder is missing, is a file or
    is not writable, or the output path is a folder)."""


class LinkError(FwctlError):
    """A MAVLink connection cannot be opened, or the vehicle on it does not answer as needed."""
