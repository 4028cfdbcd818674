r"""Transcription of an :class:`~dtqp.problem.LQProblem` into one sparse :class:`~dtqp.qp.QPData`.

Steps (all vectorized over mesh points):

1. mesh ``t`` (:mod:`dtqp.mesh`) and the problem matrices sampled on it (:class:`~dtqp.defects.Discretization`);
2. the variable layout ``z ↔ (U, Um, X, P)`` (:mod:`dtqp.layout`);
3. every variable at the quadrature samples (nodes, and midpoints for CQHS) as a stacked affine map of ``z``;
   each objective term ``ℓᵀ M r`` becomes ``Σ_s w_s ℓ_sᵀ M(t_s) r_s`` — a COO block per term (:mod:`dtqp.affine`);
4. the defects of the chosen method (:mod:`dtqp.defects`), linear path and boundary constraints, and bounds
   (several bounds on one variable intersect; variables with ``lb = ub`` become equality rows).

The Hessian is assembled symmetric once (``H = K + Kᵀ`` for the DTQP form ``zᵀ K z``) and the constant offset
is kept, so ``QPData.objective`` is the true cost. :class:`Transcription` keeps the COO structure, so
:meth:`Transcription.update` with a problem of the same structure only recomputes values and scatters them
into the existing CSC pattern (no new sparsity pattern).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from .affine import StackedAffine, quadratic_coo
from .backends import Backend, get_backend
from .defects import DefectMethod, Discretization, defect_method, interval_blocks
from .errors import ValidationError
from .layout import Layout
from .mesh import make_mesh, mesh_key
from .problem import LQProblem
from .qp import QPData
from .quadrature import DEFAULT_PAIRING, Quadrature, quadrature
from .stages import StageStructure


def _flatten(parts: list[NDArray], dtype: type | None = None) -> NDArray:
    """The C-order entries of ``parts`` (arrays of any shape, e.g. broadcast views) in one 1-D array of
    ``dtype`` (default: the parts' common type), each copied once."""
    if dtype is None:
        dtype = np.result_type(*parts) if parts else np.float64
    out = np.empty(sum(part.size for part in parts), dtype)
    start = 0
    for part in parts:
        out[start:start + part.size].reshape(part.shape)[...] = part
        start += part.size
    return out


def accumulate(index: NDArray[np.intp], values: NDArray, n: int) -> NDArray:
    """``out[i] = Σ values[index == i]`` for real or complex values."""
    if np.iscomplexobj(values):
        return (np.bincount(index, values.real, n) + 1j * np.bincount(index, values.imag, n))
    return np.bincount(index, values, n)


class _Pattern:
    """COO → CSC conversion that computes the sparsity pattern once and then only scatters values."""

    def __init__(self, rows: NDArray[np.intp], cols: NDArray[np.intp], shape: tuple[int, int]) -> None:
        self.rows, self.cols, self.shape = rows, cols, shape
        self._position: NDArray[np.intp] | None = None
        self._indptr: NDArray | None = None
        self._indices: NDArray | None = None

    def same_structure(self, rows: NDArray[np.intp], cols: NDArray[np.intp], shape: tuple[int, int]) -> bool:
        return shape == self.shape and np.array_equal(rows, self.rows) and np.array_equal(cols, self.cols)

    def matrix(self, values: NDArray) -> sp.csc_matrix:
        if self._indptr is None:
            # first build: let scipy sum duplicates (fast); the scatter map is made on first reuse
            m = sp.coo_matrix((values, (self.rows, self.cols)), shape=self.shape).tocsc()
            m.sum_duplicates()
            self._indptr, self._indices = m.indptr, m.indices
            return m
        if self._position is None:
            keys = np.repeat(np.arange(self.shape[1], dtype=np.int64), np.diff(self._indptr)) \
                * self.shape[0] + self._indices
            self._position = np.searchsorted(keys, self.cols.astype(np.int64) * self.shape[0] + self.rows)
        data = accumulate(self._position, values, self._indices.size)
        return sp.csc_matrix((data, self._indices, self._indptr), shape=self.shape)


class _SymmetricPattern(_Pattern):
    """:class:`_Pattern` for the symmetric part ``(S + Sᵀ)/2`` of the summed entries ``S``, exactly symmetric.

    ``S_ij + S_ji`` and ``S_ji + S_ij`` are the same floating-point sum, whatever order the duplicates of each
    were summed in. When the pattern of ``S`` is symmetric (a Hessian's is: every entry comes with its mirror
    image) ``Sᵀ`` has ``S``'s pattern: without duplicate entries its values are the entries in row order (one
    conversion in the entries' own order, faster than transposing ``S``), otherwise a permutation of ``S``'s
    values, made once. Any other pattern: scipy adds the transpose. Explicit zeros are dropped, so that a
    variable the objective does not involve keeps an empty column.
    """

    def __init__(self, rows: NDArray[np.intp], cols: NDArray[np.intp], shape: tuple[int, int]) -> None:
        super().__init__(rows, cols, shape)
        self._transpose: NDArray[np.intp] | None = None
        self._checked = False

    def matrix(self, values: NDArray) -> sp.csc_matrix:
        S = super().matrix(values)
        transposed = self._transposed_values(S, values)
        if transposed is None:
            return ((S + S.T) * 0.5).tocsc()  # scipy drops the zeros of a sum
        data = (S.data + transposed) * 0.5
        if data.all():
            return sp.csc_matrix((data, S.indices, S.indptr), shape=S.shape)
        H = sp.csc_matrix((data, S.indices.copy(), S.indptr.copy()), shape=S.shape)  # the pattern stays cached
        H.eliminate_zeros()
        return H

    def _transposed_values(self, S: sp.csc_matrix, values: NDArray) -> NDArray | None:
        """The values of ``Sᵀ`` on ``S``'s pattern, or ``None`` if that pattern is not symmetric."""
        if S.nnz == values.size:
            R = sp.coo_matrix((values, (self.rows, self.cols)), shape=self.shape).tocsr()
            symmetric = np.array_equal(R.indptr, S.indptr) and np.array_equal(R.indices, S.indices)
            return R.data if symmetric else None
        if not self._checked:
            self._transpose, self._checked = _transpose_permutation(S), True
        return None if self._transpose is None else S.data[self._transpose]


def _transpose_permutation(S: sp.csc_matrix) -> NDArray[np.intp] | None:
    """For a canonical CSC matrix with a symmetric pattern, the position of entry ``(j, i)`` for each entry
    ``(i, j)`` (so ``Sᵀ`` has the values ``S.data[perm]`` on ``S``'s pattern); ``None`` if the pattern is not
    symmetric."""
    # S's CSC arrays read as CSR describe Sᵀ; converting that to CSC sorts the positions into Sᵀ's CSC order
    T = sp.csr_matrix((np.arange(S.nnz, dtype=S.indices.dtype), S.indices, S.indptr), shape=S.shape).tocsc()
    symmetric = np.array_equal(T.indptr, S.indptr) and np.array_equal(T.indices, S.indices)
    return T.data if symmetric else None


def _stack_rows(top: sp.csc_matrix, bottom: sp.csc_matrix) -> sp.csc_matrix:
    """``vstack([top, bottom])`` of canonical CSC matrices, by inserting every column of ``bottom`` after the
    same column of ``top`` (no conversion of ``top``)."""
    if bottom.nnz == 0:
        return sp.csc_matrix((top.data, top.indices, top.indptr), shape=(top.shape[0] + bottom.shape[0],
                                                                         top.shape[1]))
    at = np.repeat(top.indptr[1:], np.diff(bottom.indptr))
    data = np.insert(top.data.astype(np.result_type(top.data, bottom.data), copy=False), at, bottom.data)
    indices = np.insert(top.indices, at, bottom.indices + top.shape[0])
    return sp.csc_matrix((data, indices, top.indptr + bottom.indptr),
                         shape=(top.shape[0] + bottom.shape[0], top.shape[1]))


@dataclass
class _Coo:
    """Values of one sparse matrix in COO form, appended group by group."""

    rows: list
    cols: list
    vals: list
    n_rows: int = 0

    @classmethod
    def empty(cls) -> _Coo:
        return cls([], [], [])

    def add_affine(self, aff: StackedAffine) -> slice:
        r, c, v = aff.coo()
        self.rows.append(r + self.n_rows)
        self.cols.append(c)
        self.vals.append(v)
        start = self.n_rows
        self.n_rows += aff.n_samples * aff.dim
        return slice(start, self.n_rows)

    def arrays(self) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray]:
        if not self.rows:
            return np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0)
        return (np.concatenate(self.rows).astype(np.intp), np.concatenate(self.cols).astype(np.intp),
                np.concatenate(self.vals))


