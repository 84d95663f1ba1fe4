"""The sign/scale map of every aircraft file (fwctl.aircraft.ActuatorMap): forward and inverse
for PX4 normalised controls and for servo PWM, and the signs checked with known manoeuvres on
the model: PX4's +roll command rolls right wing down, +pitch pitches nose up, +yaw yaws nose right."""

import math

import numpy as np
import pytest

from fwctl.aircraft import CONTROL_NAMES, list_aircraft, load_aircraft
from fwctl.model.dynamics import Model
from fwctl.model.layout import INPUT, STATE
from fwctl.model.trim import trim
from sysid.data import deflections_from_log


def _inputs_within_limits(ac, n=200, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(0.0, 1.0, (n, 4)) * (ac.input_upper - ac.input_lower) + ac.input_lower


@pytest.mark.parametrize("name", list_aircraft())
@pytest.mark.parametrize("channel,rate,surface", [("roll", "p", "delta_a"), ("pitch", "q", "delta_e"),
                                                  ("yaw", "r", "delta_r")])
def test_px4_command_moves_the_aircraft_the_px4_way(name, channel, rate, surface):
    ac = load_aircraft(name)
    if surface == "delta_r" and not ac.has_rudder:
        pytest.skip("no rudder")
    px4 = ac.actuator_map.px4
    tr = trim(ac, ac.envelope.cruise_airspeed_m_s)
    m = Model(ac)
    command = np.zeros((1, 4))
    command[0, CONTROL_NAMES.index(channel)] = 0.2
    u = tr.u + px4.from_controls(command, ac.actuators)[0]
    assert np.count_nonzero(u - tr.u) == 1 and u[INPUT.index(surface)] != tr.u[INPUT.index(surface)]
    x = tr.x
    for _ in range(20):  # 0.2 s
        x = m.step(x, u, h=0.01, steps=2)
    omega = STATE.get(x, "omega")
    k = ("p", "q", "r").index(rate)
    assert omega[k] > 0.02, (name, channel, omega)
    # and the exported PX4 control of that deflection is the command we started from
    np.testing.assert_allclose(px4.to_controls((u - tr.u)[None, :], ac.actuators), command, atol=1e-12)


@pytest.mark.parametrize("name", list_aircraft())
def test_forward_then_inverse_is_the_identity(name):
    ac = load_aircraft(name)
    u = _inputs_within_limits(ac)
    for m in (ac.actuator_map.px4, ac.actuator_map.ardupilot):
        c = m.to_controls(u, ac.actuators)
        assert np.all(np.abs(c[:, :3]) <= 1.0) and np.all((c[:, 3] >= 0.0) & (c[:, 3] <= 1.0))
        np.testing.assert_allclose(m.from_controls(c, ac.actuators), u, atol=1e-12)
        pwm = m.to_pwm(u, ac.actuators)
        assert np.all(pwm[:, :3] >= m.pwm_trim_us - m.pwm_range_us - 1e-9)
        assert np.all(pwm[:, :3] <= m.pwm_trim_us + m.pwm_range_us + 1e-9)
        np.testing.assert_allclose(m.from_pwm(pwm, ac.actuators), u, atol=1e-12)


def test_known_values_and_clipping():
    ac = load_aircraft("aerosonde")
    de = math.radians(ac.actuators.elevator_max_deg)
    px4 = ac.actuator_map.px4
    c = px4.to_controls(np.array([[0.5, 0.5 * de, 0.0, 0.0], [1.5, 3.0 * de, 0.0, 0.0]]), ac.actuators)
    # +δe is trailing edge down = nose down; PX4 +pitch is nose up
    np.testing.assert_allclose(c, [[0.0, -0.5, 0.0, 0.5], [0.0, -1.0, 0.0, 1.0]])
    ap = ac.actuator_map.ardupilot
    pwm = ap.to_pwm(np.array([[0.25, 0.5 * de, 0.0, 0.0]]), ac.actuators)[0]
    assert pwm[1] == pytest.approx(ap.pwm_trim_us + ap.pwm_range_us * 0.5 * ap.elevator_sign)
    assert pwm[3] == pytest.approx(ap.pwm_throttle_min_us + 0.25 * (ap.pwm_throttle_max_us - ap.pwm_throttle_min_us))
    # asymmetric servo limits of a log, and an undriven channel (0 µs)
    np.testing.assert_allclose(ap.surface_from_pwm(np.array([1900.0, 1200.0, 0.0]), trim_us=1500.0,
                                                   min_us=1100.0, max_us=1900.0), [1.0, -0.75, 0.0])
    np.testing.assert_allclose(ap.throttle_from_pwm(np.array([900.0, 1500.0, 2100.0])), [0.0, 0.5, 1.0])


def test_flying_wing_has_no_rudder_either_way():
    ac = load_aircraft("x8")
    u = _inputs_within_limits(ac)
    m = ac.actuator_map.px4
    assert np.all(m.to_controls(u, ac.actuators)[:, 2] == 0.0)
    assert np.all(m.from_controls(np.ones((3, 4)), ac.actuators)[:, 3] == 0.0)


class _Series:
    def __init__(self, t, values):
        self.t_s, self.values = t, values

    def __len__(self):
        return len(self.t_s)


class _Log:
    def __init__(self, fmt, series, params):
        self.format, self.series, self.params = fmt, series, params
        self.vehicle_type, self.path = "fixed_wing", "test.log"


def test_log_readers_invert_the_writers_map():
    """sysid reads PX4 actuator_controls and ArduPilot servo PWM back into the deflections that
    the aircraft's map wrote."""
    ac = load_aircraft("aerosonde")
    u = _inputs_within_limits(ac, n=50, seed=1)
    t = np.arange(50) * 0.01
    px4 = ac.actuator_map.px4
    log = _Log("ulog", {"actuator_controls": _Series(t, px4.to_controls(u, ac.actuators))}, {})
    _, got, rudder = deflections_from_log(log, ac, warn=lambda msg: None)
    np.testing.assert_allclose(got, u, atol=1e-12)
    assert rudder
    ap = ac.actuator_map.ardupilot
    pwm16 = np.zeros((50, 16))
    channels = (ap.aileron_channel, ap.elevator_channel, ap.rudder_channel, ap.throttle_channel)
    for col, ch in enumerate(channels):
        pwm16[:, ch - 1] = ap.to_pwm(u, ac.actuators)[:, col]
    notes = []
    _, got, rudder = deflections_from_log(_Log("tlog", {"servo_pwm": _Series(t, pwm16)}, {}), ac, notes.append)
    np.testing.assert_allclose(got, u, atol=1e-12)
    assert rudder and any("SERVOn_FUNCTION" in n for n in notes)
    # a reversed elevator servo in the log's parameters flips the read-back sign
    params = {f"SERVO{ch}_FUNCTION": fn for ch, fn in zip(channels, (4, 19, 21, 70))}
    params[f"SERVO{ap.elevator_channel}_REVERSED"] = 1
    _, got, _ = deflections_from_log(_Log("tlog", {"servo_pwm": _Series(t, pwm16)}, params), ac, notes.append)
    np.testing.assert_allclose(got[:, 1], -u[:, 1], atol=1e-12)
    np.testing.assert_allclose(got[:, [0, 2, 3]], u[:, [0, 2, 3]], atol=1e-12)
