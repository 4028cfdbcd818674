r"""Small pure conversions of :class:`~dtqp.qp.QPData` shared by the backends.

Two-sided form (OSQP, and the starting point of Clarabel's cone form):

.. math::

    l \le A z \le u, \qquad
    A = \begin{bmatrix} A_{eq} \\ A_{in} \\ S \end{bmatrix},\;
    l = \begin{bmatrix} b_{eq} \\ -\infty \\ lb_S \end{bmatrix},\;
    u = \begin{bmatrix} b_{eq} \\ b_{in} \\ ub_S \end{bmatrix},

where ``S`` selects the variables with at least one finite bound (rows for infinite-only bounds are left
out). Its single multiplier ``y`` (``P z + q + Aᵀ y = 0``, ``y ≥ 0`` on active upper sides, ``y ≤ 0`` on
active lower sides) splits directly into the :mod:`dtqp.qp` convention: ``y_eq = y[eq]``,
``λ = y[in]``, ``μ[S] = y[bounds]`` (``μ = μ⁺ - μ⁻``), since both use the same sign of the Lagrangian.

Cone form (Clarabel, ``A z + s = b``, ``s ∈ K``, ``P z + q + Aᵀ w = 0``, ``w ∈ K*``): rows with ``l = u``
go to the zero cone, finite upper sides become ``a z ≤ u`` and finite lower sides ``-a z ≤ -l`` in the
nonnegative cone; the two-sided multiplier is ``y = w_zero + w_upper - w_lower``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from ..qp import QPData


@dataclass(frozen=True)
class TwoSided:
    """``l ≤ A z ≤ u`` with the row blocks ``[eq; ineq; bounds]`` (see the module docstring)."""

    A: sp.csc_matrix
    l: NDArray
    u: NDArray
    n_eq: int
    n_ineq: int
    bound_idx: NDArray  # variable index of each bound row

    @property
    def m(self) -> int:
        return self.l.size


def bound_indices(qp: QPData) -> NDArray:
    """Indices of the variables with a finite lower or upper bound."""
    return np.flatnonzero(np.isfinite(qp.lb) | np.isfinite(qp.ub))


def selection_matrix(idx: NDArray, n: int) -> sp.csc_matrix:
    """``S`` with ``S z = z[idx]`` (one row per index), CSC."""
    k = idx.size
    return sp.csc_matrix((np.ones(k), (np.arange(k), idx)), shape=(k, n))


def two_sided(qp: QPData) -> TwoSided:
    """Stack ``QPData`` into ``l ≤ A z ≤ u`` (bound rows only for variables with a finite bound)."""
    idx = bound_indices(qp)
    A = sp.vstack([qp.Aeq, qp.Aineq, selection_matrix(idx, qp.n)], format="csc")
    n_eq, n_ineq = qp.Aeq.shape[0], qp.Aineq.shape[0]
    l = np.concatenate([qp.beq, np.full(n_ineq, -np.inf), qp.lb[idx]])
    u = np.concatenate([qp.beq, qp.bineq, qp.ub[idx]])
    return TwoSided(sp.csc_matrix(A), l.astype(float), u.astype(float), n_eq, n_ineq, idx)


def split_two_sided(y: NDArray, ts: TwoSided, n: int) -> tuple[NDArray, NDArray, NDArray]:
    """Split the two-sided multiplier ``y`` into ``(y_eq, λ, μ)`` of the :mod:`dtqp.qp` convention."""
    i1, i2 = ts.n_eq, ts.n_eq + ts.n_ineq
    mu = np.zeros(n)
    mu[ts.bound_idx] = y[i2:]
    return np.array(y[:i1]), np.array(y[i1:i2]), mu


def join_two_sided(ts: TwoSided, y_eq: NDArray | None, y_ineq: NDArray | None, mu: NDArray | None) -> NDArray:
    """Inverse of :func:`split_two_sided` (missing parts as zeros), for warm starts."""
    y = np.zeros(ts.m)
    i1, i2 = ts.n_eq, ts.n_eq + ts.n_ineq
    if y_eq is not None:
        y[:i1] = y_eq
    if y_ineq is not None:
        y[i1:i2] = y_ineq
    if mu is not None:
        y[i2:] = np.asarray(mu)[ts.bound_idx]
    return y


@dataclass(frozen=True)
class ConeForm:
    """``A z + s = b`` with ``s`` in ``{0}^n_zero × R+^(n_upper + n_lower)`` (rows: zero, upper, lower)."""

    A: sp.csc_matrix
    b: NDArray
    zero: NDArray  # two-sided row index of each zero-cone row
    upper: NDArray  # ... of each ``a z ≤ u`` row
    lower: NDArray  # ... of each ``-a z ≤ -l`` row

    def two_sided_dual(self, w: NDArray, m: int) -> NDArray:
        """The two-sided multiplier ``y`` from the cone dual ``w``."""
        nz, nu = self.zero.size, self.upper.size
        y = np.zeros(m)
        y[self.zero] = w[:nz]
        np.add.at(y, self.upper, w[nz : nz + nu])
        np.subtract.at(y, self.lower, w[nz + nu :])
        return y


def cone_form(ts: TwoSided) -> ConeForm:
    """Rewrite ``l ≤ A z ≤ u`` as zero-cone and nonnegative-cone rows (infinite sides dropped)."""
    fixed = ts.l == ts.u
    zero = np.flatnonzero(fixed)
    upper = np.flatnonzero(~fixed & np.isfinite(ts.u))
    lower = np.flatnonzero(~fixed & np.isfinite(ts.l))
    Ar = ts.A.tocsr()
    A = sp.vstack([Ar[zero], Ar[upper], -Ar[lower]], format="csc")
    b = np.concatenate([ts.u[zero], ts.u[upper], -ts.l[lower]])
    return ConeForm(sp.csc_matrix(A), b, zero, upper, lower)


def upper_triangle(H: sp.spmatrix) -> sp.csc_matrix:
    """The upper triangle of the (symmetric) Hessian, CSC with sorted indices, as OSQP and Clarabel read it."""
    P = sp.csc_matrix(sp.triu(H, format="csc"))
    P.sort_indices()
    return P


def same_pattern(a: sp.csc_matrix, b: sp.csc_matrix) -> bool:
    """Whether two CSC matrices have the same shape and stored sparsity pattern."""
    return (
        a.shape == b.shape
        and a.nnz == b.nnz
        and np.array_equal(a.indptr, b.indptr)
        and np.array_equal(a.indices, b.indices)
    )
