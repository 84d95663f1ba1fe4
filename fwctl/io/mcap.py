"""Write and read fwctl MCAP artifacts (plan.mcap, flight.mcap, sysid.mcap).

Every artifact is an MCAP file with JSON messages and JSON schemas, ZSTD-compressed ~1 MiB
chunks, profile ``""`` and library ``"fwctl <version>"``. Topic names and flat field lists live in
:mod:`fwctl.io.topics`; Foxglove well-known schemas in :mod:`fwctl.io.foxglove`.

Time: ``log_time`` and ``publish_time`` are flight time ``t_s`` (s, >= 0) in integer
nanoseconds. Flat ``fwctl.*`` rows also carry ``t_s`` as a field so that it survives exactly.

Numbers: a browser cannot parse NaN or Infinity in JSON, so non-finite values are written as
``null`` (the schema still says ``"number"``; a Foxglove plot shows a gap) and the reader turns
``null`` back into NaN in :meth:`Artifact.table`.

Atomicity: :class:`ArtifactWriter` writes ``<path>.partial`` and renames it onto ``path`` only
after the MCAP summary and footer are written, so a file at ``path`` is always complete.
"""

from __future__ import annotations

import fcntl
import itertools
import json
import math
import operator
import os
import shlex
import signal
import struct
import sys
import threading
import warnings
import zlib
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO, NamedTuple

import numpy as np
import zstandard

from fwctl import __version__
from fwctl.errors import ArtifactError, FwctlWarning
from fwctl.io import topics

if TYPE_CHECKING:
    from mcap.records import Schema

LIBRARY_PREFIX = "fwctl"
LIBRARY = f"{LIBRARY_PREFIX} {__version__}"
MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"
DEFAULT_CHUNK_SIZE = 1 << 20  # bytes of uncompressed chunk content (~1 MiB)
MCAP_MAGIC = b"\x89MCAP0\r\n"
ROS2_PROFILE = "ros2"
"""The header profile of a ROS 2 bag (read by :mod:`fwctl.io.ros2bag`, not as an artifact)."""

# Run metadata keys (under topics.METADATA_RUN).
RUN_COMMAND_LINE = "command_line"
RUN_FWCTL_VERSION = "fwctl_version"
RUN_KIND = "kind"


class TruncatedArtifactWarning(FwctlWarning):
    """An artifact was cut short; only the complete chunks before the cut were read. ``path``
    names the file."""


# --- JSON helpers --------------------------------------------------------------------------------


def _numpy_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    raise TypeError(f"object of type {type(obj).__name__} is not JSON serializable")


_ENCODER = json.JSONEncoder(allow_nan=False, separators=(",", ":"), default=_numpy_default)


