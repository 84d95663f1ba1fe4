"""Bernstein basis: values, derivatives, difference matrices, Gram matrices, de Casteljau."""

from math import comb

import numpy as np
import pytest

from fwctl.plan.bernstein import BernsteinBasis


@pytest.mark.parametrize("degree", [1, 3, 7, 9])
def test_partition_of_unity_and_nonnegativity(degree):
    b = BernsteinBasis(degree)
    tau = np.linspace(0.0, 1.0, 101)
    vals = b.evaluate(tau)
    assert vals.shape == (101, degree + 1)
    np.testing.assert_allclose(vals.sum(axis=1), 1.0, atol=1e-14)
    assert np.all(vals >= 0.0)
    # derivatives of a partition of unity sum to zero
    for k in range(1, degree + 1):
        np.testing.assert_allclose(b.evaluate(tau, k).sum(axis=1), 0.0, atol=1e-9 * comb(2 * degree, degree))


def test_scalar_tau_and_endpoint_interpolation():
    b = BernsteinBasis(5)
    assert b.evaluate(0.3).shape == (6,)
    np.testing.assert_array_equal(b.evaluate(0.0), np.eye(6)[0])
    np.testing.assert_array_equal(b.evaluate(1.0), np.eye(6)[-1])


@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_derivatives_match_finite_differences(order):
    b = BernsteinBasis(7)
    rng = np.random.default_rng(3)
    ctrl = rng.normal(size=(8, 3))
    tau = np.linspace(0.05, 0.95, 19)
    h = 1e-4
    lower = (b.evaluate(tau + h, order - 1) - b.evaluate(tau - h, order - 1)) / (2 * h)
    exact = b.evaluate(tau, order) @ ctrl
    np.testing.assert_allclose(exact, lower @ ctrl, rtol=0, atol=1e-6 * np.abs(exact).max())


def test_derivative_control_points_are_scaled_differences():
    b = BernsteinBasis(4)
    c = np.array([0.0, 1.0, 3.0, 2.0, 5.0])
    np.testing.assert_allclose(b.derivative_control_points(c, 1), 4 * np.diff(c))
    np.testing.assert_allclose(b.derivative_control_points(c, 2), 12 * np.diff(c, 2))
    # derivative polynomial evaluated in the lower basis equals the basis-derivative evaluation
    tau = np.linspace(0, 1, 7)
    np.testing.assert_allclose(BernsteinBasis(2).evaluate(tau) @ b.derivative_control_points(c, 2),
                               b.evaluate(tau, 2) @ c, atol=1e-12)


def test_monomial_reproduction():
    # t^2 in degree 3 has control points i(i-1)/(3*2)
    b = BernsteinBasis(3)
    c = np.array([i * (i - 1) / 6 for i in range(4)])
    tau = np.linspace(0, 1, 11)
    np.testing.assert_allclose(b.evaluate(tau) @ c, tau**2, atol=1e-15)


@pytest.mark.parametrize("degree,order", [(3, 0), (7, 0), (7, 3), (7, 4), (9, 2)])
def test_gram_matrix_matches_quadrature(degree, order):
    b = BernsteinBasis(degree)
    x, w = np.polynomial.legendre.leggauss(degree + 2)
    tau, w = 0.5 * (x + 1), 0.5 * w
    vals = b.evaluate(tau, order)
    numeric = vals.T @ (w[:, None] * vals)
    g = b.gram(order)
    np.testing.assert_allclose(g, numeric, rtol=1e-11, atol=1e-9 * np.abs(numeric).max())
    np.testing.assert_array_equal(g, g.T)


def test_gram_closed_form_entries():
    g = BernsteinBasis(2).gram(0)
    # C(2,i)C(2,j)/(5 C(4,i+j)): (0,0) = 1/5, (0,1) = 2/20, (1,1) = 4/30
    np.testing.assert_allclose([g[0, 0], g[0, 1], g[1, 1]], [0.2, 0.1, 4 / 30])


def test_de_casteljau_agrees_with_direct_evaluation():
    b = BernsteinBasis(7)
    rng = np.random.default_rng(0)
    ctrl = rng.normal(size=(8, 3))
    tau = np.linspace(0, 1, 23)
    np.testing.assert_allclose(b.de_casteljau(ctrl, tau), b.evaluate(tau) @ ctrl, atol=1e-13)
    assert b.de_casteljau(ctrl, 0.5).shape == (3,)


def test_endpoint_rows_and_errors():
    b = BernsteinBasis(7)
    r0, r1 = b.endpoint_rows(1)
    np.testing.assert_allclose(r0[:2], [-7, 7])
    np.testing.assert_allclose(r1[-2:], [-7, 7])
    with pytest.raises(ValueError):
        BernsteinBasis(-1)
    with pytest.raises(ValueError):
        b.derivative_matrix(8)
    np.testing.assert_array_equal(b.evaluate([0.2, 0.4], 8), 0.0)
