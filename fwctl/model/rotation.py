"""Rotations and quaternions: the one home of fwctl's attitude arithmetic.

Conventions (docs/conventions.md): R is the body(FRD)-to-NED rotation, a body vector b has NED
components R b; quaternions are unit, w-first (w, x, y, z) as PX4 stores them, and q ⊗ r is the
Hamilton product (q then r in body axes: R(q ⊗ r) = R(q) R(r)). Euler angles are ZYX (yaw ψ,
pitch θ, roll φ, rad): R = Rz(ψ) Ry(θ) Rx(φ). A rotation vector φ (rad) is the axis times the
angle, R = exp(S(φ)).

NumPy functions take leading batch axes (``...``) unless they say otherwise; :func:`skew`,
:func:`rx`, :func:`ry` and :func:`rz` also build CasADi expressions from CasADi arguments, and
:func:`body_to_wind_expr` is CasADi only (the model's symbolic trim and inversion use it).
"""

from __future__ import annotations

import math
import sys

import numpy as np

# CasADi is imported only where a symbolic expression is built: reading a log or scoring a flight
# uses the NumPy half of this module, and a value can only be symbolic once casadi is loaded.


def _is_symbolic(a) -> bool:
    ca = sys.modules.get("casadi")
    return ca is not None and isinstance(a, (ca.SX, ca.MX, ca.DM))


def skew(w):
    """S(w) with S(w) a = w × a: (..., 3, 3) from (..., 3), or a 3x3 CasADi matrix."""
    if _is_symbolic(w):
        import casadi as ca

        return ca.vertcat(ca.horzcat(0, -w[2], w[1]), ca.horzcat(w[2], 0, -w[0]), ca.horzcat(-w[1], w[0], 0))
    w = np.asarray(w, dtype=float)
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    o = np.zeros_like(x)
    return np.stack([o, -z, y, z, o, -x, -y, x, o], axis=-1).reshape(w.shape[:-1] + (3, 3))


def _elementary(a, rows):
    """(..., 3, 3) NumPy matrices from 9 entries that are functions of cos a, sin a."""
    c, s = np.cos(a), np.sin(a)
    o, i = np.zeros_like(c), np.ones_like(c)
    return np.stack(rows(c, s, o, i), axis=-1).reshape(np.shape(c) + (3, 3))


def rx(a):
    """Rotation by ``a`` (rad) about x: vectors of the rotated frame to the original frame."""
    if _is_symbolic(a):
        import casadi as ca

        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, ca.cos(a), -ca.sin(a)),
                          ca.horzcat(0, ca.sin(a), ca.cos(a)))
    return _elementary(a, lambda c, s, o, i: (i, o, o, o, c, -s, o, s, c))


def ry(a):
    """Rotation by ``a`` (rad) about y (see :func:`rx`)."""
    if _is_symbolic(a):
        import casadi as ca

        return ca.vertcat(ca.horzcat(ca.cos(a), 0, ca.sin(a)), ca.horzcat(0, 1, 0),
                          ca.horzcat(-ca.sin(a), 0, ca.cos(a)))
    return _elementary(a, lambda c, s, o, i: (c, o, s, o, i, o, -s, o, c))


def rz(a):
    """Rotation by ``a`` (rad) about z (see :func:`rx`)."""
    if _is_symbolic(a):
        import casadi as ca

        return ca.vertcat(ca.horzcat(ca.cos(a), -ca.sin(a), 0), ca.horzcat(ca.sin(a), ca.cos(a), 0),
                          ca.horzcat(0, 0, 1))
    return _elementary(a, lambda c, s, o, i: (c, -s, o, s, c, o, o, o, i))


def body_to_wind_expr(alpha, beta):
    """C_wb (CasADi 3x3): body(FRD) components to wind-frame components for angle of attack α
    and sideslip β (rad); the wind frame's x axis is along the air-relative velocity."""
    import casadi as ca

    ca_, sa, cb, sb = ca.cos(alpha), ca.sin(alpha), ca.cos(beta), ca.sin(beta)
    return ca.vertcat(ca.horzcat(ca_ * cb, sb, sa * cb),
                      ca.horzcat(-ca_ * sb, cb, -sa * sb),
                      ca.horzcat(-sa, 0, ca_))


# --- Euler angles -------------------------------------------------------------------------------

def euler_to_R(roll, pitch, yaw) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), (..., 3, 3) from angles in rad."""
    if np.ndim(roll) == 0 and np.ndim(pitch) == 0 and np.ndim(yaw) == 0 and not _is_symbolic(roll):
        # one rotation (a simulator's every step): the same product in scalar arithmetic
        cr, sr = math.cos(roll), math.sin(roll)
        cp, sp = math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                         [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                         [-sp, cp * sr, cp * cr]])
    return rz(yaw) @ ry(pitch) @ rx(roll)


def R_to_roll(R: np.ndarray) -> np.ndarray:
    """The roll (bank) angle (rad) of R (..., 3, 3), the first of :func:`R_to_euler`'s angles."""
    return np.arctan2(R[..., 2, 1], R[..., 2, 2])


