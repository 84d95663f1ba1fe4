"""The sweep index (``sweep.json``): which flights form one sweep and their sweep labels.

Written by ``fwctl sweep`` (:func:`fwctl.sim.sweep.run_sweep`), read by ``fwctl score``
(:func:`fwctl.io.score_inputs.resolve_inputs`). Format::

    {
      "kind": "fwctl.sweep",
      "version": 1,
      "flights": [
        {"path": "wind_4/time.mcap", "labels": {"wind_m_s": 4, "sampling": "time"}},
        {"path": "/abs/path/flight.mcap", "labels": {...}, "name": "optional column name"}
      ]
    }

``path`` is relative to the folder of the index file (or absolute) and names a sim MCAP or a
flight log (not another index). ``labels`` maps sweep parameters to JSON strings, numbers or
booleans (``wind_m_s``, ``sampling``, ``wind_dir_deg``, ``seed``, ...); they are read as text
(:func:`fwctl.score.flight.label_text`: integral numbers without a decimal point, booleans as
``true``/``false``) and override labels of the same name in the flight's own run metadata.
``name`` is optional (default: the file stem, made unique across the sweep).

Version 2 (written by ``fwctl sweep`` since it became resumable) adds, per entry, ``case`` (the
case's parameters), ``key`` (a SHA-256 of everything that determines the flight) and ``sha256``
(of the flight file), and records a case that failed as an entry with ``error`` (its one-line
message) and no ``path``. Readers of flights (:func:`read_sweep_index`) skip failed entries with
a warning; :func:`read_sweep_record` gives every entry as stored (what a resumed sweep reads).
"""

from __future__ import annotations

import json
import math
import re
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fwctl.errors import ConfigError, FwctlWarning
from fwctl.score.flight import label_text
from fwctl.io.atomic import write_atomically

SWEEP_KIND = "fwctl.sweep"
SWEEP_VERSION = 2
_ENTRY_KEYS = {"path", "labels", "name", "case", "key", "sha256", "error"}


@dataclass(frozen=True)
class SweepEntry:
    """One flight of a sweep: its file, its sweep labels (str -> str) and an optional name."""

    path: Path
    labels: Mapping[str, str] = field(default_factory=dict)
    name: str | None = None


def read_sweep_index(path: str | Path) -> list[SweepEntry]:
    """Read a sweep index (module docstring) and return its entries with absolute paths.

    Raises ConfigError (naming the file and the offending entry) when the file is missing, is
    not JSON, is not of kind ``fwctl.sweep``, or an entry lacks a path or has malformed labels.
    Whether the flight files exist is checked when they are loaded, not here.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("file not found", path=p) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read sweep index ({exc})", path=p) from exc
    try:
        doc = json.loads(text)
    except ValueError as exc:
        raise ConfigError(f"sweep index is not valid JSON ({exc})", path=p) from exc
    if not isinstance(doc, dict) or doc.get("kind") != SWEEP_KIND:
        kind = doc.get("kind") if isinstance(doc, dict) else None
        raise ConfigError(f"JSON file is not an fwctl sweep index (kind {kind!r}, expected "
                          f"{SWEEP_KIND!r})", path=p)
    version = doc.get("version", SWEEP_VERSION)
    if not isinstance(version, int) or version > SWEEP_VERSION:
        raise ConfigError(f"sweep index version {version!r} is not supported (this fwctl reads "
                          f"version {SWEEP_VERSION})", path=p)
    flights = doc.get("flights")
    if not isinstance(flights, list) or not flights:
        raise ConfigError("sweep index has no 'flights' list (or it is empty)", path=p)
    base = p.resolve().parent
    entries = []
    failed: list[str] = []
    for i, item in enumerate(flights):
        where = f"flights[{i}]"
        if not isinstance(item, dict):
            raise ConfigError(f"{where} is not an object", path=p)
        unknown = sorted(set(item) - _ENTRY_KEYS)
        if unknown:
            raise ConfigError(f"{where} has unknown key(s) {', '.join(unknown)} "
                              f"(allowed: {', '.join(sorted(_ENTRY_KEYS))})", path=p)
        if item.get("error") is not None and "path" not in item:
            failed.append(str(item.get("name") or where))
            continue
        fp = item.get("path")
        if not isinstance(fp, str) or not fp:
            raise ConfigError(f"{where} has no 'path' string", path=p)
        labels = item.get("labels", {})
        if not isinstance(labels, dict):
            raise ConfigError(f"{where}.labels is not an object", path=p)
        for k, v in labels.items():
            if isinstance(v, (dict, list)) or v is None:
                raise ConfigError(f"{where}.labels.{k} must be a string, number or boolean",
                                  path=p)
        name = item.get("name")
        if name is not None and (not isinstance(name, str) or not name):
            raise ConfigError(f"{where}.name must be a non-empty string", path=p)
        target = Path(fp)
        entries.append(SweepEntry(path=target if target.is_absolute() else base / target,
                                  labels={str(k): label_text(v) for k, v in labels.items()},
                                  name=name))
    if failed:
        warnings.warn(FwctlWarning(f"{len(failed)} case(s) of the sweep failed and are left out: "
                                   f"{', '.join(failed[:5])}{' ...' if len(failed) > 5 else ''}", path=p),
                      stacklevel=2)
    if not entries:
        raise ConfigError("every case of the sweep failed: no flight to read", path=p)
    return entries


def read_sweep_record(path: str | Path) -> list[dict]:
    """Every entry of a sweep index as stored (failed ones included), for a sweep that resumes;
    an unreadable index is an error (ConfigError naming the file) rather than a fresh start, so
    that no finished case is silently flown again over a damaged index."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ConfigError(f"cannot read the sweep index to resume from ({exc}); move it away to start afresh",
                          path=p) from None
    if not isinstance(doc, dict) or doc.get("kind") != SWEEP_KIND or not isinstance(doc.get("flights"), list):
        raise ConfigError("not an fwctl sweep index; move it away to start afresh", path=p)
    return [item for item in doc["flights"] if isinstance(item, dict)]


