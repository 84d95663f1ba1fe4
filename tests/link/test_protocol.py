"""The MAVLink pieces of fwctl.link without a vehicle: PX4 modes, the setpoint's type mask, signing
keys, signed and impaired links on loopback, the telemetry assembly and the hold geometry."""

from __future__ import annotations

import hashlib
import math
import socket
import time

import numpy as np
import pytest

from fwctl.errors import ConfigError
from fwctl.link import protocol as proto
from fwctl.link.hold import orbit_through
from fwctl.link.telemetry import VehicleTelemetry
from fwctl.model.layout import STATE, rotation_from_state
from fwctl.model.rotation import R_to_quat, euler_to_R

m = proto.mavlink_module()


def test_px4_custom_modes_pack_main_and_sub_mode_like_px4():
    assert proto.px4_custom_mode(proto.OFFBOARD) == 6 << 16
    assert proto.px4_custom_mode(proto.HOLD) == (4 << 16) | (3 << 24)
    for mode in (proto.OFFBOARD, proto.HOLD, (3, 0), (4, 5)):
        assert proto.px4_mode(proto.px4_custom_mode(mode)) == mode
    assert proto.mode_name(proto.HOLD) == "AUTO.LOITER" and proto.mode_name((4, 5)) == "AUTO.RTL"
    assert proto.mode_name(proto.OFFBOARD) == "OFFBOARD" and proto.mode_name((9, 2)) == "9.2"


def test_rate_setpoint_type_mask_is_what_px4_reads_as_body_rates():
    mask = proto.rate_setpoint_type_mask()
    assert proto.is_rate_setpoint(mask) and proto.thrust_used(mask)
    assert not proto.is_rate_setpoint(0)  # attitude not ignored: an attitude setpoint
    assert not proto.is_rate_setpoint(mask | m.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE)
    assert not proto.thrust_used(mask | m.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE)


def test_signing_key_hex_or_passphrase():
    key = bytes(range(32))
    assert proto.parse_signing_key(key.hex()) == key
    assert proto.parse_signing_key("secret") == hashlib.sha256(b"secret").digest()
    with pytest.raises(ConfigError):
        proto.parse_signing_key("  ")
    with pytest.raises(ConfigError):
        proto.LinkImpairment(loss=1.0)
    with pytest.raises(ConfigError):
        proto.LinkImpairment(latency_s=-0.1)


def _port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pair(key_a=None, key_b=None, impairment=None):
    port = _port()
    a = proto.MavLink(f"udpin:127.0.0.1:{port}", system=1, component=1, signing_key=key_a, impairment=impairment)
    b = proto.MavLink(f"udpout:127.0.0.1:{port}", system=255, component=191, signing_key=key_b)
    return a, b


def _receive(link, n_expected: int, timeout_s: float = 2.0) -> list:
    got, end = [], time.monotonic() + timeout_s
    while time.monotonic() < end and len(got) < n_expected:
        got += link.poll()
        time.sleep(0.005)
    return got


def _heartbeat(link):
    link.send(link.mav.heartbeat_encode(m.MAV_TYPE_ONBOARD_CONTROLLER, m.MAV_AUTOPILOT_INVALID, 0, 0, 0))


def test_signed_links_talk_and_a_wrong_key_is_refused():
    key = proto.parse_signing_key("k1")
    a, b = _pair(key, key)
    try:
        for _ in range(5):
            _heartbeat(b)
        got = _receive(a, 5)
        assert [g.get_type() for g in got] == ["HEARTBEAT"] * 5 and a.rejected == 0
    finally:
        a.close(), b.close()
    a, b = _pair(key, proto.parse_signing_key("k2"))
    try:
        for _ in range(5):
            _heartbeat(b)
        time.sleep(0.2)
        assert _receive(a, 1, 0.3) == [] and a.rejected == 5
    finally:
        a.close(), b.close()
    a, b = _pair(key, None)  # unsigned messages to a signing vehicle
    try:
        for _ in range(3):
            _heartbeat(b)
        time.sleep(0.2)
        assert _receive(a, 1, 0.3) == [] and a.rejected == 3
    finally:
        a.close(), b.close()


