"""The band-ordered factorization of trust-constr's augmented systems (dtqp.nlp.projections): the same projections
as scipy's ``AugmentedSystem``, a band plus a dense border for a transcription, the replacement confined to the
solve, and the same optimum through solve_nlp."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.optimize._trustregion_constr import projections as scipy_projections

import dtqp
from dtqp.nlp import solve_nlp
from dtqp.nlp.projections import (NORMAL_MIN_ROWS, band_factorization, band_ordering, banded_projections,
                                  normal_solver)
from tests.dtqp.test_nlp import bounded_plant_problem


def transcription_like(rng, nt=30, nx=4, nu=2, n_p=2):
    """A random Jacobian with the stage structure of a TR transcription: defect row block k touches the states and
    controls of nodes k and k+1 (stage-major columns) and every static parameter (the last n_p columns)."""
    stage = nx + nu
    rows, cols, vals = [], [], []
    for k in range(nt - 1):
        for i in range(nx):
            r = k * nx + i
            for c in list(range(k * stage, (k + 2) * stage)) + list(range(nt * stage, nt * stage + n_p)):
                rows.append(r)
                cols.append(c)
                vals.append(rng.standard_normal())
    return sp.csr_matrix((vals, (rows, cols)), shape=((nt - 1) * nx, nt * stage + n_p))


def test_projections_equal_scipys(rng):
    A = transcription_like(rng)
    m, n = A.shape
    ours = banded_projections(A, m, n, 1e-12, 3, 1e-15)
    ref = scipy_projections.augmented_system_projections(A, m, n, 1e-12, 3, 1e-15)
    x, y = rng.standard_normal(n), rng.standard_normal(m)
    for mine, theirs, arg in zip(ours, ref, (x, x, y)):
        np.testing.assert_allclose(mine(arg), theirs(arg), rtol=1e-9, atol=1e-11)
    z = ours[0](x)
    assert np.linalg.norm(A @ z) <= 1e-10 * np.linalg.norm(x)       # the null-space projection


def test_normal_equations_path_equals_scipys_projections(rng):
    """At NORMAL_MIN_ROWS rows and above the projections come from the banded normal equations (the parameter
    columns split off by Sherman–Morrison–Woodbury), equal to scipy's augmented-system ones."""
    A = transcription_like(rng, nt=NORMAL_MIN_ROWS // 4 + 2)
    m, n = A.shape
    assert m >= NORMAL_MIN_ROWS
    solve = normal_solver(A)
    assert solve is not None
    v = rng.standard_normal(m)
    np.testing.assert_allclose(A @ (A.T @ solve(v)), v, rtol=0, atol=1e-10 * np.abs(v).max())
    ours = banded_projections(A, m, n, 1e-12, 3, 1e-15)
    ref = scipy_projections.augmented_system_projections(A, m, n, 1e-12, 3, 1e-15)
    x, y = rng.standard_normal(n), rng.standard_normal(m)
    for mine, theirs, arg in zip(ours, ref, (x, x, y)):
        np.testing.assert_allclose(mine(arg), theirs(arg), rtol=1e-9, atol=1e-11)


def test_normal_equations_path_declines_an_ill_conditioned_jacobian(rng):
    """Rows that are nearly dependent square into A Aᵀ with a condition number near 1/eps: the probe solve misses
    NORMAL_RESIDUAL and the band-ordered LU of the augmented system is used instead."""
    A = transcription_like(rng, nt=NORMAL_MIN_ROWS // 4 + 2).tolil()
    A[1] = A[0] + 1e-9 * A[1]
    A = A.tocsr()
    assert normal_solver(A) is None
    m, n = A.shape
    x = rng.standard_normal(n)
    z = banded_projections(A, m, n, 1e-12, 3, 1e-15)[0](x)
    # scipy's orthogonality test, |A z| / (|A|_F |z|), at its tolerance up to the refinement it could reach
    assert np.linalg.norm(A @ z) <= 1e-11 * sp.linalg.norm(A) * np.linalg.norm(z)


def test_band_ordering_puts_the_dense_columns_last(rng):
    A = transcription_like(rng, n_p=2)
    m, n = A.shape
    K = sp.bmat([[sp.eye(n), A.T], [A, None]], format="csc")
    perm = band_ordering(K)
    assert np.array_equal(np.sort(perm), np.arange(K.shape[0]))
    assert set(perm[-2:]) == {n - 2, n - 1}                            # the parameter columns
    P = K[perm][:, perm].tocoo()
    inner = (P.row < K.shape[0] - 2) & (P.col < K.shape[0] - 2)
    assert np.max(np.abs(P.row - P.col)[inner]) < 4 * (4 + 2) * 2     # a band a few stages wide


def test_replacement_is_confined_to_the_block():
    original = scipy_projections.augmented_system_projections
    with band_factorization() as active:
        assert active and scipy_projections.augmented_system_projections is banded_projections
        with band_factorization():
            pass
        assert scipy_projections.augmented_system_projections is banded_projections
    assert scipy_projections.augmented_system_projections is original


def test_same_optimum_as_scipys_factorization():
    """A bounded control and a plant parameter in the dynamics: the banded and scipy's own factorization take the
    same iterates to the same point (an explicit factorization_method skips the replacement)."""
    problem = bounded_plant_problem()
    banded = solve_nlp(problem, nt=41)
    plain = solve_nlp(problem, nt=41, options={"native": {"factorization_method": "AugmentedSystem"}})
    assert scipy_projections.augmented_system_projections.__module__.startswith("scipy")
    assert banded.status is plain.status and banded.status.is_optimal, banded.message
    # the same iterates up to rounding, which the second phase (a small barrier parameter from a point off the
    # central path) can turn into an iteration or two; the objective is flat in P near the optimum (P fixed 1e-5
    # away from it changes the optimal objective by less than 1e-8 relative), so P agrees to 1e-5 where the
    # objectives agree to 1e-8
    assert abs(banded.iterations - plain.iterations) <= 2
    assert abs(banded.objective - plain.objective) <= 1e-8 * abs(plain.objective)
    np.testing.assert_allclose(banded.P, plain.P, rtol=1e-5)