def R_to_euler(R: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) in rad from R (..., 3, 3); pitch in [−π/2, π/2]."""
    R = np.asarray(R)
    if R.shape == (3, 3):
        return np.array([math.atan2(R[2, 1], R[2, 2]), -math.asin(min(1.0, max(-1.0, R[2, 0]))),
                         math.atan2(R[1, 0], R[0, 0])])
    roll = R_to_roll(R)
    pitch = -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def euler_to_quat(roll, pitch, yaw) -> np.ndarray:
    """Unit quaternions (..., 4), w-first, of ZYX Euler angles (rad)."""
    roll, pitch, yaw = (np.asarray(a, dtype=float) for a in (roll, pitch, yaw))
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ], axis=-1)


# --- quaternions --------------------------------------------------------------------------------

def R_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w ≥ 0, from R (..., 3, 3) (Shepperd's method, vectorised).

    For a rotation, K = 4 q qᵀ is linear in R; its row with the largest diagonal entry is
    4 q_k q with |q_k| ≥ 1/2, the best-conditioned branch, and normalising it gives ±q."""
    R = np.asarray(R, dtype=float)
    if R.shape == (3, 3):  # one rotation (every simulation step): the same in scalar arithmetic
        return _quat_one(*R.ravel().tolist())
    shape = R.shape[:-2]
    m = R.reshape(-1, 9).T
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = m
    d21, d02, d10 = r21 - r12, r02 - r20, r10 - r01
    s01, s02, s12 = r01 + r10, r02 + r20, r12 + r21
    K = np.stack([1.0 + r00 + r11 + r22, d21, d02, d10,
                  d21, 1.0 + r00 - r11 - r22, s01, s02,
                  d02, s01, 1.0 - r00 + r11 - r22, s12,
                  d10, s02, s12, 1.0 - r00 - r11 + r22], axis=1).reshape(-1, 4, 4)
    n = K.shape[0]
    k = np.argmax(K.reshape(-1, 16)[:, ::5], axis=1)
    q = K[np.arange(n), k]
    q *= np.where(q[:, :1] < 0, -1.0, 1.0) / np.sqrt(np.einsum("ij,ij->i", q, q))[:, None]
    return q.reshape(shape + (4,))


def _quat_one(r00, r01, r02, r10, r11, r12, r20, r21, r22) -> np.ndarray:
    d21, d02, d10 = r21 - r12, r02 - r20, r10 - r01
    s01, s02, s12 = r01 + r10, r02 + r20, r12 + r21
    K = ((1.0 + r00 + r11 + r22, d21, d02, d10), (d21, 1.0 + r00 - r11 - r22, s01, s02),
         (d02, s01, 1.0 - r00 + r11 - r22, s12), (d10, s02, s12, 1.0 - r00 - r11 + r22))
    row = K[max(range(4), key=lambda i: K[i][i])]
    n = math.sqrt(sum(c * c for c in row))
    n = -n if row[0] < 0 else n
    return np.array([c / n for c in row])