def test_impaired_link_delays_and_drops():
    a, b = _pair(impairment=proto.LinkImpairment(latency_s=0.05, loss=0.5, seed=1))
    try:
        t0 = time.monotonic()
        for _ in range(200):
            _heartbeat(b)
        first = _receive(a, 1, 1.0)
        assert first and time.monotonic() - t0 >= 0.05  # held for the latency
        got = first + _receive(a, 200, 0.5)
        assert 60 < len(got) < 140 and a.dropped == 200 - len(got)
    finally:
        a.close(), b.close()


class _Msg:
    def __init__(self, kind, system=1, **fields):
        self._kind, self._system = kind, system
        self.__dict__.update(fields)

    def get_type(self):
        return self._kind

    def get_srcSystem(self):
        return self._system


def test_telemetry_builds_the_named_state_relative_to_home():
    tel = VehicleTelemetry(system=1, frame="home")
    R = euler_to_R(0.2, 0.05, 1.0)
    q = R_to_quat(R)
    tel.update(_Msg("ATTITUDE_QUATERNION", q1=q[0], q2=q[1], q3=q[2], q4=q[3], rollspeed=0.1, pitchspeed=0.2,
                    yawspeed=0.3), 10.0)
    tel.update(_Msg("LOCAL_POSITION_NED", x=110.0, y=-5.0, z=-90.0, vx=20.0, vy=3.0, vz=-1.0), 10.02)
    assert not tel.complete  # home not known yet
    tel.update(_Msg("HOME_POSITION", x=10.0, y=5.0, z=10.0), 10.03)
    tel.update(_Msg("LOCAL_POSITION_NED", x=1.0, y=1.0, z=1.0, vx=0.0, vy=0.0, vz=0.0, system=2), 10.04)  # other
    assert tel.complete
    x = tel.state()
    assert np.allclose(STATE.get(x, "p"), [100.0, -10.0, -100.0])
    assert np.allclose(STATE.get(x, "v"), [20.0, 3.0, -1.0])
    assert np.allclose(rotation_from_state(x), R, atol=1e-12)
    assert np.allclose(STATE.get(x, "omega"), [0.1, 0.2, 0.3])
    assert tel.age_s(10.25) == pytest.approx(0.25)  # the older of attitude and position
    assert np.all(tel.wind() == 0.0)
    tel.update(_Msg("WIND_COV", wind_x=1.0, wind_y=8.0, wind_z=0.0), 10.1)
    assert np.allclose(tel.wind(), [1.0, 8.0, 0.0])
    tel.update(_Msg("HEARTBEAT", autopilot=m.MAV_AUTOPILOT_PX4, custom_mode=proto.px4_custom_mode(proto.HOLD)), 10.1)
    assert tel.mode == proto.HOLD and tel.autopilot == m.MAV_AUTOPILOT_PX4


@pytest.mark.parametrize("clockwise", [True, False])
def test_orbit_through_a_point_is_tangent_to_the_course(clockwise):
    p = np.array([100.0, 50.0, -80.0])
    course = math.radians(30.0)
    orb = orbit_through(p, course, 120.0, clockwise)
    r = np.array([p[0] - orb.center_ne[0], p[1] - orb.center_ne[1]])
    assert np.linalg.norm(r) == pytest.approx(120.0)
    velocity = np.array([math.cos(course), math.sin(course)])
    assert abs(r @ velocity) < 1e-9  # on the circle, flying along it
    turn = r[0] * velocity[1] - r[1] * velocity[0]  # > 0: clockwise seen from above (NED)
    assert (turn > 0) == clockwise and orb.altitude_m == 80.0
