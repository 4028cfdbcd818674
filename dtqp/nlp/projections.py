r"""Factorizations of the augmented systems of scipy ``trust-constr`` for transcribed problems.

Every iteration of scipy's trust-region interior point factors the augmented system of the barrier
subproblem's constraint Jacobian ``A`` (``m × n``: defects, linear rows, bound rows with their slacks)::

    K = [ I   Aᵀ ]        Z x = x − Aᵀ (A Aᵀ)⁻¹ A x,   (A Aᵀ)⁻¹ A x,   Aᵀ (A Aᵀ)⁻¹ x
        [ A   0  ]        come from solves with K (plus iterative refinement)

and solves with it once per projected-CG step. scipy factors ``K`` by SuperLU with its default column
ordering (COLAMD), which does not see that a transcription's ``K`` is a band along the mesh plus a few dense
rows and columns (the static parameters ``p``, which every defect row touches): the factors fill in to a
large fraction of a dense matrix.

:func:`banded_projections` computes the same three projections in one of two ways:

* **Normal equations, banded** (first choice). The columns of ``A`` with far more entries than the typical
  column (``> max(10 · median, √m)``: the parameters) are split off, ``A = [A_s, A_p]``, so that
  ``A Aᵀ = B + A_p A_pᵀ`` with ``B = A_s A_sᵀ`` a band along the mesh in reverse Cuthill–McKee order. ``B`` is
  factored by LAPACK's banded Cholesky (``dpbtrf``) and the rank-``k`` term by the Sherman–Morrison–Woodbury
  formula; every solve with ``A Aᵀ`` is refined against ``A Aᵀ`` itself, and the null-space projection is
  refined like scipy's (``z ← z − Aᵀ (A Aᵀ)⁻¹ A z`` while its orthogonality test fails). Used when ``A`` has at
  least :data:`NORMAL_MIN_ROWS` rows, ``B`` is numerically positive definite, its band is narrow (band storage at
  most :data:`BAND_FILL` × ``nnz(B)``) and a refined probe solve meets :data:`NORMAL_RESIDUAL` (``A`` not too
  ill-conditioned for the squared condition number).
* **Augmented system, band-ordered LU** (otherwise). The rows/columns of ``K`` whose degree in the symmetric
  pattern is far above the typical degree (``> max(2 · 99th percentile, √N)``) are moved to the end, the rest
  ordered by reverse Cuthill–McKee, and SuperLU runs with that ordering kept (``permc_spec="NATURAL"``) and a
  threshold pivoting that prefers the diagonal (``diag_pivot_thresh`` :data:`PIVOT_THRESHOLD`, symmetric
  mode), with scipy's own iterative refinement against the same orthogonality test.

Both give scipy's projections up to rounding; ``‖A‖_F`` of the orthogonality test is computed once per
factorization (scipy recomputes it at every projection).

:func:`band_factorization` is the context manager that makes scipy's ``trust-constr`` use it for its sparse
``AugmentedSystem`` projections (it replaces the private function
``scipy.optimize._trustregion_constr.projections.augmented_system_projections`` for the duration, under a
lock, restored when the last user leaves; if that function does not exist in the installed scipy, nothing is
replaced and scipy's own factorization is used).
"""
from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray
from scipy.sparse.csgraph import reverse_cuthill_mckee

#: SuperLU's ``diag_pivot_thresh`` for the band-ordered augmented system (1 = partial pivoting).
PIVOT_THRESHOLD = 0.01
#: Fewest rows of ``A`` for the normal equations path (below, SuperLU factors the small ``K`` in little time).
NORMAL_MIN_ROWS = 1000
#: Largest ratio of the band storage of ``B = A_s A_sᵀ`` to its stored entries for the normal equations path.
BAND_FILL = 50.0
#: Largest relative residual ``‖A Aᵀ y − v‖ / ‖v‖`` of the refined probe solve for the normal equations path.
NORMAL_RESIDUAL = 1e-10
#: Refinement steps of a solve with ``A Aᵀ`` (each: two products with ``A`` and one banded solve).
NORMAL_REFINEMENTS = 2

