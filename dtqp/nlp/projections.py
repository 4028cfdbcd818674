r"""Banded factorization of the augmented systems of scipy ``trust-constr`` for transcribed problems.

Every iteration of scipy's trust-region interior point factors the augmented system of the barrier
subproblem's constraint Jacobian ``A`` (``m × n``: defects, linear rows, bound rows with their slacks)::

    K = [ I   Aᵀ ]        Z x = x − Aᵀ (A Aᵀ)⁻¹ A x,   (A Aᵀ)⁻¹ A x,   Aᵀ (A Aᵀ)⁻¹ x
        [ A   0  ]        come from solves with K (plus iterative refinement)

and solves with it once per projected-CG step. scipy factors ``K`` by SuperLU with its default column
ordering (COLAMD), which does not see that a transcription's ``K`` is a band along the mesh plus a few dense
rows and columns (the static parameters ``p``, which every defect row touches): the factors fill in to a
large fraction of a dense matrix.

:func:`banded_projections` factors ``K`` instead in a **band ordering**: the rows/columns of ``K`` whose
degree in the symmetric pattern is far above the typical degree (``> max(2 · 99th percentile, √N)``) are
moved to the end, the rest ordered by reverse Cuthill–McKee, and SuperLU runs with that ordering kept
(``permc_spec="NATURAL"``) and a threshold pivoting that prefers the diagonal (``diag_pivot_thresh``
:data:`PIVOT_THRESHOLD`, symmetric mode). The projections are those of scipy's ``AugmentedSystem`` (same
iterative refinement against the same orthogonality test), so the optimizer's iterates are the same up to
rounding; only the factorization is cheaper. ``‖A‖_F`` of that test is computed once per factorization
(scipy recomputes it at every projection).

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
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray
from scipy.sparse.csgraph import reverse_cuthill_mckee

#: SuperLU's ``diag_pivot_thresh`` for the band-ordered augmented system (1 = partial pivoting).
PIVOT_THRESHOLD = 0.01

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


def banded_projections(A: sp.spmatrix, m: int, n: int, orth_tol: float, max_refin: int, tol: float
                       ) -> tuple[Callable, Callable, Callable]:
    """``(null_space, least_squares, row_space)`` of ``A`` (``m × n``) as scipy's ``AugmentedSystem``
    projections compute them, with ``K`` factored by :func:`banded_solver` (the signature of scipy's
    ``augmented_system_projections``; ``tol`` is unused there too)."""
    K = sp.bmat([[sp.eye(n), A.T], [A, None]], format="csc")
    try:
        solve = banded_solver(K)
    except RuntimeError:  # singular: scipy's own path (it falls back to a dense SVD with a warning)
        return _saved[0](A, m, n, orth_tol, max_refin, tol)
    norm_A = float(spla.norm(A, ord="fro")) if sp.issparse(A) else float(np.linalg.norm(A))

    def orthogonality(z: NDArray) -> float:
        norm_z = np.linalg.norm(z)
        if norm_z == 0 or norm_A == 0:
            return 0.0
        return float(np.linalg.norm(A @ z) / (norm_A * norm_z))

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
