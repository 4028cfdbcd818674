"""The output-form objective ∫ (C x + D u + e)ᵀ W (C x + D u + e) dt with constant and time-varying weights."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import trapezoid

import dtqp

A = [[0.0, 1.0], [-4.0, -0.2]]
B = [[0.0], [1.0]]
C = np.array([[1.0, 0.0], [0.3, 1.0]])
D = np.array([[0.0], [0.5]])
W0 = np.array([[2.0, 0.3], [0.3, 1.0]])


def _e(t):
    return np.stack([np.sin(3 * t), np.cos(2 * t)], axis=1)[:, :, None]


def _window(edge):
    """0 before ``edge``, 1/2 at it, 1 after: the window a composite rule integrates exactly when ``edge`` is a node."""
    return lambda t: np.heaviside(t - edge, 0.5)


def _problem(W, Cy=C):
    lagrange = dtqp.output_objective(Cy, D, _e, W, n_states=2, n_controls=1)
    return dtqp.LQProblem(0.0, 2.0, A=A, B=B, d=lambda t: 0.2 * np.sin(t)[:, None, None] * np.array([[0.0], [1.0]]),
                          lagrange=lagrange + [("u", "u", [[0.05]])], bounds=[("x0", [0.1, 0.0], [0.1, 0.0])])


def test_time_varying_terms_equal_the_pointwise_products(rng):
    def W(t):
        s = 1.0 + 0.5 * np.sin(t)
        return s[:, None, None] * W0 + np.cos(t)[:, None, None] * np.eye(2)

    t = np.sort(rng.uniform(0.0, 2.0, 7))
    terms = dtqp.output_objective(C, D, _e, W, n_states=2, n_controls=1)
    e, Wt = _e(t), W(t)
    expected = [C.T @ Wt @ C, D.T @ Wt @ D, 2 * C.T @ Wt @ D, 2 * np.swapaxes(e, 1, 2) @ Wt @ C,
                np.swapaxes(e, 1, 2) @ Wt @ e, 2 * np.swapaxes(e, 1, 2) @ Wt @ D]
    for term, ref in zip(terms, expected):
        np.testing.assert_allclose(term.matrix(t), ref, rtol=1e-14, atol=1e-14)
    # a constant W given as a time function is the constant weight
    const = dtqp.output_objective(C, D, _e, lambda t: np.broadcast_to(W0, (t.size, 2, 2)), n_states=2, n_controls=1)
    for a, b in zip(const, dtqp.output_objective(C, D, _e, W0, n_states=2, n_controls=1)):
        np.testing.assert_allclose(a.matrix(t), b.matrix(t), rtol=1e-14)


def test_windowed_objective_is_the_trapezoid_over_the_window():
    """A window with its edge on a node: the CTR objective is exactly the composite trapezoid of the integrand
    over ``[edge, tf]`` (plus the control penalty over the whole horizon)."""
    nt, edge = 41, 0.5                      # h = 0.05: the edge is node 10
    sol = dtqp.solve(_problem(lambda t: _window(edge)(t)[:, None, None] * W0), nt=nt,
                     defects="TR", quadrature="CTR")
    assert sol.success
    r = sol.X @ C.T + sol.U @ D.T + _e(sol.t)[:, :, 0]
    integrand = np.einsum("ni,ij,nj->n", r, W0, r)
    inside = sol.t >= edge - 1e-12
    expected = trapezoid(integrand[inside], sol.t[inside]) + 0.05 * trapezoid(sol.U[:, 0] ** 2, sol.t)
    assert sol.objective == pytest.approx(expected, rel=1e-9)
    # and the window changes the optimum: the full-horizon objective is larger and its controls differ
    full = dtqp.solve(_problem(W0), nt=nt, defects="TR", quadrature="CTR")
    assert full.objective > sol.objective * 1.01
    assert not np.allclose(full.U, sol.U)


def test_gradient_through_a_time_varying_weight_matches_finite_differences():
    window = _window(0.5)

    def W(t):
        return window(t)[:, None, None] * W0

    def problem(c):
        return _problem(W, C + c * dC)

    dC = np.zeros((2, 2))
    dC[0, 0] = 1.0
    der = dtqp.ProblemDerivative(lagrange=dtqp.output_objective_derivative(C, D, _e, W, dC=dC, n_states=2,
                                                                           n_controls=1))
    tr = dtqp.transcribe(problem(0.0), nt=41)
    grad = dtqp.objective_gradient(tr, dtqp.solve(tr), [der])[0]
    h = 1e-6
    fd = (dtqp.solve(problem(h), nt=41).objective - dtqp.solve(problem(-h), nt=41).objective) / (2 * h)
    assert grad == pytest.approx(fd, rel=1e-6)


def test_time_varying_weight_must_be_symmetric():
    def W(t):
        out = np.broadcast_to(W0, (t.size, 2, 2)).copy()
        out[t > 1.0, 0, 1] += 1.0
        return out

    terms = dtqp.output_objective(C, None, None, W, n_states=2)
    with pytest.raises(dtqp.ValidationError, match=r"W must be symmetric at every time it is evaluated; got an "
                                                    r"asymmetric matrix at t=1.5"):
        terms[0].matrix(np.array([0.5, 1.5]))
    with pytest.raises(dtqp.ValidationError, match=r"W must return shape \(2, 2, 2\)"):
        dtqp.output_objective(C, None, None, lambda t: np.ones((t.size, 3, 3)), n_states=2)[0].matrix(
            np.array([0.0, 1.0]))
