"""The sign/scale map of every aircraft file, checked with known manoeuvres on the model:
PX4's +roll command rolls right wing down, +pitch pitches nose up, +yaw yaws nose right."""

import math

import pytest

from fwctl.aircraft import list_aircraft, load_aircraft
from fwctl.io.px4_export import px4_controls
from fwctl.model.dynamics import Model
from fwctl.model.layout import INPUT, STATE
from fwctl.model.trim import trim


def _deflection(ac, channel: str, px4_command: float) -> float:
    """Internal deflection (rad) for a normalised PX4 command through the file's map."""
    m = ac.actuator_map.px4
    sign, max_deg = {"roll": (m.aileron_sign, ac.actuators.aileron_max_deg),
                     "pitch": (m.elevator_sign, ac.actuators.elevator_max_deg),
                     "yaw": (m.rudder_sign, ac.actuators.rudder_max_deg)}[channel]
    return sign * px4_command * math.radians(max_deg)


@pytest.mark.parametrize("name", list_aircraft())
@pytest.mark.parametrize("channel,rate,surface", [("roll", "p", "delta_a"), ("pitch", "q", "delta_e"),
                                                  ("yaw", "r", "delta_r")])
def test_px4_command_moves_the_aircraft_the_px4_way(name, channel, rate, surface):
    ac = load_aircraft(name)
    if surface == "delta_r" and not ac.has_rudder:
        pytest.skip("no rudder")
    tr = trim(ac, ac.envelope.cruise_airspeed_m_s)
    m = Model(ac)
    u = tr.u.copy()
    u[INPUT.index(surface)] += _deflection(ac, channel, 0.2)
    x = tr.x
    for _ in range(20):  # 0.2 s
        x = m.step(x, u, h=0.01, steps=2)
    omega = STATE.get(x, "omega")
    k = ("p", "q", "r").index(rate)
    assert omega[k] > 0.02, (name, channel, omega)
    # and the exported PX4 control of that deflection is the command we started from
    ctl = px4_controls(ac, (u - tr.u)[None, :])[0]
    assert ctl[("roll", "pitch", "yaw").index(channel)] == pytest.approx(0.2, abs=1e-12)
