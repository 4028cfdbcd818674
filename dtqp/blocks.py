r"""CSC assembly of sparse matrices made of dense per-sample blocks, sorting runs instead of entries.

A :class:`Block` puts ``values[s, k, m]`` at ``(rows[s, k], cols[s, m])`` for every sample ``s``: the defect
rows of one variable block (``rows[s] = s · dim + (0 … dim-1)``), or one Hessian piece ``w_s ℓ_sᵀ M_s r_s``,
whose quadrature weights ``w_s`` a block may keep apart from a matrix that is the same on every sample.
Column ``cols[s, m]`` receives a *run*: the rows ``rows[s, :]`` (increasing) with the values
``values[s, :, m]``. When no two runs of a column overlap in row range — so there are no duplicate entries —
the CSC matrix is the runs in (column, first row) order. Only the runs are sorted (one per sample and column,
a 34-fold fewer keys than entries for 34 states) and each block is written by one row-wise scatter through a
window view of the output, or through one strided view when its runs are evenly spaced in it. Overlapping
runs (duplicate entries, interleaved rows) are not :meth:`BlockPattern.build`'s case: it returns ``None``.

:class:`StencilPattern` removes the overlaps where the blocks act on *tuples*: when the rows of every block
sample are one tuple of a partition of the row indices (a variable block ``x_k``, ``u_k``, ``p`` …), and its
columns one tuple of a partition of the columns, the contributions that reach one column tuple are summed into
one dense *stencil* of that tuple — its rows the union of the row tuples coupled to it, sorted — before
placing. A midpoint Hessian couples ``x_k`` with ``x_{k-1}, x_k, x_{k+1}`` through two intervals and the node
term; its column ``x_k`` is then one run instead of three interleaved, overlapping ones. Column tuples with
the same stencil shape form one stencil block (a class: interior nodes, the two ends, the parameters), so
the stencils are :class:`Block` s again and :class:`BlockPattern` places them. A class whose stencils are
evenly spaced in the CSC values (the interior nodes on a uniform layout) is summed in place there, one
stencil column at a time while it is in cache, and for constant matrices without forming the weighted blocks.
Every entry is the sum of its contributions in the order of the block list, so a block list that holds each
piece with its mirror image (as :func:`dtqp.affine.quadratic_blocks` gives them) sums to an exactly symmetric
matrix.

:class:`BlockPattern` and :class:`StencilPattern` keep the placement, so a re-assembly with new values of the
same blocks is only the sums and the scatter, and the matrices share the memory of the pattern's ``indptr`` /
``indices`` (no new sparsity pattern).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.lib.stride_tricks import as_strided
from numpy.typing import NDArray


@dataclass(frozen=True)
class Block:
    """``weights[s] · values[s, k, m]`` at ``(rows[s, k], cols[s, m])``.

    Attributes
    ----------
    rows : ``(n_s, n_l)`` row indices, increasing along each sample.
    cols : ``(n_s, n_r)`` column indices.
    values : ``(n_s, n_l, n_r)``; broadcast views are fine.
    weights : ``(n_s,)`` per-sample factors (quadrature weights), or ``None`` for ones. Kept apart, the
        product of a weight and a matrix that is the same on every sample is formed only where it is stored.
    """

    rows: NDArray[np.intp]
    cols: NDArray[np.intp]
    values: NDArray
    weights: NDArray | None = None

    @property
    def size(self) -> int:
        return self.rows.size * self.cols.shape[1]

    def entries(self, samples: slice | NDArray[np.intp] = slice(None), columns: slice = slice(None)) -> NDArray:
        """The entries ``(n_s, n_l, n_r)`` of ``samples`` and block columns ``columns``, weights applied."""
        values = self.values[samples][:, :, columns]
        return values if self.weights is None else self.weights[samples][:, None, None] * values

    def coo(self) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray]:
        """Rows, columns and values of the entries (broadcast views, C order)."""
        shape = (self.rows.shape[0], self.rows.shape[1], self.cols.shape[1])
        return (np.broadcast_to(self.rows[:, :, None], shape), np.broadcast_to(self.cols[:, None, :], shape),
                np.broadcast_to(self.entries(), shape))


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
    def build(cls, blocks: list[Block], shape: tuple[int, int], drop_zeros: bool = False,
              masks: list[NDArray[np.bool_]] | None = None, single_runs: bool = False) -> BlockPattern | None:
        """The placement, or ``None`` when runs of a column overlap or a block's rows do not increase.

        ``masks`` (with ``drop_zeros``): the ``(n_l, n_r)`` entries of each block to store, instead of those
        nonzero on some sample. ``single_runs``: the caller knows that the rows of every block increase and that
        no column receives two runs (stencils), so each run starts its column and nothing is checked or sorted.
        """
        if masks is None:
            blocks = [b for b in blocks if b.size]
            masks = [_mask(b, drop_zeros) for b in blocks]
        else:
            blocks, masks = [b for b in blocks if b.size], [m for b, m in zip(blocks, masks) if b.size]
        if not single_runs and any(b.rows.shape[1] > 1 and not np.all(np.diff(b.rows, axis=1) > 0) for b in blocks):
            return None
        n_rows, n_cols = shape
        # the runs of every block: columns m of the block that hold entries, their counts, first and last rows
        held = [np.flatnonzero(mask.any(axis=0)) for mask in masks]
        counts = [mask[:, m].sum(axis=0) for mask, m in zip(masks, held)]
        col = _concat([b.cols[:, m].ravel() for b, m in zip(blocks, held)])
        length = _concat([np.tile(c, b.rows.shape[0]) for b, c in zip(blocks, counts)])
        if not single_runs:
            first = _concat([b.rows[:, mask[:, m].argmax(axis=0)].ravel()
                             for b, mask, m in zip(blocks, masks, held)])
            last = _concat([b.rows[:, mask.shape[0] - 1 - mask[::-1, m].argmax(axis=0)].ravel()
                            for b, mask, m in zip(blocks, masks, held)])
            order = np.argsort(col.astype(np.int64) * n_rows + first)
            col_s, first_s, last_s = col[order], first[order], last[order]
            if np.any((col_s[1:] == col_s[:-1]) & (last_s[:-1] >= first_s[1:])):
                return None
        nnz = int(length.sum())
        itype = np.int32 if max(nnz, n_rows, n_cols) < np.iinfo(np.int32).max else np.int64
        indptr = np.zeros(n_cols + 1, itype)
        np.cumsum(np.bincount(col, weights=length, minlength=n_cols).astype(itype), out=indptr[1:])
        if single_runs:
            start = indptr[col].astype(np.int64)
        else:
            start = np.empty(order.size, np.int64)
            start[order] = np.cumsum(length[order]) - length[order]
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
                spacing = _spacing(starts[:, j]) if dense else None
                groups.append((int(c), starts[:, j], None if dense else (k, m[j][:, None]), spacing))
                if spacing is None:
                    _windows(indices, int(c))[starts[:, j]] = rows[:, None, :] if dense else rows[:, k]
                else:
                    _box(indices, int(c), *spacing, (rows.shape[0], j.size))[...] = rows[:, :, None]
            placement.append(groups)
        structure = [(b.rows, b.cols, mask) for b, mask in zip(blocks, masks)]
        return cls(shape, structure, placement, indptr, indices, drop_zeros)

    def same_structure(self, blocks: list[Block], shape: tuple[int, int],
                       masks: list[NDArray[np.bool_]] | None = None) -> bool:
        if masks is None:
            blocks = [b for b in blocks if b.size]
            masks = [_mask(b, self.drop_zeros) for b in blocks]
        else:
            blocks, masks = [b for b in blocks if b.size], [m for b, m in zip(blocks, masks) if b.size]
        return (shape == self.shape and len(blocks) == len(self._structure)
                and all(np.array_equal(b.rows, r) and np.array_equal(b.cols, c) and np.array_equal(m, mask)
                        for b, m, (r, c, mask) in zip(blocks, masks, self._structure)))

    def matrix(self, blocks: list[Block]) -> sp.csc_matrix:
        """The CSC matrix of ``blocks`` (the structure this pattern was built for, any values)."""
        blocks = [b for b in blocks if b.size]
        data = np.empty(self.indices.size, _dtype(blocks))
        for i, b in enumerate(blocks):
            self.write(data, i, b.entries())
        return sp.csc_matrix((data, self.indices, self.indptr), shape=self.shape)

    def write(self, data: NDArray, index: int, entries: NDArray) -> None:
        """Place the entries ``(n_s, n_l, n_r)`` of block ``index`` in the CSC values ``data``."""
        for width, starts, gather, _ in self._placement[index]:
            _windows(data, width)[starts] = np.swapaxes(entries, 1, 2) if gather is None \
                else entries[:, gather[0], gather[1]]

    def box(self, index: int, data: NDArray) -> NDArray | None:
        """The entries of block ``index`` as a writable view ``(n_s, n_l, n_r)`` of the CSC values ``data``, when
        they are all stored and their runs are evenly spaced (:func:`_spacing`); else ``None``."""
        groups = self._placement[index]
        if len(groups) != 1 or groups[0][3] is None:
            return None
        width, starts, _, spacing = groups[0]
        return _box(data, width, *spacing, starts.shape)


def _spacing(starts: NDArray) -> tuple[int, int, int] | None:
    """``(first, per_sample, per_column)`` when the run starts ``(n_s, n_r)`` of a block are
    ``first + s · per_sample + m · per_column``, else ``None``."""
    ns, nr = starts.shape
    step_s = int(starts[1, 0] - starts[0, 0]) if ns > 1 else 0
    step_c = int(starts[0, 1] - starts[0, 0]) if nr > 1 else 0
    if not np.array_equal(starts, starts[0, 0] + step_s * np.arange(ns)[:, None] + step_c * np.arange(nr)):
        return None
    return int(starts[0, 0]), step_s, step_c


def _box(out: NDArray, width: int, first: int, per_sample: int, per_column: int, shape: tuple[int, int]) -> NDArray:
    """Writable view ``(n_s, width, n_r)`` of ``out``: the runs of ``width`` entries from ``first + s · per_sample
    + m · per_column``."""
    size = out.itemsize
    return as_strided(out[first:], shape=(shape[0], width, shape[1]), strides=(per_sample * size, size,
                                                                                per_column * size), writeable=True)


#: Stencil entries summed in place per chunk of stencil columns (a few hundred kB, to stay in cache).
_CHUNK = 1 << 16


@dataclass(frozen=True)
class _Sum:
    """Add ``values[samples]`` of block ``block`` to ``stencil[at, rows]`` of class ``cls`` (slices when they are
    arithmetic, else index arrays). ``at`` repeats a stencil when samples share one (a parameter's column
    gets every sample of a node term): an ``int`` when all do, whose samples are summed first."""

    block: int
    cls: int
    samples: slice | NDArray[np.intp]
    at: int | slice | NDArray[np.intp]
    rows: slice | NDArray[np.intp]


class StencilPattern:
    """Blocks on tuples summed into one stencil per column tuple, then placed (see the module docstring).

    The stencil of a column tuple holds the row tuples of every block sample on it; the stencils of a class
    (column tuples of the same width whose row tuples, in order of their first row, have the same widths and
    interleave the same way) form one :class:`Block` of shape ``(n_class, n_l, n_r)``. With ``drop_zeros`` a
    stencil entry is stored when some block entry summed into it is nonzero on some sample (a structural
    union: a pattern with its mirror image stays symmetric, whatever the sums cancel), and a block sample
    that is zero everywhere (a node of zero quadrature weight) contributes nothing, not even its pattern.
    """

    def __init__(self, shape: tuple[int, int], drop_zeros: bool, structure: list[tuple], sums: list[_Sum],
                 stencils: list[tuple[NDArray, NDArray]], masks: list[NDArray[np.bool_]]) -> None:
        self.shape, self.drop_zeros = shape, drop_zeros
        self._structure = structure
        self._stencils = stencils  # (rows, cols) of every class
        self._class_sums = [[s for s in sums if s.cls == c] for c in range(len(stencils))]  # each in order
        self._first = [_first_sums(class_sums, R.shape[1]) for class_sums, (R, _) in zip(self._class_sums, stencils)]
        # the placement of the stencils: their structure alone (the masks with drop_zeros, else every entry)
        shells = [Block(R, C, np.broadcast_to(np.zeros(()), (R.shape[0], R.shape[1], C.shape[1])))
                  for R, C in stencils]
        self._inner = BlockPattern.build(shells, shape, drop_zeros,
                                         masks if drop_zeros else [np.ones(m.shape, bool) for m in masks],
                                         single_runs=True)

    @property
    def indptr(self) -> NDArray:
        return self._inner.indptr

    @property
    def indices(self) -> NDArray:
        return self._inner.indices

    @classmethod
    def build(cls, blocks: list[Block], shape: tuple[int, int], drop_zeros: bool = False) -> StencilPattern | None:
        """The stencils, or ``None`` when the block rows or columns are not tuples of a partition, or when no two
        block samples share a column tuple (then there is nothing to sum: place the blocks as they are)."""
        blocks = [b for b in blocks if b.size]
        n_rows, n_cols = shape
        row_tuples = _tuples([b.rows for b in blocks], n_rows) if blocks else None
        col_tuples = _tuples([b.cols for b in blocks], n_cols) if row_tuples is not None else None
        if col_tuples is None:
            return None
        # the block samples that hold a nonzero (with drop_zeros): a sample that is zero everywhere, e.g. a node
        # of zero quadrature weight, adds nothing and must not make its variables look coupled
        known: dict[int, np.floating | None] = {}
        factored = [_factored_zeros(b, known) for b in blocks]
        live = [np.flatnonzero(_live(b, f)) if drop_zeros else np.arange(b.rows.shape[0])
                for b, f in zip(blocks, factored)]
        sizes = np.array([idx.size for idx in live])
        c_first = _concat([b.cols[idx, 0] for b, idx in zip(blocks, live)]).astype(np.int64)
        r_first = _concat([b.rows[idx, 0] for b, idx in zip(blocks, live)]).astype(np.int64)
        r_width = np.repeat([b.rows.shape[1] for b in blocks], sizes)
        c_width = np.repeat([b.cols.shape[1] for b in blocks], sizes)
        # column tuples in order of their first column, and the tuple of every sample (a rank, without sorting)
        present = np.zeros(n_cols, bool)
        present[c_first] = True
        firsts = np.flatnonzero(present)
        tup = (np.cumsum(present) - 1)[c_first]
        if firsts.size == c_first.size:
            return None
        n_tup = firsts.size
        width = np.zeros(n_tup, np.int64)
        width[tup] = c_width
        # the row tuples of every stencil, in order of their first row, and where each starts in its stencil
        pairs, pair = np.unique(tup * n_rows + r_first, return_inverse=True)
        pair_tup = pairs // n_rows
        pair_width = np.zeros(pairs.size, np.int64)
        pair_width[pair] = r_width
        n_pairs = np.bincount(pair_tup, minlength=n_tup)
        length = np.bincount(pair_tup, pair_width, minlength=n_tup).astype(np.int64)  # rows of every stencil
        first_pair = np.cumsum(n_pairs) - n_pairs
        before = np.cumsum(pair_width) - pair_width
        offset = before - before[first_pair][pair_tup]  # first row of the pair within its stencil
        rank = np.arange(pairs.size) - first_pair[pair_tup]
        # the rows of every stencil, stencil after stencil: the rows of its row tuples in order
        members_r, where_r = row_tuples
        at_pair = np.repeat(where_r[pairs % n_rows] - before, pair_width)
        flat = members_r[at_pair + np.arange(at_pair.size)]
        flat_start = np.cumsum(length) - length
        members_c, where_c = col_tuples
        # classes: column tuples with the same width, stencil length and widths of the row tuples (a digest)
        signature = np.stack([width, length, n_pairs, np.bincount(pair_tup, (rank + 1) * pair_width, n_tup)], 1)
        label = _row_labels(signature)
        start = np.cumsum(sizes) - sizes
        for attempt in range(2):  # the second splits classes whose stencils interleave their tuples differently
            klass, at, members = _classes(label)
            stencils = [(flat[flat_start[m][:, None] + np.arange(length[m[0]])],
                         members_c[where_c[firsts[m]][:, None] + np.arange(width[m[0]])]) for m in members]
            order = [np.argsort(R[0], kind="stable") for R, _ in stencils]
            ordered = [R[:, o] for (R, _), o in zip(stencils, order)]
            uniform = [R.shape[1] < 2 or bool(np.all(R[:, 1:] > R[:, :-1])) for R in ordered]
            if all(uniform):
                break
            if attempt:
                return None
            for c, ok in enumerate(uniform):
                if not ok:  # label the column tuples of this class by the order of their stencil rows
                    R = stencils[c][0]
                    sub = np.unique(np.argsort(R, axis=1, kind="stable"), axis=0, return_inverse=True)[1].ravel()
                    label[members[c]] = label.max() + 1 + sub
        position = [np.argsort(o) for o in order]  # stencil row (tuple order) -> its place among sorted rows
        sums, masks = [], [np.zeros((R.shape[1], C.shape[1]), bool) for R, C in stencils]
        block_masks = [_mask(block, drop_zeros, f) for block, f in zip(blocks, factored)]
        for b, (block, mask) in enumerate(zip(blocks, block_masks)):
            if not sizes[b]:
                continue
            j = slice(start[b], start[b] + sizes[b])
            cb, ab, ob = klass[tup[j]], at[tup[j]], offset[pair[j]]
            key = cb.astype(np.int64) * (ob.max() + 1) + ob
            for k in np.unique(key):
                sel = np.flatnonzero(key == k)
                c, o = int(cb[sel[0]]), int(ob[sel[0]])
                samples = live[b][sel]
                rows = position[c][o:o + block.rows.shape[1]]
                masks[c][rows] |= mask
                targets = ab[sel]
                if targets.size > 1 and targets[0] == targets[-1] and np.all(targets == targets[0]):
                    targets = int(targets[0])
                sums.append(_Sum(b, c, _as_slice(samples, increasing=True),
                                 targets if isinstance(targets, int) else _as_slice(targets), _as_slice(rows)))
        stencils = [(R, C) for R, (_, C) in zip(ordered, stencils)]
        structure = [(b.rows, b.cols, (mask, idx) if drop_zeros else None)
                     for b, mask, idx in zip(blocks, block_masks, live)]
        return cls(shape, drop_zeros, structure, sums, stencils, masks)

    def same_structure(self, blocks: list[Block], shape: tuple[int, int]) -> bool:
        blocks = [b for b in blocks if b.size]
        return (shape == self.shape and len(blocks) == len(self._structure)
                and all(np.array_equal(b.rows, r) and np.array_equal(b.cols, c)
                        and (zeros is None or (np.array_equal(_mask(b, True), zeros[0])
                                               and np.array_equal(np.flatnonzero(_live(b)), zeros[1])))
                        for b, (r, c, zeros) in zip(blocks, self._structure)))

    def matrix(self, blocks: list[Block]) -> sp.csc_matrix:
        """The CSC matrix of ``blocks`` (the structure this pattern was built for, any values).

        The stencils of a class whose entries are evenly spaced in the CSC values (:meth:`BlockPattern.box`) are
        summed in place there, a chunk of stencil columns at a time while the chunk is in cache; the others are
        summed into an array and then placed.
        """
        blocks = [b for b in blocks if b.size]
        dtype = _dtype(blocks)
        data = np.zeros(self._inner.indices.size, dtype)
        constant = [_constant_factors(b) for b in blocks]
        for c, ((R, C), sums) in enumerate(zip(self._stencils, self._class_sums)):
            box = self._inner.box(c, data)
            if box is None:
                out = np.zeros((R.shape[0], R.shape[1], C.shape[1]), dtype)
                _add_sums(out, sums, blocks)
                self._inner.write(data, c, out)
            elif self._first[c] is not None and all(constant[s.block] for s in sums):
                _sum_in_place(box, *self._first[c], blocks)
            elif all(isinstance(s.at, slice) for s in sums):
                width = max(1, _CHUNK // R.size)
                for j in range(0, C.shape[1], width):
                    _add_sums(box[:, :, j:j + width], sums, blocks, slice(j, j + width))
            else:
                _add_sums(box, sums, blocks)
        return sp.csc_matrix((data, self._inner.indices, self._inner.indptr), shape=self.shape)


def _first_sums(sums: list[_Sum], n_rows: int) -> tuple[list[_Sum], list[_Sum]] | None:
    """The sums of one class split into those that come first on all their stencil rows (so they hold distinct
    rows) and the others, each in their order; ``None`` unless every sum is on a slice of stencils."""
    if not all(isinstance(s.at, slice) for s in sums):
        return None
    seen = np.zeros(n_rows, bool)
    first: list[_Sum] = []
    rest: list[_Sum] = []
    for s in sums:
        (rest if seen[s.rows].any() else first).append(s)
        seen[s.rows] = True
    return first, rest


def _constant_factors(block: Block) -> bool:
    """Whether the values of ``block`` are the same on every sample and, with its weights, finite."""
    return block.values.strides[0] == 0 and bool(np.all(np.isfinite(block.values[0]))) and (
        block.weights is None or bool(np.all(np.isfinite(block.weights))))


def _sum_in_place(box: NDArray, first: list[_Sum], rest: list[_Sum], blocks: list[Block]) -> None:
    """The stencils ``box`` ``(n_m, n_l, n_r)`` of one class whose blocks have constant values
    (:func:`_constant_factors`), one stencil column at a time: the first sums on their rows together are the outer
    product of per-entry weights ``W (n_m, n_l)`` and the column of a matrix ``P (n_l, n_r)`` of their values
    (zero on the rows and stencils they do not reach), written at once; the other sums are added to it in order.
    Every entry is then the sum of its products ``w_s · v`` in the order of the sums (a ``W · 0`` start changes
    no value, only the sign of a zero)."""
    n_m, n_l, n_r = box.shape
    weights = [blocks[s.block].weights for s in first if blocks[s.block].weights is not None]
    W = np.zeros((n_m, n_l), np.result_type(*weights, np.float64))
    P = np.zeros((n_l, n_r), box.dtype)
    for s in first:
        block = blocks[s.block]
        W[s.at, s.rows] = 1.0 if block.weights is None else block.weights[s.samples][:, None]
        P[s.rows] = block.values[0]
    # the other sums, consecutive ones on the same stencils and rows chained: (t + a) + b, one pass over t
    later: list[tuple[slice, slice, list]] = []
    for s in rest:
        block = blocks[s.block]
        term = (None if block.weights is None else block.weights[s.samples][:, None], block.values[0])
        if later and (later[-1][0], later[-1][1]) == (s.at, s.rows):
            later[-1][2].append(term)
        else:
            later.append((s.at, s.rows, [term]))
    for j in range(n_r):
        plane = box[:, :, j]
        np.multiply(W, P[:, j], out=plane)
        for at, rows, terms in later:
            target = plane[at, rows]
            parts = (v[:, j] if w is None else w * v[:, j] for w, v in terms)
            if len(terms) == 1:
                target += next(parts)
            else:
                total = target + next(parts)
                for part in parts:
                    total += part
                target[...] = total


def _add_sums(out: NDArray, sums: list[_Sum], blocks: list[Block], columns: slice = slice(None)) -> None:
    """Add the entries of ``sums`` (of one class), in their order, to the stencils ``out`` (the stencil columns
    ``columns`` of the class)."""
    for s in sums:
        v = blocks[s.block].entries(s.samples, columns)
        if isinstance(s.at, int):
            out[s.at, s.rows] += v.sum(axis=0)
        elif isinstance(s.at, slice):
            out[s.at, s.rows] += v
        elif np.unique(s.at).size == s.at.size:
            out[s.at[:, None], s.rows] += v
        else:  # some samples share a stencil, others not
            rows = np.arange(out.shape[1])[s.rows]
            np.add.at(out, (s.at[:, None], rows), v)


def _tuples(arrays: list[NDArray[np.intp]], n: int) -> tuple[NDArray[np.int64], NDArray[np.int64]] | None:
    """The tuples when the rows of ``arrays`` (``(n_s, width)`` each) are tuples of one partition of
    ``range(n)`` — every index in one tuple only, always at the same position of it — else ``None``.

    Returns ``(members, where)``: the indices tuple after tuple, each in its order, and for the first index
    ``f`` of a tuple ``where[f]``, the position of its tuple in ``members``.
    """
    unique = _distinct_rows(arrays)
    if any(a.size and (a.min() < 0 or a.max() >= n) for a in unique):
        return None
    bits = max(a.shape[1] for a in unique).bit_length()  # code = first index << bits | position
    code = np.full(n, -1, np.int64)
    width = np.zeros(n, np.int64)
    codes = [(a[:, :1].astype(np.int64) << bits) | np.arange(a.shape[1]) for a in unique]
    for a, c in zip(unique, codes):  # an index's tuple (its first index) and position in it, and every width
        code[a] = c
        width[a[:, 0]] = a.shape[1]
    if not all(np.array_equal(code[a], c) and np.all(width[a[:, 0]] == a.shape[1]) for a, c in zip(unique, codes)):
        return None
    # tuples in order of their first index, each in its order: index i goes to the start of its tuple plus its
    # position in it (no sort)
    used = np.flatnonzero(code >= 0)
    start = np.cumsum(width) - width
    members = np.empty(used.size, np.int64)
    c = code[used]
    members[start[c >> bits] + (c & ((1 << bits) - 1))] = used
    where = np.zeros(n, np.int64)
    firsts = np.flatnonzero(width)
    where[firsts] = start[firsts]
    return members, where


def _distinct_rows(arrays: list[NDArray]) -> list[NDArray]:
    """``arrays`` without repeats and without those whose rows are rows of another one in memory (the views
    ``x[:-1]``, ``x[1:]`` of a layout array ``x``): the same rows, read once."""
    unique = list({(a.__array_interface__["data"][0], a.shape, a.strides): a for a in arrays}.values())
    address = [a.__array_interface__["data"][0] for a in unique]

    def inside(i: int, j: int) -> bool:  # every row of unique[i] is a row of unique[j]
        a, b = unique[i], unique[j]
        if i == j or a.dtype != b.dtype or a.strides != b.strides or a.shape[1] != b.shape[1] or b.strides[0] <= 0:
            return False
        row, rest = divmod(address[i] - address[j], b.strides[0])
        return rest == 0 and 0 <= row and row + a.shape[0] <= b.shape[0]

    return [a for i, a in enumerate(unique) if not any(inside(i, j) for j in range(len(unique)))]


def _row_labels(a: NDArray) -> NDArray[np.intp]:
    """Labels ``0 …`` of the rows of an array ``(n, k)`` of non-negative integers (of any type), equal for equal
    rows, in the lexicographic order of the rows (``np.unique(a, axis=0)``'s, through one integer key when it
    fits)."""
    sizes = [int(col.max()) + 1 if col.size else 1 for col in a.T]
    if np.prod(np.array(sizes, dtype=float)) >= 2.0 ** 62:
        return np.unique(a, axis=0, return_inverse=True)[1].ravel()
    key = np.ravel_multi_index(tuple(a.T.astype(np.int64)), sizes)
    return np.unique(key, return_inverse=True)[1].ravel()


def _classes(label: NDArray[np.intp]) -> tuple[NDArray[np.intp], NDArray[np.intp], list[NDArray[np.intp]]]:
    """For labels of items: each item's class (labels renumbered 0 …), its place in the class, the members."""
    classes, klass = np.unique(label, return_inverse=True)
    klass = klass.ravel()
    order = np.argsort(klass, kind="stable")
    counts = np.bincount(klass, minlength=classes.size)
    at = np.empty(label.size, np.intp)
    at[order] = np.arange(label.size) - np.repeat(np.cumsum(counts) - counts, counts)
    return klass, at, np.split(order, np.cumsum(counts)[:-1])


