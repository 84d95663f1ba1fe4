"""The vehicle's state as ``fwctl fly`` reads it from the messages PX4 streams.

Per message (each stamped with the local monotonic time it arrived):

* ``ATTITUDE_QUATERNION``: attitude (w, x, y, z: body FRD to NED) and body rates;
* ``LOCAL_POSITION_NED`` (or ``ODOMETRY`` in a local NED frame, body-frame velocity rotated to
  NED): position and velocity in PX4's local frame, whose origin is ``GPS_GLOBAL_ORIGIN``;
* ``HOME_POSITION``: home in that local frame (``frame="home"`` puts the plan's origin there);
* ``VFR_HUD``: airspeed and throttle; ``WIND_COV``: the vehicle's wind estimate (NED, towards);
* ``HIGHRES_IMU``: specific force (body FRD); ``HEARTBEAT``: the vehicle's mode;
* ``COMMAND_ACK`` and ``STATUSTEXT``: kept for the flight record;
* ``TIMESYNC`` replies (``tc1`` ≠ 0) to the requests ``fwctl fly`` stamps with its own clock in
  ``ts1`` (ns): the link's round trip, as PX4's timesync measures it (:attr:`round_trip_s`).

:meth:`VehicleTelemetry.state` gives the named state (:data:`fwctl.model.layout.STATE`) in the
plan's frame and :meth:`age_s` how old the older of attitude and position is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fwctl.link import protocol as proto
from fwctl.model.layout import make_state
from fwctl.model.rotation import quat_to_R

FRAMES = ("home", "local")

#: TIMESYNC round trips the median is taken over.
ROUND_TRIPS_KEPT = 9


@dataclass
class VehicleTelemetry:
    """The latest of each message of the module docstring from vehicle ``system``."""

    system: int
    frame: str = "home"
    q_wxyz: np.ndarray | None = None
    omega: np.ndarray | None = None
    p_local: np.ndarray | None = None
    v_ned: np.ndarray | None = None
    home_local: np.ndarray | None = None
    airspeed_m_s: float = math.nan
    throttle: float = math.nan
    wind_ned: np.ndarray | None = None
    specific_force: np.ndarray = field(default_factory=lambda: np.full(3, math.nan))
    mode: tuple[int, int] | None = None
    autopilot: int | None = None
    attitude_rx: float = -math.inf
    position_rx: float = -math.inf
    heartbeat_rx: float = -math.inf
    acks: list = field(default_factory=list)
    texts: list = field(default_factory=list)
    round_trips: list = field(default_factory=list)  # s, the latest TIMESYNC round trips

    def update(self, msg, rx_s: float) -> None:
        """Take in one message received at monotonic time ``rx_s``."""
        if msg.get_srcSystem() != self.system:
            return
        kind = msg.get_type()
        if kind == "ATTITUDE_QUATERNION":
            self.q_wxyz = np.array([msg.q1, msg.q2, msg.q3, msg.q4], dtype=float)
            self.omega = np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed], dtype=float)
            self.attitude_rx = rx_s
        elif kind == "LOCAL_POSITION_NED":
            self.p_local = np.array([msg.x, msg.y, msg.z], dtype=float)
            self.v_ned = np.array([msg.vx, msg.vy, msg.vz], dtype=float)
            self.position_rx = rx_s
        elif kind == "ODOMETRY" and msg.frame_id == proto.mavlink_module().MAV_FRAME_LOCAL_NED:
            q = np.array(msg.q, dtype=float)
            v_body = np.array([msg.vx, msg.vy, msg.vz], dtype=float)
            self.p_local = np.array([msg.x, msg.y, msg.z], dtype=float)
            self.v_ned = quat_to_R(q) @ v_body
            self.position_rx = rx_s
        elif kind == "HOME_POSITION":
            self.home_local = np.array([msg.x, msg.y, msg.z], dtype=float)
        elif kind == "VFR_HUD":
            self.airspeed_m_s = float(msg.airspeed)
            self.throttle = float(msg.throttle) / 100.0
        elif kind == "WIND_COV":
            self.wind_ned = np.array([msg.wind_x, msg.wind_y, msg.wind_z], dtype=float)
        elif kind == "HIGHRES_IMU":
            self.specific_force = np.array([msg.xacc, msg.yacc, msg.zacc], dtype=float)
        elif kind == "HEARTBEAT" and msg.autopilot != proto.mavlink_module().MAV_AUTOPILOT_INVALID:
            self.mode = proto.px4_mode(msg.custom_mode)
            self.autopilot = int(msg.autopilot)
            self.heartbeat_rx = rx_s
        elif kind == "COMMAND_ACK":
            self.acks.append((rx_s, int(msg.command), int(msg.result)))
        elif kind == "STATUSTEXT":
            self.texts.append((rx_s, msg.text))
        elif kind == "TIMESYNC" and msg.tc1 != 0:  # a reply to our request stamped ts1 (ns, our clock)
            rtt = rx_s - msg.ts1 * 1e-9
            if 0.0 <= rtt < 5.0:
                self.round_trips = (self.round_trips + [rtt])[-ROUND_TRIPS_KEPT:]

    @property
    def round_trip_s(self) -> float:
        """The link's round trip (s): the median of the latest TIMESYNC round trips (NaN before one)."""
        return float(np.median(self.round_trips)) if self.round_trips else math.nan

    @property
    def complete(self) -> bool:
        """Attitude, rates, position and velocity have all arrived (and home, in frame "home")."""
        have = self.q_wxyz is not None and self.p_local is not None
        return have and (self.frame == "local" or self.home_local is not None)

    def age_s(self, now_s: float) -> float:
        """Age (s) of the older of the latest attitude and position at monotonic time ``now_s``."""
        return now_s - min(self.attitude_rx, self.position_rx)

    @property
    def newest_rx(self) -> float:
        return max(self.attitude_rx, self.position_rx)

    def state(self) -> np.ndarray:
        """The named state in the plan's frame: position relative to home (frame "home") or to
        PX4's local origin (frame "local")."""
        p = self.p_local - (self.home_local if self.frame == "home" else 0.0)
        return make_state(p, self.v_ned, quat_to_R(self.q_wxyz / np.linalg.norm(self.q_wxyz)), self.omega)

    def wind(self) -> np.ndarray:
        """The vehicle's wind estimate (NED towards, m/s); zero until WIND_COV arrives."""
        return np.zeros(3) if self.wind_ned is None or not np.all(np.isfinite(self.wind_ned)) else self.wind_ned
