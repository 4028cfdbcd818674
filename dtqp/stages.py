r"""The stage view of a transcribed QP: what a stage-wise (Riccati) solver needs, read off the QP itself.

:class:`StageStructure` is the hook: a small descriptor that :class:`~dtqp.transcription.Transcription` attaches
to every :class:`~dtqp.qp.QPData` it builds (``qp.structure``). It holds no matrices, only the variable
:class:`~dtqp.layout.Layout` (which entries of ``z`` are ``x_k, u_k, um_k, p``) and the defect method, so it
costs nothing to build and cannot disagree with the QP. :func:`dtqp.solve` carries it over to the equilibrated
QP it hands to the backend, together with the :class:`~dtqp.scaling.ScaledQP` that maps between the two
(``source`` / ``scaling``): a stage-wise solver then eliminates on the *unscaled* stage data (exact
elimination does not need equilibration) and returns its point in the coordinates of the QP it was given.
Backends that do not know the field ignore it.

:class:`StageMap` turns a QP with that structure into dense stage blocks (:class:`StageData`): every stored entry
of ``H``, ``f``, ``A_eq``, ``b_eq`` is assigned to the mesh interval whose variables it couples and to its
position in the stage vector ``w_k = (x_k, u_k, p, 1, ν, u_{k+1}, um_k)`` (see :class:`StageDims`); entries
that couple variables of different intervals make the QP unsupported (:class:`UnsupportedStructure`, with the
reason). The assignment is a pure function of the sparsity pattern and the layout, so it is computed once
(vectorized over entries) and reused while the pattern stays the same; each extraction is then a handful of
scatters of ``H.data`` and ``A_eq.data``. Reading the blocks off the QP, rather than rebuilding them from the
problem, means the stage sweep solves exactly the QP that is certified, for any defect method and quadrature.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from .layout import Layout

if TYPE_CHECKING:
    from .qp import QPData
    from .scaling import ScaledQP


@dataclass(frozen=True)
class StageStructure:
    """Stage structure of a single-phase one-step transcription (see the module docstring).

    Attributes
    ----------
    layout : index map of ``z`` (``x (n_points, n_states)``, ``u``, ``um``, ``p``).
    method : registry name of the defect method (all registered methods are one-step: each defect involves
        ``x_k, x_{k+1}, u_k, u_{k+1}, um_k, p`` of one interval only).
    source : the unscaled QP the structure was built with, when it is attached to a scaled copy; ``None``
        means "the QP that carries this structure".
    scaling : the scaling that maps ``source`` to the QP carrying this structure (``None`` = identity).
    """

    layout: Layout
    method: str
    source: QPData | None = None
    scaling: ScaledQP | None = None

    def for_scaled(self, qp: QPData, scaled: ScaledQP) -> StageStructure:
        """The structure to attach to ``scaled.qp``: same stages, stage data read from the unscaled ``qp``."""
        return replace(self, source=qp, scaling=scaled)


# --------------------------------------------------------------------------------------------------
# Stage data read off a QP
# --------------------------------------------------------------------------------------------------
class UnsupportedStructure(ValueError):
    """The QP has couplings a stage-wise sweep cannot take (the message says which); solve it generically."""


_X, _U, _UM, _P = 0, 1, 2, 3


@dataclass(frozen=True)
class StageDims:
    r"""Sizes and positions of the Riccati stage vector ``w_k = [s̃_k; v_k]`` (see :mod:`dtqp.backends.riccati_`).

    ``s̃_k = (x_k, u_k, p, 1, ν)`` is the stage state: the node state, the node control, the parameters, the
    constant 1 (linear terms) and the multipliers ``ν`` of the boundary rows that involve the final node,
    the last three carried as constant augmented states. ``v_k = (u_{k+1}, um_k)`` is the stage input.
    """

    nx: int
    nu: int
    nm: int
    n_p: int
    mt: int
    N: int

    @property
    def ns(self) -> int:
        return self.nx + self.nu + self.n_p + 1 + self.mt

    @property
    def nv(self) -> int:
        return self.nu + self.nm

    @property
    def nw(self) -> int:
        return self.ns + self.nv

    @property
    def n0(self) -> int:
        """Size of ``σ = (x_0, u_0, p)``, the free part of the first stage state."""
        return self.nx + self.nu + self.n_p

    @property
    def one(self) -> int:
        return self.n0

    @property
    def nu_start(self) -> int:
        return self.n0 + 1


@dataclass
class StageData:
    """Dense stage blocks of one QP (values; the pattern lives in :class:`StageMap`).

    Attributes
    ----------
    L : ``(N + 1, nw, nw)`` stage Hessians over ``w_k`` (linear terms in the row/column of the constant 1);
        ``L[N]`` is the terminal one over ``s̃_N`` and holds the boundary rows on the final node in its ``ν``
        rows.
    Cx : ``(N, nw, nx)`` Hessian couplings of ``w_k`` with ``x_{k+1}`` (midpoint quadratures), or ``None``.
    E1 : ``(N, nx, nx)`` defect coefficient of ``x_{k+1}``; ``Ew`` ``(N, nx, nw)`` of ``w_k`` (``-b`` in the 1
        column), so that defect ``k`` reads ``E1_k x_{k+1} + Ew_k w_k = 0``.
    C0t, et : boundary rows on the final node: their ``σ`` part and right-hand side.
    C0i, ei : boundary rows on ``σ`` only (initial states and controls, parameters).
    """

    dims: StageDims
    L: NDArray
    Cx: NDArray | None
    E1: NDArray
    Ew: NDArray
    C0t: NDArray
    et: NDArray
    C0i: NDArray
    ei: NDArray


class StageMap:
    """Where every stored entry of ``H, f, A_eq, b_eq`` goes in :class:`StageData` (computed once per pattern).

    Raises
    ------
    UnsupportedStructure
        If a Hessian entry or an equality row couples variables that are not in one interval (e.g. a Mayer
        term ``x0ᵀ M xf``, a path equality constraint, a fixed state inside the horizon).
    """

    def __init__(self, structure: StageStructure, qp: QPData) -> None:
        lay = structure.layout
        self.H_key, self.A_key = _pattern_key(qp.H), _pattern_key(qp.Aeq)
        n, N = qp.n, lay.n_points - 1
        nx, nu, n_p = lay.x.shape[1], lay.u.shape[1], lay.p.size
        nm = nu if lay.um.shape[0] else 0
        kind, node, comp = (np.full(n, -1, np.int64) for _ in range(3))
        for code, index in ((_X, lay.x), (_U, lay.u), (_UM, lay.um)):
            kind[index] = code
            node[index] = np.arange(index.shape[0])[:, None]
            comp[index] = np.arange(index.shape[1])[None, :]
        kind[lay.p], node[lay.p], comp[lay.p] = _P, -1, np.arange(n_p)
        if np.any(kind < 0):
            raise UnsupportedStructure("every entry of z must be a state, control or parameter of the layout")
        big = 2 * N + 10
        level = np.where(kind == _P, big, 2 * node + (kind == _UM))
        self.layout, self.n = lay, n
        self._level = level

        # equality rows: defects and boundary rows --------------------------------------------------
        rows, cols = _entries(qp.Aeq)
        groups = qp.eq_groups
        if "defects" not in groups:
            raise UnsupportedStructure("qp.eq_groups must name the defect rows ('defects')")
        ds = groups["defects"]
        d0, d1 = ds.start or 0, ds.stop
        if d1 - d0 != N * nx:
            raise UnsupportedStructure(f"the defect rows must be {N} intervals x {nx} states; got {d1 - d0} rows")
        in_def = (rows >= d0) & (rows < d1)
        other_rows = np.r_[np.arange(d0), np.arange(d1, qp.Aeq.shape[0])]
        # classify the boundary rows by the nodes they touch
        o_sel = np.flatnonzero(~in_def)
        o_rows, o_cols = rows[o_sel], cols[o_sel]
        o_kind, o_node = kind[o_cols], node[o_cols]
        if np.any(o_kind == _UM):
            raise UnsupportedStructure("an equality constraint involves midpoint controls (a path equality "
                                       "constraint); the riccati sweep takes boundary constraints only")
        inner = (o_kind != _P) & (o_node != 0) & (o_node != N)
        if np.any(inner):
            r = o_rows[np.argmax(inner)]
            raise UnsupportedStructure(f"equality row {r} ({_group_of(groups, r)}) involves the node "
                                       f"{o_node[np.argmax(inner)]} inside the horizon (a path equality "
                                       "constraint or a fixed interior value); the riccati sweep takes boundary "
                                       "constraints (x0, xf, u0, uf, p) only")
        final_rows = np.unique(o_rows[(o_kind != _P) & (o_node == N)])
        initial_rows = np.setdiff1d(other_rows, final_rows)
        self.final_rows, self.initial_rows = final_rows, initial_rows
        self.dims = dims = StageDims(nx, nu, nm, n_p, final_rows.size, N)
        # position in w of every variable by its level relative to the interval (<0, node k, um_k, node k+1, >):
        # >= 0 a position, -2 for x_{k+1} (not in w), -1 not in the interval
        table = np.full((n, 5), -1, np.int64)
        for code, column, value in ((_X, 1, comp), (_X, 3, -2 + 0 * comp), (_U, 1, nx + comp),
                                    (_U, 3, dims.ns + comp), (_UM, 2, dims.ns + nu + comp)):
            table[kind == code, column] = value[kind == code]
        table[kind == _P, :] = (nx + nu + comp[kind == _P])[:, None]
        self._table = table.ravel()
        self.defect_rows = slice(d0, d1)

        # defects: E1 (x_{k+1}) and Ew (w_k)
        d_sel = np.flatnonzero(in_def)
        r_loc = rows[d_sel] - d0  # = k nx + i for row i of defect k
        row_level = 2 * (np.arange(N * nx) // nx)  # per row (small), not per entry
        pos, nxt, ok = self._positions(cols[d_sel], row_level[r_loc])
        if not np.all(ok):
            bad = d_sel[np.argmin(ok)]
            raise UnsupportedStructure(f"defect row {rows[bad]} involves z[{cols[bad]}], which is not a variable of "
                                       "its interval (not a one-step method)")
        self.e1_sel, self.e1_flat = d_sel[nxt], r_loc[nxt] * nx + comp[cols[d_sel][nxt]]
        self.ew_sel, self.ew_flat = d_sel[~nxt], r_loc[~nxt] * dims.nw + pos[~nxt]
        del r_loc, pos, nxt, ok
        self.rhs_flat = (np.arange(N * nx) * dims.nw + dims.one)
        # boundary rows: σ part (x_0, u_0, p) and final-node part (x_N, u_N, into L[N]'s ν rows)
        o_pos = np.where(o_kind == _X, comp[o_cols], np.where(o_kind == _U, nx + comp[o_cols], nx + nu + comp[o_cols]))
        at_final = (o_kind != _P) & (o_node == N)
        t_index = np.searchsorted(final_rows, o_rows)
        i_index = np.searchsorted(initial_rows, o_rows)
        is_final_row = np.isin(o_rows, final_rows)
        self.nuN_sel = o_sel[at_final]
        self.nuN_flat = (N * dims.nw + dims.nu_start + t_index[at_final]) * dims.nw + o_pos[at_final]
        self.nuN_flatT = (N * dims.nw + o_pos[at_final]) * dims.nw + dims.nu_start + t_index[at_final]
        s0t = ~at_final & is_final_row
        self.c0t_sel, self.c0t_flat = o_sel[s0t], t_index[s0t] * dims.n0 + o_pos[s0t]
        s0i = ~is_final_row
        self.c0i_sel, self.c0i_flat = o_sel[s0i], i_index[s0i] * dims.n0 + o_pos[s0i]
        del rows, cols, in_def, d_sel  # per-entry temporaries: free them before the Hessian's (peak memory)

        # Hessian: L (w_k x w_k) and Cx (w_k x x_{k+1}) ------------------------------------------------
        hr, hc = _entries(qp.H)
        lev_r, lev_c = level[hr], level[hc]
        interval_of_level = np.minimum(np.arange(big + 1) // 2, N)
        interval = interval_of_level[np.minimum(lev_r, lev_c)]
        del lev_r, lev_c
        base = 2 * interval
        pr, nr, okr = self._positions(hr, base)
        pc, nc, okc = self._positions(hc, base)
        ok = okr & okc
        self.h_bad = np.flatnonzero(~ok)
        self._h_bad_pairs = (hr[self.h_bad[:1]], hc[self.h_bad[:1]])
        keep = ok & ~nr
        to_x = keep & nc
        plain = keep & ~nc
        self.L_sel = np.flatnonzero(plain)
        self.L_flat = (interval[plain] * dims.nw + pr[plain]) * dims.nw + pc[plain]
        self.Cx_sel = np.flatnonzero(to_x)
        self.Cx_flat = (interval[to_x] * dims.nw + pr[to_x]) * nx + comp[hc[to_x]]
        del hr, hc, interval, base, pr, nr, okr, pc, nc, okc, ok, keep, to_x, plain
        # linear term f: every variable in its own stage, against the constant 1
        fi = np.arange(n)
        f_interval = np.where(level == big, N, level // 2)
        pf, _, _ = self._positions(fi, 2 * f_interval)
        self.f_flat = (f_interval * dims.nw + pf) * dims.nw + dims.one
        self.f_flatT = (f_interval * dims.nw + dims.one) * dims.nw + pf
        self.diag_flat = (f_interval * dims.nw + pf) * dims.nw + pf
        # scatter in destination order (2x faster than in CSC order), and the z index of every w position
        sizes = {"e1": N * nx * nx, "ew": N * nx * dims.nw, "L": (N + 1) * dims.nw ** 2, "Cx": N * dims.nw * nx}
        for name, size in sizes.items():
            sel, flat = getattr(self, f"{name}_sel"), getattr(self, f"{name}_flat")
            if not flat.size:
                continue
            order = _destination_order(flat, size)
            setattr(self, f"{name}_sel", sel[order])
            setattr(self, f"{name}_flat", flat[order])
        wz = np.full((N, dims.nw), n, np.int64)
        wz[:, :nx], wz[:, nx:nx + nu], wz[:, nx + nu:dims.n0] = lay.x[:-1], lay.u[:-1], lay.p
        wz[:, dims.ns:dims.ns + nu] = lay.u[1:]
        if nm:
            wz[:, dims.ns + nu:] = lay.um
        self.wz = wz
        self._buffers: tuple[NDArray, NDArray, NDArray] | None = None
        self._unused = np.zeros(0, np.int64)

    def _positions(self, cols: NDArray, base: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """Position in ``w`` of each variable relative to interval level ``base`` (``2k``), whether it is
        ``x_{k+1}`` (which is not in ``w``) and whether it belongs to the interval at all."""
        rel = np.clip(self._level[cols] - base, -1, 3) + 1
        pos = self._table[cols * 5 + rel]
        return pos, pos == -2, pos != -1

    def matches(self, qp: QPData) -> bool:
        return _same_pattern(qp.H, self.H_key) and _same_pattern(qp.Aeq, self.A_key)

    def extract(self, qp: QPData) -> StageData:
        """The stage blocks of ``qp`` (same pattern as the QP this map was built from).

        ``L``, ``E1`` and ``Ew`` live in buffers of this map that the next extraction overwrites (no page faults
        for fresh arrays in a co-design loop); callers must not modify them.
        """
        d = self.dims
        N, nx, nw = d.N, d.nx, d.nw
        H, A = _canonical(qp.H), _canonical(qp.Aeq)
        if self.h_bad.size and np.any(H.data[self.h_bad]):
            i, j = int(self._h_bad_pairs[0][0]), int(self._h_bad_pairs[1][0])
            raise UnsupportedStructure(f"the Hessian couples z[{i}] and z[{j}], which are not in one mesh interval "
                                       "(e.g. a Mayer term x0ᵀ M xf); the riccati sweep needs stage-wise costs")
        if self._buffers is None:  # the pattern fixes which entries are written: later extractions overwrite them
            self._buffers = (np.zeros((N + 1, nw, nw)), np.zeros((N, nx, nx)), np.zeros((N, nx, nw)))
        L, E1, Ew = self._buffers
        Lf = L.reshape(-1)
        Lf[self.L_flat] = H.data[self.L_sel]
        Lf[self.f_flat] = qp.f
        Lf[self.f_flatT] = qp.f
        # a variable that appears nowhere (e.g. u_N under left-Euler quadrature) is indifferent: the cost ½ z_i²
        # changes no other variable and picks z_i = 0, as the regularized KKT solve does
        unused = np.flatnonzero((np.diff(H.indptr) == 0) & (np.diff(A.indptr) == 0)
                                & (np.diff(qp.Aineq.tocsc().indptr) == 0) & (qp.f == 0))
        Lf[self._unused] = 0.0
        self._unused = self.diag_flat[unused]
        Lf[self._unused] = 1.0
        Cx = None
        if self.Cx_sel.size:
            Cx = np.zeros((N, nw, nx))
            Cx.reshape(-1)[self.Cx_flat] = H.data[self.Cx_sel]
        E1.reshape(-1)[self.e1_flat] = A.data[self.e1_sel]
        Ewf = Ew.reshape(-1)
        Ewf[self.ew_flat] = A.data[self.ew_sel]
        Ewf[self.rhs_flat] = -qp.beq[self.defect_rows]
        Lf[self.nuN_flat] = A.data[self.nuN_sel]
        Lf[self.nuN_flatT] = A.data[self.nuN_sel]
        C0t = np.zeros((d.mt, d.n0))
        C0t.reshape(-1)[self.c0t_flat] = A.data[self.c0t_sel]
        C0i = np.zeros((self.initial_rows.size, d.n0))
        C0i.reshape(-1)[self.c0i_flat] = A.data[self.c0i_sel]
        return StageData(d, L, Cx, E1, Ew, C0t, qp.beq[self.final_rows], C0i, qp.beq[self.initial_rows])


def _pattern_key(M) -> tuple:
    return (M.shape, M.indptr, M.indices)


def _same_pattern(M, key: tuple) -> bool:
    shape, indptr, indices = key
    return (M.shape == shape and (M.indptr is indptr or np.array_equal(M.indptr, indptr))
            and (M.indices is indices or np.array_equal(M.indices, indices)))


def _destination_order(flat: NDArray, size: int) -> NDArray:
    """The permutation that sorts distinct destinations ``flat`` (in ``[0, size)``): a counting sort."""
    inverse = np.full(size, -1, np.int64)
    inverse[flat] = np.arange(flat.size)
    return inverse[inverse >= 0]


def _canonical(M):
    if not M.has_canonical_format:
        M = M.copy()
        M.sum_duplicates()
    return M


def _entries(M) -> tuple[NDArray, NDArray]:
    """Rows and columns of the stored entries of a CSC matrix (canonical order)."""
    M = _canonical(M)
    cols = np.repeat(np.arange(M.shape[1]), np.diff(M.indptr))
    return M.indices.astype(np.int64), cols


def _group_of(groups: dict[str, slice], row: int) -> str:
    for name, sl in groups.items():
        if (sl.start or 0) <= row < sl.stop:
            return name
    return "ungrouped"
