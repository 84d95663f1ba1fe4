"""Bernstein polynomial basis on the unit parameter interval τ ∈ [0, 1].

A degree-m polynomial segment is ``p(τ) = Σ_i c_i b_{i,m}(τ)`` with
``b_{i,m}(τ) = C(m, i) τ^i (1 − τ)^(m − i)``. Its k-th derivative is again a Bernstein
polynomial, of degree m − k, whose control points are scaled forward differences of the
``c_i`` (:meth:`BernsteinBasis.derivative_matrix`). Because a Bernstein polynomial lies in the
convex hull of its control points, bounds on the curve or on any derivative are linear
constraints on the control points.

The parameter τ is dimensionless; a caller that maps a segment of parametric duration T onto
τ = (σ − σ₀)/T multiplies the k-th τ-derivative by T^(−k).
"""

from __future__ import annotations

from functools import lru_cache
from math import comb

import numpy as np


@lru_cache(maxsize=64)
def _difference_matrix(degree: int, order: int) -> np.ndarray:
    """Matrix D (degree−order+1, degree+1): control points of the order-th τ-derivative."""
    d = np.eye(degree + 1)
    for r in range(order):
        m = degree - r
        d = m * (d[1:] - d[:-1])
    d.setflags(write=False)
    return d


@lru_cache(maxsize=64)
def _gram0(degree: int) -> np.ndarray:
    """∫₀¹ b_{i,m} b_{j,m} dτ = C(m,i) C(m,j) / ((2m+1) C(2m, i+j))."""
    m = degree
    g = np.empty((m + 1, m + 1))
    for i in range(m + 1):
        for j in range(m + 1):
            g[i, j] = comb(m, i) * comb(m, j) / ((2 * m + 1) * comb(2 * m, i + j))
    g.setflags(write=False)
    return g


class BernsteinBasis:
    """Bernstein basis of a fixed degree on τ ∈ [0, 1] (dimensionless parameter).

    Control-point arrays have the coefficient index first: shape ``(degree + 1, ...)``; any
    trailing axes (e.g. 3 for a NED position) are carried along.
    """

    def __init__(self, degree: int):
        if int(degree) != degree or degree < 0:
            raise ValueError(f"Bernstein degree must be a non-negative integer, got {degree!r}")
        self.degree = int(degree)
        self._binom = np.array([comb(self.degree, i) for i in range(self.degree + 1)], float)

    @property
    def size(self) -> int:
        """Number of basis functions (degree + 1)."""
        return self.degree + 1

    def __repr__(self) -> str:
        return f"BernsteinBasis(degree={self.degree})"

    # --- evaluation ---------------------------------------------------------------------------
    @staticmethod
    def _values(degree: int, tau: np.ndarray) -> np.ndarray:
        """Basis values b_{i,degree}(τ), shape (len(τ), degree+1), by direct evaluation."""
        i = np.arange(degree + 1)
        binom = np.array([comb(degree, k) for k in i], float)
        t = tau[:, None]
        return binom * t**i * (1.0 - t) ** (degree - i)

    def evaluate(self, tau, order: int = 0) -> np.ndarray:
        """Order-th τ-derivative of every basis function at τ.

        ``tau`` is a scalar or 1-D array; returns shape ``(len(tau), degree + 1)`` (or
        ``(degree + 1,)`` for a scalar). Orders above the degree give zeros.
        """
        tau_arr = np.asarray(tau, dtype=float)
        flat = np.atleast_1d(tau_arr).ravel()
        if order < 0:
            raise ValueError(f"derivative order must be >= 0, got {order}")
        if order > self.degree:
            out = np.zeros((flat.size, self.size))
        else:
            low = self._values(self.degree - order, flat)
            out = low @ self.derivative_matrix(order)
        return out[0] if tau_arr.ndim == 0 else out

    def derivative_matrix(self, order: int) -> np.ndarray:
        """D_k of shape (degree−k+1, degree+1): ``D_k @ c`` are the control points of the
        k-th τ-derivative (degree m−k), i.e. m!/(m−k)! times the k-th forward differences."""
        if order < 0 or order > self.degree:
            raise ValueError(f"derivative order must be in [0, {self.degree}], got {order}")
        return _difference_matrix(self.degree, order)

    def derivative_control_points(self, ctrl, order: int) -> np.ndarray:
        """Control points of the order-th τ-derivative of the polynomial with points ``ctrl``."""
        c = np.asarray(ctrl, dtype=float)
        return np.tensordot(self.derivative_matrix(order), c, axes=(1, 0))

    def gram(self, order: int = 0) -> np.ndarray:
        """G_k with ``cᵀ G_k c = ∫₀¹ (dᵏp/dτᵏ)² dτ``, shape (degree+1, degree+1).

        Built from the closed form of the degree-(m−k) Gram matrix and D_k: G_k = D_kᵀ G⁰ D_k.
        """
        d = self.derivative_matrix(order)
        g = d.T @ _gram0(self.degree - order) @ d
        return 0.5 * (g + g.T)

    def de_casteljau(self, ctrl, tau) -> np.ndarray:
        """Evaluate the polynomial with control points ``ctrl`` (shape (degree+1, ...)) at τ by
        de Casteljau's algorithm (numerically the most stable); returns shape (len(τ), ...)."""
        c = np.asarray(ctrl, dtype=float)
        tau_arr = np.asarray(tau, dtype=float)
        t = np.atleast_1d(tau_arr).ravel()
        shape = (t.size,) + (1,) * (c.ndim - 1)
        tt = t.reshape(shape)
        pts = [np.broadcast_to(c[i], (t.size,) + c.shape[1:]).copy() for i in range(self.size)]
        for r in range(1, self.size):
            for i in range(self.size - r):
                pts[i] = (1.0 - tt) * pts[i] + tt * pts[i + 1]
        out = pts[0]
        return out[0] if tau_arr.ndim == 0 else out

    def endpoint_rows(self, order: int) -> tuple[np.ndarray, np.ndarray]:
        """Rows r0, r1 (length degree+1) with ``r0 @ c = dᵏp/dτᵏ(0)``, ``r1 @ c = dᵏp/dτᵏ(1)``."""
        d = self.derivative_matrix(order)
        return d[0].copy(), d[-1].copy()
