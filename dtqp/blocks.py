r"""CSC assembly of sparse matrices made of dense per-sample blocks, sorting runs instead of entries.

A :class:`Block` puts ``values[s, k, m]`` at ``(rows[s, k], cols[s, m])`` for every sample ``s``: the defect
rows of one variable block (``rows[s] = s · dim + (0 … dim-1)``), or one Hessian piece ``ℓ_sᵀ W_s r_s``.
Column ``cols[s, m]`` receives a *run*: the rows ``rows[s, :]`` (increasing) with the values
``values[s, :, m]``. When no two runs of a column overlap in row range — so there are no duplicate entries —
the CSC matrix is the runs in (column, first row) order. Only the runs are sorted (one per sample and column,
a 34-fold fewer keys than entries for 34 states) and each block is written by one row-wise scatter through a
window view of the output. Overlapping runs (duplicate entries, interleaved rows) are not this module's case:
:meth:`BlockPattern.build` returns ``None`` and the caller goes through COO.

:class:`BlockPattern` keeps the placement, so a re-assembly with new values of the same blocks is only the
scatter, and the matrices share the memory of its ``indptr`` / ``indices`` (no new sparsity pattern).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.lib.stride_tricks import as_strided
from numpy.typing import NDArray


@dataclass(frozen=True)
class Block:
    """``values[s, k, m]`` at ``(rows[s, k], cols[s, m])``.

    Attributes
    ----------
    rows : ``(n_s, n_l)`` row indices, increasing along each sample.
    cols : ``(n_s, n_r)`` column indices.
    values : ``(n_s, n_l, n_r)``; broadcast views are fine.
    """

    rows: NDArray[np.intp]
    cols: NDArray[np.intp]
    values: NDArray

    @property
    def size(self) -> int:
        return self.rows.size * self.cols.shape[1]

    def coo(self) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray]:
        """Rows, columns and values of the entries (broadcast views, C order)."""
        shape = (self.rows.shape[0], self.rows.shape[1], self.cols.shape[1])
        return (np.broadcast_to(self.rows[:, :, None], shape), np.broadcast_to(self.cols[:, None, :], shape),
                np.broadcast_to(self.values, shape))


class BlockPattern:
    """Placement of the runs of a list of blocks in a canonical CSC matrix (see the module docstring).

    With ``drop_zeros`` an entry ``(k, m)`` of a block that is zero on every sample is not stored (the zero
    pattern of a constant weight, e.g. the off-diagonal of a diagonal ``R``): runs then hold the rows of the
    block's nonzero entries of their column, and columns with the same count are written together.
    """

    def __init__(self, shape: tuple[int, int], structure: list[tuple], placement: list[list[tuple]],
                 indptr: NDArray, indices: NDArray, drop_zeros: bool) -> None:
        self.shape, self.drop_zeros = shape, drop_zeros
        self._structure = structure
        self._placement = placement
        self.indptr, self.indices = indptr, indices

    @classmethod
    def build(cls, blocks: list[Block], shape: tuple[int, int], drop_zeros: bool = False) -> BlockPattern | None:
        """The placement, or ``None`` when runs of a column overlap or a block's rows do not increase."""
        blocks = [b for b in blocks if b.size]
        if any(b.rows.shape[1] > 1 and not np.all(np.diff(b.rows, axis=1) > 0) for b in blocks):
            return None
        n_rows, n_cols = shape
        masks = [_mask(b, drop_zeros) for b in blocks]
        # the runs of every block: columns m of the block that hold entries, their counts, first and last rows
        held = [np.flatnonzero(mask.any(axis=0)) for mask in masks]
        counts = [mask[:, m].sum(axis=0) for mask, m in zip(masks, held)]
        col = _concat([b.cols[:, m].ravel() for b, m in zip(blocks, held)])
        first = _concat([b.rows[:, mask[:, m].argmax(axis=0)].ravel() for b, mask, m in zip(blocks, masks, held)])
        last = _concat([b.rows[:, mask.shape[0] - 1 - mask[::-1, m].argmax(axis=0)].ravel()
                        for b, mask, m in zip(blocks, masks, held)])
        length = _concat([np.tile(c, b.rows.shape[0]) for b, c in zip(blocks, counts)])
        order = np.argsort(col.astype(np.int64) * n_rows + first)
        col_s, first_s, last_s = col[order], first[order], last[order]
        if np.any((col_s[1:] == col_s[:-1]) & (last_s[:-1] >= first_s[1:])):
            return None
        nnz = int(length.sum())
        itype = np.int32 if max(nnz, n_rows, n_cols) < np.iinfo(np.int32).max else np.int64
        start = np.empty(order.size, np.int64)
        start[order] = np.cumsum(length[order]) - length[order]
        indptr = np.zeros(n_cols + 1, itype)
        np.cumsum(np.bincount(col, weights=length, minlength=n_cols).astype(itype), out=indptr[1:])
        indices = np.empty(nnz, itype)
        placement, at = [], 0
        for b, mask, m, count in zip(blocks, masks, held, counts):
            starts = start[at:at + b.rows.shape[0] * m.size].reshape(b.rows.shape[0], m.size)
            at += starts.size
            rows = b.rows.astype(itype, copy=False)
            groups = []
            for c in np.unique(count):  # the runs of c entries: one scatter of width c
                j = np.flatnonzero(count == c)
                k = np.nonzero(mask[:, m[j]].T)[1].reshape(j.size, c)  # (run, entry) -> row k of the block
                dense = c == mask.shape[0] and j.size == mask.shape[1]
                groups.append((int(c), starts[:, j], None if dense else (k, m[j][:, None])))
                _windows(indices, int(c))[starts[:, j]] = rows[:, None, :] if dense else rows[:, k]
            placement.append(groups)
        structure = [(b.rows, b.cols, mask) for b, mask in zip(blocks, masks)]
        return cls(shape, structure, placement, indptr, indices, drop_zeros)

    def same_structure(self, blocks: list[Block], shape: tuple[int, int]) -> bool:
        blocks = [b for b in blocks if b.size]
        return (shape == self.shape and len(blocks) == len(self._structure)
                and all(np.array_equal(b.rows, r) and np.array_equal(b.cols, c)
                        and np.array_equal(_mask(b, self.drop_zeros), mask)
                        for b, (r, c, mask) in zip(blocks, self._structure)))

    def matrix(self, blocks: list[Block]) -> sp.csc_matrix:
        """The CSC matrix of ``blocks`` (the structure this pattern was built for, any values)."""
        blocks = [b for b in blocks if b.size]
        dtype = np.result_type(*(b.values for b in blocks)) if blocks else np.float64
        data = np.empty(self.indices.size, dtype)
        for b, groups in zip(blocks, self._placement):
            for width, starts, gather in groups:
                _windows(data, width)[starts] = np.swapaxes(b.values, 1, 2) if gather is None \
                    else b.values[:, gather[0], gather[1]]
        return sp.csc_matrix((data, self.indices, self.indptr), shape=self.shape)


def _mask(block: Block, drop_zeros: bool) -> NDArray[np.bool_]:
    """``(n_l, n_r)``: the entries of ``block`` to store (nonzero on some sample, or all)."""
    shape = block.values.shape[1:]
    if not drop_zeros:
        return np.ones(shape, bool)
    values = block.values[:1] if block.values.strides[0] == 0 else block.values
    return np.any(values != 0, axis=0)


def _concat(parts: list[NDArray]) -> NDArray:
    return np.concatenate(parts) if parts else np.zeros(0, np.intp)


def _windows(out: NDArray, width: int) -> NDArray:
    """Writable view ``(out.size - width + 1, width)`` whose row ``i`` is ``out[i:i + width]``: fancy-indexing
    its rows scatters runs of ``width`` consecutive entries at once."""
    return as_strided(out, shape=(max(out.size - width + 1, 0), width), strides=(out.itemsize, out.itemsize),
                      writeable=True)
