r"""Direct transcription of an :class:`~dtqp.nlp.problem.NLProblem` into a sparse NLP.

Decision vector and mesh are those of the LQ path (:class:`~dtqp.transcription.Transcription`, same
:class:`~dtqp.layout.Layout`, meshes and quadratures). On interval ``k`` (``h = t_{k+1} − t_k``,
``F_k = f(t_k, x_k, u_k, p)``):

* ``TR``: ``ζ_k = x_{k+1} − x_k − h/2 (F_k + F_{k+1})``;
* ``HS`` (compressed, midpoint controls ``um_k`` are variables):
  ``x_m = (x_k + x_{k+1})/2 + h/8 (F_k − F_{k+1})``, ``F_m = f(t_m, x_m, um_k, p)``,
  ``ζ_k = x_{k+1} − x_k − h/6 (F_k + 4 F_m + F_{k+1})``.

Objective: ``½ zᵀ H z + gᵀ z + c_0 + Σ_s q_s(z)``. The quadratic part is the LQ objective transcribed by the
LQ machinery at the quadrature *nodes* (and the Mayer terms); the samples ``q_s`` are the nonlinear integrand
``w_s L(t_s, x_s, u_s, p)`` at the nodes and, for a midpoint quadrature (``CQHS``), ``w_m (L + ℓᵀMr)`` at the
midpoints, where the state is the cubic Hermite midpoint ``x_m`` above (nonlinear in ``z``, so the LQ
Lagrange terms are evaluated there as part of ``q``) and the control the midpoint control (HS) or the mean
of the node controls (TR). Linear constraints and bounds are the LQ transcription's rows. Linear path
constraints that involve ``u`` are imposed at the midpoints as well for HS, with the midpoint state taken as
``(x_k + x_{k+1})/2`` so that they stay linear (the LQ path uses the Hermite midpoint there: the two agree
to ``O(h²)`` in such constraints only).

Derivatives (all vectorized over the mesh, sparse, fixed structure):

* defect Jacobian from ``jac`` by the chain rule (through ``x_m`` for HS), e.g. for HS
  ``∂ζ/∂x_k = −I − h/6 (f_x,k + 4 f_x,m (I/2 + h/8 f_x,k))``; otherwise central finite differences with
  column grouping (:mod:`dtqp.nlp.sparsity`) on the stage structure;
* gradients of the samples from ``L_grad`` and the LQ weights through the same chain rule (or grouped
  finite differences);
* the Lagrangian Hessian from per-stage second derivatives (the model's ``hess``/``L_hess``, else the complex
  step of ``jac``/``L_grad``), assembled on a fixed pattern by :class:`~dtqp.nlp.hessian.LagrangianHessian`.
"""
from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from ..defects import defect_method
from ..errors import ValidationError
from ..quadrature import DEFAULT_PAIRING, Quadrature
from ..quadrature import quadrature as lookup_quadrature
from ..transcription import Transcription
from .problem import NLProblem
from .hessian import LagrangianHessian
from .sparsity import CENTRAL_STEP, fd_jacobian, group_columns
from .structure import STAGE_BLOCKS, defect_masks, stage_blocks

#: Defect methods the NLP path implements.
NLP_METHODS = ("trapezoidal", "hermite-simpson")
#: Interval blocks a defect (or midpoint sample) depends on.
INTERVAL_KEYS = ("xk", "xk1", "uk", "uk1", "um", "p")


class _NodePart(Quadrature):
    """A quadrature's node weights only (midpoint weights zero): the LQ objective at the nodes."""

    def __init__(self, base: Quadrature) -> None:
        self.base = base
        self.name, self.aliases, self.order = base.name, base.aliases, base.order

    def weights(self, t):
        w, wm = self.base.weights(t)
        return w, None if wm is None else np.zeros_like(wm)


