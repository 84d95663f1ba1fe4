"""MAVLink 2 as fwctl's link uses it: PX4 custom modes, the body-rate setpoint, signing, and a
connection with optional latency, jitter and loss (for the test vehicle).

PX4 facts used here (checked against PX4-Autopilot's source):

* ``HEARTBEAT.custom_mode`` packs PX4's main mode in bits 16-23 and its sub mode in bits 24-31
  (``union px4_custom_mode`` of ``px4_custom_mode.h``); main modes MANUAL 1, ALTCTL 2, POSCTL 3,
  AUTO 4, ACRO 5, OFFBOARD 6, STABILIZED 7; AUTO sub modes READY 1, TAKEOFF 2, LOITER 3 (Hold),
  MISSION 4, RTL 5, LAND 6.
* ``MAV_CMD_DO_SET_MODE``: param1 the base mode with ``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED``,
  param2 the custom main mode, param3 the custom sub mode.
* ``SET_ATTITUDE_TARGET`` (``MavlinkReceiver::handle_message_set_attitude_target``): with
  ``ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE`` set and neither roll- nor pitch-rate ignored it
  is a body-rate setpoint; every such message publishes ``offboard_control_mode`` (body_rate),
  which keeps offboard alive, and the rates reach the rate controller only while the vehicle is in
  OFFBOARD; for a fixed-wing (``fill_thrust``) ``thrust`` is the normalised body-x thrust.
"""

from __future__ import annotations

import hashlib
import heapq
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fwctl.errors import ConfigError, LinkError

PX4_MAIN_MANUAL, PX4_MAIN_ALTCTL, PX4_MAIN_POSCTL, PX4_MAIN_AUTO, PX4_MAIN_ACRO = 1, 2, 3, 4, 5
PX4_MAIN_OFFBOARD, PX4_MAIN_STABILIZED = 6, 7
PX4_SUB_AUTO_LOITER = 3

_MODE_NAMES = {(1, 0): "MANUAL", (2, 0): "ALTCTL", (3, 0): "POSCTL", (5, 0): "ACRO", (6, 0): "OFFBOARD",
               (7, 0): "STABILIZED", (4, 1): "AUTO.READY", (4, 2): "AUTO.TAKEOFF", (4, 3): "AUTO.LOITER",
               (4, 4): "AUTO.MISSION", (4, 5): "AUTO.RTL", (4, 6): "AUTO.LAND"}

OFFBOARD = (PX4_MAIN_OFFBOARD, 0)
HOLD = (PX4_MAIN_AUTO, PX4_SUB_AUTO_LOITER)


def px4_custom_mode(mode: tuple[int, int]) -> int:
    """``HEARTBEAT.custom_mode`` of a PX4 (main, sub) mode."""
    main, sub = mode
    return (int(main) << 16) | (int(sub) << 24)


def px4_mode(custom_mode: int) -> tuple[int, int]:
    """(main, sub) PX4 mode of a ``HEARTBEAT.custom_mode``."""
    return (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF


def mode_name(mode: tuple[int, int]) -> str:
    """PX4's name of a (main, sub) mode, e.g. ``AUTO.LOITER``; ``main.sub`` numbers when unknown."""
    main, sub = mode
    return _MODE_NAMES.get((main, sub)) or _MODE_NAMES.get((main, 0)) or f"{main}.{sub}"


def _mavlink2():
    from pymavlink.dialects.v20 import common

    return common


def mavlink_module():
    """The MAVLink 2 ``common`` dialect module of pymavlink (message classes and constants)."""
    return _mavlink2()


def rate_setpoint_type_mask() -> int:
    """``SET_ATTITUDE_TARGET.type_mask`` of a body-rate + thrust setpoint: attitude ignored."""
    return _mavlink2().ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE


def is_rate_setpoint(type_mask: int) -> bool:
    """PX4's reading of a ``SET_ATTITUDE_TARGET``: a body-rate setpoint when the attitude is
    ignored and neither the roll nor the pitch rate is."""
    m = _mavlink2()
    return bool(type_mask & m.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE) and not (
        type_mask & (m.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE | m.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE))


def thrust_used(type_mask: int) -> bool:
    return not (type_mask & _mavlink2().ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE)


def parse_signing_key(text: str) -> bytes:
    """The 32-byte MAVLink 2 signing key of ``text``: 64 hexadecimal digits are the key itself,
    anything else is a passphrase whose SHA-256 is the key (as MAVProxy and QGroundControl derive
    it)."""
    text = text.strip()
    if not text:
        raise ConfigError("signing key is empty")
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode("utf-8")).digest()


@dataclass(frozen=True)
class LinkImpairment:
    """What the link does to each packet, each direction: a one-way delay ``latency_s`` plus a
    uniform random extra in [0, ``jitter_s``] (order kept), and loss with probability ``loss``
    (seeded)."""

    latency_s: float = 0.0
    jitter_s: float = 0.0
    loss: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if not (self.latency_s >= 0 and self.jitter_s >= 0) or not math.isfinite(self.latency_s + self.jitter_s):
            raise ConfigError(f"link latency and jitter must be finite and ≥ 0, got {self.latency_s:g} s and "
                              f"{self.jitter_s:g} s")
        if not 0.0 <= self.loss < 1.0:
            raise ConfigError(f"packet loss must be in [0, 1), got {self.loss}")

    @property
    def active(self) -> bool:
        return self.latency_s > 0 or self.jitter_s > 0 or self.loss > 0


