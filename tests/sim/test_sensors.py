"""Sensor and state-estimate models of fwctl.sim.sensors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwctl.errors import ConfigError
from fwctl.io.topics import SENSORS_FIELDS
from fwctl.model.rotation import quat_multiply, quat_to_R, rotvec_to_quat
from fwctl.sim.sensors import SensorModel, StateEstimate


def _quat_conj(q):
    return np.array([q[0], -q[1], -q[2], -q[3]])


Q_TRUE = rotvec_to_quat([0.3, -0.2, 1.1])  # some attitude away from identity

TRUTH = {
    "q_wxyz": Q_TRUE,
    "omega_body": np.array([0.1, -0.05, 0.2]),
    "specific_force_body": np.array([0.5, -0.1, -9.6]),
    "p_ned": np.array([100.0, -50.0, -120.0]),
    "v_ned": np.array([18.0, 5.0, -1.0]),
    "airspeed": 20.0,
    "wind_est_ned": np.array([2.0, -3.0, 0.0]),
    "rho": 1.2,
    "inputs": np.array([0.6, -0.02, 0.01, 0.0]),
}

SIGMAS = {"gyro_noise": 0.01, "accel_noise": 0.2, "airspeed_noise": 0.5, "attitude_noise": 0.02,
          "position_noise": 1.5, "velocity_noise": 0.4}


def _collect(model: SensorModel, n: int, truth=TRUTH) -> dict[str, np.ndarray]:
    rows = [model.measure(truth) for _ in range(n)]
    return {k: np.array([r[k] for r in rows]) for k in SENSORS_FIELDS}


@pytest.fixture(scope="module")
def samples():
    model = SensorModel(seed=21, gyro_bias=0.0, gyro_bias_walk=0.0, accel_bias=0.0,
                        accel_bias_walk=0.0, **SIGMAS)
    return _collect(model, 20000)


def test_fields_and_pass_through():
    out = SensorModel(seed=1).measure(TRUTH)
    assert tuple(out) == SENSORS_FIELDS
    assert all(isinstance(v, float) for v in out.values())
    assert (out["wind_n_m_s"], out["wind_e_m_s"], out["wind_d_m_s"]) == (2.0, -3.0, 0.0)
    assert out["rho_kg_m3"] == 1.2
    assert (out["delta_t"], out["delta_e_rad"], out["delta_a_rad"], out["delta_r_rad"]) == (0.6, -0.02, 0.01, 0.0)


@pytest.mark.parametrize("fields, truth_key, sigma_key", [
    (("gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s"), "omega_body", "gyro_noise"),
    (("accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2"), "specific_force_body", "accel_noise"),
    (("north_m", "east_m", "down_m"), "p_ned", "position_noise"),
    (("vn_m_s", "ve_m_s", "vd_m_s"), "v_ned", "velocity_noise"),
    (("airspeed_m_s",), "airspeed", "airspeed_noise"),
])
def test_noise_statistics_match_configured_sigmas(samples, fields, truth_key, sigma_key):
    truth = np.atleast_1d(TRUTH[truth_key])
    for field, t in zip(fields, truth):
        err = samples[field] - t
        assert err.std() == pytest.approx(SIGMAS[sigma_key], rel=0.03)
        assert abs(err.mean()) < 4.0 * SIGMAS[sigma_key] / math.sqrt(err.size)


def test_attitude_noise_is_small_unit_rotation(samples):
    q = np.column_stack([samples[k] for k in ("qw", "qx", "qy", "qz")])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-14)
    # error rotation in body axes: q_true^-1 ⊗ q_meas ≈ [1, δθ/2]
    conj = _quat_conj(Q_TRUE)
    err = np.array([quat_multiply(conj, qi) for qi in q[:5000]])
    err *= np.sign(err[:, :1])
    dtheta = 2.0 * err[:, 1:]
    assert dtheta.std(axis=0) == pytest.approx([0.02] * 3, rel=0.05)
    assert np.all(np.abs(dtheta.mean(axis=0)) < 4 * 0.02 / math.sqrt(5000))


def test_quaternion_normalised_even_from_slightly_denormalised_truth():
    truth = dict(TRUTH, q_wxyz=Q_TRUE * 1.001)
    out = SensorModel(seed=2, attitude_noise=0.0).measure(truth)
    q = np.array([out[k] for k in ("qw", "qx", "qy", "qz")])
    np.testing.assert_allclose(q, Q_TRUE, atol=1e-12)


def test_biases_constant_drawn_or_given():
    model = SensorModel(seed=5, gyro_noise=0.0, gyro_bias_walk=0.0, accel_noise=0.0,
                        accel_bias_walk=0.0, accel_bias_value=[0.1, -0.2, 0.3])
    b = model.gyro_bias
    assert np.all(b != 0.0) and np.all(np.abs(b) < 5 * 8.7e-3)
    for _ in range(3):
        out = model.measure(TRUTH)
        np.testing.assert_allclose([out["gyro_x_rad_s"], out["gyro_y_rad_s"], out["gyro_z_rad_s"]],
                                   TRUTH["omega_body"] + b, atol=1e-15)
        np.testing.assert_allclose([out["accel_x_m_s2"], out["accel_y_m_s2"], out["accel_z_m_s2"]],
                                   TRUTH["specific_force_body"] + [0.1, -0.2, 0.3], atol=1e-15)


def test_bias_random_walk_variance_grows_linearly():
    rate, walk, n = 100.0, 0.01, 400  # bias std after n samples: walk * sqrt(n / rate)
    finals = []
    for seed in range(300):
        m = SensorModel(seed=seed, gyro_bias=0.0, gyro_bias_walk=walk, accel_bias=0.0,
                        accel_bias_walk=0.0, sample_rate_hz=rate)
        for _ in range(n):
            m.measure(TRUTH)
        finals.append(m.gyro_bias)
    finals = np.array(finals)
    assert finals.std() == pytest.approx(walk * math.sqrt(n / rate), rel=0.1)


def test_airspeed_reading_never_negative():
    out = _collect(SensorModel(seed=3, airspeed_noise=1.0), 500, dict(TRUTH, airspeed=0.2))
    assert out["airspeed_m_s"].min() == 0.0


def test_reproducible_and_seed_dependent():
    a = _collect(SensorModel(seed=8), 50)
    b = _collect(SensorModel(seed=8), 50)
    c = _collect(SensorModel(seed=9), 50)
    for k in SENSORS_FIELDS:
        np.testing.assert_array_equal(a[k], b[k])
    assert not np.array_equal(a["gyro_x_rad_s"], c["gyro_x_rad_s"])


def test_sensor_errors():
    with pytest.raises(ConfigError):
        SensorModel(gyro_noise=-1.0)
    with pytest.raises(ConfigError):
        SensorModel(sample_rate_hz=0.0)
    truth = dict(TRUTH)
    del truth["rho"]
    with pytest.raises(KeyError, match="rho"):
        SensorModel().measure(truth)


# --- state estimate ------------------------------------------------------------------------------

def test_state_estimate_truth_is_exact_copy():
    est = StateEstimate("truth")
    p, v, q, w = TRUTH["p_ned"], TRUTH["v_ned"], TRUTH["q_wxyz"], TRUTH["omega_body"]
    out = est.estimate(p, v, q, w)
    for a, b in zip(out, (p, v, q, w)):
        np.testing.assert_array_equal(a, b)
        assert a is not b


def test_state_estimate_noisy_statistics_and_attitude_forms():
    est = StateEstimate("noisy", seed=4, position_noise=2.0, velocity_noise=0.5,
                        attitude_noise=0.01, rate_noise=0.02)
    R_true = quat_to_R(Q_TRUE)
    p0, v0, w0 = TRUTH["p_ned"], TRUTH["v_ned"], TRUTH["omega_body"]
    dp, dv, dw, dth = [], [], [], []
    for _ in range(5000):
        p, v, R, w = est.estimate(p0, v0, R_true, w0)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        dp.append(p - p0)
        dv.append(v - v0)
        dw.append(w - w0)
        E = R_true.T @ R  # body-axis error rotation
        dth.append([E[2, 1], E[0, 2], E[1, 0]])
    assert np.std(dp, axis=0) == pytest.approx([2.0] * 3, rel=0.05)
    assert np.std(dv, axis=0) == pytest.approx([0.5] * 3, rel=0.05)
    assert np.std(dw, axis=0) == pytest.approx([0.02] * 3, rel=0.05)
    assert np.std(dth, axis=0) == pytest.approx([0.01] * 3, rel=0.05)
    _, _, q, _ = est.estimate(p0, v0, Q_TRUE, w0)
    assert q.shape == (4,) and np.linalg.norm(q) == pytest.approx(1.0, abs=1e-14)
    with pytest.raises(ConfigError):
        est.estimate(p0, v0, np.eye(2), w0)
    with pytest.raises(ConfigError):
        StateEstimate("kalman")
