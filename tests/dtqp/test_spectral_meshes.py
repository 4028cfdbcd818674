"""LGL / CGL meshes and the Gauss–Lobatto and Clenshaw–Curtis quadratures on them."""
from __future__ import annotations

import numpy as np
import pytest

import dtqp
from dtqp.mesh import cgl_nodes, lgl_nodes, lgl_weights, make_mesh
from dtqp.quadrature import clenshaw_curtis_weights, quadrature


@pytest.mark.parametrize("n", [2, 3, 4, 7, 12, 25, 40])
def test_lgl_nodes_are_the_roots_of_the_legendre_derivative(n):
    roots = np.sort(np.polynomial.legendre.Legendre.basis(n - 1).deriv().roots().real)
    tau = lgl_nodes(n)
    np.testing.assert_allclose(tau[1:-1], roots, atol=1e-13)
    assert tau[0] == -1.0 and tau[-1] == 1.0
    np.testing.assert_array_equal(tau, -tau[::-1])


@pytest.mark.parametrize("n", [2, 3, 4, 7, 12, 25, 40])
def test_cgl_nodes_are_the_chebyshev_extrema(n):
    np.testing.assert_allclose(cgl_nodes(n), np.polynomial.chebyshev.chebpts2(n), atol=1e-15)
    if n > 2:
        roots = np.sort(np.polynomial.chebyshev.Chebyshev.basis(n - 1).deriv().roots().real)
        np.testing.assert_allclose(cgl_nodes(n)[1:-1], roots, atol=1e-12)


@pytest.mark.parametrize("n", [1001, 4001])
def test_nodes_stable_for_large_n(n):
    for tau in (lgl_nodes(n), cgl_nodes(n)):
        assert np.all(np.diff(tau) > 0) and np.all(np.isfinite(tau))
    assert lgl_weights(n).sum() == pytest.approx(2.0, abs=1e-12)
    assert clenshaw_curtis_weights(n).sum() == pytest.approx(2.0, abs=1e-12)
    assert np.all(lgl_weights(n) > 0) and np.all(clenshaw_curtis_weights(n) > 0)


def _exact_monomial_integral(k, a, b):
    return (b ** (k + 1) - a ** (k + 1)) / (k + 1)


@pytest.mark.parametrize("name, mesh, degree", [("G", "LGL", lambda n: 2 * n - 3),
                                                ("CC", "CGL", lambda n: n - 1)])
@pytest.mark.parametrize("n", [2, 3, 4, 5, 8, 13, 20])
def test_weights_exact_for_polynomials_of_their_degree(name, mesh, degree, n):
    a, b = 0.5, 2.0
    t = make_mesh(mesh, a, b, n)
    w, w_mid = quadrature(name).weights(t)
    assert w_mid is None
    c, r = 0.5 * (a + b), 0.5 * (b - a)
    s = (t - c) / r  # monomials of the centred, scaled variable keep the test well-conditioned
    for k in range(degree(n) + 1):
        exact = r * _exact_monomial_integral(k, -1.0, 1.0)
        assert w @ s ** k == pytest.approx(exact, rel=1e-12, abs=1e-14), k
    # and not for the Legendre polynomial of the next (even) degree, whose integral is 0: the degree is sharp
    k = degree(n) + 1 + (name == "CC" and n % 2 == 1)
    assert abs(w @ np.polynomial.legendre.Legendre.basis(k)(s)) > 1e-5 * r


def test_clenshaw_curtis_weights_match_the_direct_cosine_sum():
    for n in (3, 6, 11, 30):
        N = n - 1
        theta = np.pi * np.arange(n) / N
        k = np.arange(0, N // 2 + 1)
        b = np.where((k == 0) | (2 * k == N), 1.0, 2.0)
        c = np.where((np.arange(n) == 0) | (np.arange(n) == N), 1.0, 2.0)
        direct = c / N * (1 - np.sum(b[1:, None] / (4 * k[1:, None] ** 2 - 1)
                                     * np.cos(2 * k[1:, None] * theta[None, :]), axis=0))
        np.testing.assert_allclose(clenshaw_curtis_weights(n), direct, atol=1e-15)


def test_global_quadrature_rejects_a_different_mesh():
    with pytest.raises(dtqp.ValidationError, match="must be used on the LGL mesh"):
        quadrature("G").weights(np.linspace(0, 1, 7))
    with pytest.raises(dtqp.ValidationError, match="must be used on the CGL mesh"):
        quadrature("CC").weights(make_mesh("LGL", 0, 1, 7))
