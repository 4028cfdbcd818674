"""The compiled CSC kernels equal their NumPy twins bit for bit, and Ruiz equilibration does what it claims."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import dtqp
from dtqp import kernels
from dtqp.reference_problems import lqr_problem
from dtqp.scaling import scale_qp

numba = pytest.importorskip("numba", reason="the compiled kernels need numba (the 'fast' extra)")


def _matrix(rng: np.random.Generator, shape: tuple[int, int], density: float) -> sp.csc_matrix:
    M = sp.random(*shape, density=density, format="csc", random_state=rng)
    M.data = rng.normal(size=M.nnz) * 10.0 ** rng.integers(-8, 8, M.nnz)
    return M


@pytest.mark.parametrize("shape, density", [((40, 30), 0.1), ((7, 200), 0.02), ((300, 5), 0.3), ((9, 9), 0.0)])
def test_compiled_maxima_and_scaling_equal_numpy(shape, density):
    rng = np.random.default_rng(sum(shape))
    M = _matrix(rng, shape, density)
    r = np.exp2(rng.integers(-20, 20, shape[0]).astype(float))
    c = 10.0 ** rng.uniform(-5, 5, shape[1])
    args = (np.abs(M.data), M.indices, M.indptr, shape[0], r, c)
    for rows in (True, False):
        col_n, row_n = kernels.csc_maxima(*args, rows=rows, compiled=False)
        col_c, row_c = kernels.csc_maxima(*args, rows=rows, compiled=True)
        assert np.array_equal(col_n, col_c)
        assert (row_n is None and row_c is None) or np.array_equal(row_n, row_c)
    dense = np.abs(r[:, None] * M.toarray() * c[None, :])
    col, row = kernels.csc_maxima(*args, compiled=True)
    assert np.allclose(col, dense.max(axis=0, initial=0.0), rtol=1e-15, atol=0)
    assert np.allclose(row, dense.max(axis=1, initial=0.0), rtol=1e-15, atol=0)
    values_n, scale_n = kernels.csc_scaled(M.data, M.indices, M.indptr, r, c, compiled=False)
    values_c, scale_c = kernels.csc_scaled(M.data, M.indices, M.indptr, r, c, compiled=True)
    assert np.array_equal(values_n, values_c) and np.array_equal(scale_n, scale_c)


def test_ruiz_equilibration_is_the_same_compiled_or_not_and_balances_the_kkt_matrix(monkeypatch):
    # a mass-spring pair in physical units: 1e6 N/m over 500 kg, a 1e4 N actuator
    A = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0], [-4e3, 2e3, -1.0, 0.5], [2e3, -2e3, 0.5, -0.5]])
    B = np.array([[0.0], [0.0], [2e-3], [0.0]])
    problem = lqr_problem(A, B, np.diag([1e6, 1e6, 1.0, 1.0]), np.array([[1e-8]]), np.eye(4), [1e-3, 0, 0, 0], 1.0)
    tr = dtqp.transcribe(problem, nt=300, defects="HS")
    qp = tr.qp
    n = qp.n
    scale = np.exp2(np.arange(n) % 7 - 3.0)  # a user scale that is far from balanced
    monkeypatch.setattr(kernels, "MIN_ENTRIES", 0)
    monkeypatch.setattr(kernels, "COMPILE_AFTER", 0.0)
    compiled = scale_qp(qp, scale, np.zeros(n))
    monkeypatch.setattr(kernels, "MIN_ENTRIES", 10**18)
    plain = scale_qp(qp, scale, np.zeros(n))
    for name in ("d", "e_eq", "e_ineq"):
        assert np.array_equal(getattr(compiled, name), getattr(plain, name))
    assert compiled.sigma == plain.sigma
    for name in ("H", "Aeq"):
        assert np.array_equal(getattr(compiled.qp, name).data, getattr(plain.qp, name).data)
    # converged Ruiz: every nonzero column and row of [H Aeqᵀ; Aeq 0] (before σ) has its largest entry in [1/2, 2]
    H = compiled.qp.H / compiled.sigma
    K = sp.bmat([[H, compiled.qp.Aeq.T], [compiled.qp.Aeq, None]]).tocsc()
    col = abs(K).max(axis=0).toarray().ravel()
    assert np.all((col[col > 0] >= 0.5) & (col[col > 0] <= 2.0)), (col[col > 0].min(), col.max())


def test_the_compiled_kernels_take_over_after_the_numpy_twins_spent_their_budget(monkeypatch):
    rng = np.random.default_rng(3)
    M = _matrix(rng, (200, 200), 0.2)
    args = (np.abs(M.data), M.indices, M.indptr, 200, np.ones(200), np.ones(200))
    monkeypatch.setattr(kernels, "MIN_ENTRIES", 1)
    monkeypatch.setattr(kernels, "COMPILE_AFTER", 3600.0)
    monkeypatch.setattr(kernels, "_numpy_time", 0.0)
    assert kernels._kernel("maxima", M.nnz, None) is None
    kernels.csc_maxima(*args)  # a NumPy pass, timed
    assert 0.0 < kernels._numpy_time < 3600.0 and kernels._kernel("maxima", M.nnz, None) is None
    monkeypatch.setattr(kernels, "COMPILE_AFTER", kernels._numpy_time)
    assert kernels._kernel("maxima", M.nnz, None) is not None
    monkeypatch.setattr(kernels, "MIN_ENTRIES", 10**9)  # small matrices stay with NumPy whatever was spent
    assert kernels._kernel("maxima", M.nnz, None) is None
