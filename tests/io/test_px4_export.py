import math

import numpy as np
import pytest

from fwctl.io.logs import read_log
from fwctl.io.px4_export import export_px4_ulog


@pytest.fixture(scope="module")
def flight(synthetic_flight):
    flown = synthetic_flight("aerosonde", 20.0, seed=3)
    return flown.aircraft, flown.flight, flown.path


def test_ulog_round_trip(flight, tmp_path):
    ac, f, p = flight
    out = tmp_path / "f.ulg"
    export_px4_ulog(p, ac, out)
    log = read_log(out)
    assert log.vehicle_type == "fixed_wing"
    assert log.fixed_wing_segments and log.fixed_wing_segments[0][1] > 19.0
    att = log.series["attitude"]
    assert len(att) == len(f.t_s)
    np.testing.assert_allclose(att.values[:, 0], f.sensors["qw"], atol=1e-6)
    np.testing.assert_allclose(log.series["airspeed"].values[:, 0], f.sensors["airspeed_m_s"], rtol=1e-6)
    np.testing.assert_allclose(log.series["wind"].values[:, 0], f.sensors["wind_n_m_s"], atol=1e-6)
    ctl = log.series["actuator_controls"].values
    u = np.column_stack([f.sensors[k] for k in ("delta_t", "delta_e_rad", "delta_a_rad", "delta_r_rad")])
    np.testing.assert_allclose(ctl, ac.actuator_map.px4.to_controls(u, ac.actuators), atol=1e-6)
    da_max = math.radians(ac.actuators.aileron_max_deg)
    np.testing.assert_allclose(ctl[:, 0], f.sensors["delta_a_rad"] / da_max, atol=1e-6)  # aileron_sign +1
    np.testing.assert_allclose(log.series["rates"].t_s - log.series["rates"].t_s[0], f.t_s - f.t_s[0], atol=2e-6)
