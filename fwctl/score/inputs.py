"""Resolve what ``fwctl score`` is given into scored :class:`~fwctl.score.flight.Flight` objects.

Three kinds of input, told apart by their content (not their extension):

* a ``fwctl sim`` MCAP (magic ``\\x89MCAP0``, run metadata ``kind = "sim"`` or a ``/fwctl/state``
  topic): it holds its own reference, see :func:`fwctl.score.flight.flight_from_artifact`;
* a real flight log (PX4 ULog, MAVLink .tlog, ArduPilot DataFlash .bin, read by
  :func:`fwctl.io.logs.read_log`), scored against a ``plan.mcap`` (its ``/plan/reference`` rows)
  or, without a plan, against the setpoints the log recorded;
* a sweep index (a JSON file, first non-blank character ``{``), see below.

Sweep index format (``sweep.json``, written by :func:`write_sweep_index`)::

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
booleans (``wind_m_s``, ``sampling``, ``wind_dir_deg``, ``seed``, ...); they are stored as text
(integral numbers without a decimal point, booleans as ``true``/``false``) and override labels
of the same name in the flight's own run metadata. ``name`` is optional (default: the file stem,
made unique across the sweep).

Plan origin: a plan artifact may state the geodetic origin (WGS-84 latitude/longitude in deg,
altitude AMSL in m) of its NED frame in its ``fwctl.run`` metadata, either as ``origin`` = JSON
list ``[lat_deg, lon_deg, alt_m]`` or as the three keys ``origin_lat_deg``, ``origin_lon_deg``,
``origin_alt_m``. When both that origin and the log's EKF origin are known, the plan is shifted
onto the log's frame (label ``origin = "plan-to-ekf"``); otherwise the plan is taken to be in the
log's local NED frame as it is (label ``origin`` says which origin was unknown).

Library code: nothing here prints. Warnings of the readers (:class:`fwctl.io.logs.LogWarning`,
:class:`fwctl.io.mcap.TruncatedArtifactWarning`) and notes of this module are returned as text
lines in :attr:`ResolvedFlights.warnings`; errors are :class:`fwctl.errors.FwctlError` subclasses
with one-line messages naming the file.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import tempfile
import warnings as _warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fwctl.errors import ArtifactError, ConfigError, LogError
from fwctl.io import topics
from fwctl.score.flight import (
    ALIGN_NEAREST,
    ALIGN_TIME,
    Flight,
    flight_from_artifact,
    flight_from_log,
    origin_offset_ned,
)

SWEEP_KIND = "fwctl.sweep"
SWEEP_VERSION = 1
ALIGNMENTS = (ALIGN_TIME, ALIGN_NEAREST)
"""Ways of pairing a real log with a plan: by time since the start of fixed-wing flight, or each
sample with the nearest plan point."""

INPUT_SIM = "sim"
INPUT_LOG = "log"
INPUT_SWEEP = "sweep"

ORIGIN_ALIGNED = "plan-to-ekf"
ORIGIN_PLAN_UNKNOWN = "plan-origin-unknown"
ORIGIN_LOG_UNKNOWN = "ekf-origin-unknown"
FAR_ORIGIN_M = 50_000.0
"""A plan origin farther than this (m, horizontal) from the log's EKF origin is reported."""

_MCAP_MAGIC = b"\x89MCAP0\r\n"
_FORMAT_NAMES = {"ulog": "ULog", "tlog": "MAVLink telemetry log", "dataflash": "DataFlash log"}
_NON_FLIGHT_KINDS = {"plan": "a plan artifact (give it with --plan next to a real flight log)",
                     "sysid": "a sysid artifact, not a flight"}


# --- sweep index --------------------------------------------------------------------------------

@dataclass(frozen=True)
class SweepEntry:
    """One flight of a sweep: its file, its sweep labels (str -> str) and an optional name."""

    path: Path
    labels: Mapping[str, str] = field(default_factory=dict)
    name: str | None = None