def quat_to_R(q: np.ndarray, *, assume_unit: bool = False) -> np.ndarray:
    """R (..., 3, 3) from quaternion(s) (w, x, y, z), normalised first (a zero or non-finite
    quaternion gives a NaN matrix) unless ``assume_unit`` says they are unit already (e.g. the
    output of :func:`quat_interp`), which skips the normalisation."""
    q = np.asarray(q, dtype=float)
    if not assume_unit:
        with np.errstate(invalid="ignore", divide="ignore"):
            q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], axis=-1)
    return R.reshape(q.shape[:-1] + (3, 3))


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of w-first quaternions (..., 4)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_angle(q_wxyz: np.ndarray, q_ref_wxyz: np.ndarray) -> np.ndarray:
    """Geodesic rotation angle (rad) between w-first quaternions (..., 4): the angle of
    q_ref⁻¹ ⊗ q, in [0, π], computed as 2·atan2(|vec|, |w|) (accurate for small angles)."""
    q = np.asarray(q_wxyz, float)
    r = np.asarray(q_ref_wxyz, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
        r = r / np.linalg.norm(r, axis=-1, keepdims=True)
    w0, v0 = r[..., 0], -r[..., 1:]  # conjugate of the reference
    w1, v1 = q[..., 0], q[..., 1:]
    w = w0 * w1 - np.einsum("...j,...j->...", v0, v1)
    v = w0[..., None] * v1 + w1[..., None] * v0 + np.cross(v0, v1)
    return 2.0 * np.arctan2(np.linalg.norm(v, axis=-1), np.abs(w))


def quat_interp(t_src: np.ndarray, q_wxyz: np.ndarray, t_dst: np.ndarray) -> np.ndarray:
    """Normalised linear interpolation (nlerp) of w-first quaternions (k, 4) sampled at
    ``t_src`` (s) onto ``t_dst`` (s), (m, 4).

    Samples that are not finite or have a norm ≤ 0.5 are dropped; the rest are sign-aligned
    (q and −q are the same rotation) so that each interval follows the short arc. NaN outside
    [first, last] kept sample time."""
    t_src = np.asarray(t_src, dtype=float)
    q = np.asarray(q_wxyz, dtype=float).reshape(len(t_src), 4)
    t_dst = np.asarray(t_dst, dtype=float).reshape(-1)
    finite = np.isfinite(t_src) & np.all(np.isfinite(q), axis=1)
    good = finite & (np.linalg.norm(np.where(finite[:, None], q, 0.0), axis=1) > 0.5)
    ts, q = t_src[good], q[good]
    out = np.full((t_dst.size, 4), np.nan)
    if ts.size == 0:
        return out
    if ts.size > 1:
        dots = np.einsum("ij,ij->i", q[1:], q[:-1])
        q[1:] *= np.cumprod(np.where(dots < 0, -1.0, 1.0))[:, None]
        out = np.column_stack([np.interp(t_dst, ts, q[:, j]) for j in range(4)])
        out[(t_dst < ts[0]) | (t_dst > ts[-1])] = np.nan
    else:
        out[t_dst == ts[0]] = q[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        return out / np.linalg.norm(out, axis=1, keepdims=True)


# --- rotation vectors ---------------------------------------------------------------------------

def rotvec_to_quat(phi) -> np.ndarray:
    """Unit w-first quaternion (4,) of the rotation by angle |φ| (rad) about φ/|φ| (one φ (3,))."""
    x, y, z = phi
    ang = math.sqrt(x * x + y * y + z * z)
    if ang < 1e-12:
        return np.array([1.0, 0.5 * x, 0.5 * y, 0.5 * z]) / math.sqrt(1.0 + 0.25 * ang * ang)
    s = math.sin(0.5 * ang) / ang
    return np.array([math.cos(0.5 * ang), s * x, s * y, s * z])


def quat_times_rotvec(qw: float, qx: float, qy: float, qz: float, x: float, y: float, z: float):
    """q ⊗ exp(φ/2) on Python floats for one q (w-first) and one φ = (x, y, z) rad, as a tuple
    (w, x, y, z), not renormalised: :func:`quat_multiply` of q and :func:`rotvec_to_quat` of φ
    in scalar arithmetic, for the sensor model's per-sample path."""
    ang = math.sqrt(x * x + y * y + z * z)
    if ang < 1e-12:
        rw, s = 1.0, 0.5
    else:
        rw, s = math.cos(0.5 * ang), math.sin(0.5 * ang) / ang
    rx_, ry_, rz_ = s * x, s * y, s * z
    return (qw * rw - qx * rx_ - qy * ry_ - qz * rz_,
            qw * rx_ + qx * rw + qy * rz_ - qz * ry_,
            qw * ry_ - qx * rz_ + qy * rw + qz * rx_,
            qw * rz_ + qx * ry_ - qy * rx_ + qz * rw)


def rotvec_to_R(phi) -> np.ndarray:
    """R = exp(S(φ)) (3, 3) by Rodrigues' formula for one rotation vector φ (3,) in rad."""
    x, y, z = phi
    ang = math.sqrt(x * x + y * y + z * z)
    if ang < 1e-8:
        a, b = 1.0 - ang * ang / 6.0, 0.5 - ang * ang / 24.0
    else:
        a, b = math.sin(ang) / ang, (1.0 - math.cos(ang)) / (ang * ang)
    S = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + a * S + b * (S @ S)


def R_to_rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3), rad, of rotations R (..., 3, 3) (angle in [0, π])."""
    R = np.asarray(R, dtype=float)
    tr = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1) / 2, -1.0, 1.0)
    ang = np.arccos(tr)
    v = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    s = np.where(ang > 1e-9, ang / (2 * np.sin(np.maximum(ang, 1e-9))), 0.5)
    return v * s[..., None]


def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Geodesic angle (rad) between rotations Ra and Rb (..., 3, 3)."""
    M = np.swapaxes(Ra, -1, -2) @ Rb
    c = (np.trace(M, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(c, -1.0, 1.0))