class _Structure:
    """Fixed-pattern sparse matrix ``rows = s·dim + i``, ``cols = index_key[s, j]``, values per key block.

    ``masks[key]`` ``(dim, width)`` selects the structural entries ``(i, j)`` of a block (default: all); the
    blocks passed to :meth:`data` and :meth:`matrix` are dense ``(ns, dim, width)`` and must be zero outside.
    """

    def __init__(self, dim: int, index: dict[str, NDArray[np.intp]], n_cols: int,
                 masks: dict[str, NDArray[np.bool_]] | None = None) -> None:
        self.keys = [k for k, idx in index.items() if idx.shape[1] > 0]
        self.index = {k: index[k] for k in self.keys}
        self.dim = dim
        ns = next(iter(index.values())).shape[0]
        base = (np.arange(ns) * dim)[:, None]
        self._select: dict[str, tuple[NDArray, NDArray] | None] = {}
        rows, cols = [], []
        for key in self.keys:
            mask = None if masks is None else masks.get(key)
            dense = mask is None or bool(np.all(mask))
            ii, jj = np.nonzero(np.ones((dim, index[key].shape[1]), dtype=bool) if dense else mask)
            self._select[key] = None if dense else (ii, jj)
            rows.append((base + ii).ravel())
            cols.append(index[key][:, jj].ravel())
        rows = np.concatenate(rows) if rows else np.zeros(0, dtype=np.intp)
        cols = np.concatenate(cols) if cols else np.zeros(0, dtype=np.intp)
        self.shape = (ns * dim, n_cols)
        order = sp.csr_matrix((np.arange(rows.size, dtype=float) + 1, (rows, cols)), shape=self.shape)
        if order.nnz != rows.size:  # duplicate entries: sum them on every build
            self._perm = None
            self._rows, self._cols = rows, cols
        else:
            self._perm = order.data.astype(np.intp) - 1
            self._indices, self._indptr = order.indices, order.indptr
        self.pattern = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=self.shape)

    def _values(self, blocks: dict[str, NDArray]) -> NDArray:
        """The structural entries of the blocks, key by key, sample-major."""
        if not self.keys:
            return np.zeros(0)
        parts = []
        for key in self.keys:
            B, sel = blocks[key], self._select[key]
            parts.append(np.asarray(B, dtype=float).ravel() if sel is None
                         else np.asarray(B, dtype=float)[:, sel[0], sel[1]].ravel())
        return np.concatenate(parts)

    @property
    def fixed(self) -> bool:
        """Whether every entry has a position of its own (no duplicates): :meth:`data` is then available."""
        return self._perm is not None

    @property
    def indices(self) -> NDArray:
        return self._indices

    @property
    def indptr(self) -> NDArray:
        return self._indptr

    def data(self, blocks: dict[str, NDArray]) -> NDArray:
        """The CSR values (on ``indices``, ``indptr``) of the matrix of ``blocks`` (needs :attr:`fixed`)."""
        return self._values(blocks)[self._perm]

    def matrix(self, blocks: dict[str, NDArray]) -> sp.csr_matrix:
        if self._perm is None:
            return sp.csr_matrix((self._values(blocks), (self._rows, self._cols)), shape=self.shape)
        return sp.csr_matrix((self.data(blocks), self._indices, self._indptr), shape=self.shape)

    def vjp(self, blocks: dict[str, NDArray], v: NDArray) -> NDArray:
        """``Jᵀ v`` straight from the blocks (no sparse matrix is formed)."""
        V = np.asarray(v, dtype=float).reshape(-1, self.dim)
        out = np.zeros(self.shape[1])
        for key in self.keys:
            contrib = np.matmul(V[:, None, :], blocks[key])[:, 0, :]
            out += np.bincount(self.index[key].ravel(), contrib.ravel(), self.shape[1])
        return out


def _bmm(a: NDArray, b: NDArray) -> NDArray:
    """Batched matrix product ``a[s] @ b[s]`` (``matmul``: much faster than ``einsum`` for small blocks)."""
    return np.matmul(a, b)


