"""Air data from kinematics (fwctl.model.airdata): the model's symbolic form and the NumPy
form used on flights and logs give the same V_a, α and β."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwctl.aircraft import load_aircraft
from fwctl.model.airdata import V_A_MIN, air_data_from_kinematics
from fwctl.model.dynamics import Model
from fwctl.model.layout import make_state
from fwctl.model.rotation import euler_to_R, quat_to_R


def test_air_data_from_kinematics_known_cases():
    theta = math.radians(5.0)  # pitched up 5 deg, flying level north in still air
    q = np.array([[math.cos(theta / 2), 0.0, math.sin(theta / 2), 0.0]])
    va, alpha, beta = air_data_from_kinematics(np.array([[20.0, 0.0, 0.0]]), np.zeros((1, 3)), quat_to_R(q))
    assert va[0] == pytest.approx(20.0)
    assert alpha[0] == pytest.approx(theta)
    assert beta[0] == pytest.approx(0.0, abs=1e-12)
    # heading north while the air mass moves east: the air-relative velocity points west of
    # the nose, v_r = -5 m/s, so beta = asin(-5 / |v_a|) < 0
    va, alpha, beta = air_data_from_kinematics(np.array([[20.0, 0.0, 0.0]]), np.array([[0.0, 5.0, 0.0]]),
                                               np.eye(3)[None])
    assert va[0] == pytest.approx(math.hypot(20.0, 5.0))
    assert beta[0] == pytest.approx(math.asin(-5.0 / math.hypot(20.0, 5.0)))
    # no air-relative motion: β is undefined
    va, alpha, beta = air_data_from_kinematics(np.array([[3.0, 1.0, 0.0]]), np.array([[3.0, 1.0, 0.0]]),
                                               np.eye(3)[None])
    assert va[0] == 0.0 and np.isnan(beta[0])


def test_model_air_data_of_a_known_state():
    m = Model(load_aircraft("aerosonde"))
    alpha, beta, V = 0.1, -0.05, 20.0
    vb = V * np.array([math.cos(alpha) * math.cos(beta), math.sin(beta), math.sin(alpha) * math.cos(beta)])
    R = euler_to_R(0.2, 0.1, -0.7)
    wind = np.array([2.0, 1.0, 0.0])
    x = make_state([0, 0, -50], R @ vb + wind, R, [0, 0, 0])
    assert m.air_data(x, wind) == pytest.approx((V, alpha, beta), abs=1e-12)
    # the model's airspeed is clipped from below (documented guard)
    x0 = make_state([0, 0, 0], wind, R, [0, 0, 0])
    assert m.air_data(x0, wind)[0] == V_A_MIN


def test_symbolic_and_numpy_forms_agree():
    rng = np.random.default_rng(8)
    m = Model(load_aircraft("aerosonde"))
    e = rng.uniform(-1.0, 1.0, (50, 3))
    R = euler_to_R(*e.T)
    v = rng.normal(size=(50, 3)) * 15.0 + [20.0, 0.0, 0.0]
    w = rng.normal(size=(50, 3)) * 4.0
    va, alpha, beta = air_data_from_kinematics(v, w, R)
    assert np.all(va > V_A_MIN)
    model = np.array([m.air_data(make_state(np.zeros(3), v[k], R[k], np.zeros(3)), w[k]) for k in range(50)])
    np.testing.assert_allclose(model, np.column_stack([va, alpha, beta]), atol=1e-12)
