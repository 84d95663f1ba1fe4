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
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fwctl.errors import ConfigError
from fwctl.score.flight import label_text

SWEEP_KIND = "fwctl.sweep"
SWEEP_VERSION = 1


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
    for i, item in enumerate(flights):
        where = f"flights[{i}]"
        if not isinstance(item, dict):
            raise ConfigError(f"{where} is not an object", path=p)
        unknown = sorted(set(item) - {"path", "labels", "name"})
        if unknown:
            raise ConfigError(f"{where} has unknown key(s) {', '.join(unknown)} "
                              "(allowed: path, labels, name)", path=p)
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
    return entries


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
        if isinstance(e, SweepEntry):
            fp, labels, name = e.path, dict(e.labels), e.name
        elif isinstance(e, Mapping) and e.get("path"):
            fp, labels, name = e["path"], dict(e.get("labels") or {}), e.get("name")
        else:
            raise ConfigError(f"sweep entry {i} has no path", path=p)
        target = Path(fp).resolve()
        try:
            stored = target.relative_to(base).as_posix()
        except ValueError:
            stored = str(target)
        item: dict[str, Any] = {"path": stored,
                                "labels": {str(k): _json_label(v) for k, v in labels.items()}}
        if name:
            item["name"] = str(name)
        flights.append(item)
    if not flights:
        raise ConfigError("a sweep index needs at least one flight", path=p)
    doc = {"kind": SWEEP_KIND, "version": SWEEP_VERSION, "flights": flights}
    text = json.dumps(doc, indent=2, allow_nan=False) + "\n"
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".partial", dir=p.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return p