def _identity_map(index: NDArray[np.intp]) -> StackedAffine:
    aff = StackedAffine(index.shape[1], index.shape[0])
    aff.add_block(None, index)
    return aff


def _ones_map(n_samples: int) -> StackedAffine:
    return StackedAffine(1, n_samples, offset=np.ones((n_samples, 1)))


class Transcription:
    """A problem transcribed on a mesh: the QP, its layout, and what is needed to rebuild values fast.

    Parameters
    ----------
    problem : the LQDO problem.
    nt : number of mesh points (nodes, both ends included); ignored for user meshes.
    defects : defect method name or alias (``"TR"`` default, ``"EF"``, ``"HS"``, ``"RK4"``, ``"ZO"``, ``"FO"``,
        ``"PS"``).
    quadrature : quadrature name (default: DTQP's pairing, ``TR→CTR``, ``HS→CQHS``, ``EF→CEF``, ``PS→G`` on
        LGL and ``PS→CC`` on CGL, ...).
    mesh : ``"ED"`` (equidistant), ``"LGL"``, ``"CGL"`` or an array of user points from ``t0`` to ``tf``;
        default (``None``): the method's (``LGL`` for ``PS``, ``ED`` otherwise).
    ordering : ``"blocked"`` (DTQP) or ``"interleaved"`` variable ordering.
    """

    def __init__(self, problem: LQProblem, nt: int | None = 100, defects: str | DefectMethod = "TR",
                 quadrature: str | Quadrature | None = None, mesh: str | ArrayLike | None = None,
                 ordering: str = "blocked") -> None:
        if not isinstance(problem, LQProblem):
            raise ValidationError(f"problem must be an LQProblem; got {type(problem).__name__}")
        self.method = defect_method(defects)
        if mesh is None:
            mesh = self.method.default_mesh
        self.quadrature = _resolve_quadrature(quadrature, self.method, mesh)
        self.method.check(problem)
        if self.method.midpoint_controls and self.quadrature.weights(np.array([0.0, 1.0]))[1] is None:
            raise ValidationError(
                f"quadrature must sample interval midpoints for defects {self.method.name!r}, whose midpoint "
                f"controls a node-only quadrature leaves uncharged; got {self.quadrature.name!r} (use 'CQHS')")
        self.t = make_mesh(mesh, problem.t0, problem.tf, nt)
        self.layout = Layout.build(self.t.size, problem.n_states, problem.n_controls, problem.n_params,
                                   self.method.midpoint_controls, ordering)
        self.problem = problem
        self._patterns: dict[str, _Pattern] = {}
        self._backends: dict[str, Backend] = {}
        #: the last equilibration per scaling option (reused by :func:`dtqp.solve` on re-solves)
        self.scaling_cache: dict[str, Any] = {}
        start = time.perf_counter()
        self.qp = self._build(problem)
        self.transcribe_time = time.perf_counter() - start

    @property
    def n_points(self) -> int:
        return self.t.size

    @property
    def tm(self) -> NDArray[np.float64]:
        """Interval midpoints (where midpoint controls live)."""
        return 0.5 * (self.t[1:] + self.t[:-1])

    def determined_states(self) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """State entries of ``z`` and the defect rows that determine them (for the convexity check)."""
        return self.method.determined_states(self.layout, self.t)

    def backend(self, name: str) -> Backend:
        """The backend object for ``name``, created once per transcription so that it can reuse structure."""
        key = name.lower()
        if key not in self._backends:
            self._backends[key] = get_backend(key)
        return self._backends[key]

    # -- rebuild with new values -----------------------------------------------------------------------
    def update(self, problem: LQProblem) -> QPData:
        """Transcribe a problem with the same dimensions on the same mesh, reusing sparsity patterns.

        Raises
        ------
        ValidationError
            If the dimensions differ or the method cannot handle the new problem.
        """
        old = self.problem
        dims_new = (problem.n_states, problem.n_controls, problem.n_params)
        dims_old = (old.n_states, old.n_controls, old.n_params)
        if dims_new != dims_old or (problem.t0, problem.tf) != (old.t0, old.tf):
            raise ValidationError(f"update needs the same dimensions and horizon; got (nx, nu, np) = {dims_new}, "
                                  f"horizon [{problem.t0:g}, {problem.tf:g}] for a transcription of {dims_old}, "
                                  f"[{old.t0:g}, {old.tf:g}]")
        self.method.check(problem)
        start = time.perf_counter()
        self.problem = problem
        self.qp = self._build(problem)
        self.transcribe_time = time.perf_counter() - start
        return self.qp

    def assemble(self, problem: LQProblem) -> QPData:
        """The QP of ``problem`` on this mesh and layout, without changing the transcription's own QP."""
        return self._build(problem)

    def data_lagrangian(self, problem: LQProblem, z: NDArray, y_eq: NDArray, y_ineq: NDArray) -> complex:
        """``J(z) + y_eqᵀ(A_eq z − b_eq) + y_inᵀ(A_in z − b_in)`` of ``problem`` on this mesh, evaluated from the
        stacked maps without assembling any matrix, and without the bound rows (``lb = ub`` variables), which do
        not depend on problem data. Complex data are allowed (the complex-step sensitivities use this).
        """
        qp = self.qp
        disc = Discretization(problem, self.t)
        value = 0.0
        w_nodes, w_mid = self.quadrature.weights(self.t)
        samples = [(self.t, w_nodes, self._node_maps())]
        if w_mid is not None:
            samples.append((disc.tm, w_mid, self._midpoint_maps(disc)))
        for times, weights, maps in samples:
            values = {k: m.evaluate(z) for k, m in maps.items()}
            for term in problem.lagrange:
                value = value + _weighted_form(weights, values[term.left], term.matrix, times, values[term.right])
        bvalues = {k: m.evaluate(z) for k, m in self._boundary_maps().items()}
        for term in problem.mayer:
            value = value + np.einsum("si,sij,sj->", bvalues[term.left], term.matrix(self.t[:1]), bvalues[term.right])
        zeta = self.method.affine(disc, self.layout).evaluate(z).ravel()
        value = value + y_eq[qp.eq_groups["defects"]] @ zeta
        for kind, constraints, y, groups in (("equality", problem.equality, y_eq, qp.eq_groups),
                                             ("inequality", problem.inequality, y_ineq, qp.ineq_groups)):
            for i, con in enumerate(constraints):
                residual = np.concatenate([(aff.evaluate(z) - b).ravel()
                                           for aff, b in self._constraint_maps(con, self.t, disc)])
                value = value + y[groups[f"{kind}[{i}]"]] @ residual
        return value

    def _matrix(self, key: str, rows: NDArray, cols: NDArray, vals: NDArray, shape: tuple[int, int],
                symmetric: bool = False) -> sp.csc_matrix:
        """The CSC matrix of COO entries through the pattern cached under ``key`` (symmetric: see
        :class:`_SymmetricPattern`)."""
        kind = _SymmetricPattern if symmetric else _Pattern
        pattern = self._patterns.get(key)
        if pattern is None or not pattern.same_structure(rows, cols, shape):
            pattern = self._patterns[key] = kind(rows, cols, shape)
        return pattern.matrix(vals)

    # -- assembly --------------------------------------------------------------------------------------
    def _interval_index(self) -> dict[str, NDArray[np.intp]]:
        return interval_blocks(self.layout)

    def _node_maps(self) -> dict[str, StackedAffine]:
        lay, nt = self.layout, self.t.size
        return {"u": _identity_map(lay.u), "x": _identity_map(lay.x),
                "p": _identity_map(np.broadcast_to(lay.p, (nt, lay.p.size))), "1": _ones_map(nt)}

    def _midpoint_maps(self, disc: Discretization) -> dict[str, StackedAffine]:
        lay, ns = self.layout, self.t.size - 1
        index = self._interval_index()
        nu = lay.u.shape[1]
        if self.method.midpoint_controls:
            u_mid = _identity_map(lay.um)
        else:
            half = np.broadcast_to(0.5 * np.eye(nu), (ns, nu, nu))
            u_mid = StackedAffine(nu, ns)
            u_mid.add_block(half, lay.u[:-1])
            u_mid.add_block(half, lay.u[1:])
        return {"u": u_mid, "x": self.method.midpoint_state(disc).to_affine(index),
                "p": _identity_map(index["p"]), "1": _ones_map(ns)}

    def _boundary_maps(self) -> dict[str, StackedAffine]:
        lay = self.layout
        return {"x0": _identity_map(lay.x[:1]), "xf": _identity_map(lay.x[-1:]), "u0": _identity_map(lay.u[:1]),
                "uf": _identity_map(lay.u[-1:]), "p": _identity_map(lay.p[None, :]), "1": _ones_map(1)}

    def _build(self, problem: LQProblem) -> QPData:
        lay, t = self.layout, self.t
        n = lay.n
        disc = Discretization(problem, t)
        # objective -------------------------------------------------------------------------------
        hr, hc, hv, gi, gv = [], [], [], [], []
        c0 = 0.0
        w_nodes, w_mid = self.quadrature.weights(t)
        samples = [(t, w_nodes, self._node_maps())]
        if w_mid is not None:
            samples.append((disc.tm, w_mid, self._midpoint_maps(disc)))
        for times, weights, maps in samples:
            for term in problem.lagrange:
                weight = weights[:, None, None] * term.matrix(times)
                pieces = quadratic_coo(maps[term.left], maps[term.right], weight, term.left == term.right)
                for acc, piece in zip((hr, hc, hv, gi, gv), pieces[:5]):
                    acc.extend(piece)
                c0 = c0 + pieces[5]
        bmaps = self._boundary_maps()
        for term in problem.mayer:
            weight = term.matrix(t[:1])
            pieces = quadratic_coo(bmaps[term.left], bmaps[term.right], weight, term.left == term.right)
            for acc, piece in zip((hr, hc, hv, gi, gv), pieces[:5]):
                acc.extend(piece)
            c0 = c0 + pieces[5]
        index = np.int32 if n < np.iinfo(np.int32).max else np.intp  # scipy's own index type: no conversion
        H = self._matrix("H", _flatten(hr, index), _flatten(hc, index), _flatten(hv), (n, n), symmetric=True)
        f = accumulate(_flatten(gi, np.intp), _flatten(gv), n)
        # bounds ------------------------------------------------------------------------------------
        lb, ub = np.full(n, -np.inf), np.full(n, np.inf)
        where = {"u": (lay.u, t), "x": (lay.x, t), "x0": (lay.x[:1], t[:1]), "xf": (lay.x[-1:], t[-1:]),
                 "u0": (lay.u[:1], t[:1]), "uf": (lay.u[-1:], t[-1:]), "p": (lay.p[None, :], t[:1])}
        for bound in problem.bounds:
            targets = [where[bound.var]]
            if bound.var == "u" and lay.um.size:
                targets.append((lay.um, self.tm))
            for index, times in targets:
                lb[index] = np.maximum(lb[index], bound.lb(times)[:, :, 0])
                ub[index] = np.minimum(ub[index], bound.ub(times)[:, :, 0])
        infeasible = [f"the bounds on z[{i}] intersect to an empty set (lb={lb[i]:g} > ub={ub[i]:g})"
                      for i in np.flatnonzero(lb > ub)[:5]]
        fixed = np.flatnonzero((lb == ub) & np.isfinite(lb))
        # equality rows: defects, fixed variables, linear equalities --------------------------------
        eq, eq_rhs, eq_groups = _Coo.empty(), [], {}
        defects = self.method.affine(disc, lay)
        defect_rows = defects.csc(n)  # assembled directly (the bulk of A_eq)
        eq.n_rows = defect_rows.shape[0]  # the other equality rows follow the defects
        eq_groups["defects"] = slice(0, eq.n_rows)
        eq_rhs.append(-defects.offset_or_zero().ravel())
        fixed_map = StackedAffine(1, fixed.size)
        fixed_map.add_block(None, fixed[:, None])
        eq_groups["fixed"] = eq.add_affine(fixed_map)
        eq_rhs.append(lb[fixed])
        lb[fixed], ub[fixed] = -np.inf, np.inf
        ineq, ineq_rhs, ineq_groups = _Coo.empty(), [], {}
        for kind, constraints, coo, rhs, groups in (("equality", problem.equality, eq, eq_rhs, eq_groups),
                                                    ("inequality", problem.inequality, ineq, ineq_rhs,
                                                     ineq_groups)):
            for i, con in enumerate(constraints):
                first = coo.n_rows
                for aff, b in self._constraint_maps(con, t, disc):
                    coo.add_affine(aff)
                    rhs.append((b - aff.offset_or_zero()).ravel())
                groups[f"{kind}[{i}]"] = slice(first, coo.n_rows)
        rows, cols, vals = eq.arrays()
        others = self._matrix("Aeq", rows - defect_rows.shape[0], cols, vals, (eq.n_rows - defect_rows.shape[0], n))
        Aeq = _stack_rows(defect_rows, others)
        Aineq = self._matrix("Aineq", *ineq.arrays(), (ineq.n_rows, n))
        beq = np.concatenate(eq_rhs) if eq_rhs else np.zeros(0)
        bineq = np.concatenate(ineq_rhs) if ineq_rhs else np.zeros(0)
        c0_value = complex(c0) if np.iscomplexobj(c0) else float(c0)
        structure = StageStructure(lay, self.method.name) if self.method.one_step else None
        return QPData(H, f, c0_value, Aeq, beq, Aineq, bineq, lb, ub, eq_groups, ineq_groups, infeasible,
                      structure)

    def _constraint_maps(self, con: Any, t: NDArray[np.float64], disc: Discretization
                         ) -> list[tuple[StackedAffine, NDArray]]:
        """Stacked maps and right-hand sides of one linear constraint.

        A boundary constraint has one sample; a path constraint one per node and, when the method has
        midpoint controls and the constraint involves ``u``, one per interval midpoint too (with the
        method's midpoint state), so that the midpoint controls cannot escape it.
        """
        lay = self.layout
        if not con.is_path:
            samples = [(t[:1], self._boundary_maps())]
        else:
            nt = t.size
            node = self._node_maps()
            node.update({v: _identity_map(np.broadcast_to(idx, (nt, idx.size))) for v, idx in
                         (("x0", lay.x[0]), ("xf", lay.x[-1]), ("u0", lay.u[0]), ("uf", lay.u[-1]))})
            samples = [(t, node)]
            if self.method.midpoint_controls and any(v == "u" for v, _ in con.terms):
                mid = self._midpoint_maps(disc)
                mid.update({v: _identity_map(np.broadcast_to(idx, (nt - 1, idx.size))) for v, idx in
                            (("x0", lay.x[0]), ("xf", lay.x[-1]), ("u0", lay.u[0]), ("uf", lay.u[-1]))})
                samples.append((disc.tm, mid))
        out = []
        for times, maps in samples:
            aff = StackedAffine(con.n_rows, times.size, offset=np.zeros((times.size, con.n_rows)))
            for var, coef in con.terms:
                aff.compose_add(np.asarray(coef(times)), maps[var])
            out.append((aff, con.b(times)[:, :, 0]))
        return out