_lock = threading.Lock()
_users = [0]
_saved: list[Any] = []


def band_ordering(K: sp.spmatrix) -> NDArray[np.intp]:
    """A permutation of the rows and columns of the symmetric ``K`` that makes it a band plus a dense border:
    reverse Cuthill–McKee on the pattern without its dense rows, those appended last."""
    S = sp.csr_matrix(K, copy=True)
    S.data = np.ones_like(S.data)
    S = (S + S.T).tocsr()
    degree = np.diff(S.indptr)
    limit = max(2.0 * np.percentile(degree, 99), np.sqrt(S.shape[0]))
    dense = degree > limit
    keep = np.flatnonzero(~dense)
    order = reverse_cuthill_mckee(S[keep][:, keep].tocsr(), symmetric_mode=True)
    return np.concatenate([keep[order], np.flatnonzero(dense)]).astype(np.intp)


def banded_solver(K: sp.spmatrix) -> Callable[[NDArray], NDArray]:
    """``solve(b) = K⁻¹ b`` by SuperLU in :func:`band_ordering` (raises ``RuntimeError`` when ``K`` is
    singular, as ``scipy.sparse.linalg.factorized`` does)."""
    perm = band_ordering(K)
    Kp = sp.csc_matrix(K)[perm][:, perm].tocsc()
    lu = spla.splu(Kp, permc_spec="NATURAL", diag_pivot_thresh=PIVOT_THRESHOLD, options={"SymmetricMode": True})

    def solve(b: NDArray) -> NDArray:
        out = np.empty_like(b, dtype=float)
        out[perm] = lu.solve(np.asarray(b, dtype=float)[perm])
        return out

    return solve


def normal_solver(A: sp.spmatrix) -> Callable[[NDArray], NDArray] | None:
    """``solve(v) = (A Aᵀ)⁻¹ v`` by the banded normal equations of the module docstring, or ``None`` when that
    path does not apply to ``A`` (a wide band, ``B`` not positive definite, or a probe residual above
    :data:`NORMAL_RESIDUAL`)."""
    A = sp.csc_matrix(A)
    m = A.shape[0]
    count = np.diff(A.indptr)
    used = count[count > 0]
    if m == 0 or used.size == 0:
        return None
    dense = count > max(10.0 * np.median(used), np.sqrt(m))
    B = (A[:, ~dense] @ A[:, ~dense].T).tocsr()
    pattern = sp.csr_matrix((np.ones(B.nnz), B.indices, B.indptr), shape=B.shape)
    perm = reverse_cuthill_mckee(pattern, symmetric_mode=True)
    Bp = sp.coo_matrix(B[perm][:, perm])
    upper = Bp.col >= Bp.row
    band = int(np.max(Bp.col[upper] - Bp.row[upper], initial=0))
    if (band + 1) * m > BAND_FILL * max(B.nnz, 1):
        return None
    ab = np.zeros((band + 1, m))
    ab[band + Bp.row[upper] - Bp.col[upper], Bp.col[upper]] = Bp.data[upper]
    try:
        factor = sla.cholesky_banded(ab, lower=False, check_finite=False)
    except np.linalg.LinAlgError:
        return None

    def solve_B(v: NDArray) -> NDArray:
        out = np.empty_like(v)
        out[perm] = sla.cho_solve_banded((factor, False), v[perm], check_finite=False)
        return out

    U = A[:, dense].toarray()
    if U.shape[1]:  # Sherman–Morrison–Woodbury for A Aᵀ = B + U Uᵀ
        W = np.column_stack([solve_B(U[:, j]) for j in range(U.shape[1])])
        try:
            C = sla.cho_factor(np.eye(U.shape[1]) + U.T @ W)
        except np.linalg.LinAlgError:
            return None

        def solve_M(v: NDArray) -> NDArray:
            y = solve_B(v)
            return y - W @ sla.cho_solve(C, U.T @ y)
    else:
        solve_M = solve_B
    Ar, At = sp.csr_matrix(A), sp.csr_matrix(A.T)

    def solve(v: NDArray) -> NDArray:
        v = np.asarray(v, dtype=float)
        y = solve_M(v)
        for _ in range(NORMAL_REFINEMENTS):
            y += solve_M(v - Ar @ (At @ y))
        return y

    probe = Ar @ np.random.default_rng(0).standard_normal(A.shape[1])
    scale = np.linalg.norm(probe)
    if not np.all(np.isfinite(y := solve(probe))) or \
            np.linalg.norm(probe - Ar @ (At @ y)) > NORMAL_RESIDUAL * max(scale, 1e-300):
        return None
    return solve


