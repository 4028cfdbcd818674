"""Structural sparsity of NLP stage derivatives (dtqp.nlp.structure): detection, the boolean chain rule of the
defect and Hessian patterns (the sparse transcription equals the dense one entry for entry), the check against
the model at the initial guess, and the same optimum with and without it."""
from __future__ import annotations

import numpy as np
import pytest

from dtqp.errors import ValidationError
from dtqp.nlp import NLPTranscription, StageSparsity, detect_sparsity, solve_nlp
from tests.dtqp.test_nlp import pendulum_problem
from tests.dtqp.test_nlp_hessian import pendulum_hess, pendulum_L_hess

SETTINGS = [("TR", "CTR"), ("TR", "CQHS"), ("HS", "CQHS")]
# columns x0, x1, u0, p0
PENDULUM_JACOBIAN = np.array([[0, 1, 0, 0],
                              [1, 1, 1, 1]], dtype=bool)
PENDULUM_HESSIAN = np.array([[1, 0, 1, 1],
                             [0, 1, 0, 1],
                             [1, 0, 1, 0],
                             [1, 1, 0, 0]], dtype=bool)


def _sparse_pendulum(**changes):
    problem = pendulum_problem(hess=pendulum_hess, L_hess=pendulum_L_hess, **changes)
    return problem.replace(sparsity=detect_sparsity(problem))


def test_detected_pattern_is_the_structural_one():
    sparsity = _sparse_pendulum().sparsity
    assert np.array_equal(sparsity.jacobian, PENDULUM_JACOBIAN)
    assert np.array_equal(sparsity.hessian, PENDULUM_HESSIAN)
    # without model Hessian blocks the Hessian pattern is not known: dense
    assert detect_sparsity(pendulum_problem()).hessian is None


@pytest.mark.parametrize("defects, quadrature", SETTINGS)
def test_sparse_transcription_equals_the_dense_one(rng, defects, quadrature):
    sparse, dense = _sparse_pendulum(), pendulum_problem(hess=pendulum_hess, L_hess=pendulum_L_hess)
    trs, trd = NLPTranscription(sparse, 9, defects, quadrature), NLPTranscription(dense, 9, defects, quadrature)
    z, nu = rng.normal(size=trs.n), rng.normal(size=trs.n_defects)
    Js, Jd = trs.defects_jacobian(z), trd.defects_jacobian(z)
    assert Js.nnz < Jd.nnz
    assert np.array_equal(Js.toarray(), Jd.toarray())
    Hs, Hd = trs.lagrangian_hessian(z, 0.7, nu), trd.lagrangian_hessian(z, 0.7, nu)
    # node blocks only with CTR; the midpoint samples of CQHS couple a whole interval (here: every entry)
    assert Hs.nnz < Hd.nnz if quadrature == "CTR" else Hs.nnz <= Hd.nnz
    assert np.max(np.abs(Hs.toarray() - Hd.toarray())) <= 1e-14 * np.max(np.abs(Hd.toarray()))
    assert np.array_equal(trs.defects_vjp(z, nu), trd.defects_vjp(z, nu))


@pytest.mark.parametrize("method", ["trust-constr", "ipopt"])
def test_same_optimum_with_and_without_sparsity(method):
    if method == "ipopt":
        pytest.importorskip("cyipopt")
    dense = solve_nlp(pendulum_problem(hess=pendulum_hess, L_hess=pendulum_L_hess), nt=21, defects="HS",
                      method=method)
    sparse = solve_nlp(_sparse_pendulum(), nt=21, defects="HS", method=method)
    assert dense.status.value == sparse.status.value == "optimal"
    assert sparse.objective == pytest.approx(dense.objective, rel=1e-9)
    assert np.allclose(sparse.P, dense.P, rtol=1e-7)


@pytest.mark.parametrize("which, match", [("jacobian", "sparsity.jacobian misses"),
                                          ("hessian", "sparsity.hessian misses")])
def test_a_pattern_that_misses_model_nonzeros_is_rejected(which, match):
    J, H = PENDULUM_JACOBIAN.copy(), PENDULUM_HESSIAN.copy()
    if which == "jacobian":
        J[1, 2] = False                  # ∂f₁/∂u = cos θ
    else:
        H[0, 2] = H[2, 0] = False        # ∂²/∂θ∂u
    problem = pendulum_problem(hess=pendulum_hess, L_hess=pendulum_L_hess, sparsity=StageSparsity(J, H))
    with pytest.raises(ValidationError, match=match):
        solve_nlp(problem, nt=9)


@pytest.mark.parametrize("jacobian, hessian, match", [
    (np.ones((2, 3), dtype=bool), None, r"sparsity.jacobian must have shape .* = \(2, 4\); got \(2, 3\)"),
    (np.ones(4, dtype=bool), None, "2-D boolean array"),
    (np.ones((2, 4), dtype=bool), np.ones((3, 3), dtype=bool), r"shape \(m, m\) = \(4, 4\)"),
    (np.ones((2, 4)), None, "boolean array"),
])
def test_pattern_shape_errors(jacobian, hessian, match):
    with pytest.raises(ValidationError, match=match):
        pendulum_problem(sparsity=StageSparsity(jacobian, hessian))


def test_detection_needs_a_jacobian():
    with pytest.raises(ValidationError, match="detect_sparsity needs problem.jac"):
        detect_sparsity(pendulum_problem(jac=None))
    with pytest.raises(ValidationError, match="sparsity must be a dtqp.nlp.StageSparsity"):
        pendulum_problem(sparsity=np.ones((2, 4), dtype=bool))
