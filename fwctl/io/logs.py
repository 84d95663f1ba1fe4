"""Open a flight log of any supported format: PX4 ULog, a ROS 2 bag of PX4 topics (.mcap),
MAVLink telemetry (.tlog) or ArduPilot DataFlash (.bin) → one :class:`~fwctl.io.log_types.FlightLog`, shared by ``fwctl score`` and
``fwctl sysid``.

This module only tells the formats apart (by content, not extension) and hands the file to its
reader; the data model the readers fill lives in :mod:`fwctl.io.log_types`.
"""

from __future__ import annotations

from pathlib import Path

from fwctl.errors import LogError
from fwctl.io.log_types import FlightLog
from fwctl.io.ros2bag import is_ros2_bag

ULOG_MAGIC = b"ULog\x01\x12\x35"
DATAFLASH_MAGIC = b"\xa3\x95"
MAVLINK_V1_STX = 0xFE
MAVLINK_V2_STX = 0xFD


def sniff_format(path: Path) -> str:
    """Detect the log format from the file content (not the extension)."""
    with open(path, "rb") as fh:
        head = fh.read(4096)
    if not head:
        raise LogError("file is empty", path=path)
    if head.startswith(ULOG_MAGIC):
        return "ulog"
    if is_ros2_bag(path):
        return "ros2"
    if head.startswith(DATAFLASH_MAGIC) and len(head) >= 3 and head[2] == 0x80:
        return "dataflash"  # 0xA3 0x95 then the FMT message id (128)
    # tlog: each MAVLink frame is preceded by a big-endian uint64 unix time in µs.
    for offset in range(0, min(len(head) - 9, 512)):
        if head[offset + 8] in (MAVLINK_V1_STX, MAVLINK_V2_STX):
            stamp = int.from_bytes(head[offset:offset + 8], "big")
            if 9.0e14 < stamp < 4.1e15:  # 1998 .. 2099
                return "tlog"
    if head.startswith(DATAFLASH_MAGIC):
        return "dataflash"
    raise LogError("unknown log format (not ULog, ROS 2 bag, MAVLink .tlog or DataFlash .bin)", path=path)


def _reader(fmt: str):
    """The reader of one format, imported when a log of that format is read (scoring a sim flight
    or reading another format does not load it)."""
    if fmt == "ulog":
        from fwctl.io.ulog import read_ulog

        return read_ulog
    if fmt == "ros2":
        from fwctl.io.ros2bag import read_ros2_bag

        return read_ros2_bag
    if fmt == "tlog":
        from fwctl.io.mavlink import read_tlog

        return read_tlog
    from fwctl.io.dataflash import read_dataflash

    return read_dataflash


def read_log(path: str | Path) -> FlightLog:
    """Read a PX4 ULog, ROS 2 bag, MAVLink .tlog or ArduPilot DataFlash .bin into a :class:`FlightLog`.

    The format is detected from the content. Missing, empty, foreign or unreadable files raise
    :class:`LogError` naming the file; partly bad logs return what is readable, with warnings.
    """
    p = Path(path)
    if not p.exists():
        raise LogError("file not found", path=p)
    if not p.is_file():
        raise LogError("not a regular file", path=p)
    fmt = sniff_format(p)
    log = _reader(fmt)(p)
    if not log.series:
        detail = f" ({log.warnings[0]})" if log.warnings else ""
        raise LogError(f"no flight data could be read from this {fmt} log{detail}", path=p)
    return log
