"""Rotation helpers (NumPy). R is body(FRD)-to-NED; quaternions are w-first (PX4).

Euler angles are ZYX (yaw ψ, pitch θ, roll φ): R = Rz(ψ) Ry(θ) Rx(φ).
"""

from __future__ import annotations

import math

import numpy as np


def skew(w) -> np.ndarray:
    """S(w) with S(w) a = w × a."""
    x, y, z = w
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def euler_to_R(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return Rz @ Ry @ Rx


def R_to_euler(R: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) in rad from R (..., 3, 3)."""
    R = np.asarray(R)
    if R.shape == (3, 3):
        return np.array([math.atan2(R[2, 1], R[2, 2]), -math.asin(min(1.0, max(-1.0, R[2, 0]))),
                         math.atan2(R[1, 0], R[0, 0])])
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    pitch = -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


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


def quat_to_R(q: np.ndarray) -> np.ndarray:
    """R (..., 3, 3) from quaternion(s) (w, x, y, z) (normalised first)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], axis=-1)
    return R.reshape(q.shape[:-1] + (3, 3))


def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Geodesic angle (rad) between rotations Ra and Rb (..., 3, 3)."""
    M = np.swapaxes(Ra, -1, -2) @ Rb
    c = (np.trace(M, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(c, -1.0, 1.0))


def expm_so3(w) -> np.ndarray:
    """exp(S(w)) by Rodrigues' formula."""
    w = np.asarray(w, dtype=float)
    th = np.linalg.norm(w)
    S = skew(w)
    if th < 1e-12:
        return np.eye(3) + S
    return np.eye(3) + np.sin(th) / th * S + (1 - np.cos(th)) / th**2 * (S @ S)
