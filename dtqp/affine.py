r"""Stacked affine maps of the decision vector: the one building block of transcription.

A :class:`StackedAffine` describes ``n_samples`` vectors of length ``dim``,

.. math::  v_s = \sum_b C_{b,s}\, z[I_{b,s}] + o_s ,\qquad s = 0, \dots, n_s - 1,

with coefficient blocks ``C_b`` of shape ``(n_s, dim, n_b)`` (``None`` means the identity) acting on index
blocks ``I_b`` of shape ``(n_s, n_b)``, plus optional scattered entries ``(s, i, column, value)`` for maps whose
coefficients are sparse within a block (a pseudospectral differentiation matrix couples component ``i`` of
every node with component ``i`` only). Defects (one sample per interval), variables at quadrature points,
path and boundary constraints are all such maps, so one vectorized assembly from their blocks
(:mod:`dtqp.blocks`) serves all of them: there is no loop over mesh points anywhere in transcription.

:class:`LinearCombination` is the algebra used to *derive* such maps (``x_m = (x_k + x_{k+1})/2 + ...``): a
dict from a variable block name to per-sample coefficient arrays, with sums, per-sample scalings and
left-multiplication by per-sample matrices; coefficients that are the same on every sample (constant
matrices on a uniform mesh) stay one matrix through it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .blocks import Block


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
        parts = [block.coo() for block in self.blocks()] + [self.entry_coo()]
        return tuple(np.concatenate([part[i].ravel() for part in parts]) for i in range(3))

    def entry_coo(self) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray]:
        """Rows, columns and values of the scattered entries alone."""
        if not self.entries:
            return np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0)
        return tuple(np.concatenate(part) for part in zip(*[(s_ * self.dim + i, col, v)
                                                             for s_, i, col, v in self.entries]))

    def blocks(self, first_row: int = 0) -> list[Block]:
        """The coefficient blocks as :class:`~dtqp.blocks.Block` s: sample ``s`` owns rows ``first_row + s · dim
        + i`` (identity blocks as identity matrices; scattered entries are not blocks)."""
        ns, dim = self.n_samples, self.dim
        rows = first_row + np.arange(ns * dim).reshape(ns, dim)
        return [Block(rows, index, np.broadcast_to(np.eye(dim), (ns, dim, dim)) if coef is None else coef)
                for coef, index in zip(self.coefs, self.indices)]

    def evaluate(self, z: NDArray) -> NDArray:
        """The values ``(n_samples, dim)`` at a decision vector ``z``."""
        dtype = np.result_type(z, self.offset_or_zero(), *(c for c in self.coefs if c is not None),
                               *(v for *_, v in self.entries))
        out = self.offset_or_zero().astype(dtype, copy=True)
        for coef, index in zip(self.coefs, self.indices):
            if coef is None:
                out += z[index]
            elif coef.strides[0] == 0:  # the same coefficient on every sample: one matrix product
                out += z[index] @ coef[0].T
            else:
                out += np.matmul(coef, z[index][:, :, None])[:, :, 0]
        for s_, i, col, v in self.entries:
            np.add.at(out, (s_, i), v * z[col])
        return out


def quadratic_blocks(left: StackedAffine, right: StackedAffine, weights: NDArray, matrix: NDArray, symmetric: bool
                     ) -> tuple[list[Block], list, list, complex | float]:
    r""":math:`\sum_s w_s\, l_s^\top M_s r_s` as ``½ zᵀ H z + gᵀ z + c``: the Hessian as blocks, exactly symmetric.

    Parameters
    ----------
    weights : ``(n_s,)`` quadrature weights.
    matrix : ``(n_s, dim_l, dim_r)`` per-sample matrices (a broadcast view when constant: the symmetric part
        is then formed once, not per sample).
    symmetric : ``left`` and ``right`` are the same map; then ``H = Σ_ab C_aᵀ W_s C_b`` over its blocks with
        ``W_s = w_s (M_s + M_sᵀ)``.

    Returns
    -------
    ``(hessian, g_index, g_vals, constant)``. ``hessian`` holds each block pair once with its mirror image
    (the same values, transposed) right after it, so entries summed in the order of the list are exactly
    symmetric; a diagonal pair ``C_aᵀ W C_a`` is symmetrized (an identity one, ``W``, already is), and so is
    a pair of a cross term whose two index blocks are the same (``P + Pᵀ`` as one block). Gradient pieces
    are arrays whose entries in C order are the entries.
    """
    if left.entries or right.entries:
        raise NotImplementedError("quadratic_blocks takes block maps only (no scattered entries)")
    hessian, gi, gv = [], [], []
    m = per_sample(matrix)
    core = m + np.swapaxes(m, 1, 2) if symmetric else m
    # an offset that is zero on every sample (a midpoint state without d) adds no gradient and no constant
    left_offset, right_offset = (None if a.offset is None or not np.any(per_sample(a.offset)) else a.offset
                                 for a in (left, right))
    # (C_l z)ᵀ W o_r: gradient C_lᵀ W o_r
    wo = None if right_offset is None else weights[:, None] * np.einsum("sij,sj->si", m, right_offset)
    for a, (cl, il) in enumerate(zip(left.coefs, left.indices)):
        if wo is not None:
            gi.append(il.ravel())
            gv.append((wo if cl is None else np.einsum("sik,si->sk", cl, wo)).ravel())
        left_core = core if cl is None else np.matmul(np.swapaxes(per_sample(cl), 1, 2), core)
        for b, (cr, ir) in enumerate(zip(right.coefs, right.indices)):
            if symmetric and b < a:
                continue  # the mirror image of pair (b, a)
            # C_lᵀ M C_r on the fewest samples (one when constant); the weights stay apart (Block.weights)
            pair = left_core if cr is None else np.matmul(left_core, per_sample(cr))
            if symmetric and a == b and cl is not None:
                pair = 0.5 * (pair + np.swapaxes(pair, 1, 2))
            pair = np.broadcast_to(pair, (weights.size, *pair.shape[1:]))
            if symmetric and a == b:
                hessian.append(Block(il, ir, pair, weights))
            elif not symmetric and il.shape == ir.shape and np.array_equal(il, ir):
                # the pair and its mirror image on the same entries (a cross term ℓᵀ M r whose maps share a
                # variable block): one block, exactly symmetric, instead of two sums in different orders
                block = weights[:, None, None] * pair
                hessian.append(Block(il, ir, block + np.swapaxes(block, 1, 2)))
            else:
                hessian += [Block(il, ir, pair, weights), Block(ir, il, np.swapaxes(pair, 1, 2), weights)]
    if left_offset is not None:  # o_lᵀ W (C_r z)
        ow = weights[:, None] * np.einsum("si,sij->sj", left_offset, m)
        for cr, ir in zip(right.coefs, right.indices):
            gi.append(ir.ravel())
            gv.append((ow if cr is None else np.einsum("sj,sjm->sm", ow, cr)).ravel())
    constant = 0.0
    if left_offset is not None and right_offset is not None:
        constant = weights @ np.einsum("si,sij,sj->s", left_offset, m, right_offset)
    return hessian, gi, gv, constant


def per_sample(a: NDArray) -> NDArray:
    """``a`` with a leading sample axis of length 1 when it holds the same value for every sample (a broadcast
    view, as constant problem matrices are), else ``a`` itself: arithmetic on the result stays that small."""
    a = np.asarray(a)
    return a[:1] if a.ndim and a.shape[0] > 1 and a.strides[0] == 0 else a


class LinearCombination:
    """Per-sample linear combination of variable blocks plus an offset, used to derive defect formulas.

    ``terms[key]`` is an ``(n_s, dim, n_key)`` coefficient array applied to block ``key`` (e.g. ``"xk"``,
    ``"xk1"``, ``"uk"``, ``"uk1"``, ``"um"``, ``"p"``); ``offset`` is ``(n_s, dim)``. A coefficient or offset
    that is the same on every sample is kept with a sample axis of length 1 (see :func:`per_sample`), so the
    algebra of constant-coefficient defects on a uniform mesh costs one small matrix per term; numpy
    broadcasting combines such terms with per-sample ones, and :meth:`to_affine` expands them as views.
    """

    def __init__(self, terms: dict[str, NDArray], offset: NDArray, n_samples: int | None = None) -> None:
        self.terms = {key: per_sample(value) for key, value in terms.items()}
        self.offset = per_sample(offset)
        sizes = [value.shape[0] for value in self.terms.values()] + [self.offset.shape[0]]
        self.n_samples = max(sizes) if n_samples is None else n_samples

    def __add__(self, other: LinearCombination) -> LinearCombination:
        terms = dict(self.terms)
        for key, value in other.terms.items():
            terms[key] = terms[key] + value if key in terms else value
        return LinearCombination(terms, self.offset + other.offset, max(self.n_samples, other.n_samples))

    def __sub__(self, other: LinearCombination) -> LinearCombination:
        terms = dict(self.terms)
        for key, value in other.terms.items():
            terms[key] = terms[key] - value if key in terms else -value
        return LinearCombination(terms, self.offset - other.offset, max(self.n_samples, other.n_samples))

    def scale(self, factor: NDArray | float) -> LinearCombination:
        """Multiply by a scalar or by a per-sample scalar (``(n_s,)``, or ``(1,)`` for the same on every sample)."""
        f = per_sample(factor)
        fm = f[:, None, None] if f.ndim == 1 else f
        fo = f[:, None] if f.ndim == 1 else f
        return LinearCombination({k: v * fm for k, v in self.terms.items()}, self.offset * fo, self.n_samples)

    def left_multiply(self, matrix: NDArray) -> LinearCombination:
        """Left-multiply every sample by ``matrix[s]`` (``(n_s, m, dim)``)."""
        matrix = per_sample(matrix)
        return LinearCombination({k: np.einsum("sij,sjk->sik", matrix, v) for k, v in self.terms.items()},
                                 np.einsum("sij,sj->si", matrix, self.offset), self.n_samples)

    def to_affine(self, indices: dict[str, NDArray[np.intp]]) -> StackedAffine:
        """Bind block names to index arrays ``(n_s, n_key)`` (coefficients of length-1 sample axes broadcast)."""
        ns, dim = self.n_samples, self.offset.shape[1]
        out = StackedAffine(dim, ns, offset=np.broadcast_to(self.offset, (ns, dim)))
        for key, coef in self.terms.items():
            out.add_block(np.broadcast_to(coef, (ns, *coef.shape[1:])), indices[key])
        return out
