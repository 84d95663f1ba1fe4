"""Resolve what ``fwctl score`` is given into scored :class:`~fwctl.score.flight.Flight` objects.

Three kinds of input, told apart by their content (not their extension):

* a ``fwctl sim`` MCAP (magic ``\\x89MCAP0``, run metadata ``kind = "sim"`` or a ``/fwctl/state``
  topic): it holds its own reference, see :func:`fwctl.io.flight_reader.flight_from_artifact`;
* a real flight log (PX4 ULog, MAVLink .tlog, ArduPilot DataFlash .bin, read by
  :func:`fwctl.io.logs.read_log`), scored against a ``plan.mcap`` (its ``/plan/reference`` rows)
  or, without a plan, against the setpoints the log recorded
  (:func:`fwctl.io.log_flight.flight_from_log`);
* a sweep index (a JSON file, first non-blank character ``{``; format in
  :mod:`fwctl.io.sweep_index`): its flights, with their sweep labels.

Plan origin: a plan artifact may state the geodetic origin (WGS-84 latitude/longitude in deg,
altitude AMSL in m) of its NED frame in its ``fwctl.run`` metadata, either as ``origin`` = JSON
list ``[lat_deg, lon_deg, alt_m]`` or as the three keys ``origin_lat_deg``, ``origin_lon_deg``,
``origin_alt_m``. When both that origin and the log's EKF origin are known, the plan is shifted
onto the log's frame (label ``origin = "plan-to-ekf"``); otherwise the plan is taken to be in the
log's local NED frame as it is (label ``origin`` says which origin was unknown).

Library code: nothing here prints. Warnings of the readers (:class:`fwctl.errors.FwctlWarning`:
:class:`fwctl.io.log_types.LogWarning`, :class:`fwctl.io.mcap.TruncatedArtifactWarning`) and
notes of this module are returned as text lines in :attr:`ResolvedFlights.warnings`; errors are
:class:`fwctl.errors.FwctlError` subclasses with one-line messages naming the file.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import warnings as _warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from fwctl.errors import ArtifactError, ConfigError, FwctlWarning, LogError
from fwctl.io import topics
from fwctl.io.choices import ALIGN_TIME, ALIGNMENTS
from fwctl.io.flight_reader import flight_from_artifact
from fwctl.io.mcap import MCAP_MAGIC, ROS2_PROFILE, Artifact, header_profile, read_artifact
from fwctl.model.geodesy import surface_distance_m
from fwctl.score.flight import Flight

if TYPE_CHECKING:  # the log readers and the sweep index are imported when such an input is given
    from fwctl.io.log_flight import Origin
    from fwctl.io.log_types import FlightLog
    from fwctl.io.sweep_index import SweepEntry

INPUT_SIM = "sim"
INPUT_LOG = "log"
INPUT_SWEEP = "sweep"

ORIGIN_ALIGNED = "plan-to-ekf"
ORIGIN_PLAN_UNKNOWN = "plan-origin-unknown"
ORIGIN_LOG_UNKNOWN = "ekf-origin-unknown"
FAR_ORIGIN_M = 50_000.0
"""A plan origin farther than this (m, horizontal) from the log's EKF origin is reported."""

_FORMAT_NAMES = {"ulog": "ULog", "tlog": "MAVLink telemetry log", "dataflash": "DataFlash log"}
_NON_FLIGHT_KINDS = {"plan": "a plan artifact (give it with --plan next to a real flight log)",
                     "sysid": "a sysid artifact, not a flight"}


# --- detection and warnings ---------------------------------------------------------------------

