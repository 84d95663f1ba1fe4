"""Write MAVLink 2 telemetry logs (.tlog) as QGroundControl and MAVProxy record them.

A .tlog is a sequence of records: an 8-byte big-endian unsigned integer, the unix time in µs at
which the ground station received the frame, followed by the MAVLink frame itself (here
MAVLink 2, encoded by pymavlink's ``common`` dialect with a running sequence number per
system/component). :class:`TlogWriter` collects messages with their reception times and writes
them in time order (stable for equal times) to a temporary file renamed onto the path, so a
failed export leaves no partial file.
"""

from __future__ import annotations

import struct
from pathlib import Path

from fwctl.errors import LogError
from fwctl.io.atomic import write_atomically


class TlogWriter:
    """``add(t_unix_us, msg)`` for pymavlink message objects (``mav.<name>_encode(...)`` of
    :attr:`mav`), then :meth:`write` once. ``system_id``/``component_id`` are the sender's (1/1:
    the autopilot)."""

    def __init__(self, path: str | Path, *, system_id: int = 1, component_id: int = 1):
        from pymavlink.dialects.v20 import common as mavlink2

        self.path = Path(path)
        self.dialect = mavlink2
        self.mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self._records: list[tuple[int, int, object]] = []

    def add(self, t_unix_us: int, msg) -> None:
        """Queue ``msg`` as received at ``t_unix_us`` (µs since the unix epoch)."""
        t = int(t_unix_us)
        if t < 0 or t >= 1 << 64:
            raise LogError(f"tlog time {t} µs outside uint64", path=self.path)
        self._records.append((t, len(self._records), msg))

    def __len__(self) -> int:
        return len(self._records)

    def write(self) -> Path:
        """Encode the queued messages in time order and write the file atomically."""
        mav = self.mav
        chunks = []
        for t, _, msg in sorted(self._records, key=lambda r: (r[0], r[1])):
            frame = msg.pack(mav)
            mav.seq = (mav.seq + 1) % 256
            chunks.append(struct.pack(">Q", t) + frame)
        return write_atomically(self.path, b"".join(chunks))
