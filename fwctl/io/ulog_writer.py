"""Write PX4 ULog files (format version 1) from numpy arrays.

Used to turn simulated flights into logs that PX4 tooling (pyulog, Flight Review, PlotJuggler) and
:func:`fwctl.io.logs.read_log` open. Byte layout (little endian) per the PX4 ULog spec:

- header (16 B): magic ``ULog\\x01\\x12\\x35``, version ``0x01``, uint64 start time (µs);
- every message: uint16 payload size, uint8 type, payload;
- definitions: ``B`` flag bits (compat[8], incompat[8], appended offsets 3×uint64), ``I`` info
  (uint8 key length, key ``"<type> <name>"``, value), ``P`` parameter (same, type ``float`` or
  ``int32_t``), ``F`` format (``"topic:type field;type field;..."``);
- data: ``A`` add-logged (uint8 multi id, uint16 msg id, topic name), ``D`` data (uint16 msg id,
  packed fields in format order).

Data messages of all topics are interleaved in timestamp order, as a logger would write them.
"""

from __future__ import annotations

import re
import struct
from pathlib import Path

import numpy as np

from fwctl.errors import LogError
from fwctl.io.atomic import write_atomically

ULOG_HEADER_MAGIC = b"ULog\x01\x12\x35"
ULOG_VERSION = 1

# numpy dtype -> ULog type name; floating inputs are written as float32 ("float").
_ULOG_TYPES: dict[np.dtype, str] = {
    np.dtype(np.bool_): "bool",
    np.dtype(np.int8): "int8_t",
    np.dtype(np.uint8): "uint8_t",
    np.dtype(np.int16): "int16_t",
    np.dtype(np.uint16): "uint16_t",
    np.dtype(np.int32): "int32_t",
    np.dtype(np.uint32): "uint32_t",
    np.dtype(np.int64): "int64_t",
    np.dtype(np.uint64): "uint64_t",
    np.dtype(np.float32): "float",
    np.dtype(np.float64): "double",
}
# .msg primitive type -> numpy dtype (typed formats, see write_ulog's ``formats``)
_MSG_DTYPES: dict[str, np.dtype] = {
    "bool": np.dtype(np.bool_), "int8": np.dtype(np.int8), "uint8": np.dtype(np.uint8),
    "int16": np.dtype(np.int16), "uint16": np.dtype(np.uint16), "int32": np.dtype(np.int32),
    "uint32": np.dtype(np.uint32), "int64": np.dtype(np.int64), "uint64": np.dtype(np.uint64),
    "float32": np.dtype(np.float32), "float64": np.dtype(np.float64),
}
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_ELEMENT_RE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\[(\d+)\]$")


def _message(msg_type: bytes, payload: bytes) -> bytes:
    if len(payload) > 0xFFFF:
        raise ValueError(f"ULog message of {len(payload)} bytes exceeds 65535")
    return struct.pack("<HB", len(payload), msg_type[0]) + payload


def _key_value(key: str, value: bytes) -> bytes:
    k = key.encode("ascii")
    if len(k) > 255:
        raise ValueError(f"ULog key too long: {key!r}")
    return struct.pack("<B", len(k)) + k + value


def _typed_fields(path: Path, topic: str, fields, spec):
    """Order and cast the normalised ``fields`` of ``topic`` to the format ``spec``
    ((msg type, name, array length or 0), ...; the leading timestamp excluded): every field of
    the format must be given with its length, and nothing else."""
    given = {name: (w, arr) for name, _, w, arr in fields}
    wanted = [name for _, name, _ in spec]
    missing = [n for n in wanted if n not in given]
    extra = [n for n in given if n not in wanted]
    if missing or extra:
        raise LogError(f"topic {topic}: fields do not match its format"
                       + (f"; missing {', '.join(missing)}" if missing else "")
                       + (f"; unknown {', '.join(extra)}" if extra else ""), path=path)
    out = []
    for msg_type, name, count in spec:
        w, arr = given[name]
        if w != count and not (count == 1 and w == 0):
            raise LogError(f"topic {topic}: field {name} has {w or 1} elements, its format "
                           f"{count or 1}", path=path)
        dtype = _MSG_DTYPES[msg_type]
        out.append((name, dtype, count, arr.astype(dtype)))
    return out