class NLPTranscription:
    """An :class:`NLProblem` transcribed on a mesh: functions and sparse derivatives of ``z``.

    Parameters
    ----------
    problem : the nonlinear problem.
    nt, mesh, ordering : as for :class:`~dtqp.transcription.Transcription`.
    defects : ``"TR"`` or ``"HS"``.
    quadrature : default DTQP pairing (``TR→CTR``, ``HS→CQHS``).
    jacobian : ``"auto"`` (analytic when ``problem.jac`` is given), ``"analytic"`` or ``"fd"``.

    Attributes
    ----------
    t, layout : mesh and index map (shared with the internal LQ transcription ``lq``).
    H, g, c0 : quadratic part of the objective.
    Aeq, beq, Aineq, bineq, lb, ub : the linear constraints and bounds (defect rows excluded).
    eq_groups, ineq_groups : row groups of the linear rows (``"fixed"``, ``"equality[i]"``, ...).
    """

    def __init__(self, problem: NLProblem, nt: int | None = 100, defects: str = "TR",
                 quadrature: str | Quadrature | None = None, mesh: str | ArrayLike = "ED",
                 ordering: str = "blocked", jacobian: str = "auto") -> None:
        if not isinstance(problem, NLProblem):
            raise ValidationError(f"problem must be an NLProblem; got {type(problem).__name__}")
        method = defect_method(defects)
        if method.name not in NLP_METHODS:
            raise ValidationError(f"defects must be 'TR' or 'HS' for a nonlinear problem; got {defects!r}")
        if jacobian not in ("auto", "analytic", "fd"):
            raise ValidationError(f"jacobian must be 'auto', 'analytic' or 'fd'; got {jacobian!r}")
        if jacobian == "analytic" and problem.jac is None:
            raise ValidationError("jacobian='analytic' needs problem.jac; got jac=None (use 'fd' or give jac)")
        start = time.perf_counter()
        base = lookup_quadrature(DEFAULT_PAIRING[method.name] if quadrature is None else quadrature)
        self.problem, self.method, self.quadrature = problem, method, base
        self.lq = Transcription(problem.lq, nt, method, _NodePart(base), mesh, ordering)
        self.t, self.layout = self.lq.t, self.lq.layout
        self.h = np.diff(self.t)
        self.tm = 0.5 * (self.t[1:] + self.t[:-1])
        self.hs = method.name == "hermite-simpson"
        self.analytic = problem.jac is not None and jacobian != "fd"
        qp = self.lq.qp
        defect_rows = qp.eq_groups["defects"]
        keep = np.setdiff1d(np.arange(qp.Aeq.shape[0]), np.arange(qp.Aeq.shape[0])[defect_rows])
        shift = defect_rows.stop - defect_rows.start
        self.H, self.g, self.c0 = qp.H.tocsr(), qp.f, float(qp.c0)
        self.Aeq, self.beq = qp.Aeq[keep].tocsr(), qp.beq[keep]
        self.Aineq, self.bineq = qp.Aineq.tocsr(), qp.bineq
        self.lb, self.ub = qp.lb, qp.ub
        self.infeasible = list(qp.infeasible)
        self.eq_groups = {k: slice(s.start - shift, s.stop - shift) for k, s in qp.eq_groups.items()
                          if k != "defects"}
        self.ineq_groups = dict(qp.ineq_groups)
        self.w_nodes, self.w_mid = base.weights(self.t)
        lay, n = self.layout, self.layout.n
        ns = self.t.size - 1
        self.n = n
        self.n_defects = ns * problem.n_states
        self.interval_index = {"xk": lay.x[:-1], "xk1": lay.x[1:], "uk": lay.u[:-1], "uk1": lay.u[1:],
                               "um": lay.um, "p": np.broadcast_to(lay.p, (ns, lay.p.size))}
        keys = INTERVAL_KEYS if self.hs else tuple(k for k in INTERVAL_KEYS if k != "um")
        self.sparsity = problem.sparsity
        masks = None if problem.sparsity is None else defect_masks(problem.sparsity.jacobian, problem.n_states,
                                                                     problem.n_controls, self.hs)
        self.defect_structure = _Structure(problem.n_states, {k: self.interval_index[k] for k in keys}, n, masks)
        # samples of the nonlinear objective: nodes (when L is given), midpoints (midpoint quadrature)
        self.node_samples = problem.L is not None
        self.mid_samples = self.w_mid is not None and (problem.L is not None or len(problem.lagrange) > 0)
        self.node_structure = _Structure(1, {"x": lay.x, "u": lay.u, "p": np.broadcast_to(lay.p, (
            self.t.size, lay.p.size))}, n) if self.node_samples else None
        mid_keys = ("xk", "xk1", "uk", "uk1", "um" if self.hs else "", "p")
        self.mid_structure = _Structure(1, {k: self.interval_index[k] for k in mid_keys if k}, n) \
            if self.mid_samples else None
        self._defect_groups = None if self.analytic else group_columns(self.defect_structure.pattern)
        self._hessian: LagrangianHessian | None = None
        self._mid_weights = [(term, term.matrix(self.tm)) for term in problem.lagrange] if self.mid_samples \
            else []
        self._cache_z: NDArray | None = None
        self._cache: dict[str, Any] = {}
        self.evaluations = {"f": 0, "jac": 0}
        self.transcribe_time = time.perf_counter() - start

    # -- sizes -----------------------------------------------------------------------------------------
    @property
    def n_points(self) -> int:
        return self.t.size

    @property
    def has_samples(self) -> bool:
        return self.node_samples or self.mid_samples

    # -- user callables ----------------------------------------------------------------------------------
    def _f(self, t: NDArray, X: NDArray, U: NDArray, P: NDArray) -> NDArray:
        self.evaluations["f"] += 1
        return np.asarray(self.problem.f(t, X, U, P), dtype=float)

    def _jac(self, t: NDArray, X: NDArray, U: NDArray, P: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        self.evaluations["jac"] += 1
        if self.problem.jac is None:
            D = self._stage_differences(lambda *a: (self._f(t, *a),), X, U, P)[0]
            nx, nu = X.shape[1], U.shape[1]
            return D[:, :, :nx], D[:, :, nx:nx + nu], D[:, :, nx + nu:]
        return tuple(np.asarray(v, dtype=float) for v in self._raw_jac(t, X, U, P))

    def _raw_jac(self, t: NDArray, X: NDArray, U: NDArray, P: NDArray) -> tuple[NDArray, ...]:
        """``problem.jac`` with empty blocks filled in, values as returned (complex for a complex step)."""
        prob = self.problem
        fx, fu, fp = prob.jac(t, X, U, P)
        n, nx = t.size, prob.n_states
        fu = np.zeros((n, nx, 0)) if fu is None and prob.n_controls == 0 else np.asarray(fu)
        fp = np.zeros((n, nx, 0)) if fp is None and prob.n_params == 0 else np.asarray(fp)
        return np.asarray(fx), fu, fp

    def _components(self, X: NDArray, U: NDArray, P: NDArray) -> list[tuple[int, int]]:
        """``(argument, column)`` of every stage variable, in the order ``x, u, p``."""
        return [(a, j) for a, v in enumerate((X, U, P)) for j in range(v.shape[-1])]

    def _stage_differences(self, fn: Callable[..., tuple[NDArray, ...]], X: NDArray, U: NDArray, P: NDArray,
                           step: float = CENTRAL_STEP) -> tuple[NDArray, ...]:
        """Derivatives of ``fn(X, U, P)`` (a tuple of arrays, one row per time) with respect to the stage
        variables ``x, u, p``, by central differences of one component of every stage at a time (the stages do
        not interact, so this is the column grouping of the stage structure: ``2 (n_x + n_u + n_p)`` calls).
        Returns, per output, the array with the derivative index appended last."""
        columns = [self._direction(fn, X, U, P, a, j, False, step) for a, j in self._components(X, U, P)]
        out = fn(X, U, P)
        return tuple(np.stack([col[i] for col in columns], axis=-1) if columns
                     else np.zeros((*np.shape(o), 0)) for i, o in enumerate(out))

    @staticmethod
    def _direction(fn: Callable[..., tuple[NDArray, ...]], X: NDArray, U: NDArray, P: NDArray, arg: int, j: int,
                   complex_step: bool, step: float = CENTRAL_STEP) -> tuple[NDArray, ...] | None:
        """Derivative of the outputs of ``fn`` along component ``j`` of argument ``arg`` (0 ``X``, 1 ``U``, 2 ``P``)
        at every stage at once. ``complex_step``: ``Im fn(v + i δ e_j) / δ`` (exact), or ``None`` when ``fn`` does
        not carry the imaginary part (a ``ComplexWarning`` or a real result); else central differences."""
        values = (X, U, P)
        scale = max(1.0, float(np.max(np.abs(values[arg][..., j]), initial=0.0)))
        if complex_step:
            delta = 1e-20 * scale
            args = [v.astype(complex) for v in values]
            args[arg][..., j] += 1j * delta
            with warnings.catch_warnings():
                warnings.simplefilter("error", np.exceptions.ComplexWarning)
                try:
                    out = fn(*args)
                except np.exceptions.ComplexWarning:
                    return None
            if not any(np.iscomplexobj(o) for o in out):
                return None
            return tuple(np.imag(o) / delta for o in out)
        delta = step * scale
        plus, minus = [v.copy() for v in values], [v.copy() for v in values]
        plus[arg][..., j] += delta
        minus[arg][..., j] -= delta
        return tuple((np.asarray(a, dtype=float) - np.asarray(b, dtype=float)) / (2 * delta)
                     for a, b in zip(fn(*plus), fn(*minus)))

    def stage_hessian(self, t: NDArray, X: NDArray, U: NDArray, P: NDArray, lam: NDArray | None,
                      wL: NDArray | None) -> NDArray:
        """``∇² (Σ_a λ_a f_a + w L)`` over the stage variables ``(x, u, p)`` at every time, ``(n, m, m)``.

        From ``problem.hess`` / ``L_hess`` when given; else the complex step of ``jac`` / ``L_grad`` along each
        stage variable (central differences where the model does not carry complex values, and differences of
        stage differences when there is no ``jac`` / ``L_grad``)."""
        prob = self.problem
        n, m = t.size, prob.n_states + prob.n_controls + prob.n_params
        out = np.zeros((n, m, m))
        if lam is not None:
            if prob.hess is not None:
                out += stage_blocks(prob.hess(t, X, U, P, lam), prob)
            else:
                def contract(D):
                    return np.matmul(lam[:, None, :], np.concatenate(D, axis=2))[:, 0, :]
                fn = (lambda *a: self._raw_jac(t, *a)) if prob.jac is not None else (lambda *a: self._jac(t, *a))
                out += self._second(fn, X, U, P, contract, prob.jac is not None)
        if wL is not None and prob.L is not None:
            if prob.L_hess is not None:
                out += wL[:, None, None] * stage_blocks(prob.L_hess(t, X, U, P), prob)
            else:
                def contract(D):
                    return wL[:, None] * np.concatenate(D, axis=1)
                out += self._second(lambda *a: self._L_grad(t, *a), X, U, P, contract, prob.L_grad is not None)
        return 0.5 * (out + np.swapaxes(out, 1, 2))

    def _second(self, fn: Callable[..., tuple[NDArray, ...]], X: NDArray, U: NDArray, P: NDArray,
                contract: Callable[[tuple[NDArray, ...]], NDArray], analytic: bool) -> NDArray:
        """Columns ``contract(∂fn/∂v_j)`` stacked over the stage variables ``v_j``: the complex step of an
        analytic ``fn`` (central differences where it fails), wider central differences of a difference ``fn``."""
        cols = []
        for a, j in self._components(X, U, P):
            D = self._direction(fn, X, U, P, a, j, True) if analytic else None
            if D is None:
                D = self._direction(fn, X, U, P, a, j, False, CENTRAL_STEP if analytic else np.finfo(float).eps ** 0.2)
            cols.append(contract(D))
        return np.stack(cols, axis=2)

    def check_callables(self, z: NDArray) -> None:
        """Check the shapes and finiteness of ``f``, ``jac``, ``L``, ``L_grad`` once, at the point ``z``.

        Raises
        ------
        ValidationError
            Naming the callable, the expected and the received shape.
        """
        prob = self.problem
        U, X, P, _ = self.layout.unpack(z)
        t, n = self.t, self.t.size
        nx, nu, n_p = prob.n_states, prob.n_controls, prob.n_params

        def check(name: str, value: Any, shape: tuple[int, ...], labels: str) -> None:
            got = np.shape(value)
            if got != shape:
                raise ValidationError(f"{name} must return an array of shape {labels} = {shape} for t of shape "
                                      f"({n},); got {got}")
            if not np.all(np.isfinite(value)):
                raise ValidationError(f"{name} must return finite values; got NaN or Inf at the initial guess "
                                      "(give an initial_guess inside the domain of the model)")

        check("f", prob.f(t, X, U, P), (n, nx), "(n, n_states)")
        if prob.jac is not None:
            out = prob.jac(t, X, U, P)
            if not (isinstance(out, (tuple, list)) and len(out) == 3):
                raise ValidationError(f"jac must return a tuple (fx, fu, fp); got {type(out).__name__}")
            fx, fu, fp = (np.zeros((n, nx, 0)) if v is None and m == 0 else v for v, m in zip(out, (nx, nu, n_p)))
            check("jac fx", fx, (n, nx, nx), "(n, n_states, n_states)")
            check("jac fu", fu, (n, nx, nu), "(n, n_states, n_controls)")
            check("jac fp", fp, (n, nx, n_p), "(n, n_states, n_params)")
        if prob.L is not None:
            check("L", prob.L(t, X, U, P), (n,), "(n,)")
        shapes = {"x": nx, "u": nu, "p": n_p}
        for name, fn, args in (("hess", prob.hess, (t, X, U, P, np.ones((n, nx)))), ("L_hess", prob.L_hess,
                                                                                     (t, X, U, P))):
            if fn is None:
                continue
            out = fn(*args)
            if not (isinstance(out, (tuple, list)) and len(out) == 6):
                raise ValidationError(f"{name} must return a tuple (Hxx, Hxu, Huu, Hxp, Hup, Hpp); got "
                                      f"{type(out).__name__}")
            for (block, r, c), value in zip(STAGE_BLOCKS, out):
                shape = (n, shapes[r], shapes[c])
                check(f"{name} H{block}", np.zeros(shape) if value is None and 0 in shape else value, shape,
                      f"(n, n_{'states' if r == 'x' else 'controls' if r == 'u' else 'params'}, "
                      f"n_{'states' if c == 'x' else 'controls' if c == 'u' else 'params'})")
        if prob.L_grad is not None:
            out = prob.L_grad(t, X, U, P)
            if not (isinstance(out, (tuple, list)) and len(out) == 3):
                raise ValidationError(f"L_grad must return a tuple (Lx, Lu, Lp); got {type(out).__name__}")
            for name, value, shape, labels in zip(("L_grad Lx", "L_grad Lu", "L_grad Lp"), out,
                                                  ((n, nx), (n, nu), (n, n_p)),
                                                  ("(n, n_states)", "(n, n_controls)", "(n, n_params)")):
                check(name, np.zeros((n, 0)) if value is None and shape[1] == 0 else value, shape, labels)
        if self.sparsity is not None:
            self._check_sparsity(t, X, U, P)

    def _check_sparsity(self, t: NDArray, X: NDArray, U: NDArray, P: NDArray) -> None:
        """Raise a ValidationError when the model's derivatives at these stages have nonzeros outside
        :attr:`NLProblem.sparsity` (the transcription would drop them)."""
        prob, sparsity = self.problem, self.sparsity
        names = ([f"x{i}" for i in range(prob.n_states)] + [f"u{i}" for i in range(prob.n_controls)]
                 + [f"p{i}" for i in range(prob.n_params)])

        def fail(what: str, outside: NDArray) -> None:
            r, c = np.argwhere(outside)[0]
            raise ValidationError(f"sparsity.{what} misses {int(outside.sum())} structural nonzeros of the model at "
                                  f"the initial guess, e.g. row {r}, column {c} ({names[c]}): declare them (or give "
                                  f"no sparsity)")

        if prob.jac is not None:
            J = np.concatenate(self._jac(t, X, U, P), axis=2)
            outside = np.any(J != 0, axis=0) & ~sparsity.jacobian
            if outside.any():
                fail("jacobian", outside)
        if sparsity.hessian is not None:
            lam = np.random.default_rng(0).uniform(0.5, 1.5, X.shape)
            H = self.stage_hessian(t, X, U, P, lam, np.ones(t.size) if prob.L is not None else None)
            outside = np.any(H != 0, axis=0) & ~sparsity.hessian
            if outside.any():
                fail("hessian", outside)

    def _L_grad(self, t, X, U, P) -> tuple[NDArray, NDArray, NDArray]:
        """``L_grad`` with empty blocks filled in (values as returned), or stage differences of ``L``."""
        if self.problem.L_grad is None:
            g = self._stage_differences(lambda *a: (np.asarray(self.problem.L(t, *a), dtype=float),), X, U, P)[0]
            nx, nu = X.shape[1], U.shape[1]
            return g[:, :nx], g[:, nx:nx + nu], g[:, nx + nu:]
        gx, gu, gp = self.problem.L_grad(t, X, U, P)
        n = t.size
        gu = np.zeros((n, 0)) if gu is None else np.asarray(gu)
        gp = np.zeros((n, 0)) if gp is None else np.asarray(gp)
        return np.asarray(gx), gu, gp

    # -- stage evaluation (cached per z) -------------------------------------------------------------------
    def _stage(self, z: NDArray) -> dict[str, Any]:
        if self._cache_z is None or not np.array_equal(z, self._cache_z):
            self._cache_z = np.array(z, dtype=float, copy=True)
            U, X, P, Um = self.layout.unpack(self._cache_z)
            c: dict[str, Any] = {"U": U, "X": X, "P": P, "Um": Um}
            c["F"] = F = self._f(self.t, X, U, P)
            if self.hs or self.mid_samples:
                c["Xm"] = 0.5 * (X[:-1] + X[1:]) + (self.h / 8)[:, None] * (F[:-1] - F[1:])
                c["Ue"] = Um if self.hs else 0.5 * (U[:-1] + U[1:])
            if self.hs:
                c["Fm"] = self._f(self.tm, c["Xm"], Um, P)
            self._cache = c
        return self._cache

    def _stage_derivatives(self, z: NDArray) -> dict[str, Any]:
        c = self._stage(z)
        if "fx" not in c:
            c["fx"], c["fu"], c["fp"] = self._jac(self.t, c["X"], c["U"], c["P"])
            if "Xm" in c:
                h8 = (self.h / 8)[:, None, None]
                nx = self.problem.n_states
                eye = np.eye(nx)
                fx, fu, fp = c["fx"], c["fu"], c["fp"]
                c["dXm"] = {"xk": 0.5 * eye + h8 * fx[:-1], "xk1": 0.5 * eye - h8 * fx[1:],
                            "uk": h8 * fu[:-1], "uk1": -h8 * fu[1:], "p": h8 * (fp[:-1] - fp[1:])}
            if self.hs:
                c["fxm"], c["fum"], c["fpm"] = self._jac(self.tm, c["Xm"], c["Um"], c["P"])
        return c

    # -- defects ------------------------------------------------------------------------------------------
    def defects(self, z: NDArray) -> NDArray:
        """Defects ``ζ`` ``(n_intervals · n_states,)`` (interval-major)."""
        c = self._stage(z)
        X, F = c["X"], c["F"]
        if self.hs:
            zeta = X[1:] - X[:-1] - (self.h / 6)[:, None] * (F[:-1] + 4.0 * c["Fm"] + F[1:])
        else:
            zeta = X[1:] - X[:-1] - (self.h / 2)[:, None] * (F[:-1] + F[1:])
        return zeta.ravel()

    def defects_jacobian(self, z: NDArray) -> sp.csr_matrix:
        """Sparse ``∂ζ/∂z`` (analytic by the chain rule when possible, else grouped central differences)."""
        if not self.analytic:
            return fd_jacobian(self.defects, np.asarray(z, dtype=float), self.defect_structure.pattern,
                               self._defect_groups).tocsr()
        return self.defect_structure.matrix(self._defect_blocks(z))

    def defects_vjp(self, z: NDArray, v: NDArray) -> NDArray:
        """``(∂ζ/∂z)ᵀ v`` from the chain-rule blocks (with ``f_x, f_u, f_p`` by stage differences when there is
        no ``jac``)."""
        return self.defect_structure.vjp(self._defect_blocks(z), v)

    def _defect_blocks(self, z: NDArray) -> dict[str, NDArray]:
        c = self._stage_derivatives(z)
        fx, fu, fp = c["fx"], c["fu"], c["fp"]
        nx = self.problem.n_states
        eye = np.eye(nx)
        if self.hs:
            h6 = (self.h / 6)[:, None, None]
            fxm = c["fxm"]
            dFm = {k: _bmm(fxm, v) for k, v in c["dXm"].items()}
            dFm["p"] = dFm["p"] + c["fpm"]
            blocks = {"xk": -eye - h6 * (fx[:-1] + 4 * dFm["xk"]), "xk1": eye - h6 * (fx[1:] + 4 * dFm["xk1"]),
                      "uk": -h6 * (fu[:-1] + 4 * dFm["uk"]), "uk1": -h6 * (fu[1:] + 4 * dFm["uk1"]),
                      "um": -4 * h6 * c["fum"], "p": -h6 * (fp[:-1] + 4 * dFm["p"] + fp[1:])}
        else:
            h2 = (self.h / 2)[:, None, None]
            blocks = {"xk": -eye - h2 * fx[:-1], "xk1": eye - h2 * fx[1:], "uk": -h2 * fu[:-1],
                      "uk1": -h2 * fu[1:], "p": -h2 * (fp[:-1] + fp[1:])}
        return blocks

    # -- objective ----------------------------------------------------------------------------------------
    def _mid_integrand(self, c: dict[str, Any], gradient: bool) -> tuple[NDArray, ...]:
        """Integrand at the midpoints (``L`` plus the LQ Lagrange terms) and its gradient in ``x, u, p``."""
        tm, Xm, Ue, P = self.tm, c["Xm"], c["Ue"], c["P"]
        ns = tm.size
        value = np.zeros(ns)
        grads = {"x": np.zeros_like(Xm), "u": np.zeros_like(Ue), "p": np.zeros((ns, P.size))}
        if self.problem.L is not None:
            value = value + self.problem.L(tm, Xm, Ue, P)
            if gradient:
                for key, g in zip("xup", self._L_grad(tm, Xm, Ue, P)):
                    grads[key] = grads[key] + g
        values = {"x": Xm, "u": Ue, "p": np.broadcast_to(P, (ns, P.size)), "1": np.ones((ns, 1))}
        for term, M in self._mid_weights:
            left, right = values[term.left], values[term.right]
            value = value + np.einsum("ni,nij,nj->n", left, M, right)
            if gradient:
                if term.left != "1":
                    grads[term.left] = grads[term.left] + np.einsum("nij,nj->ni", M, right)
                if term.right != "1":
                    grads[term.right] = grads[term.right] + np.einsum("nij,ni->nj", M, left)
        return (value, grads) if gradient else (value,)

    def samples(self, z: NDArray) -> NDArray:
        """The weighted nonlinear objective samples ``q_s`` (nodes, then midpoints)."""
        c = self._stage(z)
        parts = []
        if self.node_samples:
            parts.append(self.w_nodes * self.problem.L(self.t, c["X"], c["U"], c["P"]))
        if self.mid_samples:
            parts.append(self.w_mid * self._mid_integrand(c, False)[0])
        return np.concatenate(parts) if parts else np.zeros(0)

    def samples_jacobian(self, z: NDArray) -> sp.csr_matrix:
        """Sparse ``∂q/∂z``."""
        z = np.asarray(z, dtype=float)
        c = self._stage_derivatives(z) if self.mid_samples else self._stage(z)
        parts = []
        if self.node_samples:
            gx, gu, gp = self._L_grad(self.t, c["X"], c["U"], c["P"])
            w = self.w_nodes[:, None, None]
            parts.append(self.node_structure.matrix({"x": w * gx[:, None, :], "u": w * gu[:, None, :],
                                                     "p": w * gp[:, None, :]}))
        if self.mid_samples:
            _, g = self._mid_integrand(c, True)
            w = self.w_mid[:, None, None]
            gx = g["x"][:, None, :]
            blocks = {k: w * _bmm(gx, v) for k, v in c["dXm"].items()}
            gu = w * g["u"][:, None, :]
            if self.hs:
                blocks["um"] = gu
            else:
                blocks["uk"] = blocks["uk"] + 0.5 * gu
                blocks["uk1"] = blocks["uk1"] + 0.5 * gu
            blocks["p"] = blocks["p"] + w * g["p"][:, None, :]
            parts.append(self.mid_structure.matrix(blocks))
        return sp.vstack(parts, format="csr") if parts else sp.csr_matrix((0, self.n))

    def objective(self, z: NDArray) -> float:
        """``½ zᵀ H z + gᵀ z + c_0 + Σ q_s(z)``."""
        value = 0.5 * z @ (self.H @ z) + self.g @ z + self.c0
        if self.has_samples:
            value += float(np.sum(self.samples(z)))
        return float(value)

    def gradient(self, z: NDArray) -> NDArray:
        grad = self.H @ z + self.g
        if self.has_samples:
            grad = grad + np.asarray(self.samples_jacobian(z).sum(axis=0)).ravel()
        return grad

    # -- Hessian -----------------------------------------------------------------------------------------
    @property
    def hessian(self) -> LagrangianHessian:
        """The fixed-pattern Lagrangian Hessian (built on first use)."""
        if self._hessian is None:
            self._hessian = LagrangianHessian(self)
        return self._hessian

    def lagrangian_hessian(self, z: NDArray, sigma: float = 1.0, nu: NDArray | None = None) -> sp.csr_matrix:
        """``σ ∇²φ(z) + Σ_r ν_r ∇²ζ_r(z)`` (sparse, symmetric; ``nu=None``: the objective's Hessian only)."""
        hess = self.hessian
        return hess.matrix(hess.values(np.asarray(z, dtype=float), sigma, nu))

    # -- initial guess --------------------------------------------------------------------------------------
    def initial_point(self, guess: Any = None) -> NDArray:
        """A starting ``z``: from ``(X, U, P)``, a :class:`~dtqp.solution.Solution` (interpolated onto this
        mesh), or by default the bounds' midpoints / fixed end states (linear in between), clipped to the
        bounds."""
        from ..solution import Solution

        prob, lay, t = self.problem, self.layout, self.t
        nt, nx, nu, n_p = t.size, prob.n_states, prob.n_controls, prob.n_params
        Um = None
        if guess is None:
            lb, ub = self._all_bounds()
            s = ((t - t[0]) / (t[-1] - t[0]))[:, None]
            X = (1 - s) * _inside(lb[lay.x[0]], ub[lay.x[0]]) + s * _inside(lb[lay.x[-1]], ub[lay.x[-1]])
            z = lay.pack(np.zeros((nt, nu)), X, _inside(lb[lay.p], ub[lay.p]))
            return np.clip(z, lb, ub)
        if isinstance(guess, Solution):
            if guess.t.size == nt and np.allclose(guess.t, t):
                X, U, P, Um = guess.X, guess.U, guess.P, (guess.Um if guess.Um.shape == lay.um.shape else None)
            else:
                X, U = guess.interpolate(np.clip(t, guess.t[0], guess.t[-1]))
                P = guess.P
        elif isinstance(guess, (tuple, list)) and len(guess) == 3:
            X, U, P = (np.asarray(g, dtype=float) for g in guess)
        else:
            raise ValidationError(f"initial_guess must be None, a Solution or a tuple (X, U, P); got "
                                  f"{type(guess).__name__}")
        X, U, P = np.asarray(X, dtype=float), np.asarray(U, dtype=float), np.asarray(P, dtype=float).reshape(-1)
        for name, value, shape in (("X", X, (nt, nx)), ("U", U, (nt, nu)), ("P", P, (n_p,))):
            if value.shape != shape:
                raise ValidationError(f"initial_guess {name} must have shape {shape}; got {value.shape}")
        return lay.pack(U, X, P, Um)

    def _all_bounds(self) -> tuple[NDArray, NDArray]:
        """Bounds on ``z`` including the fixed variables (which the LQ transcription made equality rows)."""
        lb, ub = self.lb.copy(), self.ub.copy()
        rows = self.eq_groups["fixed"]
        fixed = self.Aeq[rows]
        cols = fixed.indices
        lb[cols] = ub[cols] = self.beq[rows][np.repeat(np.arange(fixed.shape[0]), np.diff(fixed.indptr))]
        return lb, ub


def _inside(lb: NDArray, ub: NDArray) -> NDArray:
    """Midpoint of finite bounds, the finite bound when one-sided, 0 when free."""
    lo, hi = np.isfinite(lb), np.isfinite(ub)
    return np.where(lo & hi, 0.5 * (np.where(lo, lb, 0.0) + np.where(hi, ub, 0.0)),
                    np.where(lo, lb, np.where(hi, ub, 0.0)))