def _as_slice(index: NDArray[np.intp], increasing: bool = False) -> slice | NDArray[np.intp]:
    """``index`` as a slice when it is an increasing arithmetic sequence, else itself (``increasing``: it is known
    to increase strictly, so that consecutive first and last entries make it a run)."""
    first = int(index[0])
    if index.size == 1:
        return slice(first, first + 1)
    step, last = int(index[1]) - first, int(index[-1])
    if step > 0 and last - first == step * (index.size - 1) and (
            (increasing and step == 1) or np.all(index[1:] - index[:-1] == step)):
        return slice(first, last + 1, step)
    return index


def _mask(block: Block, drop_zeros: bool, factored: bool | None = None) -> NDArray[np.bool_]:
    """``(n_l, n_r)``: the entries of ``block`` to store (nonzero on some sample, or all); ``factored``: the
    value of :func:`_factored_zeros` when known."""
    shape = block.values.shape[1:]
    if not drop_zeros:
        return np.ones(shape, bool)
    if _factored_zeros(block) if factored is None else factored:
        live = block.weights != 0
        if not live.any():
            return np.zeros(shape, bool)
        values = block.values[:1] if block.values.strides[0] == 0 else block.values[live]
    else:
        values = block.entries()
        values = values[:1] if values.strides[0] == 0 else values
    first = values[0] != 0
    return first if first.all() else np.any(values != 0, axis=0)  # no zero on the first sample: all stored


