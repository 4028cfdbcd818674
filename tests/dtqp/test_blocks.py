"""Direct CSC placement of per-sample blocks (dtqp.blocks) against scipy's COO conversion."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from dtqp.blocks import Block, BlockPattern
from dtqp.layout import Layout


def _reference(blocks, shape):
    rows, cols, vals = zip(*(b.coo() for b in blocks))
    m = sp.coo_matrix((np.concatenate([v.ravel() for v in vals]),
                       (np.concatenate([r.ravel() for r in rows]), np.concatenate([c.ravel() for c in cols]))),
                      shape=shape).tocsc()
    m.sum_duplicates()
    return m


def _assert_same(m, ref):
    """Equal, canonical, and no stored entry that is not in the reference pattern."""
    assert m.has_canonical_format and m.shape == ref.shape
    assert abs(m - ref).max() == 0
    assert m.nnz == ref.nnz and np.array_equal(m.indptr, ref.indptr) and np.array_equal(m.indices, ref.indices)


@pytest.mark.parametrize("ordering", ["blocked", "interleaved"])
def test_defect_like_blocks_equal_the_coo_matrix(rng, ordering):
    """Rows s·dim + i against x_k, x_{k+1}, u_k and a parameter shared by every sample, plus one more row group
    below (a fixed initial state): the layout of TR defect rows."""
    nt, nx, nu = 9, 3, 2
    lay = Layout.build(nt, nx, nu, 1, False, ordering)
    ns = nt - 1
    rows = np.arange(ns * nx).reshape(ns, nx)
    blocks = [Block(rows, lay.x[:-1], rng.normal(size=(ns, nx, nx))),
              Block(rows, lay.x[1:], np.broadcast_to(np.eye(nx), (ns, nx, nx))),
              Block(rows, lay.u[:-1], rng.normal(size=(ns, nx, nu))),
              Block(rows, np.broadcast_to(lay.p, (ns, 1)), rng.normal(size=(ns, nx, 1))),
              Block(ns * nx + np.arange(nx)[None, :], lay.x[:1], np.eye(nx)[None])]
    shape = (ns * nx + nx, lay.n)
    pattern = BlockPattern.build(blocks, shape)
    _assert_same(pattern.matrix(blocks), _reference(blocks, shape))
    # new values, same structure: only the values are scattered, into the same pattern arrays
    new = [Block(b.rows, b.cols, rng.normal(size=b.values.shape)) for b in blocks]
    assert pattern.same_structure(new, shape)
    m = pattern.matrix(new)
    _assert_same(m, _reference(new, shape))
    assert np.shares_memory(m.indices, pattern.indices)


def test_hessian_like_blocks_with_mirrors_and_zero_pattern(rng):
    """Node blocks (x, x), (u, u) and a cross term (x, u) with its mirror image, on the blocked layout, with a
    diagonal R and a zero row of the cross weight: entries zero on every sample are not stored."""
    nt, nx, nu = 7, 4, 2
    lay = Layout.build(nt, nx, nu, 0, False, "blocked")
    w = rng.uniform(0.5, 1.0, nt)[:, None, None]
    Q = rng.normal(size=(nx, nx))
    N = rng.normal(size=(nx, nu))
    N[1] = 0.0
    xu = w * N
    blocks = [Block(lay.x, lay.x, w * (Q + Q.T)), Block(lay.u, lay.u, w * np.diag([1.0, 2.0])),
              Block(lay.x, lay.u, xu), Block(lay.u, lay.x, np.swapaxes(xu, 1, 2))]
    shape = (lay.n, lay.n)
    m = BlockPattern.build(blocks, shape, drop_zeros=True).matrix(blocks)
    ref = _reference(blocks, shape)
    ref.eliminate_zeros()
    _assert_same(m, ref)
    assert abs(m - m.T).max() == 0
    kept = BlockPattern.build(blocks, shape).matrix(blocks)  # without drop_zeros the zeros stay stored
    assert kept.nnz == nt * (nx * nx + nu * nu + 2 * nx * nu) and abs(kept - ref).max() == 0
    # a zero pattern that changes is a different structure
    changed = blocks[:2] + [Block(lay.x, lay.u, w * rng.normal(size=(nx, nu)))] + blocks[3:]
    assert not BlockPattern.build(blocks, shape, drop_zeros=True).same_structure(changed, shape)


def test_complex_values(rng):
    rows = np.arange(6).reshape(3, 2)
    cols = np.array([[0, 3], [1, 4], [2, 5]])
    values = rng.normal(size=(3, 2, 2)) + 1j * rng.normal(size=(3, 2, 2))
    blocks = [Block(rows, cols, values)]
    m = BlockPattern.build(blocks, (6, 6)).matrix(blocks)
    assert m.dtype == complex
    _assert_same(m, _reference(blocks, (6, 6)))


def test_overlapping_runs_are_declined(rng):
    """Duplicate entries (two blocks on the same positions), interleaved runs of one column and rows that do
    not increase within a sample are not placed directly (the caller goes through COO)."""
    lay = Layout.build(5, 3, 1, 0, False, "blocked")
    values = rng.normal(size=(5, 3, 3))
    same = [Block(lay.x, lay.x, values), Block(lay.x, lay.x, values)]
    assert BlockPattern.build(same, (lay.n, lay.n)) is None
    # column x_{k+1} holding rows of x_k and x_{k+1}: interleaved in the blocked ordering
    interleaved = [Block(lay.x[1:], lay.x[1:], values[1:]), Block(lay.x[:-1], lay.x[1:], values[1:])]
    assert BlockPattern.build(interleaved, (lay.n, lay.n)) is None
    assert BlockPattern.build([Block(lay.x[:, ::-1], lay.x, values)], (lay.n, lay.n)) is None
    # the same couplings in the interleaved ordering do not overlap
    lay_i = Layout.build(5, 3, 1, 0, False, "interleaved")
    blocks = [Block(lay_i.x[1:], lay_i.x[1:], values[1:]), Block(lay_i.x[:-1], lay_i.x[1:], values[1:])]
    _assert_same(BlockPattern.build(blocks, (lay_i.n, lay_i.n)).matrix(blocks), _reference(blocks, (lay_i.n,) * 2))
