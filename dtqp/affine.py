r"""Stacked affine maps of the decision vector: the one building block of transcription.

A :class:`StackedAffine` describes ``n_samples`` vectors of length ``dim``,

.. math::  v_s = \sum_b C_{b,s}\, z[I_{b,s}] + o_s ,\qquad s = 0, \dots, n_s - 1,

with coefficient blocks ``C_b`` of shape ``(n_s, dim, n_b)`` (``None`` means the identity) acting on index
blocks ``I_b`` of shape ``(n_s, n_b)``, plus optional scattered entries ``(s, i, column, value)`` for maps whose
coefficients are sparse within a block (a pseudospectral differentiation matrix couples component ``i`` of
every node with component ``i`` only). Defects (one sample per interval), variables at quadrature points,
path and boundary constraints are all such maps, so one vectorized COO assembly serves all of them: there is
no loop over mesh points anywhere in transcription.

:class:`LinearCombination` is the algebra used to *derive* such maps (``x_m = (x_k + x_{k+1})/2 + ...``): a
dict from a variable block name to per-sample coefficient arrays, with sums, per-sample scalings and
left-multiplication by per-sample matrices.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray


@dataclass
class StackedAffine:
    """``n_samples`` affine functions of ``z``, each of length ``dim`` (see the module docstring)."""

    dim: int
    n_samples: int
    coefs: list[NDArray | None] = field(default_factory=list)
    indices: list[NDArray[np.intp]] = field(default_factory=list)
    offset: NDArray | None = None
    entries: list[tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp], NDArray]] = field(default_factory=list)

    def add_entries(self, sample: NDArray[np.intp], component: NDArray[np.intp], column: NDArray[np.intp],
                    value: NDArray) -> None:
        """Add ``value · z[column]`` to component ``component`` of sample ``sample`` (equal-length 1-D arrays)."""
        self.entries.append((sample.ravel(), component.ravel(), column.ravel(), np.asarray(value).ravel()))

    def add_block(self, coef: NDArray | None, index: NDArray[np.intp]) -> None:
        """Add ``coef @ z[index]`` (``coef`` ``(n_s, dim, n_b)`` or ``None`` for the identity)."""
        if index.shape[1] == 0:
            return
        self.coefs.append(coef)
        self.indices.append(index)

    def compose_add(self, coef: NDArray, other: StackedAffine) -> None:
        """Add ``coef[s] @ other_s`` (``coef`` ``(n_s, dim, other.dim)``): a linear function of another map."""
        for c, index in zip(other.coefs, other.indices):
            self.add_block(coef if c is None else np.einsum("sij,sjk->sik", coef, c), index)
        if other.entries:
            raise NotImplementedError("compose_add takes block maps only (no scattered entries)")
        if other.offset is not None:
            self.offset = self.offset_or_zero() + np.einsum("sij,sj->si", coef, other.offset)

    def offset_or_zero(self) -> NDArray:
        return np.zeros((self.n_samples, self.dim)) if self.offset is None else self.offset

    def coo(self) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray]:
        """Rows (``s * dim + i``), columns and values of the linear part, duplicates not summed."""
        rows, cols, vals = [], [], []
        ns, dim = self.n_samples, self.dim
        for coef, index in zip(self.coefs, self.indices):
            nb = index.shape[1]
            if coef is None:
                rows.append((np.arange(ns)[:, None] * dim + np.arange(dim)).ravel())
                cols.append(index.ravel())
                vals.append(np.ones(ns * dim))
            else:
                r = np.broadcast_to((np.arange(ns)[:, None] * dim + np.arange(dim))[:, :, None], (ns, dim, nb))
                c = np.broadcast_to(index[:, None, :], (ns, dim, nb))
                rows.append(r.ravel())
                cols.append(c.ravel())
                vals.append(np.broadcast_to(coef, (ns, dim, nb)).ravel())
        for s_, i, col, v in self.entries:
            rows.append(s_ * dim + i)
            cols.append(col)
            vals.append(v)
        if not rows:
            return np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0)
        return np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)

    def csc(self, n_cols: int) -> sp.csc_matrix:
        """The linear part as a canonical CSC matrix, built without a general sort or duplicate summation.

        A coefficient block puts, for sample ``s`` and its variable ``j``, one *run* into column
        ``index[s, j]``: the ``dim`` consecutive rows of sample ``s`` with values ``coef[s, :, j]``. Only the
        runs are ordered (by column, then sample) and each block is scattered into place in one pass. Only
        valid when no two blocks of a sample refer to the same variable (true for defects: ``x_k, x_{k+1},
        u_k, ...`` are distinct). A map with identity blocks or scattered entries goes through COO
        (duplicates summed).
        """
        ns, dim = self.n_samples, self.dim
        shape = (ns * dim, n_cols)
        if self.entries or any(coef is None for coef in self.coefs):
            rows, cols, vals = self.coo()
            m = sp.coo_matrix((vals, (rows, cols)), shape=shape).tocsc()
            m.sum_duplicates()
            return m
        if not self.coefs:
            return sp.csc_matrix(shape)
        index = np.concatenate(self.indices, axis=1)
        cols = index.ravel()
        samples = np.broadcast_to(np.arange(ns)[:, None], index.shape).ravel()
        order = np.argsort(cols * ns + samples)
        position = np.empty_like(order)  # run -> its place in column order
        position[order] = np.arange(order.size)
        position = position.reshape(index.shape)
        data = np.empty((order.size, dim), np.result_type(*self.coefs))
        first = 0
        for coef, block in zip(self.coefs, self.indices):
            nb = block.shape[1]
            data[position[:, first:first + nb]] = np.swapaxes(np.broadcast_to(coef, (ns, dim, nb)), 1, 2)
            first += nb
        index_dtype = np.int32 if max(data.size, *shape) < np.iinfo(np.int32).max else np.int64
        indices = (samples[order].astype(index_dtype)[:, None] * dim + np.arange(dim, dtype=index_dtype)).ravel()
        indptr = np.zeros(n_cols + 1, index_dtype)
        np.cumsum(np.bincount(cols, minlength=n_cols) * dim, out=indptr[1:])
        return sp.csc_matrix((data.ravel(), indices, indptr), shape=shape)

    def evaluate(self, z: NDArray) -> NDArray:
        """The values ``(n_samples, dim)`` at a decision vector ``z``."""
        dtype = np.result_type(z, self.offset_or_zero(), *(c for c in self.coefs if c is not None),
                               *(v for *_, v in self.entries))
        out = self.offset_or_zero().astype(dtype, copy=True)
        for coef, index in zip(self.coefs, self.indices):
            out += z[index] if coef is None else np.einsum("sij,sj->si", coef, z[index])
        for s_, i, col, v in self.entries:
            np.add.at(out, (s_, i), v * z[col])
        return out


def quadratic_coo(left: StackedAffine, right: StackedAffine, weight: NDArray, symmetric: bool
                  ) -> tuple[list, list, list, list, list, complex | float]:
    r"""COO pieces of :math:`\sum_s l_s^\top W_s r_s` as ``zᵀ K z + gᵀ z + c``.

    Parameters
    ----------
    weight : ``(n_s, dim_l, dim_r)`` per-sample weights (quadrature weight already applied).
    symmetric : ``left`` and ``right`` are the same map; then the Hessian entries ``K + Kᵀ`` are produced
        directly (values ``Cᵀ (W + Wᵀ) C``) and no transpose is needed.

    Returns
    -------
    ``(h_rows, h_cols, h_vals, g_index, g_vals, constant)``: Hessian COO pieces of ``H`` (``½ zᵀ H z``
    convention, i.e. ``H = K + Kᵀ``), gradient pieces and the constant. Each piece is an array whose entries
    in C order are the COO entries (Hessian rows and columns are broadcast views, not copies).
    """
    if left.entries or right.entries:
        raise NotImplementedError("quadratic_coo takes block maps only (no scattered entries)")
    hr, hc, hv, gi, gv = [], [], [], [], []
    ol, orr = left.offset_or_zero(), right.offset_or_zero()
    wsym = weight + np.swapaxes(weight, 1, 2) if symmetric else None
    for cl, il in zip(left.coefs, left.indices):
        # linear part from the right offset: (C_l z)ᵀ W o_r  -> gradient C_lᵀ W o_r
        wo = np.einsum("sij,sj->si", weight, orr)
        gi.append(il.ravel())
        gv.append((wo if cl is None else np.einsum("sik,si->sk", cl, wo)).ravel())
        pairs = zip(right.coefs, right.indices)
        for cr, ir in pairs:
            wmat = wsym if symmetric else weight
            block = wmat if cl is None else np.einsum("sik,sij->skj", cl, wmat)
            if cr is not None:
                block = np.einsum("skj,sjm->skm", block, cr)
            ns, nl, nr = block.shape
            rows = np.broadcast_to(il[:, :, None], (ns, nl, nr))
            cols = np.broadcast_to(ir[:, None, :], (ns, nl, nr))
            vals = block
            hr.append(rows)
            hc.append(cols)
            hv.append(vals)
            if not symmetric:
                hr.append(cols)
                hc.append(rows)
                hv.append(vals)
    for cr, ir in zip(right.coefs, right.indices):
        ow = np.einsum("si,sij->sj", ol, weight)
        gi.append(ir.ravel())
        gv.append((ow if cr is None else np.einsum("sj,sjm->sm", ow, cr)).ravel())
    constant = np.einsum("si,sij,sj->", ol, weight, orr)
    return hr, hc, hv, gi, gv, constant


class LinearCombination:
    """Per-sample linear combination of variable blocks plus an offset, used to derive defect formulas.

    ``terms[key]`` is an ``(n_s, dim, n_key)`` coefficient array applied to block ``key`` (e.g. ``"xk"``,
    ``"xk1"``, ``"uk"``, ``"uk1"``, ``"um"``, ``"p"``); ``offset`` is ``(n_s, dim)``.
    """

    def __init__(self, terms: dict[str, NDArray], offset: NDArray) -> None:
        self.terms = terms
        self.offset = offset

    def __add__(self, other: LinearCombination) -> LinearCombination:
        terms = dict(self.terms)
        for key, value in other.terms.items():
            terms[key] = terms[key] + value if key in terms else value
        return LinearCombination(terms, self.offset + other.offset)

    def __sub__(self, other: LinearCombination) -> LinearCombination:
        terms = dict(self.terms)
        for key, value in other.terms.items():
            terms[key] = terms[key] - value if key in terms else -value
        return LinearCombination(terms, self.offset - other.offset)

    def scale(self, factor: NDArray | float) -> LinearCombination:
        """Multiply by a scalar or by a per-sample scalar ``(n_s,)``."""
        f = np.asarray(factor)
        fm = f[:, None, None] if f.ndim == 1 else f
        fo = f[:, None] if f.ndim == 1 else f
        return LinearCombination({k: v * fm for k, v in self.terms.items()}, self.offset * fo)

    def left_multiply(self, matrix: NDArray) -> LinearCombination:
        """Left-multiply every sample by ``matrix[s]`` (``(n_s, m, dim)``)."""
        return LinearCombination({k: np.einsum("sij,sjk->sik", matrix, v) for k, v in self.terms.items()},
                                 np.einsum("sij,sj->si", matrix, self.offset))

    def to_affine(self, indices: dict[str, NDArray[np.intp]]) -> StackedAffine:
        """Bind block names to index arrays ``(n_s, n_key)``."""
        ns, dim = self.offset.shape
        out = StackedAffine(dim, ns, offset=self.offset)
        for key, coef in self.terms.items():
            out.add_block(coef, indices[key])
        return out
