"""The JSBSim bridge against JSBSim itself: state round trip, command map, signs by manoeuvre, wind."""

import numpy as np
import pytest

from fwctl.jsbsim.bridge import JSBSimBridge
from fwctl.jsbsim.model_files import resolve_model
from fwctl.model.layout import INPUT, STATE, make_state, rotation_from_state
from fwctl.model.rotation import R_to_euler, euler_to_R

CRUISE = {"c172p": 50.0, "J3Cub": 28.0}


@pytest.fixture(scope="module", params=sorted(CRUISE))
def bridge(request):
    return JSBSimBridge(resolve_model(request.param))


def level_state(V, *, roll=0.0, pitch=0.03, yaw=0.4, omega=(0.0, 0.0, 0.0)):
    R = euler_to_R(roll, pitch, yaw)
    return make_state([30.0, -40.0, -300.0], R @ np.array([V, 0.0, 0.0]), R, omega)


def test_initial_state_and_inputs_read_back_exactly(bridge):
    V = CRUISE[bridge.model.name]
    x = level_state(V, roll=0.2, omega=(0.01, -0.02, 0.03))
    u = np.array([0.55, 0.04, -0.03, 0.02])
    bridge.initialize(x, u, wind_ned=(2.0, -3.0, 0.0))
    np.testing.assert_allclose(bridge.state(), x, atol=1e-6)
    np.testing.assert_allclose(bridge.applied_inputs(), u, atol=2e-4)
    m = bridge.measurements()
    assert m["airspeed"] == pytest.approx(np.linalg.norm(STATE.get(x, "v") - [2.0, -3.0, 0.0]), rel=1e-6)


def test_the_asymmetric_elevator_range_is_inverted_exactly():
    b = JSBSimBridge(resolve_model("c172p"))
    m = b.actuator_map
    lo, hi = sorted(m.elevator_sign * np.array([m.elevator_at_cmd_minus1_deg, m.elevator_at_cmd_plus1_deg]))
    assert [lo, hi] == pytest.approx([-28.0, 23.0], abs=0.1)  # c172p.xml elevator range
    for de in (np.radians(-25.0), np.radians(-5.0), np.radians(20.0)):
        b.initialize(level_state(50.0), np.array([0.6, de, 0.0, 0.0]))
        assert b.applied_inputs()[INPUT.index("delta_e")] == pytest.approx(de, abs=1e-4)


@pytest.mark.parametrize("surface, rate, sign", [("delta_e", "q", -1), ("delta_a", "p", +1), ("delta_r", "r", -1)])
def test_each_surface_moves_the_aircraft_the_beard_mclain_way(bridge, surface, rate, sign):
    """+δe pitches nose down, +δa rolls right wing down, +δr yaws nose left (in 0.3 s of flight)."""
    V = CRUISE[bridge.model.name]
    rates = {}
    for d in (+1.0, -1.0):
        u = np.array([0.6, 0.0, 0.0, 0.0])
        u[INPUT.index(surface)] = d * np.radians(5.0)
        bridge.initialize(level_state(V), u)
        bridge.run(int(0.3 / bridge.dt_s))
        rates[d] = STATE.get(bridge.state(), "omega")[("p", "q", "r").index(rate)]
    assert np.sign(rates[1.0] - rates[-1.0]) == sign


def test_a_headwind_is_airspeed_and_a_crosswind_is_sideslip(bridge):
    V = CRUISE[bridge.model.name]
    x = level_state(V, yaw=0.0)
    bridge.initialize(x, np.array([0.6, 0.0, 0.0, 0.0]), wind_ned=(-5.0, 0.0, 0.0))
    assert bridge.measurements()["airspeed"] == pytest.approx(np.linalg.norm(STATE.get(x, "v") + [5.0, 0, 0]))
    bridge.set_wind((0.0, 6.0, 0.0))
    bridge.run(1)
    np.testing.assert_allclose(bridge.wind(), [0.0, 6.0, 0.0], atol=1e-9)
    assert bridge.measurements()["beta"] == pytest.approx(np.arcsin(-6.0 / np.hypot(V, 6.0)), abs=0.01)


def test_level_flight_specific_force_carries_the_weight(bridge):
    """Near level flight, the lift carries the weight: body specific force ≈ (0, 0, −g) over 1 s."""
    V = CRUISE[bridge.model.name]
    bridge.fdm["ic/h-sl-ft"] = 1000.0
    bridge.fdm["ic/vt-fps"] = V / 0.3048
    bridge.fdm["ic/gamma-deg"] = 0.0
    bridge.fdm["propulsion/set-running"] = -1
    bridge.fdm.run_ic()
    bridge.fdm["simulation/do_simple_trim"] = 1
    bridge.run(int(1.0 / bridge.dt_s))
    x = bridge.state()
    f = bridge.measurements()["specific_force_body"]
    g_body = rotation_from_state(x).T @ np.array([0.0, 0.0, 9.80])
    np.testing.assert_allclose(f, -g_body, atol=0.1)
    assert abs(R_to_euler(rotation_from_state(x))[0]) < 0.02