class _DelayLine:
    """Packets released at their due time (monotonic s), in order, some dropped."""

    def __init__(self, impairment: LinkImpairment, rng: np.random.Generator, deliver: Callable[[bytes], None]):
        self.imp = impairment
        self.rng = rng
        self.deliver = deliver
        self._queue: list[tuple[float, int, bytes]] = []
        self._seq = 0
        self._last_due = 0.0
        self.dropped = 0
        self.blocked = False  # a link outage: everything written is lost

    def write(self, buf: bytes) -> None:
        imp = self.imp
        if self.blocked or (imp.loss > 0 and self.rng.random() < imp.loss):
            self.dropped += 1
            return
        if not (imp.latency_s > 0 or imp.jitter_s > 0):
            self.deliver(bytes(buf))
            return
        due = time.monotonic() + imp.latency_s + (self.rng.uniform(0.0, imp.jitter_s) if imp.jitter_s else 0.0)
        due = max(due, self._last_due)  # a link keeps the order of its packets
        self._last_due = due
        self._seq += 1
        heapq.heappush(self._queue, (due, self._seq, bytes(buf)))

    def flush(self, now: float) -> None:
        q = self._queue
        while q and q[0][0] <= now:
            self.deliver(heapq.heappop(q)[2])


class MavLink:
    """One MAVLink 2 connection (a pymavlink URL: ``udpin:0.0.0.0:14540``, ``udpout:host:port``,
    ``tcp:host:port``, a serial device ``/dev/ttyUSB0,57600``) speaking as ``system``/``component``.

    ``signing_key`` (32 bytes): outgoing messages are signed and incoming ones accepted only with a
    valid signature (unsigned or wrongly signed ones are counted in :attr:`rejected`).
    ``impairment``: latency, jitter and loss applied to both directions (the test vehicle's
    link). :meth:`send` encodes and writes (or queues) a message, :meth:`poll` returns the
    messages received so far, :meth:`flush` releases delayed packets.
    """

    def __init__(self, url: str, *, system: int, component: int, signing_key: bytes | None = None,
                 impairment: LinkImpairment | None = None, link_id: int = 0):
        from pymavlink import mavutil

        self.url = url
        try:
            self.conn = mavutil.mavlink_connection(url, source_system=system, source_component=component,
                                                   autoreconnect=False)
        except Exception as exc:  # pymavlink raises OSError, SerialException, ValueError, ...
            raise LinkError(f"cannot open MAVLink connection {url!r}: {exc}") from exc
        m = _mavlink2()
        self.imp = impairment or LinkImpairment()
        rng = np.random.default_rng(self.imp.seed)
        self._out = _DelayLine(self.imp, rng, self._write_raw)
        self._in = _DelayLine(self.imp, rng, self._parse)
        self.mav = m.MAVLink(self._out, srcSystem=system, srcComponent=component)
        self.mav.robust_parsing = True
        self.signed = signing_key is not None
        if signing_key is not None:
            if len(signing_key) != 32:
                raise ConfigError("a MAVLink 2 signing key has 32 bytes")
            s = self.mav.signing
            s.secret_key = signing_key
            s.sign_outgoing = True
            s.allow_unsigned_callback = None
            s.link_id = link_id
            s.timestamp = max(1, int((time.time() - 1420070400) * 1e5))  # 10 µs units since 2015-01-01
        self._received: list = []
        self.rejected = 0  # messages refused: bad signature, unsigned while signing, corrupt
        self.sent = 0
        self.last_heartbeat_s = -math.inf  # when our own HEARTBEAT last went out (monotonic s)

    # --- outage (test vehicle) -------------------------------------------------------------------
    def set_outage(self, on: bool) -> None:
        """Drop every packet in both directions while ``on`` (a link loss)."""
        self._out.blocked = self._in.blocked = on

    @property
    def dropped(self) -> int:
        return self._out.dropped + self._in.dropped

    # --- I/O -----------------------------------------------------------------------------------
    def _write_raw(self, buf: bytes) -> None:
        try:
            self.conn.write(buf)
        except OSError:
            pass  # no peer yet (udpin before the first packet), or a transient send error: UDP semantics

    def _parse(self, data: bytes) -> None:
        try:
            msgs = self.mav.parse_buffer(data)
        except Exception:  # a corrupt frame in robust mode is bad_data; anything else counts the same
            self.rejected += 1
            return
        for msg in msgs or ():
            if msg.get_type() == "BAD_DATA":
                self.rejected += 1
            else:
                self._received.append(msg)

    def send(self, msg) -> None:
        self.mav.send(msg)
        self.sent += 1

    def poll(self, max_reads: int = 200) -> list:
        """Messages that arrived since the last call (delayed ones once due)."""
        for _ in range(max_reads):
            try:
                data = self.conn.recv()
            except OSError:
                break
            if not data:
                break
            self._in.write(data if isinstance(data, (bytes, bytearray)) else bytes(data, "latin-1"))
        self.flush()
        out, self._received = self._received, []
        return out

    def flush(self) -> None:
        now = time.monotonic()
        self._out.flush(now)
        self._in.flush(now)

    def close(self) -> None:
        try:
            self.conn.close()
        except Exception:  # closing a broken socket or port
            pass
