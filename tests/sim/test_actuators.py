"""Actuator limits, lag and rate limits of fwctl.sim.actuators."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwctl.errors import ConfigError, SolverError
from fwctl.model.layout import INPUT
from fwctl.sim.actuators import ActuatorModel

LOWER = {"delta_t": 0.0, "delta_e": -0.4, "delta_a": -0.35, "delta_r": -0.3}
UPPER = {"delta_t": 1.0, "delta_e": 0.4, "delta_a": 0.35, "delta_r": 0.3}


def _cmd(model: ActuatorModel, **values: float) -> np.ndarray:
    return model.vector(values)


def test_clamp_and_saturation_flags():
    act = ActuatorModel(LOWER, UPPER)
    ie, ia = act.index("delta_e"), act.index("delta_a")
    u = act.step(_cmd(act, delta_t=1.5, delta_e=-0.9, delta_a=0.1, delta_r=0.2), 0.01)
    assert act.as_dict(u) == pytest.approx({"delta_t": 1.0, "delta_e": -0.4, "delta_a": 0.1, "delta_r": 0.2})
    sat = act.saturated
    assert sat[act.index("delta_t")] and sat[ie]
    assert not sat[ia] and not sat[act.index("delta_r")]
    act.step(_cmd(act, delta_t=0.5), 0.01)
    assert not act.saturated.any()


def test_rate_limit_slope():
    act = ActuatorModel(LOWER, UPPER, rate_limit={"delta_e": 2.0})
    ie = act.index("delta_e")
    dt = 0.01
    cmd = _cmd(act, delta_e=0.3, delta_t=0.8)
    traj = np.array([act.step(cmd, dt) for _ in range(20)])
    # elevator ramps at 2 rad/s = 0.02 per step until it reaches 0.3 after 15 steps
    np.testing.assert_allclose(traj[:15, ie], 0.02 * np.arange(1, 16), rtol=1e-12)
    np.testing.assert_allclose(traj[15:, ie], 0.3, rtol=1e-12)
    # throttle has no rate limit: immediately at its command
    np.testing.assert_allclose(traj[:, act.index("delta_t")], 0.8)
    # flag set while ramping only
    act.reset()
    act.step(cmd, dt)
    assert act.rate_limited[ie] and not act.rate_limited[act.index("delta_t")]


@pytest.mark.parametrize("dt", [0.001, 0.01])
def test_lag_step_response_63_percent_at_tau(dt):
    tau = 0.05
    act = ActuatorModel(LOWER, UPPER, time_constant_s={"delta_a": tau})
    ia = act.index("delta_a")
    cmd = _cmd(act, delta_a=0.2)
    n = int(round(tau / dt))
    for _ in range(n):
        u = act.step(cmd, dt)
    assert u[ia] == pytest.approx(0.2 * (1.0 - math.exp(-1.0)), rel=1e-9)
    for _ in range(4 * n):
        u = act.step(cmd, dt)
    assert u[ia] == pytest.approx(0.2 * (1.0 - math.exp(-5.0)), rel=1e-9)


def test_lag_and_rate_limit_together_never_exceed_rate():
    act = ActuatorModel(LOWER, UPPER, rate_limit=1.0, time_constant_s=0.02)
    dt = 0.001
    prev = act.applied
    for k in range(400):
        cmd = _cmd(act, delta_e=0.4 if (k // 100) % 2 == 0 else -0.4)
        u = act.step(cmd, dt)
        assert np.all(np.abs(u - prev) <= 1.0 * dt + 1e-15)
        prev = u


def test_absent_rudder_stays_zero():
    lower = dict(LOWER, delta_r=0.0)
    upper = dict(UPPER, delta_r=0.0)
    act = ActuatorModel(lower, upper, rate_limit=3.0, time_constant_s=0.05)
    ir = act.index("delta_r")
    assert act.reset({"delta_r": 0.2})[ir] == 0.0
    for _ in range(50):
        u = act.step(_cmd(act, delta_r=0.3, delta_e=0.1), 0.01)
        assert u[ir] == 0.0
    assert act.saturated[ir]


def test_reset_clamps_and_sets_state():
    act = ActuatorModel(LOWER, UPPER, time_constant_s=1.0)
    u = act.reset([0.6, 0.1, -2.0, 0.0])
    np.testing.assert_allclose(u, [0.6, 0.1, -0.35, 0.0])
    np.testing.assert_allclose(act.applied, u)
    # with a 1 s lag, one short step barely moves from the reset state
    u2 = act.step([0.6, 0.1, -0.35, 0.0], 0.01)
    np.testing.assert_allclose(u2, u)


def test_custom_channel_names_and_order():
    names = ("delta_t", "delta_e", "delta_a")  # a flying wing with no rudder channel at all
    act = ActuatorModel([0.0, -0.3, -0.3], [1.0, 0.3, 0.3], names=names)
    assert act.names == names and act.index("delta_a") == 2
    u = act.step({"delta_t": 0.4, "delta_e": 0.5, "delta_a": -0.1}, 0.01)
    np.testing.assert_allclose(u, [0.4, 0.3, -0.1])
    assert ActuatorModel(0.0, 1.0).names == INPUT.element_names == ("delta_t", "delta_e", "delta_a", "delta_r")


def test_invalid_configuration_and_commands():
    with pytest.raises(ConfigError, match="above upper"):
        ActuatorModel(UPPER, LOWER)
    with pytest.raises(ConfigError, match="rate limit"):
        ActuatorModel(LOWER, UPPER, rate_limit=0.0)
    with pytest.raises(ConfigError, match="time constant"):
        ActuatorModel(LOWER, UPPER, time_constant_s=-0.1)
    with pytest.raises(ConfigError, match="unknown channel"):
        ActuatorModel(LOWER, dict(UPPER, delta_x=1.0))
    with pytest.raises(ConfigError, match="no value"):
        ActuatorModel({"delta_t": 0.0}, UPPER)
    with pytest.raises(ConfigError, match="expected 4"):
        ActuatorModel([0.0, 0.0], UPPER)
    act = ActuatorModel(LOWER, UPPER)
    with pytest.raises(ConfigError, match="unknown actuator channel"):
        act.index("throttle")
    with pytest.raises(SolverError, match="delta_e"):
        act.step([0.5, math.nan, 0.0, 0.0], 0.01)
    with pytest.raises(ConfigError, match="expected 4"):
        act.step([0.5, 0.0, 0.0], 0.01)


def test_for_aircraft_reads_limits_lags_and_rates_from_the_aircraft_file():
    from fwctl.aircraft import load_aircraft

    for name in ("aerosonde", "x8"):
        ac = load_aircraft(name)
        act = ac.actuators
        m = ActuatorModel.for_aircraft(ac)
        np.testing.assert_array_equal(m.lower, ac.input_lower)
        np.testing.assert_array_equal(m.upper, ac.input_upper)
        assert m.time_constant_s[m.index("delta_t")] == act.throttle_time_constant_s
        assert m.rate_limit[m.index("delta_t")] == act.throttle_rate_max_per_s
        for ch in ("delta_e", "delta_a", "delta_r"):
            assert m.time_constant_s[m.index(ch)] == act.surface_time_constant_s
            assert m.rate_limit[m.index(ch)] == pytest.approx(math.radians(act.surface_rate_max_deg_s))


def test_fill_gives_what_stepping_gives():
    """A control period of actuator steps at once (what the built-in plant uses) is the same as
    the steps one by one: through lag, rate limit and saturation, command after command."""
    make = lambda: ActuatorModel(LOWER, UPPER, rate_limit={"delta_e": 2.0, "delta_t": 5.0},  # noqa: E731
                                 time_constant_s={"delta_a": 0.02, "delta_t": 0.05})
    a, b = make(), make()
    rng = np.random.default_rng(3)
    lo, hi = a.vector(LOWER), a.vector(UPPER)
    block = np.empty((len(lo), 10))
    for _ in range(50):
        cmd = rng.uniform(1.5 * lo - 0.2, 1.5 * hi)  # some beyond the limits
        stepped = np.column_stack([a.step(cmd, 0.001) for _ in range(10)])
        b.fill(cmd, 0.001, block)
        np.testing.assert_array_equal(block, stepped)
        np.testing.assert_array_equal(a.saturated, b.saturated)
        np.testing.assert_array_equal(a.rate_limited, b.rate_limited)