def _finite_or_none(value: Any) -> Any:
    """``value`` with numpy types made plain and non-finite floats replaced by None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, np.ndarray):
        return _finite_or_none(value.tolist())
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return _finite_or_none(value.item())
    return value


def encode_json(message: Any) -> bytes:
    """Compact JSON of ``message`` with non-finite numbers as ``null`` (never NaN/Infinity).

    numpy arrays and scalars are accepted. The final dump uses ``allow_nan=False`` so that no
    non-standard token can reach the file.
    """
    try:
        text = _ENCODER.encode(message)
    except ValueError:  # a non-finite float somewhere: sanitise and try again
        text = _ENCODER.encode(_finite_or_none(message))
    return text.encode("utf-8")


class JsonDecoderFactory:
    """mcap decoder factory for ``json`` message encoding (the mcap package ships none).

    Use with ``mcap.reader.make_reader(f, decoder_factories=[JsonDecoderFactory()])``; decoded
    messages are plain dicts (JSON ``null`` stays None). It has the one method of
    ``mcap.decoder.DecoderFactory``, all the reader calls, without deriving from it: that base
    class comes with the mcap package's record classes (~12 ms to import), which
    :func:`read_artifact` does without.
    """

    def decoder_for(self, message_encoding: str,
                    schema: Schema | None) -> Callable[[bytes], Any] | None:
        if message_encoding != MESSAGE_ENCODING:
            return None
        return json.loads


# --- schemas -------------------------------------------------------------------------------------


def flat_schema(schema_name: str, fields: Sequence[str]) -> dict[str, Any]:
    """JSON schema of a flat fwctl.* row: ``t_s`` (s) then one number per field, in order."""
    if "t_s" in fields:
        raise ValueError(f"{schema_name}: 't_s' is added to every row; do not list it in fields")
    if len(set(fields)) != len(fields):
        raise ValueError(f"{schema_name}: duplicate field names in {tuple(fields)}")
    properties: dict[str, Any] = {"t_s": {"type": "number", "description": "flight time (s)"}}
    for name in fields:
        if not isinstance(name, str) or not name:
            raise ValueError(f"{schema_name}: field names must be non-empty strings")
        properties[name] = {"type": "number"}
    return {"title": schema_name, "type": "object", "properties": properties}


def infer_schema(schema_name: str, message: Any) -> dict[str, Any]:
    """A Foxglove-compatible JSON schema describing ``message`` (a dict).

    Numbers (int or float, including None for non-finite values) become ``"number"``; nested
    dicts become objects; lists hold numbers, strings, booleans or objects (the union of the keys
    of all list elements). Lists of lists cannot be shown by Foxglove and raise ValueError: write
    them as lists of objects, e.g. ``[{"x": .., "y": .., "z": ..}]``.
    """

    def node(value: Any, where: str) -> dict[str, Any]:
        if isinstance(value, (bool, np.bool_)):
            return {"type": "boolean"}
        if value is None or isinstance(value, (int, float, np.integer, np.floating)):
            return {"type": "number"}
        if isinstance(value, str):
            return {"type": "string"}
        if isinstance(value, Mapping):
            return {"type": "object",
                    "properties": {str(k): node(v, f"{where}.{k}") for k, v in value.items()}}
        if isinstance(value, np.ndarray):
            if value.ndim != 1:
                raise ValueError(f"{schema_name}: {where} is a {value.ndim}-d array; Foxglove "
                                 "allows no arrays of arrays (use a list of objects)")
            return {"type": "array", "items": {"type": "number"}}
        if isinstance(value, (list, tuple)):
            items = [node(v, f"{where}[]") for v in value]
            if not items:
                return {"type": "array", "items": {"type": "number"}}
            kinds = {item["type"] for item in items}
            if "array" in kinds:
                raise ValueError(f"{schema_name}: {where} is a list of lists; Foxglove allows no "
                                 "arrays of arrays (use a list of objects)")
            if len(kinds) != 1:
                raise ValueError(f"{schema_name}: {where} mixes element types {sorted(kinds)}")
            if kinds == {"object"}:
                merged: dict[str, Any] = {}
                for item in items:
                    merged.update(item["properties"])
                return {"type": "array", "items": {"type": "object", "properties": merged}}
            return {"type": "array", "items": items[0]}
        raise ValueError(f"{schema_name}: {where} has a value of type {type(value).__name__} "
                         "that JSON cannot hold")

    if not isinstance(message, Mapping):
        raise ValueError(f"{schema_name}: a message must be a dict, got {type(message).__name__}")
    schema = node(message, "$")
    schema["title"] = schema_name
    return schema


def _is_flat(schema: Mapping[str, Any] | None) -> bool:
    if not schema or schema.get("type") != "object":
        return False
    props = schema.get("properties")
    return isinstance(props, Mapping) and bool(props) and all(
        isinstance(p, Mapping) and p.get("type") == "number" for p in props.values())


# --- SIGINT deferral -------------------------------------------------------------------------


class _InterruptDeferral:
    """Holds back SIGINT while the MCAP writer is in the middle of a record.

    A KeyboardInterrupt raised half-way through ``Writer.add_message`` could leave a half-built
    record in the open chunk, and ``close()`` in the interrupt handler would then seal a corrupt
    chunk. While any ArtifactWriter is open in the main thread and SIGINT has Python's default
    handler, this guard replaces it; an interrupt that arrives inside a write is raised as soon
    as the write is complete. Outside writes, SIGINT behaves exactly as before.
    """

    def __init__(self) -> None:
        self.users = 0
        self.depth = 0
        self.pending = False
        self.installed = False

    def acquire(self) -> None:
        if self.users == 0 and threading.current_thread() is threading.main_thread():
            if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
                signal.signal(signal.SIGINT, self._handler)
                self.installed = True
        self.users += 1

    def release(self) -> None:
        self.users = max(0, self.users - 1)
        if self.users == 0 and self.installed:
            if (threading.current_thread() is threading.main_thread()
                    and signal.getsignal(signal.SIGINT) == self._handler):
                signal.signal(signal.SIGINT, signal.default_int_handler)
            self.installed = False

    def _handler(self, signum: int, frame: Any) -> None:
        if self.depth:
            self.pending = True
            return
        signal.default_int_handler(signum, frame)

    def raise_pending(self) -> None:
        if self.pending and not self.depth:
            self.pending = False
            raise KeyboardInterrupt


_GUARD = _InterruptDeferral()


def _command_line() -> str:
    return shlex.join(sys.argv) if sys.argv else ""


_BLOCK_ROWS = 1000  # rows of write_row_block written with SIGINT held back


def _row_text(template: str, keys: tuple[str, ...], t: float, vals: list[float]) -> str:
    """The JSON text of one flat row: time ``t`` and ``vals`` under ``keys``; non-finite values
    are null."""
    if math.isfinite(sum(vals)):
        # Fast path: all values finite, so "%.17g" (exact for float64) is valid JSON.
        return template % (t, *vals)
    return _ENCODER.encode(dict(zip(keys, [t] + [v if math.isfinite(v) else None for v in vals])))

# (channel id, fields, keys incl. t_s, JSON template, schema name) of a flat-row topic
_Row = tuple[int, tuple[str, ...], tuple[str, ...], str, str]


# --- writer --------------------------------------------------------------------------------------


class ArtifactWriter:
    """Writes one fwctl MCAP artifact atomically.

    Parameters
    ----------
    path:
        Destination file. Data goes to ``<path>.partial``; :meth:`close` renames it onto
        ``path`` once the file is complete, :meth:`abort` deletes it.
    kind:
        What produced the file (``"plan"``, ``"sim"``, ``"sysid"``); stored in the run metadata.
    metadata:
        Extra run metadata (str -> str), e.g. ``{"aircraft": "..."}``; stored under
        :data:`fwctl.io.topics.METADATA_RUN` with the command line, fwctl version and kind. A
        ``command_line`` entry replaces the one taken from ``sys.argv``.
    chunk_size:
        Uncompressed chunk size in bytes before a chunk is compressed (ZSTD) and written.
    live:
        A live view (:class:`fwctl.io.live.FoxgloveLive`) that receives every schema, channel
        and message as it is written.

    Use as a context manager: leaving the block normally or through KeyboardInterrupt closes the
    file (a valid MCAP of what was written); any other exception aborts (no file) and propagates.
    """

    def __init__(self, path: str | os.PathLike[str], *, kind: str,
                 metadata: Mapping[str, str] | None = None,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, live: Any = None):
        from mcap.writer import CompressionType, Writer  # here: reading needs none of it (~20 ms to import)

        if not isinstance(kind, str) or not kind:
            raise ValueError("kind must be a non-empty string such as 'plan', 'sim' or 'sysid'")
        self.path = Path(path)
        self.partial_path = Path(f"{os.fspath(path)}.partial")
        self.kind = kind
        run = {RUN_COMMAND_LINE: _command_line(), RUN_FWCTL_VERSION: __version__, RUN_KIND: kind}
        for key, value in (metadata or {}).items():
            if key in (RUN_FWCTL_VERSION, RUN_KIND) and value != run[key]:
                raise ValueError(f"run metadata {key!r} is set by the writer ({run[key]!r}), "
                                 f"got {value!r}")
            run[key] = value
        _check_str_dict(topics.METADATA_RUN, run)

        self._schemas: dict[str, tuple[int, dict[str, Any]]] = {}  # name -> (id, schema)
        self._channels: dict[str, tuple[int, str]] = {}  # topic -> (channel id, schema name)
        self._rows: dict[str, _Row] = {}
        self._attachment_names: set[str] = set()
        self._state = "open"
        self._file: BinaryIO = _open_partial(self.partial_path, self.path)
        _GUARD.acquire()
        try:
            self._writer = Writer(self._file, chunk_size=int(chunk_size),
                                  compression=CompressionType.ZSTD, enable_data_crcs=True)
            if live is not None:  # a live view (fwctl.io.live) gets every record too
                from fwctl.io.live import TeeWriter

                self._writer = TeeWriter(self._writer, live)
            self._writer.start(profile="", library=LIBRARY)
            self._writer.add_metadata(topics.METADATA_RUN, run)
        except BaseException:
            self._discard()
            raise

    # -- context manager --

    def __enter__(self) -> ArtifactWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: Any) -> bool:
        if exc_type is None or issubclass(exc_type, KeyboardInterrupt):
            self.close()
        else:
            self.abort()
        return False

    # -- state --

    @property
    def closed(self) -> bool:
        """True once the file was closed or aborted."""
        return self._state != "open"

    def _check_open(self) -> None:
        if self._state != "open":
            raise RuntimeError(f"{self.path}: artifact writer is already {self._state}")

    # -- registration --

    def _schema_id(self, name: str, schema: Mapping[str, Any] | None,
                   message: Any = None) -> int:
        known = self._schemas.get(name)
        if known is not None:
            if schema is not None and dict(schema) != known[1]:
                raise ValueError(f"schema {name!r} was already registered with another "
                                 "definition")
            return known[0]
        from fwctl.io import foxglove  # the writer's (its well-known schemas); a reader needs none

        if foxglove.is_foxglove_schema(name):
            if schema is not None and dict(schema) != foxglove.foxglove_schema(name):
                raise ValueError(f"{name} is a Foxglove well-known schema; do not redefine it")
            definition = foxglove.foxglove_schema(name)
        elif schema is not None:
            definition = json.loads(json.dumps(schema))
        else:
            definition = infer_schema(name, message)
        problems = foxglove.foxglove_schema_problems(definition)
        if problems:
            raise ValueError(f"schema {name!r} is not usable by Foxglove: {problems[0]}")
        schema_id = self._guarded(self._writer.register_schema, name, SCHEMA_ENCODING,
                                  json.dumps(definition, separators=(",", ":")).encode())
        self._schemas[name] = (schema_id, definition)
        return schema_id

    def _channel_id(self, topic: str, schema_name: str, schema: Mapping[str, Any] | None,
                    message: Any = None) -> int:
        known = self._channels.get(topic)
        if known is not None:
            if known[1] != schema_name:
                raise ValueError(f"topic {topic!r} already carries schema {known[1]!r}, "
                                 f"not {schema_name!r}")
            return known[0]
        if not isinstance(topic, str) or not topic:
            raise ValueError("topic must be a non-empty string")
        schema_id = self._schema_id(schema_name, schema, message)
        channel_id = self._guarded(self._writer.register_channel, topic, MESSAGE_ENCODING,
                                   schema_id)
        self._channels[topic] = (channel_id, schema_name)
        return channel_id

    def _guarded(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Call a writer method with SIGINT held back until it returns."""
        _GUARD.depth += 1
        try:
            result = fn(*args)
        finally:
            _GUARD.depth -= 1
        if _GUARD.pending:
            _GUARD.raise_pending()
        return result

    # -- writing --

    def write_row(self, topic: str, schema_name: str, fields: tuple[str, ...],
                  values: Sequence[float] | np.ndarray, t_s: float, *,
                  log_time_s: float | None = None) -> None:
        """Write one flat ``fwctl.*`` row: ``values[i]`` is field ``fields[i]`` (units in the
        field names), with ``t_s`` (s, >= 0) as its time field and as its log time unless
        ``log_time_s`` (s) says when it was written. Non-finite values are stored as null."""
        self._check_open()
        row = self._rows.get(topic)
        if row is None or row[4] != schema_name or (
                row[1] is not fields and row[1] != tuple(fields)):
            row = self._register_row(topic, schema_name, fields)
        channel_id, _, keys, template, _ = row
        if isinstance(values, np.ndarray):
            vals = values.astype(float, copy=False).reshape(-1).tolist()
        else:
            vals = [float(v) for v in values]
        if len(vals) + 1 != len(keys):
            raise ValueError(f"{topic}: {len(vals)} values for {len(keys) - 1} fields")
        t = float(t_s)
        log_time = _log_time(t if log_time_s is None else float(log_time_s))
        text = _row_text(template, keys, t, vals)
        _GUARD.depth += 1
        try:
            self._writer.add_message(channel_id, log_time, text.encode(), log_time)
        finally:
            _GUARD.depth -= 1
        if _GUARD.pending:
            _GUARD.raise_pending()

    def write_row_block(self, topic: str, schema_name: str, fields: tuple[str, ...], t_s: np.ndarray,
                        values: np.ndarray, *, log_time_s: float | None = None) -> None:
        """:meth:`write_row` for every row of ``values`` (rows × fields) at the times ``t_s``
        (s), with the per-row work done once per block; the same messages, byte for byte."""
        self._check_open()
        if values.shape[0] == 0:
            return
        self.write_row(topic, schema_name, fields, values[0], float(t_s[0]), log_time_s=log_time_s)
        channel_id, _, keys, template, _ = self._rows[topic]
        if values.shape[1] + 1 != len(keys):
            raise ValueError(f"{topic}: {values.shape[1]} values for {len(keys) - 1} fields")
        times = [float(t) for t in t_s[1:]]
        logs = [_log_time(t) for t in times] if log_time_s is None else [_log_time(float(log_time_s))] * len(times)
        add = self._writer.add_message
        for start in range(0, len(times), _BLOCK_ROWS):  # SIGINT is held back one block at a time
            stop = min(start + _BLOCK_ROWS, len(times))
            rows = values[1 + start:1 + stop].tolist()
            _GUARD.depth += 1
            try:
                for k in range(start, stop):
                    add(channel_id, logs[k], _row_text(template, keys, times[k], rows[k - start]).encode(), logs[k])
            finally:
                _GUARD.depth -= 1
            if _GUARD.pending:
                _GUARD.raise_pending()

    def _register_row(self, topic: str, schema_name: str, fields: Sequence[str]) -> _Row:
        fields = tuple(fields)
        schema = flat_schema(schema_name, fields)
        known = self._schemas.get(schema_name)
        if known is not None and known[1] != schema:
            raise ValueError(f"schema {schema_name!r} was already registered with other fields")
        if topic in self._channels and self._channels[topic][1] != schema_name:
            raise ValueError(f"topic {topic!r} already carries schema "
                             f"{self._channels[topic][1]!r}, not {schema_name!r}")
        if topic in self._rows and self._rows[topic][1] != fields:
            raise ValueError(f"topic {topic!r} was written with fields {self._rows[topic][1]}")
        channel_id = self._channel_id(topic, schema_name, schema)
        keys = ("t_s",) + fields
        template = "{" + ",".join(
            json.dumps(k).replace("%", "%%") + (":%r" if k == "t_s" else ":%.17g") for k in keys
        ) + "}"
        row = (channel_id, fields, keys, template, schema_name)
        self._rows[topic] = row
        return row

    def write_message(self, topic: str, schema_name: str, message: Mapping[str, Any],
                      t_s: float, *, schema: Mapping[str, Any] | None = None) -> None:
        """Write one JSON message at flight time ``t_s`` (s, >= 0).

        ``schema_name`` is a Foxglove well-known name (its schema comes from
        :mod:`fwctl.io.foxglove`) or an fwctl name; for the latter give ``schema`` or let the
        schema be inferred from the first message (see :func:`infer_schema`). Each schema is
        registered once per name. Non-finite numbers are stored as null.
        """
        self._check_open()
        log_time = _log_time(float(t_s))
        channel_id = self._channel_id(topic, schema_name, schema, message)
        data = encode_json(message)
        self._guarded(self._writer.add_message, channel_id, log_time, data, log_time)

    def attach(self, name: str, data: bytes, media_type: str) -> None:
        """Attach a file (e.g. the aircraft TOML) so the artifact reproduces its run."""
        self._check_open()
        if name in self._attachment_names:
            raise ValueError(f"attachment {name!r} was already added")
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise TypeError(f"attachment {name!r}: data must be bytes")
        self._guarded(self._writer.add_attachment, 0, 0, name, media_type, bytes(data))
        self._attachment_names.add(name)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Add a metadata record (str -> str). Records of the same name are merged on reading,
        later keys winning, so this may also extend :data:`topics.METADATA_RUN`."""
        self._check_open()
        values = dict(data)
        _check_str_dict(name, values)
        self._guarded(self._writer.add_metadata, name, values)

    def flush(self) -> None:
        """End the open chunk (if it holds messages) and hand everything written so far to the
        operating system, so that ``<path>.partial`` is readable up to here even if the process
        is killed (SIGKILL) before :meth:`close`: :func:`read_artifact` recovers the complete
        chunks of a file without footer. Each flush ends a chunk, so flush per second of data,
        not per message (compression works per chunk)."""
        self._check_open()
        self._guarded(self._flush_now)

    def _flush_now(self) -> None:
        self._writer.flush()
        self._file.flush()

    # -- finishing --

    def close(self) -> Path | None:
        """Finish the MCAP (summary, footer) and rename it onto ``path``; returns ``path``.

        Idempotent, and safe to call from a KeyboardInterrupt handler: SIGINT is held back
        while a record is being written, so the file is always sealed after whole records.
        Returns None if the writer was aborted. If finishing fails, nothing is left on disk.
        """
        if self._state == "closed":
            return self.path
        if self._state == "aborted":
            return None
        _GUARD.depth += 1
        try:
            self._writer.finish()
            self._file.flush()
            os.replace(self.partial_path, self.path)  # still locked: no other run can take it first
            self._file.close()
            self._state = "closed"
        except BaseException:
            self._discard()
            raise
        finally:
            _GUARD.depth -= 1
            if self._state == "closed":
                _GUARD.release()
        _GUARD.raise_pending()
        return self.path

    def abort(self) -> None:
        """Stop writing and delete the partial file (nothing appears at ``path``)."""
        if self._state == "open":
            self._discard()

    def _discard(self) -> None:
        was_open = self._state == "open"
        self._state = "aborted"
        try:
            if not self._file.closed:
                self._file.close()
        finally:
            try:
                os.unlink(self.partial_path)
            except FileNotFoundError:
                pass
            if was_open:
                _GUARD.release()


def _open_partial(partial: Path, path: Path) -> BinaryIO:
    """``partial`` (the file being written for ``path``) opened empty for writing and locked by
    this process (``flock``) until it is renamed onto ``path``. A second run writing the same
    output at the same time gets ArtifactError (one line) instead of writing into the first one's
    file and renaming it away from under it; the ``.partial`` of a killed run holds no lock and is
    overwritten."""
    for _ in range(10):
        try:
            fd = os.open(partial, os.O_WRONLY | os.O_CREAT, 0o666)
        except OSError as exc:
            raise ArtifactError(f"cannot create artifact: {exc.strerror or exc}", path=path) from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise ArtifactError(f"another run is writing this file now (it holds {partial.name}); "
                                "give each run its own output", path=path) from None
        try:  # the run that held the lock may have renamed the file onto ``path`` meanwhile
            current = os.stat(partial).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            current = False
        if current:
            os.ftruncate(fd, 0)
            return os.fdopen(fd, "wb")
        os.close(fd)
    raise ArtifactError(f"cannot take {partial.name}: other runs keep replacing it", path=path)


def _log_time(t: float) -> int:
    if not (t >= 0.0 and math.isfinite(t)):
        raise ValueError(f"flight time must be finite and >= 0 s, got {t!r}")
    return int(t * 1e9 + 0.5)


def _check_str_dict(name: str, data: Mapping[str, Any]) -> None:
    for key, value in data.items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise TypeError(f"metadata {name!r}: keys and values must be str, got "
                            f"{key!r}: {value!r}")


# --- reader --------------------------------------------------------------------------------------


class Artifact:
    """An fwctl MCAP artifact read into memory (message payloads are decoded on demand).

    Attributes: ``path``; ``library`` (writer library string); ``metadata`` (name -> str dict);
    ``attachments`` (name -> bytes); ``topics`` (topic -> schema name); ``schemas`` (schema name
    -> JSON schema); ``truncated`` (True when the file was cut and only complete chunks were read).
    """

    def __init__(self, path: Path, library: str, metadata: dict[str, dict[str, str]],
                 attachments: dict[str, bytes], topics_: dict[str, str],
                 schemas: dict[str, dict[str, Any]], raw: dict[str, tuple[list[int], list[bytes]]],
                 truncated: bool):
        self.path = path
        self.library = library
        self.metadata = metadata
        self.attachments = attachments
        self.topics = topics_
        self.schemas = schemas
        self.truncated = truncated
        self._raw = raw
        self._decoded: dict[str, list[Any]] = {}

    def __repr__(self) -> str:
        return f"Artifact({str(self.path)!r}, {len(self.topics)} topics)"

    @property
    def kind(self) -> str | None:
        """The producing command (``plan``, ``sim``, ``sysid``) from the run metadata."""
        return self.metadata.get(topics.METADATA_RUN, {}).get(RUN_KIND)

    def has(self, topic: str) -> bool:
        """True if the artifact holds messages on ``topic``."""
        return topic in self.topics

    def require(self, *required: str) -> Artifact:
        """Raise ArtifactError naming the file and every missing topic; returns self."""
        missing = [t for t in required if t not in self.topics]
        if missing:
            have = ", ".join(sorted(self.topics)) or "none"
            raise ArtifactError(f"missing topic{'s' if len(missing) > 1 else ''} "
                                f"{', '.join(missing)} (the file has: {have})", path=self.path)
        return self

    def count(self, topic: str) -> int:
        """Number of messages on ``topic``."""
        self.require(topic)
        return len(self._raw[topic][0])

    def times(self, topic: str) -> np.ndarray:
        """Flight times (s) of the messages on ``topic``, from their log_time."""
        self.require(topic)
        return np.array(self._raw[topic][0], dtype=np.int64) / 1e9

    def _decode(self, topic: str) -> list[Any]:
        self.require(topic)
        cached = self._decoded.get(topic)
        if cached is None:
            try:
                cached = json.loads(b"[" + b",".join(self._raw[topic][1]) + b"]")
            except (ValueError, UnicodeDecodeError) as exc:
                raise ArtifactError(f"topic {topic}: a message is not valid JSON ({exc})",
                                    path=self.path) from exc
            self._decoded[topic] = cached
        return cached

    def messages(self, topic: str) -> list[tuple[float, dict[str, Any]]]:
        """``[(t_s, message_dict), ...]`` in time order; JSON null stays None."""
        decoded = self._decode(topic)
        return [(t / 1e9, msg) for t, msg in zip(self._raw[topic][0], decoded)]

    def table(self, topic: str) -> dict[str, np.ndarray]:
        """Columns of a flat ``fwctl.*`` topic: field -> float array (``t_s`` included, s).

        JSON null (a non-finite value when written) becomes NaN. Raises ArtifactError for topics
        whose schema is not flat (e.g. Foxglove messages: use :meth:`messages`).
        """
        self.require(topic)
        schema = self.schemas.get(self.topics[topic])
        if not _is_flat(schema):
            raise ArtifactError(f"topic {topic} has schema {self.topics[topic]}, not a flat "
                                "table of numbers", path=self.path)
        fields = tuple(schema["properties"])
        decoded = self._decode(topic)
        if not decoded:
            return {f: np.zeros(0) for f in fields}
        getter = operator.itemgetter(*fields)
        try:
            try:
                rows = [getter(d) for d in decoded]
            except KeyError:  # a row without some field: treat it as null
                rows = [[d.get(f) for f in fields] for d in decoded]
            array = np.array(rows, dtype=float)
        except (AttributeError, TypeError, ValueError) as exc:
            raise ArtifactError(f"topic {topic}: rows do not match schema "
                                f"{self.topics[topic]} ({exc})", path=self.path) from exc
        array = array.reshape(len(decoded), len(fields))
        out = {f: np.ascontiguousarray(array[:, i]) for i, f in enumerate(fields)}
        if "t_s" not in out:
            out["t_s"] = self.times(topic)
        return out


def header_profile(head: bytes) -> str | None:
    """The profile of the header record at the start of an MCAP file, from its first bytes
    (``head``: the magic, the header record's opcode and length, then its profile string); None
    when ``head`` does not start an MCAP file."""
    start = len(MCAP_MAGIC) + _RECORD.size
    if not head.startswith(MCAP_MAGIC) or len(head) < start + 4 or head[len(MCAP_MAGIC)] != _OP_HEADER:
        return None
    n = int.from_bytes(head[start:start + 4], "little")
    return head[start + 4:start + 4 + n].decode("utf-8", "replace")


def read_artifact(path: str | os.PathLike[str], *, allow_truncated: bool = True) -> Artifact:
    """Read an fwctl MCAP artifact.

    Raises ArtifactError (one line naming the file) if it is missing, not an MCAP file, not
    written by fwctl, or holds non-JSON channels. A file cut short (e.g. a copy interrupted) is
    read up to its last complete chunk with a :class:`TruncatedArtifactWarning`, unless
    ``allow_truncated`` is False or nothing at all can be recovered; then ArtifactError.
    """
    p = Path(path)
    try:
        f = open(p, "rb")
    except FileNotFoundError:
        raise ArtifactError("no such file", path=p) from None
    except IsADirectoryError:
        raise ArtifactError("is a directory, not an MCAP file", path=p) from None
    except OSError as exc:
        raise ArtifactError(f"cannot open: {exc.strerror or exc}", path=p) from exc
    with f:
        size = os.fstat(f.fileno()).st_size
        head = f.read(len(MCAP_MAGIC))
        if head != MCAP_MAGIC:
            raise ArtifactError("not an MCAP file", path=p)
        f.seek(0)
        return _read_stream(p, f, size, allow_truncated)


# --- reader: the records -------------------------------------------------------------------------
# The MCAP records (https://mcap.dev/spec) an artifact is read from, parsed with struct: a record
# is an opcode (uint8), a length (uint64) and that many bytes of content; a string is a uint32
# length and UTF-8, a map a uint32 byte length and key/value strings. Records fwctl does not read
# (the indexes, statistics, the data end) are skipped by their length. The mcap package's
# StreamReader parses every record field by field, the message indexes included: reading a 60 s
# flight (some 50,000 messages) took four times as long with it.

_OP_HEADER = 0x01
_OP_FOOTER = 0x02
_OP_SCHEMA = 0x03
_OP_CHANNEL = 0x04
_OP_MESSAGE = 0x05
_OP_CHUNK = 0x06
_OP_ATTACHMENT = 0x09
_OP_METADATA = 0x0C
_RECORDS_READ = frozenset((_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK,
                           _OP_ATTACHMENT, _OP_METADATA))
"""The opcodes :func:`_take_record` reads; every other record is skipped unread."""

_RECORD = struct.Struct("<BQ")  # opcode, content length
_MESSAGE = struct.Struct("<HIQ")  # channel id, sequence, log time (then publish time and the data)
_MESSAGE_DATA = 2 + 4 + 8 + 8  # offset of a message's data in its record content
_CHUNK = struct.Struct("<QQQI")  # message start and end time, uncompressed size and CRC
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")


class _Damage(Exception):
    """A record is cut short or malformed; the message says how, in words."""


class _Schema(NamedTuple):
    id: int
    name: str
    encoding: str
    data: bytes


class _Channel(NamedTuple):
    id: int
    schema_id: int
    topic: str
    message_encoding: str


class _Fields:
    """Reads the fields of one record's content in order (a record past its end is damage)."""

    def __init__(self, content: bytes, pos: int = 0):
        self.content = content
        self.pos = pos

    def _take(self, n: int) -> bytes:
        start, self.pos = self.pos, self.pos + n
        if self.pos > len(self.content):
            raise _Damage("a record is shorter than its fields")
        return self.content[start:self.pos]

    def unpack(self, fields: struct.Struct) -> tuple[Any, ...]:
        return fields.unpack(self._take(fields.size))

    def u16(self) -> int:
        return _U16.unpack(self._take(2))[0]

    def u32(self) -> int:
        return _U32.unpack(self._take(4))[0]

    def u64(self) -> int:
        return _U64.unpack(self._take(8))[0]

    def string(self) -> str:
        return str(self._take(self.u32()), "utf-8")

    def bytes4(self) -> bytes:
        return self._take(self.u32())

    def bytes8(self) -> bytes:
        return self._take(self.u64())

    def string_map(self) -> dict[str, str]:
        end = self.u32() + self.pos
        out: dict[str, str] = {}
        while self.pos < end:
            key = self.string()
            out[key] = self.string()
        if self.pos != end:
            raise _Damage("a record's map runs past its length")
        return out


def _schema(content: bytes) -> _Schema:
    r = _Fields(content)
    return _Schema(r.u16(), r.string(), r.string(), r.bytes4())


def _channel(content: bytes) -> _Channel:
    r = _Fields(content)
    channel = _Channel(r.u16(), r.u16(), r.string(), r.string())
    r.string_map()  # the channel's metadata: fwctl writes none and reads none
    return channel


class _Records:
    """What one pass over an MCAP stream collected: schema and channel records by id, the raw
    messages of each channel id as two lists (log times in ns, payloads), metadata (merged per
    name), attachments, the writer's library string, how many chunks were read whole, and the
    description of the damage that stopped the pass (None for an intact file)."""

    def __init__(self) -> None:
        self.schemas: dict[int, _Schema] = {}
        self.channels: dict[int, _Channel] = {}
        self.raw: dict[int, tuple[list[int], list[bytes]]] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.attachments: dict[str, bytes] = {}
        self.library: str | None = None
        self.damage: str | None = None
        self.chunks = 0
        self.good_bytes = 0
        self.last_time_ns = 0  # log time of the last message of the last complete chunk

    def add_messages(self, raw: Mapping[int, tuple[list[int], list[bytes]]]) -> None:
        for channel_id, (times, data) in raw.items():
            have = self.raw.get(channel_id)
            if have is None:
                self.raw[channel_id] = (times, data)
            else:
                have[0].extend(times)
                have[1].extend(data)


def _chunk_records(content: bytes, rec: _Records) -> None:
    """Keep the schemas, channels and messages of one chunk record, all or (damaged) none."""
    r = _Fields(content)
    _, _, size, crc = r.unpack(_CHUNK)
    compression = r.string()
    data = r.bytes8()
    if compression == "zstd":  # a zstandard.ZstdError means a damaged chunk (see _scan_records)
        data = zstandard.decompress(data, size)
    elif compression == "lz4":  # MCAP's other codec (fwctl writes zstd): read when lz4 is installed
        try:
            import lz4.frame
        except ImportError:
            raise _Damage("a chunk is lz4-compressed and the lz4 package is not installed") from None
        try:
            data = lz4.frame.decompress(data)
        except RuntimeError:
            raise _Damage("a chunk cannot be decompressed") from None
    elif compression:
        raise _Damage(f"a chunk uses compression {compression!r}, which MCAP does not define")
    if crc != 0 and zlib.crc32(data) != crc:
        raise _Damage("a chunk fails its CRC check")

    raw: dict[int, tuple[list[int], list[bytes]]] = {}
    schemas: list[_Schema] = []
    channels: list[_Channel] = []
    record = _RECORD.unpack_from
    message = _MESSAGE.unpack_from
    head = _RECORD.size
    end = len(data)
    pos = 0
    log_time = None
    while pos < end:
        opcode, length = record(data, pos)
        start = pos + head
        pos = start + length
        if pos > end:
            raise _Damage("a record runs past the end of its chunk")
        if opcode == _OP_MESSAGE:
            if length < _MESSAGE_DATA:
                raise _Damage("a message record is shorter than its fields")
            channel_id, _, log_time = message(data, start)
            lists = raw.get(channel_id)
            if lists is None:
                lists = raw[channel_id] = ([], [])
            lists[0].append(log_time)
            lists[1].append(data[start + _MESSAGE_DATA:pos])
        elif opcode == _OP_SCHEMA:
            schemas.append(_schema(data[start:pos]))
        elif opcode == _OP_CHANNEL:
            channels.append(_channel(data[start:pos]))
    rec.schemas.update((s.id, s) for s in schemas)
    rec.channels.update((c.id, c) for c in channels)
    rec.add_messages(raw)
    if log_time is not None:
        rec.last_time_ns = log_time
    rec.chunks += 1


def _take_record(p: Path, opcode: int, content: bytes, rec: _Records) -> bool:
    """Keep one top-level record; True at the footer (the end of the file)."""
    if rec.library is None:
        if opcode != _OP_HEADER:
            raise ArtifactError("damaged MCAP file: no header record", path=p)
        r = _Fields(content)
        r.string()  # profile
        rec.library = r.string()
        if not (rec.library == LIBRARY_PREFIX or rec.library.startswith(LIBRARY_PREFIX + " ")):
            raise ArtifactError(f"MCAP file not written by fwctl (library "
                                f"{rec.library!r}); fwctl reads only its own artifacts", path=p)
    elif opcode == _OP_CHUNK:
        _chunk_records(content, rec)
    elif opcode == _OP_MESSAGE:
        if len(content) < _MESSAGE_DATA:
            raise _Damage("a message record is shorter than its fields")
        channel_id, _, log_time = _MESSAGE.unpack_from(content, 0)
        rec.add_messages({channel_id: ([log_time], [content[_MESSAGE_DATA:]])})
    elif opcode == _OP_SCHEMA:
        schema = _schema(content)
        rec.schemas[schema.id] = schema
    elif opcode == _OP_CHANNEL:
        channel = _channel(content)
        rec.channels[channel.id] = channel
    elif opcode == _OP_METADATA:
        r = _Fields(content)
        name = r.string()
        rec.metadata.setdefault(name, {}).update(r.string_map())
    elif opcode == _OP_ATTACHMENT:
        r = _Fields(content)
        r.u64()  # log time
        r.u64()  # create time
        name = r.string()
        r.string()  # media type
        rec.attachments[name] = r.bytes8()
    elif opcode == _OP_FOOTER:
        return True
    return False


def _read_stream(p: Path, f: BinaryIO, size: int, allow_truncated: bool) -> Artifact:
    """Read the records of an fwctl MCAP (:func:`_scan_records`), group the messages by topic
    (:func:`_messages_by_topic`) and decide what a damaged file gives: ArtifactError, or the
    complete chunks before the damage with a :class:`TruncatedArtifactWarning`."""
    rec = _scan_records(p, f, size)
    topic_schema, schema_defs, raw_by_topic = _messages_by_topic(p, rec)
    if rec.damage is not None:
        if not allow_truncated:
            raise ArtifactError(f"truncated or damaged MCAP file ({rec.damage})", path=p)
        if not raw_by_topic:
            raise ArtifactError(f"truncated or damaged MCAP file ({rec.damage}); no complete "
                                "chunk to recover", path=p)
        warnings.warn(TruncatedArtifactWarning(
            f"truncated or damaged MCAP file ({rec.damage}); {_recovered(rec, raw_by_topic, size)}",
            path=p), stacklevel=3)
    return Artifact(p, rec.library, rec.metadata, rec.attachments, topic_schema, schema_defs,
                    raw_by_topic, truncated=rec.damage is not None)


def _scan_records(p: Path, f: BinaryIO, size: int) -> _Records:
    """One pass over the stream (after its magic) up to the footer or the first damaged record
    or chunk.

    The first record must be a header written by fwctl (else ArtifactError); chunks are
    decompressed and CRC-checked, a bad one ends the pass with ``damage`` set.
    """
    rec = _Records()
    pos = len(MCAP_MAGIC)
    f.seek(pos)
    while True:
        head = f.read(_RECORD.size)
        if len(head) < _RECORD.size:
            rec.damage = ("file ends before its MCAP footer" if not head else
                          "file ends inside a record, before its MCAP footer")
            break
        opcode, length = _RECORD.unpack(head)
        if length > size:
            rec.damage = "a record's length runs past the end of the file"
            break
        if opcode not in _RECORDS_READ and rec.library is not None:
            if pos + _RECORD.size + length > size:
                rec.damage = "file ends inside a record, before its MCAP footer"
                break
            f.seek(length, os.SEEK_CUR)
            pos += _RECORD.size + length
            rec.good_bytes = pos
            continue
        content = f.read(length)
        if len(content) < length:
            rec.damage = "file ends inside a record, before its MCAP footer"
            break
        try:
            if _take_record(p, opcode, content, rec):
                break
        except _Damage as exc:
            rec.damage = str(exc)
            break
        except (struct.error, UnicodeDecodeError, ValueError, OverflowError, zstandard.ZstdError) as exc:
            rec.damage = _describe_damage(exc)
            break
        except MemoryError:
            rec.damage = "a record claims more memory than there is"
            break
        pos += _RECORD.size + length
        rec.good_bytes = pos
    if rec.library is None:
        raise ArtifactError(f"damaged MCAP file ({rec.damage or 'empty'})", path=p)
    return rec


def _messages_by_topic(p: Path, rec: _Records) -> tuple[dict[str, str], dict[str, dict[str, Any]],
                                                      dict[str, tuple[list[int], list[bytes]]]]:
    """(topic -> schema name, schema name -> JSON schema, topic -> its raw messages in time
    order, as two lists: log times in ns and payloads).

    ArtifactError for a channel that is not JSON, a schema that is not a JSON schema, and a
    topic on two channels.
    """
    topic_schema: dict[str, str] = {}
    schema_defs: dict[str, dict[str, Any]] = {}
    raw_by_topic: dict[str, tuple[list[int], list[bytes]]] = {}
    for channel_id, channel in rec.channels.items():
        schema = rec.schemas.get(channel.schema_id)
        if channel.message_encoding != MESSAGE_ENCODING:
            raise ArtifactError(f"topic {channel.topic} uses message encoding "
                                f"{channel.message_encoding!r}; fwctl artifacts are JSON", path=p)
        name = schema.name if schema is not None else ""
        if schema is not None and name not in schema_defs:
            if schema.encoding != SCHEMA_ENCODING:
                raise ArtifactError(f"schema {name} has encoding {schema.encoding!r}, "
                                    f"expected {SCHEMA_ENCODING!r}", path=p)
            try:
                schema_defs[name] = json.loads(schema.data)
            except (ValueError, UnicodeDecodeError) as exc:
                raise ArtifactError(f"schema {name} is not valid JSON", path=p) from exc
        times, data = rec.raw.get(channel_id, ([], []))
        if any(map(operator.gt, times, itertools.islice(times, 1, None))):
            order = sorted(range(len(times)), key=times.__getitem__)  # stable: equal times keep their order
            times, data = [times[i] for i in order], [data[i] for i in order]
        if channel.topic in raw_by_topic:
            raise ArtifactError(f"topic {channel.topic} appears on two channels", path=p)
        topic_schema[channel.topic] = name
        raw_by_topic[channel.topic] = (times, data)
    return topic_schema, schema_defs, raw_by_topic


def _recovered(rec: _Records, raw_by_topic: Mapping[str, tuple[list[int], list[bytes]]],
               size: int) -> str:
    """What was read of a damaged file: chunks, messages, the time written last (the log time
    of the last message of the last complete chunk: where a recording in time order stops)
    and the bytes."""
    n = sum(len(times) for times, _ in raw_by_topic.values())
    return (f"recovered the {rec.chunks} complete chunk{'s' if rec.chunks != 1 else ''} before "
            f"the damage: {n} messages, written up to t = {rec.last_time_ns / 1e9:.2f} s, "
            f"{rec.good_bytes / 1e6:.2f} of {size / 1e6:.2f} MB")


def _describe_damage(exc: BaseException) -> str:
    """The damage behind a reading error, in words (not the libraries' internals)."""
    if isinstance(exc, struct.error):
        return "file ends inside a record, before its MCAP footer"
    if "Zstd" in type(exc).__name__:
        return "a chunk cannot be decompressed"
    return f"unreadable record ({type(exc).__name__})"


def write_rows(writer: ArtifactWriter, topic: str, schema_name: str, fields: tuple[str, ...],
               t_s: Iterable[float], values: np.ndarray, *, log_time_s: float | None = None) -> None:
    """Write ``values[k]`` (one row per sample, columns = ``fields``) with times ``t_s[k]`` (s),
    logged at those times or all at ``log_time_s`` (s) when given."""
    array = np.asarray(values, dtype=float)
    times = np.asarray(list(t_s) if not isinstance(t_s, np.ndarray) else t_s, dtype=float)
    if array.ndim != 2 or array.shape != (times.size, len(fields)):
        raise ValueError(f"{topic}: values must have shape ({times.size}, {len(fields)}), "
                         f"got {array.shape}")
    writer.write_row_block(topic, schema_name, fields, times, array, log_time_s=log_time_s)