def _fields_of(path: Path, topic: str, data: dict[str, np.ndarray], raw: bool = False):
    """Normalise one topic: returns (n, timestamps uint64, [(name, dtype, width, (n, width) array)]).

    Keys ``name[i]`` are grouped into one array field ``name``; a 2-D array under ``name`` becomes
    an array field of its column count.
    """
    if not _NAME_RE.match(topic):
        raise LogError(f"invalid ULog topic name {topic!r}", path=path)
    if "timestamp" not in data:
        raise LogError(f"topic {topic}: a 'timestamp' array (uint64 µs) is required", path=path)
    ts = np.asarray(data["timestamp"])
    if ts.ndim != 1 or (ts.size and (not np.all(np.isfinite(ts.astype(float))) or ts.min() < 0)):
        raise LogError(f"topic {topic}: timestamp must be a 1-D array of non-negative µs", path=path)
    n = len(ts)
    ts = ts.astype(np.uint64)
    grouped: dict[str, dict[int, np.ndarray]] = {}
    order: list[str] = []
    for key, arr in data.items():
        if key == "timestamp":
            continue
        a = np.asarray(arr)
        match = _ELEMENT_RE.match(key)
        if match:
            base, idx = match.group(1), int(match.group(2))
            if a.ndim != 1:
                raise LogError(f"topic {topic}: element field {key} must be 1-D", path=path)
            cols = {idx: a}
        elif _NAME_RE.match(key):
            base = key
            if a.ndim == 1:
                cols = {-1: a}
            elif a.ndim == 2:
                cols = {i: a[:, i] for i in range(a.shape[1])}
            else:
                raise LogError(f"topic {topic}: field {key} must be 1-D or 2-D", path=path)
        else:
            raise LogError(f"topic {topic}: invalid field name {key!r}", path=path)
        for col in cols.values():
            if len(col) != n:
                raise LogError(f"topic {topic}: field {key} has {len(col)} samples, timestamp "
                               f"has {n}", path=path)
        if base not in grouped:
            grouped[base] = {}
            order.append(base)
        if (-1 in grouped[base]) or (-1 in cols and grouped[base]):
            raise LogError(f"topic {topic}: field {base} given both as scalar and array", path=path)
        overlap = set(grouped[base]) & set(cols)
        if overlap:
            raise LogError(f"topic {topic}: field {base} given twice", path=path)
        grouped[base].update(cols)
    fields = []
    for base in order:
        cols = grouped[base]
        if -1 in cols:
            idx = [-1]
        else:
            idx = sorted(cols)
            if idx != list(range(len(idx))):
                raise LogError(f"topic {topic}: field {base} elements must be 0..k-1, got {idx}",
                               path=path)
        stacked = np.column_stack([cols[i] for i in idx])
        dtype = np.result_type(*[cols[i].dtype for i in idx])
        if raw:
            fields.append((base, dtype, len(idx) if -1 not in cols else 0, stacked))
            continue
        if dtype.kind == "f" or dtype not in _ULOG_TYPES:
            dtype = np.dtype(np.float32)
        fields.append((base, dtype, len(idx) if -1 not in cols else 0, stacked.astype(dtype)))
    return n, ts, fields