def banded_projections(A: sp.spmatrix, m: int, n: int, orth_tol: float, max_refin: int, tol: float
                       ) -> tuple[Callable, Callable, Callable]:
    """``(null_space, least_squares, row_space)`` of ``A`` (``m × n``) as scipy's ``AugmentedSystem``
    projections compute them: by :func:`normal_solver` where it applies, else with ``K`` factored by
    :func:`banded_solver` (the signature of scipy's ``augmented_system_projections``; ``tol`` is unused there
    too)."""
    norm_A = float(spla.norm(A, ord="fro")) if sp.issparse(A) else float(np.linalg.norm(A))

    def orthogonality(z: NDArray) -> float:
        norm_z = np.linalg.norm(z)
        if norm_z == 0 or norm_A == 0:
            return 0.0
        return float(np.linalg.norm(A @ z) / (norm_A * norm_z))

    normal = normal_solver(A) if sp.issparse(A) and m >= NORMAL_MIN_ROWS else None
    if normal is not None:
        def null_space_ne(x: NDArray) -> NDArray:
            z = x - A.T @ normal(A @ x)
            k = 0
            while orthogonality(z) > orth_tol and k < max_refin:
                z = z - A.T @ normal(A @ z)
                k += 1
            return z

        return null_space_ne, (lambda x: normal(A @ x)), (lambda x: A.T @ normal(x))
    K = sp.bmat([[sp.eye(n), A.T], [A, None]], format="csc")
    try:
        solve = banded_solver(K)
    except RuntimeError:  # singular: scipy's own path (it falls back to a dense SVD with a warning)
        return _saved[0](A, m, n, orth_tol, max_refin, tol)

    def null_space(x: NDArray) -> NDArray:
        v = np.hstack([x, np.zeros(m)])
        sol = solve(v)
        z = sol[:n]
        k = 0
        while orthogonality(z) > orth_tol and k < max_refin:   # iterative refinement (Gould et al. 2001, alg. 5.2)
            sol += solve(v - K @ sol)
            z = sol[:n]
            k += 1
        return z

    def least_squares(x: NDArray) -> NDArray:
        return solve(np.hstack([x, np.zeros(m)]))[n:m + n]

    def row_space(x: NDArray) -> NDArray:
        return solve(np.hstack([np.zeros(n), x]))[:n]

    return null_space, least_squares, row_space


@contextmanager
def band_factorization() -> Iterator[bool]:
    """Within the block, scipy ``trust-constr`` factors its sparse augmented systems by :func:`banded_projections`.
    Yields whether the replacement is in place (``False`` when the installed scipy has no such function)."""
    try:
        from scipy.optimize._trustregion_constr import projections as module
    except ImportError:
        module = None
    if module is None or not callable(getattr(module, "augmented_system_projections", None)):
        yield False
        return
    with _lock:
        if _users[0] == 0:
            _saved[:] = [module.augmented_system_projections]
            module.augmented_system_projections = banded_projections
        _users[0] += 1
    try:
        yield True
    finally:
        with _lock:
            _users[0] -= 1
            if _users[0] == 0:
                module.augmented_system_projections = _saved.pop()