def _json_label(value: Any) -> Any:
    """Labels are written as JSON numbers when their text is a plain number, else as text."""
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)):
        return value if math.isfinite(float(value)) else str(value)
    text = str(value)
    if re.fullmatch(r"-?\d+", text):
        return int(text)
    if re.fullmatch(r"-?(\d+\.\d*|\.\d+|\d+)([eE][-+]?\d+)?", text):
        return float(text)
    return text


def write_sweep_index(path: str | Path, entries: Iterable[SweepEntry | Mapping[str, Any]]) -> Path:
    """Write a sweep index (module docstring) atomically and return its path.

    ``entries`` are :class:`SweepEntry` objects or mappings with ``path``, optional ``labels``
    and ``name``. Paths below the index's folder are stored relative to it (the sweep folder
    can then be moved as a whole), others absolute. Label values that read as numbers are
    stored as JSON numbers. Raises ConfigError for an empty sweep or an entry without a path.
    """
    p = Path(path)
    base = p.resolve().parent
    flights = []
    for i, e in enumerate(entries):
        extra: dict[str, Any] = {}
        if isinstance(e, SweepEntry):
            fp, labels, name = e.path, dict(e.labels), e.name
        elif isinstance(e, Mapping) and (e.get("path") or e.get("error")):
            fp, labels, name = e.get("path"), dict(e.get("labels") or {}), e.get("name")
            extra = {k: e[k] for k in ("case", "key", "sha256", "error") if e.get(k) is not None}
        else:
            raise ConfigError(f"sweep entry {i} has no path", path=p)
        item: dict[str, Any] = {}
        if fp is not None and not extra.get("error"):
            target = Path(fp).resolve()
            try:
                item["path"] = target.relative_to(base).as_posix()
            except ValueError:
                item["path"] = str(target)
        item["labels"] = {str(k): _json_label(v) for k, v in labels.items()}
        if name:
            item["name"] = str(name)
        item.update(extra)
        flights.append(item)
    if not flights:
        raise ConfigError("a sweep index needs at least one flight", path=p)
    doc = {"kind": SWEEP_KIND, "version": SWEEP_VERSION, "flights": flights}
    text = json.dumps(doc, indent=2, allow_nan=False) + "\n"
    write_atomically(p, text)
    return p