def input_kind(path: str | Path) -> str:
    """``"sim"`` for an fwctl MCAP file, ``"sweep"`` for a JSON file, ``"log"`` for anything else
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
    if head.startswith(MCAP_MAGIC):  # a ROS 2 bag is a log; any other MCAP should be an artifact
        return INPUT_LOG if header_profile(head) == ROS2_PROFILE else INPUT_SIM
    if head.lstrip(b" \t\r\n\xef\xbb\xbf").startswith(b"{"):
        return INPUT_SWEEP
    return INPUT_LOG


@contextlib.contextmanager
def collect_warnings(sink: list[str]) -> Iterator[None]:
    """Append the text (``"<file>: <message>"``) of reader warnings (:class:`FwctlWarning`:
    log and MCAP warnings) raised inside the block to ``sink``, once each; other warnings pass
    on unchanged."""
    caught: list[_warnings.WarningMessage] = []
    try:
        with _warnings.catch_warnings(record=True) as caught:
            _warnings.simplefilter("always")
            yield
    finally:  # also when the block raises: the warnings explain the error
        for w in caught:
            if issubclass(w.category, FwctlWarning):
                text = str(w.message)
                if text not in sink:
                    sink.append(text)
            else:
                _warnings.warn_explicit(w.message, w.category, w.filename, w.lineno,
                                        source=w.source)


# --- loaders ------------------------------------------------------------------------------------

def load_sim_flight(path: str | Path, *, name: str | None = None) -> Flight:
    """A :class:`Flight` from a ``fwctl sim`` MCAP.

    A truncated or damaged file (a copy cut short, the ``.partial`` of a killed run) is read
    up to its last complete chunk, as every reader of :func:`fwctl.io.mcap.read_artifact` does,
    with a :class:`~fwctl.io.mcap.TruncatedArtifactWarning` saying how much was recovered.
    Raises ArtifactError for a foreign MCAP, one with nothing to recover, a plan or sysid
    artifact given as a flight, and an MCAP without the ``/fwctl/state`` topic.
    """
    p = Path(path)
    art = read_artifact(p)
    kind = art.kind
    if not art.has(topics.STATE):
        if kind in _NON_FLIGHT_KINDS:
            raise ArtifactError(f"is {_NON_FLIGHT_KINDS[kind]}", path=p)
        have = ", ".join(sorted(art.topics)) or "none"
        raise ArtifactError(f"MCAP has no {topics.STATE} topic, which score needs "
                            f"(kind {kind!r}; topics: {have})", path=p)
    return flight_from_artifact(art, name=name or p.stem)


def plan_origin(artifact: Artifact) -> Origin | None:
    """Geodetic origin (lat_deg, lon_deg, alt_m AMSL) of a plan artifact's NED frame from its
    run metadata (module docstring), or None when it does not say. Raises ArtifactError for a
    malformed origin."""
    run = artifact.metadata.get(topics.METADATA_RUN, {})
    where = artifact.path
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


def load_plan(path: str | Path) -> Artifact:
    """Read a plan artifact and check that it holds ``/plan/reference`` rows with positions.

    Returns the :class:`fwctl.io.mcap.Artifact`. Raises ArtifactError (one line naming the file)
    otherwise, ConfigError for a missing file."""
    from fwctl.io.plan_artifact import read_plan_artifact

    p = Path(path)
    if not p.exists():
        raise ConfigError("plan file not found", path=p)
    plan_file = read_plan_artifact(p)  # a truncated plan: its complete chunks, with a warning
    plan_file.reference()  # checks the rows score needs
    return plan_file.artifact


def _fmt_origin(origin: Sequence[float]) -> str:
    return f"({origin[0]:.6f} deg, {origin[1]:.6f} deg, {origin[2]:.1f} m)"


def _segments_unknown(log: FlightLog) -> bool:
    return any("fixed-wing segments unknown" in w for w in log.warnings)


def check_scorable_log(log: FlightLog) -> None:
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
    plan: Artifact | None = None,
    *,
    alignment: str = ALIGN_TIME,
    name: str | None = None,
    notes: list[str] | None = None,
) -> Flight:
    """A :class:`Flight` from a real flight log, referenced to ``plan`` (a plan artifact from
    :func:`load_plan`) or, when ``plan`` is None, to the log's own setpoints.

    With a plan, ``alignment`` is ``"time"`` or ``"nearest-path-point"``
    (:func:`fwctl.io.log_flight.flight_from_log`) and the label ``origin`` records how the plan's
    NED frame was placed (module docstring); a plan origin more than
    :data:`FAR_ORIGIN_M` from the log's EKF origin adds a line to ``notes``. Raises LogError
    for unreadable, multicopter or incomplete logs (naming the missing series), ArtifactError
    for an unusable plan.
    """
    from fwctl.io.log_flight import flight_from_log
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
        distance = surface_distance_m(p_origin, log.origin)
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


def _flight_file(path: Path, plan: Artifact | None, alignment: str, name: str | None, notes: list[str],
                 plan_path: Path | None, kind: str | None = None) -> Flight:
    """The flight of one input file, of kind ``kind`` (:func:`input_kind` when None)."""
    kind = input_kind(path) if kind is None else kind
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
            kind = input_kind(path)
            if kind == INPUT_SWEEP:
                from fwctl.io.sweep_index import read_sweep_index

                from_sweep = True
                entries = read_sweep_index(path)
                for entry, name in zip(entries, _sweep_names(entries)):
                    flight = _flight_file(entry.path, plan_art, alignment, name, notes, plan_path)
                    flight.labels.update(entry.labels)
                    flights.append(flight)
            else:
                flights.append(_flight_file(path, plan_art, alignment, None, notes, plan_path, kind))
    for flight, name in zip(flights, unique_names([f.name for f in flights])):
        flight.name = name
    return ResolvedFlights(flights, notes, from_sweep)
