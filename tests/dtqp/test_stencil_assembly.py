"""The stencil Hessian of midpoint quadratures (HS, RK4 with CQHS) against a dense sum of its blocks, exactly.

The stencils sum every entry's contributions in the order of the block list (in place in the CSC values when
their layout allows, with the quadrature weights kept apart from constant matrices). A dense matrix that adds
the blocks' weighted entries one block after the other in that order is then equal to it bit for bit, on a
uniform mesh with constant data (the in-place path) and on a user mesh with time-varying data.
"""
from __future__ import annotations

import numpy as np
import pytest

import dtqp
from dtqp.affine import quadratic_blocks
from dtqp.blocks import Block, StencilPattern, _live, _mask
from dtqp.defects import Discretization

NX, NU = 4, 2


def _problem(rng, time_varying: bool) -> dtqp.LQProblem:
    A0 = rng.normal(size=(NX, NX))
    B0 = rng.normal(size=(NX, NU))
    L = rng.normal(size=(NX, NX))
    A = (lambda t: A0 + np.sin(t)[:, None, None] * np.eye(NX)) if time_varying else A0
    B = (lambda t: B0 * (1 + t[:, None, None])) if time_varying else B0
    return dtqp.LQProblem(0.0, 2.0, A=A, B=B, n_states=NX, n_controls=NU,
                          lagrange=[("x", "x", L @ L.T), ("u", "u", np.diag([1.0, 2.0])),
                                    ("x", "u", rng.normal(size=(NX, NU))), ("1", "x", rng.normal(size=(1, NX)))],
                          mayer=[("xf", "xf", np.eye(NX))])


def _hessian_blocks(tr: dtqp.transcription.Transcription, problem: dtqp.LQProblem) -> list[Block]:
    """The Hessian blocks of the transcription, in the order it assembles them."""
    disc = Discretization(problem, tr.t)
    w_nodes, w_mid = tr.quadrature.weights(tr.t)
    samples = [(tr.t, w_nodes, tr._node_maps()), (disc.tm, w_mid, tr._midpoint_maps(disc))]
    terms = [(maps, term, w, times) for times, w, maps in samples for term in problem.lagrange]
    terms += [(tr._boundary_maps(), term, np.ones(1), tr.t[:1]) for term in problem.mayer]
    return [block for maps, term, w, times in terms
            for block in quadratic_blocks(maps[term.left], maps[term.right], w, term.matrix(times),
                                          term.left == term.right)[0]]


def _dense_in_order(blocks: list[Block], n: int) -> np.ndarray:
    D = np.zeros((n, n))
    for b in blocks:
        rows, cols, values = (np.ascontiguousarray(a) for a in b.coo())
        np.add.at(D, (rows.ravel(), cols.ravel()), values.ravel())
    return D


@pytest.mark.parametrize("defects", ["HS", "RK4"])
@pytest.mark.parametrize("ordering", ["blocked", "interleaved"])
@pytest.mark.parametrize("time_varying", [False, True])
def test_stencil_hessian_equals_the_blocks_summed_in_order(rng, defects, ordering, time_varying):
    problem = _problem(rng, time_varying)
    mesh = np.sort(np.concatenate([[0.0, 2.0], rng.uniform(0.0, 2.0, 10)])) if time_varying else None
    tr = dtqp.transcribe(problem, nt=None if time_varying else 40, defects=defects, quadrature="CQHS", mesh=mesh,
                         ordering=ordering)
    assert isinstance(tr._patterns["H"], StencilPattern)
    H = tr.qp.H
    D = _dense_in_order(_hessian_blocks(tr, problem), tr.layout.n)
    assert np.array_equal(H.toarray(), D)
    assert H.has_canonical_format and abs(H - H.T).max() == 0
    again = tr.assemble(problem).H  # the cached pattern: the same values, the pattern's arrays
    assert np.array_equal(again.data, H.data) and np.shares_memory(again.indices, tr._patterns["H"].indices)


@pytest.mark.parametrize("case", ["zero weight", "underflow"])
def test_weighted_blocks_equal_their_products(case):
    """A block with its weights kept apart has the zero pattern, the live samples and, summed into stencils with
    a neighbouring block, the matrix of the block of its products: with a zero weight, and when the products of
    nonzero factors underflow to zero (then the pattern is read from the products)."""
    rows = np.array([[0, 1], [2, 3], [4, 5]])
    matrix = np.array([[1.0, 0.0], [2.0, 3.0]])
    if case == "zero weight":
        weights, values = np.array([0.5, 0.0, 2.0]), np.broadcast_to(matrix, (3, 2, 2))
    else:
        weights, values = np.array([1e-300, 1.0, 2.0]), matrix * np.array([1e-30, 1.0, 1.0])[:, None, None]
    weighted = Block(rows, rows, values, weights)
    product = Block(rows, rows, weights[:, None, None] * values)
    assert np.array_equal(_mask(weighted, True), _mask(product, True))
    assert np.array_equal(_live(weighted), _live(product))
    assert _live(product).tolist() == [case != "underflow", case != "zero weight", True]
    # rows 2-5 of columns 0-3: the neighbouring sample's tuple, summed into the same stencils
    shifted = Block(rows[:2] + 2, rows[:2], np.broadcast_to(matrix, (2, 2, 2)))
    a = StencilPattern.build([weighted, shifted], (6, 6), drop_zeros=True).matrix([weighted, shifted])
    b = StencilPattern.build([product, shifted], (6, 6), drop_zeros=True).matrix([product, shifted])
    assert np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices)
    assert np.array_equal(a.data, b.data)
