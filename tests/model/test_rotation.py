"""The one home of rotations and quaternions: fwctl.model.rotation."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from fwctl.model.rotation import (
    R_to_euler,
    R_to_quat,
    R_to_rotvec,
    body_to_wind_expr,
    euler_to_quat,
    euler_to_R,
    quat_angle,
    quat_interp,
    quat_multiply,
    quat_times_rotvec,
    quat_to_R,
    rotation_angle,
    rotvec_to_quat,
    rotvec_to_R,
    rx,
    ry,
    rz,
    skew,
)


def _random_quats(n: int, seed: int = 3) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q * np.where(q[:, :1] < 0, -1.0, 1.0)


def test_quaternion_round_trip_including_half_turns():
    """R → q (w ≥ 0, unit) → R for random rotations and the branch-switching half turns."""
    q = _random_quats(2000)
    np.testing.assert_allclose(R_to_quat(quat_to_R(q)), q, atol=1e-14)
    np.testing.assert_allclose([R_to_quat(R) for R in quat_to_R(q[:200])], q[:200], atol=1e-14)  # one at a time
    Rs = quat_to_R(q[:200])
    np.testing.assert_allclose([R_to_euler(R) for R in Rs], R_to_euler(Rs), atol=1e-14)
    np.testing.assert_allclose([euler_to_R(*e) for e in R_to_euler(Rs)], Rs, atol=1e-13)
    np.testing.assert_allclose(euler_to_R(*R_to_euler(Rs).T), Rs, atol=1e-13)  # batched
    for angle in (math.pi, math.pi - 1e-9, 1e-12):
        for axis in np.eye(3):
            c, s = math.cos(angle / 2), math.sin(angle / 2)
            qa = np.concatenate([[c], s * axis])
            np.testing.assert_allclose(quat_to_R(R_to_quat(quat_to_R(qa))), quat_to_R(qa), atol=1e-14)
    assert R_to_quat(np.eye(3)).shape == (4,) and R_to_quat(np.zeros((2, 5, 3, 3)) + np.eye(3)).shape == (2, 5, 4)


def test_body_to_ned_convention_and_euler_order():
    # yaw 90°: the body x axis (nose) points east
    np.testing.assert_allclose(euler_to_R(0.0, 0.0, math.pi / 2) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    # pitch up 10°: the nose points up, i.e. negative down
    nose = euler_to_R(0.0, math.radians(10.0), 0.0) @ [1.0, 0.0, 0.0]
    assert nose[2] == pytest.approx(-math.sin(math.radians(10.0)))
    # roll right 30°: the right wing (body y) points down
    wing = euler_to_R(math.radians(30.0), 0.0, 0.0) @ [0.0, 1.0, 0.0]
    assert wing[2] == pytest.approx(math.sin(math.radians(30.0)))
    roll, pitch, yaw = 0.3, -0.2, 2.5
    np.testing.assert_allclose(euler_to_R(roll, pitch, yaw), rz(yaw) @ ry(pitch) @ rx(roll), atol=0)
    np.testing.assert_allclose(R_to_euler(euler_to_R(roll, pitch, yaw)), [roll, pitch, yaw], atol=1e-14)


def test_euler_to_quaternion_known_angles_and_agreement_with_R():
    q = euler_to_quat(np.array([0.0, 0.0, 0.3]), np.array([0.0, 0.2, 0.0]), np.array([math.pi / 2, 0.0, 0.0]))
    h = math.sqrt(0.5)
    np.testing.assert_allclose(q[0], [h, 0, 0, h], atol=1e-12)  # yaw 90° (nose east)
    np.testing.assert_allclose(q[1], [math.cos(0.1), 0, math.sin(0.1), 0], atol=1e-12)
    np.testing.assert_allclose(q[2], [math.cos(0.15), math.sin(0.15), 0, 0], atol=1e-12)
    e = np.random.default_rng(5).uniform(-1.4, 1.4, (500, 3))
    np.testing.assert_allclose(quat_to_R(euler_to_quat(*e.T)), euler_to_R(*e.T), atol=1e-14)


def test_elementary_rotations_numeric_and_symbolic_agree():
    a = ca.SX.sym("a")
    for f in (rx, ry, rz):
        sym = ca.Function("r", [a], [f(a)])
        for v in (0.0, 0.7, -2.9):
            np.testing.assert_allclose(np.asarray(sym(v)), f(v), atol=1e-15)
        Rb = f(np.array([0.1, 0.2]))
        assert Rb.shape == (2, 3, 3)
        np.testing.assert_allclose(Rb @ np.swapaxes(Rb, -1, -2), np.broadcast_to(np.eye(3), (2, 3, 3)), atol=1e-15)
    np.testing.assert_allclose(rx(0.5) @ [0.0, 1.0, 0.0], [0.0, math.cos(0.5), math.sin(0.5)], atol=1e-15)


def test_skew_is_the_cross_product_numeric_symbolic_and_batched():
    rng = np.random.default_rng(1)
    w, a = rng.normal(size=(2, 3))
    np.testing.assert_allclose(skew(w) @ a, np.cross(w, a), atol=1e-15)
    ws = ca.SX.sym("w", 3)
    np.testing.assert_allclose(np.asarray(ca.Function("s", [ws], [skew(ws)])(w)), skew(w), atol=0)
    W = rng.normal(size=(4, 3))
    np.testing.assert_allclose(skew(W), np.array([skew(x) for x in W]), atol=0)


def test_body_to_wind_takes_the_air_velocity_to_the_wind_x_axis():
    al, be = ca.SX.sym("al"), ca.SX.sym("be")
    C = ca.Function("C", [al, be], [body_to_wind_expr(al, be)])
    alpha, beta, V = 0.12, -0.07, 21.0
    vb = V * np.array([math.cos(alpha) * math.cos(beta), math.sin(beta), math.sin(alpha) * math.cos(beta)])
    Cwb = np.asarray(C(alpha, beta))
    np.testing.assert_allclose(Cwb @ vb, [V, 0.0, 0.0], atol=1e-13)
    np.testing.assert_allclose(Cwb @ Cwb.T, np.eye(3), atol=1e-15)


def test_rotation_vectors_quaternions_and_products_agree():
    phi = np.array([0.4, -0.7, 0.2])
    np.testing.assert_allclose(rotvec_to_R(phi), quat_to_R(rotvec_to_quat(phi)), atol=1e-14)
    np.testing.assert_allclose(rotvec_to_R(phi) @ phi, phi, atol=1e-14)  # axis is fixed
    np.testing.assert_allclose(R_to_rotvec(rotvec_to_R(phi)), phi, atol=1e-14)
    np.testing.assert_allclose(rotvec_to_quat([0.0, 0.0, 0.0]), [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(rotvec_to_R([1e-10, 0.0, 0.0]), rx(1e-10), atol=1e-18)
    rng = np.random.default_rng(4)
    phis = rng.normal(size=(50, 3))
    np.testing.assert_allclose(R_to_rotvec(np.array([rotvec_to_R(p) for p in phis * 0.5])), phis * 0.5, atol=1e-12)
    # R(a ⊗ b) = R(a) R(b), batched
    a, b = _random_quats(100, 1), _random_quats(100, 2)
    np.testing.assert_allclose(quat_to_R(quat_multiply(a, b)), quat_to_R(a) @ quat_to_R(b), atol=1e-14)
    # the scalar per-sample path is the same product
    for q, p in zip(a[:20], phis[:20] * 0.01):
        np.testing.assert_array_equal(np.array(quat_times_rotvec(*q.tolist(), *p.tolist())),
                                      quat_multiply(q, rotvec_to_quat(p)))


def test_angles_between_rotations():
    q = _random_quats(200)
    d = np.array([rotvec_to_quat(p) for p in np.random.default_rng(7).normal(size=(200, 3)) * 0.3])
    q2 = quat_multiply(q, d)
    expected = np.linalg.norm(R_to_rotvec(quat_to_R(d)), axis=1)
    np.testing.assert_allclose(quat_angle(q2, -q), expected, atol=1e-12)  # sign of q irrelevant
    np.testing.assert_allclose(rotation_angle(quat_to_R(q), quat_to_R(q2)), expected, atol=1e-7)
    tiny = quat_angle(np.array([[math.cos(5e-9), math.sin(5e-9), 0, 0]]), np.array([[1.0, 0, 0, 0]]))
    assert tiny[0] == pytest.approx(1e-8, rel=1e-6)


def test_quat_interp_follows_the_short_arc_and_is_nan_outside():
    t = np.array([0.0, 1.0, 2.0])
    qz = np.array([[math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)] for a in (0.0, 0.4, 0.8)])
    qz[1] *= -1  # the same rotation, opposite sign
    out = quat_interp(t, qz, np.array([-0.1, 0.5, 1.5, 2.0, 2.1]))
    assert np.all(np.isnan(out[[0, 4]]))
    yaw = R_to_euler(quat_to_R(out[1:4]))[:, 2]
    np.testing.assert_allclose(yaw, [0.2, 0.6, 0.8], atol=2e-3)  # nlerp: within 2 mrad of slerp here
    np.testing.assert_allclose(np.linalg.norm(out[1:4], axis=1), 1.0, atol=1e-15)


def test_quat_interp_drops_invalid_samples():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    q = np.array([[1.0, 0, 0, 0], [np.nan, 0, 0, 0], [0.0, 0, 0, 0], [1.0, 0, 0, 0]])
    np.testing.assert_allclose(quat_interp(t, q, np.array([1.5, 3.0])), [[1.0, 0, 0, 0]] * 2)
    one = quat_interp(t[:1], q[:1], np.array([0.0, 0.5]))
    np.testing.assert_allclose(one[0], [1.0, 0, 0, 0])
    assert np.all(np.isnan(one[1]))
    assert np.all(np.isnan(quat_interp(t[1:3], q[1:3], np.array([1.5]))))


def test_unit_quaternions_may_skip_the_normalisation():
    q = _random_quats(100)
    np.testing.assert_allclose(quat_to_R(q, assume_unit=True), quat_to_R(q), atol=1e-15)
    assert not np.allclose(quat_to_R(2.0 * q, assume_unit=True), quat_to_R(q))


def test_degenerate_quaternion_gives_nan_matrix_without_warning():
    with np.errstate(all="raise"):
        assert np.all(np.isnan(quat_to_R(np.zeros(4))))