def label_text(value: Any) -> str:
    """A label value as text: integral numbers without ``.0``, booleans ``true``/``false``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        return str(int(value))
    return str(value)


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


# --- detection and warnings ---------------------------------------------------------------------

def input_kind(path: str | Path) -> str:
    """``"sim"`` for an MCAP file, ``"sweep"`` for a JSON file, ``"log"`` for anything else
    (the log reader then recognises or refuses it). Raises ConfigError for a missing path."""
    p = Path(path)
    if not p.exists():
        raise ConfigError("file not found", path=p)
    if not p.is_file():
        raise ConfigError("not a regular file", path=p)
    try:
        with open(p, "rb") as fh:
            head = fh.read(512)
    except OSError as exc:
        raise ConfigError(f"cannot open: {exc.strerror or exc}", path=p) from exc
    if head.startswith(_MCAP_MAGIC):
        return INPUT_SIM
    if head.lstrip(b" \t\r\n\xef\xbb\xbf").startswith(b"{"):
        return INPUT_SWEEP
    return INPUT_LOG


@contextlib.contextmanager
def collect_warnings(sink: list[str]) -> Iterator[None]:
    """Append the text of reader warnings (log and MCAP warnings, which name their file)
    raised inside the block to ``sink``, once each; other warnings pass on unchanged."""
    from fwctl.io.logs import LogWarning
    from fwctl.io.mcap import TruncatedArtifactWarning

    caught: list[_warnings.WarningMessage] = []
    try:
        with _warnings.catch_warnings(record=True) as caught:
            _warnings.simplefilter("always")
            yield
    finally:  # also when the block raises: the warnings explain the error
        for w in caught:
            if issubclass(w.category, (LogWarning, TruncatedArtifactWarning)):
                text = str(w.message)
                if text not in sink:
                    sink.append(text)
            else:
                _warnings.warn_explicit(w.message, w.category, w.filename, w.lineno,
                                        source=w.source)


# --- loaders ------------------------------------------------------------------------------------

def load_sim_flight(path: str | Path, *, name: str | None = None) -> Flight:
    """A :class:`Flight` from a ``fwctl sim`` MCAP.

    Raises ArtifactError for a foreign, truncated or damaged MCAP, for a plan or sysid artifact
    given as a flight, and for an MCAP without the ``/fwctl/state`` topic.
    """
    from fwctl.io.mcap import read_artifact

    p = Path(path)
    art = read_artifact(p, allow_truncated=False)
    kind = art.kind
    if not art.has(topics.STATE):
        if kind in _NON_FLIGHT_KINDS:
            raise ArtifactError(f"is {_NON_FLIGHT_KINDS[kind]}", path=p)
        have = ", ".join(sorted(art.topics)) or "none"
        raise ArtifactError(f"MCAP has no {topics.STATE} topic, which score needs "
                            f"(kind {kind!r}; topics: {have})", path=p)
    return flight_from_artifact(art, name=name or p.stem)


def plan_origin(artifact: Any) -> tuple[float, float, float] | None:
    """Geodetic origin (lat_deg, lon_deg, alt_m AMSL) of a plan artifact's NED frame from its
    run metadata (module docstring), or None when it does not say. Raises ArtifactError for a
    malformed origin."""
    run = (getattr(artifact, "metadata", None) or {}).get(topics.METADATA_RUN, {})
    where = getattr(artifact, "path", None)
    keys = ("origin_lat_deg", "origin_lon_deg", "origin_alt_m")
    try:
        if "origin" in run:
            value = json.loads(run["origin"])
            if not isinstance(value, list) or len(value) != 3:
                raise ValueError("expected a JSON list [lat_deg, lon_deg, alt_m]")
            origin = tuple(float(v) for v in value)
        elif all(k in run for k in keys):
            origin = tuple(float(run[k]) for k in keys)
        else:
            return None
    except (TypeError, ValueError) as exc:
        raise ArtifactError(f"metadata {topics.METADATA_RUN} origin is malformed ({exc})",
                            path=where) from exc
    if not all(math.isfinite(v) for v in origin) or abs(origin[0]) > 90 or abs(origin[1]) > 180:
        raise ArtifactError(f"metadata {topics.METADATA_RUN} origin {origin} is not a valid "
                            "(lat_deg, lon_deg, alt_m)", path=where)
    return origin  # type: ignore[return-value]


def load_plan(path: str | Path) -> Any:
    """Read a plan artifact and check that it holds ``/plan/reference`` rows with positions.

    Returns the :class:`fwctl.io.mcap.Artifact`. Raises ArtifactError (one line naming the file)
    otherwise, ConfigError for a missing file."""
    from fwctl.io.plan_artifact import read_plan_artifact

    p = Path(path)
    if not p.exists():
        raise ConfigError("plan file not found", path=p)
    plan_file = read_plan_artifact(p, allow_truncated=False)
    plan_file.reference()  # checks the rows score needs
    return plan_file.artifact


def _fmt_origin(origin: Sequence[float]) -> str:
    return f"({origin[0]:.6f} deg, {origin[1]:.6f} deg, {origin[2]:.1f} m)"


def _segments_unknown(log: Any) -> bool:
    return any("fixed-wing segments unknown" in w for w in getattr(log, "warnings", ()))


def check_scorable_log(log: Any) -> None:
    """Refuse logs without fixed-wing flight: a multicopter, or a VTOL whose logged modes show
    no fixed-wing segment. Raises LogError naming the file."""
    fmt = _FORMAT_NAMES.get(log.format, log.format)
    if log.vehicle_type == "multicopter":
        raise LogError(f"multicopter {fmt}: fwctl score scores fixed-wing flight "
                       "(give a fixed-wing or VTOL log)", path=log.path)
    if log.vehicle_type == "vtol" and not log.fixed_wing_segments and not _segments_unknown(log):
        raise LogError(f"VTOL {fmt} without any fixed-wing segment (never in fixed-wing flight): "
                       "nothing to score", path=log.path)


def load_log_flight(
    path: str | Path,
    plan: Any = None,
    *,
    alignment: str = ALIGN_TIME,
    name: str | None = None,
    notes: list[str] | None = None,
) -> Flight:
    """A :class:`Flight` from a real flight log, referenced to ``plan`` (a plan artifact from
    :func:`load_plan`) or, when ``plan`` is None, to the log's own setpoints.

    With a plan, ``alignment`` is ``"time"`` or ``"nearest-path-point"``
    (:func:`fwctl.score.flight.flight_from_log`) and the label ``origin`` records how the plan's
    NED frame was placed (module docstring); a plan origin more than
    :data:`FAR_ORIGIN_M` from the log's EKF origin adds a line to ``notes``. Raises LogError
    for unreadable, multicopter or incomplete logs (naming the missing series), ArtifactError
    for an unusable plan.
    """
    from fwctl.io.logs import read_log

    if alignment not in ALIGNMENTS:
        raise ConfigError(f"unknown alignment {alignment!r} (use {' or '.join(ALIGNMENTS)})")
    p = Path(path)
    log = read_log(p)
    check_scorable_log(log)
    if plan is None:
        return flight_from_log(log, name=name or p.stem)
    p_origin = plan_origin(plan)
    flight = flight_from_log(log, plan, alignment=alignment, plan_origin=p_origin,
                             name=name or p.stem)
    if p_origin is None:
        flight.labels["origin"] = ORIGIN_PLAN_UNKNOWN
    elif log.origin is None:
        flight.labels["origin"] = ORIGIN_LOG_UNKNOWN
    else:
        flight.labels["origin"] = ORIGIN_ALIGNED
        offset = origin_offset_ned(p_origin, log.origin)
        distance = float(np.hypot(offset[0], offset[1]))
        if notes is not None and distance > FAR_ORIGIN_M:
            notes.append(f"{p}: the plan's origin {_fmt_origin(p_origin)} lies "
                         f"{distance / 1e3:.1f} km from the log's EKF origin "
                         f"{_fmt_origin(log.origin)}: is this the plan of this flight?")
    return flight


# --- all inputs of one command ------------------------------------------------------------------

@dataclass
class ResolvedFlights:
    """The flights of one ``fwctl score`` call, in command-line order (sweep entries in index
    order), with unique names; ``warnings`` holds one text line per reader warning or note;
    ``from_sweep`` is True when any input was a sweep index."""

    flights: list[Flight]
    warnings: list[str]
    from_sweep: bool = False


def _flight_file(path: Path, plan: Any, alignment: str, name: str | None, notes: list[str],
                 plan_path: Path | None) -> Flight:
    kind = input_kind(path)
    if kind == INPUT_SWEEP:
        raise ConfigError("a sweep index cannot list another sweep index", path=path)
    if kind == INPUT_SIM:
        flight = load_sim_flight(path, name=name)
        if plan is not None:
            notes.append(f"{path}: --plan {plan_path} not used: a sim flight holds its own reference")
        if not flight.has_reference:
            notes.append(f"{path}: no {topics.REFERENCE} topic: tracking metrics are not computed")
        return flight
    return load_log_flight(path, plan, alignment=alignment, name=name, notes=notes)


def unique_names(names: Sequence[str]) -> list[str]:
    """Make flight names unique (table columns, plot folders) by suffixing ``-2``, ``-3``, ..."""
    seen: dict[str, int] = {}
    out = []
    taken = set(names)
    for n in names:
        if n not in seen:
            seen[n] = 1
            out.append(n)
            continue
        k = seen[n]
        while True:
            k += 1
            cand = f"{n}-{k}"
            if cand not in taken:
                break
        seen[n] = k
        taken.add(cand)
        out.append(cand)
    return out


def _sweep_names(entries: Sequence[SweepEntry]) -> list[str]:
    """Names of sweep flights: the given name, else the stem, else (when stems repeat, as in
    ``wind_4/time/flight.mcap``) the path relative to the common folder with ``_`` for ``/``."""
    stems = [e.path.stem for e in entries]
    if len(set(stems)) == len(stems):
        return [e.name or s for e, s in zip(entries, stems)]
    common = Path(os.path.commonpath([str(e.path.parent) for e in entries]))
    out = []
    for e in entries:
        rel = e.path.with_suffix("").relative_to(common) if e.path.is_relative_to(common) else \
            Path(e.path.stem)
        out.append(e.name or "_".join(rel.parts))
    return out


def resolve_inputs(
    paths: Sequence[str | Path],
    *,
    plan: str | Path | None = None,
    alignment: str = ALIGN_TIME,
    warnings: list[str] | None = None,
) -> ResolvedFlights:
    """Load every input of ``fwctl score`` (module docstring) into flights.

    ``plan``: path of a plan artifact used for every real log (ignored, with a note, for sim
    flights). Sweep labels are merged into each flight's labels (the index wins). ``warnings``:
    a list that receives the warning lines as they are met, also when loading then fails (it
    becomes :attr:`ResolvedFlights.warnings`). Raises the first
    :class:`fwctl.errors.FwctlError` met (one line naming its file).
    """
    notes: list[str] = [] if warnings is None else warnings
    if not paths:
        raise ConfigError("no flight given")
    flights: list[Flight] = []
    from_sweep = False
    with collect_warnings(notes):
        plan_art = load_plan(plan) if plan is not None else None
        plan_path = Path(plan) if plan is not None else None
        for raw in paths:
            path = Path(raw)
            if input_kind(path) == INPUT_SWEEP:
                from_sweep = True
                entries = read_sweep_index(path)
                for entry, name in zip(entries, _sweep_names(entries)):
                    flight = _flight_file(entry.path, plan_art, alignment, name, notes, plan_path)
                    flight.labels.update(entry.labels)
                    flights.append(flight)
            else:
                flights.append(_flight_file(path, plan_art, alignment, None, notes, plan_path))
    for flight, name in zip(flights, unique_names([f.name for f in flights])):
        flight.name = name
    return ResolvedFlights(flights, notes, from_sweep)