def _weighted_form(weights: NDArray, left: NDArray, matrix: Any, times: NDArray, right: NDArray) -> Any:
    """``Σ_s w_s ℓ_sᵀ M(t_s) r_s``: for a constant ``M`` as ``Σ_ij M_ij S_ij`` with ``S = (w ℓ)ᵀ r`` (one matrix
    product), else one batched product per sample — not a four-operand einsum loop (50x slower at nt = 1000)."""
    if matrix.is_constant:
        return np.sum(matrix.value * ((weights[:, None] * left).T @ right))
    products = np.matmul(matrix(times), right[:, :, None])[:, :, 0]
    return weights @ np.einsum("si,si->s", left, products)

def _resolve_quadrature(name: str | Quadrature | None, method: DefectMethod, mesh: str | ArrayLike) -> Quadrature:
    if name is None:
        return quadrature(method.default_quadrature(mesh_key(mesh))
                          or DEFAULT_PAIRING.get(method.name, "composite-trapezoid"))
    return quadrature(name)


def transcribe(problem: LQProblem, nt: int | None = 100, defects: str | DefectMethod = "TR",
               quadrature: str | Quadrature | None = None, mesh: str | ArrayLike | None = None,
               ordering: str = "blocked") -> Transcription:
    """Transcribe ``problem`` into a sparse QP (see :class:`Transcription` for the arguments)."""
    return Transcription(problem, nt, defects, quadrature, mesh, ordering)
