"""Mesh refinement: Richardson doubling and error equidistribution (the 10 000 s LQR transfer)."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

import dtqp
from dtqp.refinement import refine

A = np.array([[0.0, 1.0], [0.0, 0.0]])
B = np.array([[0.0], [1.0]])
Q, R = np.eye(2), np.array([[1.0]])
X0, XF = np.array([1.0, 0.0]), np.array([2.0, 0.0])
T = 10_000.0


def _transfer():
    """Double integrator from x0 to xf over 10 000 s, cost ∫ xᵀx + u²: boundary layers of ~1 s at both ends."""
    return dtqp.LQProblem(0, T, A=A, B=B, lagrange=[("x", "x", Q), ("u", "u", R)],
                          bounds=[("x0", X0, X0), ("xf", XF, XF)])


def _reference():
    """Leaving x0 costs x0ᵀ P x0 (forward ARE), arriving at xf costs xfᵀ P̄ xf (ARE of the reversed system);
    the coupling through the 10 000 s middle is ~e^{-7000}."""
    P = scipy.linalg.solve_continuous_are(A, B, Q, R)
    P_rev = scipy.linalg.solve_continuous_are(-A, -B, Q, R)
    return X0 @ P @ X0 + XF @ P_rev @ XF


def test_reference_of_the_transfer():
    sol = dtqp.solve(_transfer().replace(tf=60.0), nt=2001, defects="HS")
    assert sol.objective == pytest.approx(_reference(), rel=1e-8)


def test_equidistribution_reaches_the_tolerance_with_few_points():
    ref = _reference()
    result = refine(_transfer(), 1e-4, defects="HS", nt=21)
    assert result.converged and result.solution.certificate.certified
    assert abs(result.solution.objective - ref) / ref < 1e-4
    assert result.n_points < 2000
    h = np.diff(result.solution.t)
    assert h.max() / h.min() > 100  # points in the boundary layers, few in the middle
    uniform = dtqp.solve(_transfer(), nt=result.n_points, defects="HS")
    assert abs(uniform.objective - ref) / ref > 1e-2  # the same number of equidistant points is far off
    assert "converged: True" in result.summary()


def test_richardson_doubling_on_a_smooth_case(peer_case_dir):
    problem = dtqp.load_problem(peer_case_dir / "lqr-scalar.json")
    ref = problem.metadata["reference"]["objective"]
    result = refine(problem, 1e-7, defects="TR", nt=11, strategy="double")
    assert result.converged
    assert [s.t.size for s in result.history] == [10 * 2 ** k + 1 for k in range(len(result.history))]
    assert abs(result.solution.objective - ref) / ref < 1e-7


@pytest.mark.slow
def test_uniform_doubling_needs_far_more_points():
    result = refine(_transfer(), 1e-4, defects="HS", nt=21, strategy="double")
    assert result.converged and result.n_points > 10_000


def test_refine_errors():
    with pytest.raises(dtqp.ValidationError, match="defects must be a one-step method for refine"):
        refine(_transfer(), defects="PS")
    with pytest.raises(dtqp.ValidationError, match=r"strategy must be one of \['equidistribute', 'double'\]"):
        refine(_transfer(), strategy="adaptive")
    with pytest.raises(dtqp.ValidationError, match="tol must be positive; got 0"):
        refine(_transfer(), 0)
