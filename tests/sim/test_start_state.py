"""``--start trim-on-plan``: every sampling strategy and the PX4-style baseline start from one state."""

from __future__ import annotations

import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from fwctl.control.nmpc import NMPC
from fwctl.control.px4.gains import fitted_params
from fwctl.control.px4.params import load_px4_params
from fwctl.errors import ConfigError
from fwctl.model.layout import STATE
from fwctl.sim.closed_loop import Scenario, run, start_on_plan
from fwctl.sim.environment import wind_from_speed_direction
from fwctl.sim.px4 import run_px4
from fwctl.sim.runner import default_plan


class FirstRow:
    """A recorder that keeps the first row's true state and applied input."""

    def __init__(self):
        self.x = self.u = None

    def record(self, *, x, u_applied, **_):
        if self.x is None:
            self.x, self.u = x.copy(), u_applied.copy()

    def log(self, *_, **__):
        pass


@pytest.fixture(scope="module")
def plan():
    return default_plan(load_aircraft("aerosonde"))


def _starts(plan, start: str, **scenario) -> dict[str, FirstRow]:
    wind = tuple(float(v) for v in wind_from_speed_direction(10.0, 180.0))  # the 12.9° α case of the old table
    mpc = NMPC(plan.aircraft, control_period_s=0.01)
    rows = {}
    for sampling in ("time", "wind-aware", "wind-triangle"):
        mpc.reset()
        rows[sampling] = FirstRow()
        run(plan, Scenario(duration_s=0.1, wind_ned=wind, sampling=sampling, start=start, **scenario),
            controller=mpc, recorder=rows[sampling])
    rows["px4"] = FirstRow()
    run_px4(plan, Scenario(duration_s=0.1, wind_ned=wind, start=start, **scenario),
            load_px4_params(fitted_params(plan.aircraft)), recorder=rows["px4"])
    return rows


def test_trim_on_plan_gives_every_strategy_the_same_initial_state(plan):
    rows = _starts(plan, "trim-on-plan", actuation="rates", wind_estimate="horizontal+lagged(2)")
    x0, u0 = start_on_plan(plan, Scenario(duration_s=0.1, wind_ned=tuple(wind_from_speed_direction(10.0, 180.0))))
    for name, row in rows.items():
        np.testing.assert_array_equal(row.x, x0, err_msg=name)
        np.testing.assert_array_equal(row.u, u0, err_msg=name)
    # flown in the wind at the planned airspeed, on the plan's first point
    va = np.linalg.norm(STATE.get(x0, "v") - np.asarray(wind_from_speed_direction(10.0, 180.0)))
    assert va == pytest.approx(plan.airspeed_m_s, abs=1e-6)
    np.testing.assert_allclose(STATE.get(x0, "p"), plan.reference_at(np.array([0.0]))["x"][0][STATE.slice("p")],
                               atol=1e-9)


def test_the_default_start_is_each_strategys_own_reference(plan):
    rows = _starts(plan, "reference")
    np.testing.assert_array_equal(rows["time"].x, rows["wind-triangle"].x)
    assert np.abs(rows["wind-aware"].x - rows["time"].x).max() > 0.1  # the still-air attitude in the wind


def test_an_unknown_start_is_refused():
    with pytest.raises(ConfigError, match="start must be one of reference, trim-on-plan"):
        Scenario(duration_s=1.0, start="trim")