def write_ulog(path: str | Path, topics: dict[str, dict[str, np.ndarray]], *,
               params: dict[str, float] | None = None, info: dict[str, str | int] | None = None,
               formats: dict[str, tuple[tuple[str, str, int], ...]] | None = None,
               logged: list[tuple[int, int, str]] | None = None) -> None:
    """Write a ULog file atomically (temporary file in the same folder, then rename).

    ``topics`` maps a uORB topic name to its fields: ``timestamp`` (µs, uint64) plus numeric
    arrays of the same length. Floating fields are stored as float32; integer and bool arrays keep
    their type (e.g. ``vehicle_status.vehicle_type`` as uint8). Array fields may be given as
    ``q[0]``..``q[3]`` or as an (n, k) array under ``q``. ``params`` become 'P' messages (ints as
    int32_t, others as float), ``info`` 'I' messages (strings as char arrays, integers as
    int32_t), ``logged`` = [(timestamp µs, level 0..7 as syslog, text)] 'L' logged-string
    messages (what PX4's ``mavlink_log_*`` and ``PX4_INFO`` write) placed in time order among the
    data. Each topic is logged with multi id 0.

    ``formats`` gives a topic a typed format: ``topic -> ((msg type, field name, array length or
    0), ...)`` with .msg primitive types (``float32``, ``float64``, ``uint8``, ``bool``, ...; the
    leading ``uint64 timestamp`` left out). Such a topic must supply exactly those fields; they
    are written in that order with those types. As PX4's logger does, each topic gets its own
    'F' message named after the topic (``vehicle_local_position_groundtruth`` has its own copy
    of the vehicle_local_position format). The file gets the mode of a new file under the umask
    (0644 with umask 022).
    """
    out = Path(path)
    header_ts = 0
    prepared = []
    format_text: dict[str, str] = {}
    for msg_id, (topic, data) in enumerate(topics.items()):
        spec = (formats or {}).get(topic)
        n, ts, fields = _fields_of(out, topic, data, raw=spec is not None)
        if spec is not None:
            fields = _typed_fields(out, topic, fields, tuple(spec))
        format_text[topic] = "uint64_t timestamp;" + "".join(
            f"{_ULOG_TYPES[dt]}{f'[{w}]' if w else ''} {fname};" for fname, dt, w, _ in fields)
        prepared.append((msg_id, topic, n, ts, fields))
    all_ts = [p[3] for p in prepared if p[2]]
    if all_ts:
        header_ts = int(min(int(t.min()) for t in all_ts))

    chunks = [ULOG_HEADER_MAGIC, bytes([ULOG_VERSION]), struct.pack("<Q", header_ts)]
    chunks.append(_message(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0)))
    for key, value in (info or {}).items():
        if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
            chunks.append(_message(b"I", _key_value(f"int32_t {key}", struct.pack("<i", int(value)))))
            continue
        v = str(value).encode("utf-8")
        chunks.append(_message(b"I", _key_value(f"char[{len(v)}] {key}", v)))
    for key, value in (params or {}).items():
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            chunks.append(_message(b"P", _key_value(f"float {key}", struct.pack("<f", float(value)))))
        else:
            chunks.append(_message(b"P", _key_value(f"int32_t {key}", struct.pack("<i", int(value)))))
    for name, desc in format_text.items():
        chunks.append(_message(b"F", f"{name}:{desc}".encode("ascii")))
    for msg_id, topic, _, _, _ in prepared:
        chunks.append(_message(b"A", struct.pack("<BH", 0, msg_id) + topic.encode("ascii")))

    # One packed structured array per topic whose rows are complete 'D' messages.
    rows_per_topic = []
    stamps, topic_index, row_index = [], [], []
    for k, (msg_id, _, n, ts, fields) in enumerate(prepared):
        dtype = [("size", "<u2"), ("type", "u1"), ("msg_id", "<u2"), ("timestamp", "<u8")]
        for name, dt, w, _ in fields:
            dtype.append((name, dt.newbyteorder("<"), (w,)) if w else (name, dt.newbyteorder("<")))
        rec = np.zeros(n, dtype=np.dtype(dtype, align=False))
        rec["size"] = rec.dtype.itemsize - 3
        rec["type"] = ord("D")
        rec["msg_id"] = msg_id
        rec["timestamp"] = ts
        for name, _, w, arr in fields:
            rec[name] = arr if w else arr[:, 0]
        raw = rec.tobytes()
        size = rec.dtype.itemsize
        rows_per_topic.append((raw, size))
        stamps.append(ts)
        topic_index.append(np.full(n, k))
        row_index.append(np.arange(n))
    if stamps:
        st = np.concatenate(stamps)
        ti = np.concatenate(topic_index)
        ri = np.concatenate(row_index)
        order = np.lexsort((ri, ti, st))
        view = [memoryview(raw) for raw, _ in rows_per_topic]
        sizes = [size for _, size in rows_per_topic]
        data = [view[k][r * sizes[k]:(r + 1) * sizes[k]] for k, r in zip(ti[order], ri[order])]
        st_sorted = st[order]
    else:
        data, st_sorted = [], np.zeros(0, dtype=np.uint64)
    if logged:
        # 'L': uint8 log level (ASCII digit), uint64 timestamp, message; inserted after the data
        # of the same timestamp
        inserts = sorted((int(ts), i, _message(b"L", struct.pack("<BQ", ord(str(int(level))[0]), int(ts))
                                                + text.encode("utf-8")))
                         for i, (ts, level, text) in enumerate(logged))
        pos = np.searchsorted(st_sorted, np.array([x[0] for x in inserts], dtype=np.uint64), side="right")
        for j, (_, _, msg) in sorted(zip(pos.tolist(), inserts), key=lambda z: (z[0], z[1][1]), reverse=True):
            data.insert(int(j), msg)
    chunks.extend(data)

    write_atomically(out, b"".join(chunks))