def _live(block: Block, factored: bool | None = None) -> NDArray[np.bool_]:
    """``(n_s,)``: the samples of ``block`` with a nonzero value (``factored`` as for :func:`_mask`)."""
    if not (_factored_zeros(block) if factored is None else factored):
        return _live_values(block.entries())
    return (block.weights != 0) & _live_values(block.values)


def _factored_zeros(block: Block, known: dict | None = None) -> bool:
    """Whether ``block`` has weights and an entry ``w_s · v_skm`` is zero exactly when ``w_s`` or ``v_skm`` is:
    finite factors whose smallest nonzero magnitudes have a product that does not underflow. ``known``: the
    smallest magnitudes of weights already seen, by the identity of their array (blocks share weights)."""
    if block.weights is None:
        return False
    known = {} if known is None else known
    if id(block.weights) not in known:
        known[id(block.weights)] = _smallest_magnitude(block.weights)
    low = [known[id(block.weights)],
           _smallest_magnitude(block.values[:1] if block.values.strides[0] == 0 else block.values)]
    if None in low:
        return False
    return bool(low[0] * low[1] >= np.finfo(np.result_type(*low)).tiny) if np.isfinite(low[0] * low[1]) else True


def _smallest_magnitude(a: NDArray) -> np.floating | None:
    """The smallest nonzero magnitude of the real and imaginary parts of ``a`` (``inf`` when all are zero), or
    ``None`` when one is not finite."""
    parts = np.abs(np.stack([a.real, a.imag])) if np.iscomplexobj(a) else np.abs(a)
    if not np.isfinite(parts.max(initial=0.0)):
        return None
    low = parts.min(initial=np.inf)
    return low if low > 0 else parts.min(where=parts > 0, initial=np.inf)


def _live_values(values: NDArray) -> NDArray[np.bool_]:
    """``(n_s,)``: the samples of ``values`` ``(n_s, n_l, n_r)`` with a nonzero entry."""
    if values.strides[0] == 0:
        return np.full(values.shape[0], bool(np.any(values[0])))
    return np.any(values.reshape(values.shape[0], -1), axis=1)  # truth of the values: no temporary array


def _dtype(blocks: list[Block]) -> np.dtype:
    """The type of the entries of ``blocks``, weights applied."""
    factors = [b.values for b in blocks] + [b.weights for b in blocks if b.weights is not None]
    return np.result_type(*factors) if factors else np.dtype(np.float64)


def _concat(parts: list[NDArray]) -> NDArray:
    return np.concatenate(parts) if parts else np.zeros(0, np.intp)


def _windows(out: NDArray, width: int) -> NDArray:
    """Writable view ``(out.size - width + 1, width)`` whose row ``i`` is ``out[i:i + width]``: fancy-indexing
    its rows scatters runs of ``width`` consecutive entries at once."""
    return as_strided(out, shape=(max(out.size - width + 1, 0), width), strides=(out.itemsize, out.itemsize),
                      writeable=True)
