"""ROS 2 bags (MCAP, profile ``ros2``) of PX4's uXRCE-DDS topics → :class:`FlightLog`.

PX4's ``/fmu/out/<topic>`` topics (``vehicle_attitude``, ``vehicle_local_position``,
``sensor_combined``, ``airspeed_validated``, ``wind``, ``vehicle_status``, ...) carry the uORB
messages of the ULog, as ``px4_msgs/msg/<Name>`` in CDR; newer PX4 versions append a message
version to some topic names (``vehicle_status_v1``), which is dropped. Each topic becomes a table
of the message's fields (arrays as ``name[i]``, as pyulog names them) with the message's own
``timestamp`` (µs since boot) as its clock, and goes through the ULog alias table
(:func:`fwctl.io.ulog.px4_flight_log`), so a bag and the ULog of the same flight give the same
series. A bag holds no parameters (``MAV_TYPE``, ``CA_SV_CS*``): the vehicle type comes from
``vehicle_status``. ``/fmu/out/<topic>`` under a namespace (``/px4_1/fmu/out/...``) is read too.

Decoding uses the maintained ``mcap-ros2-support`` package (``pip install fwctl[ros2]``).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from fwctl.errors import LogError
from fwctl.io.log_types import FlightLog, WarningSink, topics_for
from fwctl.io.mcap import ROS2_PROFILE, header_profile
from fwctl.io.ulog import px4_flight_log

_TOPIC_RE = re.compile(r"^(?:/[^/]+)*?/fmu/out/([a-z0-9_]+?)(?:_v\d+)?$")
_STATUS_TOPICS = ("vehicle_status", "vtol_vehicle_status", "vehicle_thrust_setpoint", "vehicle_local_position")


def mcap_profile(path: str | Path) -> str | None:
    """The profile of an MCAP file's header record, None when the file is not an MCAP."""
    with open(path, "rb") as fh:
        return header_profile(fh.read(8 + 9 + 4 + 256))


def is_ros2_bag(path: str | Path) -> bool:
    """True for an MCAP file written by ``ros2 bag`` (profile ``ros2``)."""
    try:
        return mcap_profile(path) == ROS2_PROFILE
    except OSError:
        return False


class _Table:
    """A topic's columns, shaped like a pyulog dataset (``.data``)."""

    def __init__(self, data: dict[str, np.ndarray]):
        self.data = data


def _flatten(rows: list[Any], fields: list[str]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for f in fields:
        values = [getattr(r, f) for r in rows]
        first = values[0]
        if isinstance(first, (list, tuple, np.ndarray)):
            arr = np.asarray(values)
            if arr.ndim != 2:
                continue  # nested or ragged: not a series fwctl reads
            for i in range(arr.shape[1]):
                out[f"{f}[{i}]"] = arr[:, i]
        elif isinstance(first, (bool, int, float, np.number)):
            out[f] = np.asarray(values)
    return out


def read_ros2_bag(path: str | Path) -> FlightLog:
    """Read a ROS 2 MCAP bag of PX4 topics (module docstring) into a :class:`FlightLog`."""
    p = Path(path)
    try:
        from mcap.exceptions import McapError
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory
    except ImportError:
        raise LogError("reading ROS 2 bags needs the mcap-ros2-support package "
                       "(pip install 'fwctl[ros2]')", path=p) from None
    warn = WarningSink(str(p))
    wanted = set(topics_for("ulog")) | set(_STATUS_TOPICS)
    rows: dict[str, list[Any]] = {}
    fields: dict[str, list[str]] = {}
    try:
        with open(p, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for schema, channel, _, decoded in reader.iter_decoded_messages():
                m = _TOPIC_RE.match(channel.topic)
                if m is None or m.group(1) not in wanted or schema is None:
                    continue
                if schema.encoding != "ros2msg" or not schema.name.startswith("px4_msgs/"):
                    continue
                name = m.group(1)
                if name not in fields:
                    fields[name] = [s for s in decoded.__slots__] if hasattr(decoded, "__slots__") \
                        else [k for k in vars(decoded) if not k.startswith("_")]
                rows.setdefault(name, []).append(decoded)
    except (McapError, ValueError, KeyError, EOFError, OSError) as exc:
        if not rows:
            raise LogError(f"unreadable ROS 2 bag ({type(exc).__name__}: {exc})", path=p) from None
        warn(f"bag read only in part ({type(exc).__name__}: {exc})")
    datasets = {}
    for name, msgs in rows.items():
        data = _flatten(msgs, fields[name])
        if "timestamp" not in data:
            warn(f"/fmu/out/{name} has no timestamp field; skipped")
            continue
        ts = data["timestamp"].astype(np.uint64)
        order = np.argsort(ts, kind="stable")
        datasets[(name, 0)] = _Table({k: v[order] for k, v in data.items()})
    if not datasets:
        raise LogError("no PX4 /fmu/out/ topics with px4_msgs messages in this ROS 2 bag", path=p)
    return px4_flight_log(p, "ros2", datasets, {}, 0, warn)
