r"""Linear-quadratic dynamic optimization (LQDO) problems.

An :class:`LQProblem` states

.. math::

    \min_{u(\cdot), x(\cdot), p}\; \sum_{\text{lagrange}} \int_{t_0}^{t_f} \ell(t)^\top M(t)\, r(t)\,dt
        + \sum_{\text{mayer}} \ell^\top M r
    \quad\text{s.t.}\quad \dot x = A(t) x + B(t) u + G(t) p + d(t),

with simple bounds on ``u(t), x(t), p, x0, xf, u0, uf`` and linear equality / inequality constraints. The
left and right factors ``ℓ, r`` of a term are any of the variables ``u, x, p, x0 (= x(t0)), xf (= x(tf)),
u0, uf`` or the constant ``"1"`` (linear and constant terms). DTQP semantics: there is no implicit ½ and a
cross term is counted once.

A linear constraint ``Σ coef_vᵀ v (= or ≤) b`` is a *path constraint* (imposed at every mesh point) when a
term is ``u`` or ``x`` or a coefficient depends on time; otherwise it is a single *boundary constraint*.
Everything is validated here, once; transcription and backends trust these objects. Time-varying data are
callables or expressions, whose values exist only where they are evaluated: :mod:`dtqp.timefunc` checks them
there, on every mesh the transcription uses (and here on :data:`SAMPLE_POINTS` times, to fail early).

The horizon must be one that floating-point times resolve: ``tf - t0 ≥`` :data:`HORIZON_RESOLUTION` ``·
max(1, |t0|, |tf|)`` (at ``t0 = 1e15`` the doubles are 0.125 apart, and a 1-s horizon has 9 of them; below
1e-9 time units the solvers' absolute tolerances no longer resolve the dynamics — on Bryson–Denham every
backend reports a feasible problem "infeasible" for ``tf - t0 = 1e-11``), and :meth:`LQProblem.check_mesh`
rejects meshes whose intervals span fewer than :data:`MESH_RESOLUTION` rounding units of the times.
"""
from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ValidationError
from .timefunc import TimeMatrix, as_time_matrix, check_functions, zeros

VARIABLES = ("u", "x", "p", "x0", "xf", "u0", "uf", "1")
#: Variables that are functions of time.
PATH_VARIABLES = ("u", "x")
#: Factors allowed in Lagrange and Mayer terms.
LAGRANGE_VARIABLES = ("u", "x", "p", "1")
MAYER_VARIABLES = ("x0", "xf", "u0", "uf", "p", "1")
#: DTQP numeric type codes for the variables.
TYPE_CODES = {1: "u", 2: "x", 3: "p", 4: "x0", 5: "xf", 6: "u0", 7: "uf", 0: "1"}
#: shortest horizon ``tf - t0`` relative to ``max(1, |t0|, |tf|)``
HORIZON_RESOLUTION = 1e-9
#: shortest mesh interval, in rounding units ``eps · max(|t0|, |tf|)`` of the times (relative rounding of an
#: interval length at most 1e-4)
MESH_RESOLUTION = 1e4
#: times at which time-varying data are evaluated (and so checked) when a problem is built
SAMPLE_POINTS = 7
#: default limit [bytes] on the estimated memory of one transcription (see :func:`set_memory_limit`)
DEFAULT_MEMORY_LIMIT = 8 * 2**30
_memory_limit: list[float | None] = [None]


def set_memory_limit(limit: float | None) -> None:
    """Set the largest estimated memory [bytes] a transcription may take (``None``: the default, or the
    ``DTQP_MEMORY_LIMIT`` environment variable when set; ``float('inf')``: no limit)."""
    if limit is not None and not (isinstance(limit, (int, float)) and limit > 0):
        raise ValidationError(f"limit must be a positive number of bytes or None; got {limit!r}")
    _memory_limit[0] = None if limit is None else float(limit)


def memory_limit() -> float:
    """The current limit of :func:`set_memory_limit` [bytes]."""
    if _memory_limit[0] is not None:
        return _memory_limit[0]
    env = os.environ.get("DTQP_MEMORY_LIMIT")
    try:
        return float(env) if env else float(DEFAULT_MEMORY_LIMIT)
    except ValueError as exc:
        raise ValidationError(f"DTQP_MEMORY_LIMIT must be a number of bytes; got {env!r}") from exc


def transcription_memory(n_states: int, n_controls: int, n_params: int, n_points: int,
                         midpoint_controls: bool = False) -> float:
    """Estimated peak memory [bytes] of transcribing a problem of these sizes on ``n_points`` mesh points: per
    point, the sampled matrices (``A, B, G, d`` and the objective weights at nodes and midpoints), the stored
    entries of ``H`` (``(n_x + n_u)²``) and of the defect rows (``n_x (2 n_x + 2 n_u + n_p)``) at 16 bytes each,
    times 4 for the assembly copies, and the vectors of the QP."""
    nx, nu, n_p = n_states, n_controls, n_params
    nu_all = nu * (2 if midpoint_controls else 1)
    samples = 2 * 8 * (nx * nx + nx * nu + nx * n_p + nx + (nx + nu + 1) ** 2)
    entries = 16 * ((nx + nu_all) ** 2 + nx * (2 * nx + 2 * nu_all + n_p)) * 4
    vectors = 8 * 12 * (nx + nu_all)
    return float(n_points) * (samples + entries + vectors)


def _sequence(value: Any, argument: str, what: str) -> Sequence[Any]:
    """``value`` if it is a list or tuple (of ``what``), else a clear error (``None`` is no empty list)."""
    if isinstance(value, (list, tuple)):
        return value
    return_type = "None" if value is None else type(value).__name__
    raise ValidationError(f"{argument} must be a list of {what} (or an empty list); got {return_type}")


def _variable(name: Any, allowed: Sequence[str], argument: str) -> str:
    if isinstance(name, (int, np.integer)) and int(name) in TYPE_CODES:
        name = TYPE_CODES[int(name)]
    if name not in allowed:
        raise ValidationError(f"{argument} must be one of {list(allowed)}; got {name!r}")
    return str(name)


def _fields(value: Any, cls: type, keys: tuple[str, ...], argument: str) -> tuple[Any, ...]:
    """The fields ``keys`` of a ``cls`` instance, a dict with (a subset of) those keys, or a tuple of them."""
    if isinstance(value, cls):
        return tuple(getattr(value, k) for k in keys)
    if isinstance(value, Mapping):
        unknown = set(value) - set(keys)
        if unknown:
            raise ValidationError(f"{argument} may have keys {', '.join(keys)}; got {sorted(unknown)}")
        return tuple(value.get(k) for k in keys)
    if isinstance(value, Sequence) and not isinstance(value, str) and len(value) == len(keys):
        return tuple(value)
    raise ValidationError(f"{argument} must be a {cls.__name__}, a ({', '.join(keys)}) tuple or a dict; "
                          f"got {value!r}")


@dataclass(frozen=True)
class Term:
    """One objective term ``leftᵀ M right`` (integrated over time when it is a Lagrange term).

    ``matrix`` has shape ``(dim(left), dim(right))``; it may depend on time in Lagrange terms.
    """

    left: str
    right: str
    matrix: TimeMatrix


@dataclass(frozen=True)
class Bound:
    """Simple bounds ``lb ≤ var ≤ ub`` (column vectors; ``±inf`` where unbounded; time-varying for u, x)."""

    var: str
    lb: TimeMatrix
    ub: TimeMatrix


@dataclass(frozen=True)
class LinearConstraint:
    """``Σ_v C_v v (= or ≤) b`` with ``C_v`` of shape ``(m, dim(v))`` and ``b`` of shape ``(m, 1)``."""

    terms: tuple[tuple[str, TimeMatrix], ...]
    b: TimeMatrix
    kind: str  # "eq" or "ineq"

    @property
    def n_rows(self) -> int:
        return self.b.shape[0]

    @property
    def is_path(self) -> bool:
        """Whether the constraint holds at every mesh point (it involves u, x or time-varying data)."""
        return (any(v in PATH_VARIABLES or not c.is_constant for v, c in self.terms)
                or not self.b.is_constant)


@dataclass(frozen=True)
class LQProblem:
    """A linear-quadratic dynamic optimization problem (see the module docstring for the math).

    Parameters
    ----------
    t0, tf : horizon [s] (or whatever unit ``t`` has); ``tf > t0``.
    A, B, G, d : dynamics matrices of shapes ``(nx, nx)``, ``(nx, nu)``, ``(nx, np)``, ``(nx, 1)``; each a
        number/array/nested list (entries may be expression strings in ``t``) or a vectorized callable of
        ``t`` of shape ``(n,)`` returning ``(n, rows, cols)``. Missing ones are zero.
    n_states, n_controls, n_params : dimensions; inferred from the matrices when omitted.
    lagrange, mayer : objective terms: :class:`Term`, ``(left, right, matrix)`` tuples or
        ``{"left", "right", "matrix"}`` dicts.
    bounds : :class:`Bound`, ``(var, lb, ub)`` or ``{"var", "lb", "ub"}``; ``None`` entries are unbounded.
    equality, inequality : :class:`LinearConstraint` or ``{"terms": [{"var", "coef"}], "b"}`` dicts (the
        problem-file form); ``coef`` is a vector (one row) or an ``(m, dim)`` matrix.
    name : label used in summaries.
    metadata : other keys of a problem file (``reference``, ``notes``, ...), kept as they are.
    functions : ``{name: f}`` vectorized functions of time that expression strings may call besides the
        whitelist (e.g. a road velocity ``z0dot(t)`` from measured data); see :func:`dtqp.timefunc.compile_expression`.
    """

    t0: float
    tf: float
    A: Any = None
    B: Any = None
    G: Any = None
    d: Any = None
    n_states: int | None = None
    n_controls: int | None = None
    n_params: int | None = None
    lagrange: Sequence[Any] = ()
    mayer: Sequence[Any] = ()
    bounds: Sequence[Any] = ()
    equality: Sequence[Any] = ()
    inequality: Sequence[Any] = ()
    name: str = ""
    metadata: Mapping[str, Any] = field(default_factory=dict)
    functions: Mapping[str, Callable[..., Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for arg in ("t0", "tf"):
            value = getattr(self, arg)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                    or not np.isfinite(value):
                raise ValidationError(f"{arg} must be a finite number; got {value!r}")
            set_(self, arg, float(value))
        if not self.tf > self.t0:
            raise ValidationError(f"tf must be greater than t0; got t0={self.t0:g}, tf={self.tf:g}")
        shortest = HORIZON_RESOLUTION * max(1.0, abs(self.t0), abs(self.tf))
        if self.tf - self.t0 < shortest:
            raise ValidationError(
                f"tf - t0 must be at least {HORIZON_RESOLUTION:g}·max(1, |t0|, |tf|) = {shortest:.3g}, so that "
                f"floating-point times and the solvers' tolerances resolve the horizon; got t0={self.t0!r}, "
                f"tf={self.tf!r} (tf - t0 = {self.tf - self.t0:.3g}): shift time so that t0 = 0, or choose a "
                "time unit in which the horizon is not tiny")
        set_(self, "functions", check_functions(self.functions))
        for arg, what in (("lagrange", "terms"), ("mayer", "terms"), ("bounds", "bounds"),
                          ("equality", "constraints"), ("inequality", "constraints")):
            _sequence(getattr(self, arg), arg, what)
        nx = self._dimension("n_states", [(self.A, 0), (self.A, 1), (self.B, 0), (self.G, 0), (self.d, 0)])
        nu = self._dimension("n_controls", [(self.B, 1)])
        n_p = self._dimension("n_params", [(self.G, 1)])
        if nx == 0:
            raise ValidationError("n_states must be at least 1; got 0 (give A, B, G or d, or n_states)")
        set_(self, "n_states", nx)
        set_(self, "n_controls", nu)
        set_(self, "n_params", n_p)
        for name, shape in (("A", (nx, nx)), ("B", (nx, nu)), ("G", (nx, n_p)), ("d", (nx, 1))):
            value = getattr(self, name)
            set_(self, name, zeros(shape) if value is None else
                 as_time_matrix(value, name, shape, vector=(name == "d"), functions=self.functions))
        set_(self, "lagrange", tuple(self._term(t, LAGRANGE_VARIABLES, f"lagrange[{i}]", True)
                                     for i, t in enumerate(self.lagrange)))
        set_(self, "mayer", tuple(self._term(t, MAYER_VARIABLES, f"mayer[{i}]", False)
                                  for i, t in enumerate(self.mayer)))
        set_(self, "bounds", tuple(self._bound(b, f"bounds[{i}]") for i, b in enumerate(self.bounds)))
        set_(self, "equality", tuple(self._constraint(c, "eq", f"equality[{i}]")
                                     for i, c in enumerate(self.equality)))
        set_(self, "inequality", tuple(self._constraint(c, "ineq", f"inequality[{i}]")
                                       for i, c in enumerate(self.inequality)))
        set_(self, "metadata", dict(self.metadata))
        self._check_finite()

    # -- construction helpers -------------------------------------------------------------------------
    def _dimension(self, name: str, sources: Iterable[tuple[Any, int]]) -> int:
        given = getattr(self, name)
        if given is not None:
            if isinstance(given, bool) or not isinstance(given, (int, np.integer)) or given < 0:
                raise ValidationError(f"{name} must be a non-negative integer; got {given!r}")
            return int(given)
        for data, axis in sources:
            if data is None or callable(data) and not isinstance(data, TimeMatrix):
                continue
            shape = data.shape if isinstance(data, TimeMatrix) else np.shape(np.array(data, dtype=object))
            if len(shape) == 0:
                shape = (1, 1)
            elif len(shape) == 1:
                shape = (shape[0], 1) if (name == "n_states" and data is self.d) else (1, shape[0])
            return int(shape[axis])
        if name == "n_states":
            raise ValidationError("n_states must be given when A, B, G and d are all callables or missing")
        return 0

    def dim(self, var: str) -> int:
        """Dimension of a variable name (``"1"`` has dimension 1)."""
        return {"u": self.n_controls, "x": self.n_states, "p": self.n_params, "x0": self.n_states,
                "xf": self.n_states, "u0": self.n_controls, "uf": self.n_controls, "1": 1}[var]

    def _term(self, term: Any, allowed: Sequence[str], argument: str, lagrange: bool) -> Term:
        left, right, matrix = _fields(term, Term, ("left", "right", "matrix"), argument)
        left = _variable(left, allowed, f"{argument}.left")
        right = _variable(right, allowed, f"{argument}.right")
        shape = (self.dim(left), self.dim(right))
        if 0 in shape:
            raise ValidationError(f"{argument} uses {left!r}/{right!r} but that variable has dimension 0")
        tm = as_time_matrix(matrix, f"{argument}.matrix", shape, functions=self.functions)
        if not lagrange and not tm.is_constant:
            raise ValidationError(f"{argument}.matrix must be constant in a Mayer term; got a time function")
        return Term(left, right, tm)

    def _bound(self, bound: Any, argument: str) -> Bound:
        var, lb, ub = _fields(bound, Bound, ("var", "lb", "ub"), argument)
        var = _variable(var, VARIABLES[:-1], f"{argument}.var")
        n = self.dim(var)
        if n == 0:
            raise ValidationError(f"{argument}.var is {var!r}, which has dimension 0 in this problem")
        lb_tm = self._bound_side(lb, -np.inf, n, f"{argument}.lb")
        ub_tm = self._bound_side(ub, np.inf, n, f"{argument}.ub")
        if var not in PATH_VARIABLES and not (lb_tm.is_constant and ub_tm.is_constant):
            raise ValidationError(f"{argument} on {var!r} must be constant; only u and x bounds may depend on t")
        if lb_tm.is_constant and ub_tm.is_constant and np.any(lb_tm.value > ub_tm.value):
            i = int(np.argmax(lb_tm.value[:, 0] > ub_tm.value[:, 0]))
            raise ValidationError(f"{argument}.lb must not exceed ub; got lb[{i}]={lb_tm.value[i, 0]:g} > "
                                  f"ub[{i}]={ub_tm.value[i, 0]:g}")
        return Bound(var, lb_tm, ub_tm)

    def _bound_side(self, side: Any, default: float, n: int, argument: str) -> TimeMatrix:
        """One side of a bound: ``None`` (unbounded), a scalar for every component, a list of ``n`` entries
        (numbers, ``None``, expression strings), a callable of ``t`` or a time matrix; NaN is no bound value."""
        if isinstance(side, TimeMatrix):
            tm = side
        elif side is None:
            value = np.full((n, 1), default)
            value.setflags(write=False)
            return TimeMatrix((n, 1), value, source=[None] * n)
        elif callable(side):
            tm = as_time_matrix(side, argument, (n, 1), vector=True, allow_infinite=True)
        else:
            entries = _vector_entries(side, n, argument, "(a single number, not a list, bounds every component)")
            entries = np.array([default if e is None else e for e in entries], dtype=object)
            if not any(isinstance(e, str) for e in entries):
                value = np.array([_bound_number(e, f"{argument}[{i}]") for i, e in enumerate(entries)])
                value = value.reshape(n, 1)
                value.setflags(write=False)
                return TimeMatrix((n, 1), value, source=[None if not np.isfinite(v) else float(v)
                                                         for v in value[:, 0]])
            tm = as_time_matrix(list(entries), argument, (n, 1), vector=True, functions=self.functions,
                                allow_infinite=True)
        if tm.shape != (n, 1):
            raise ValidationError(f"{argument} must have {n} entries; got shape {tm.shape}")
        return tm

    def _constraint(self, con: Any, kind: str, argument: str) -> LinearConstraint:
        if isinstance(con, LinearConstraint):
            return LinearConstraint(con.terms, con.b, kind)
        if not isinstance(con, Mapping) or "terms" not in con:
            raise ValidationError(f"{argument} must be a LinearConstraint or a dict with 'terms' and 'b'; got {con!r}")
        unknown = set(con) - {"terms", "b"}
        if unknown:
            raise ValidationError(f"{argument} may have keys terms, b; got {sorted(unknown)}")
        terms_in = _sequence(con["terms"], f"{argument}.terms", "{var, coef} terms")
        if not terms_in:
            raise ValidationError(f"{argument}.terms must not be empty")
        rows = None
        terms = []
        for j, term in enumerate(terms_in):
            where = f"{argument}.terms[{j}]"
            if not isinstance(term, Mapping) or set(term) != {"var", "coef"}:
                raise ValidationError(f"{where} must be a dict with keys var and coef; got {term!r}")
            var = _variable(term["var"], VARIABLES[:-1], f"{where}.var")
            n = self.dim(var)
            coef = term["coef"]
            arr = np.array(coef, dtype=object) if not callable(coef) else None
            if arr is not None and arr.ndim <= 1:
                coef = np.reshape(arr, (1, -1))
            m = rows if rows is not None else (np.shape(coef)[0] if arr is not None else None)
            if m is None:
                raise ValidationError(f"{where}.coef given as a callable needs a matrix-valued first term")
            tm = as_time_matrix(coef, f"{where}.coef", (m, n), functions=self.functions)
            rows = m
            terms.append((var, tm))
        b = con.get("b", 0.0)
        if not (callable(b) or isinstance(b, TimeMatrix)):
            b = list(_vector_entries(b, rows, f"{argument}.b", "(a single number, not a list, applies to every "
                                                                "row)"))
        b_tm = as_time_matrix(b, f"{argument}.b", (rows, 1), vector=True, functions=self.functions)
        return LinearConstraint(tuple(terms), b_tm, kind)

    def time_matrices(self) -> Iterable[tuple[str, TimeMatrix, bool]]:
        """``(argument name, time matrix, whether ±inf is allowed)`` of every piece of problem data."""
        for name in ("A", "B", "G", "d"):
            yield name, getattr(self, name), False
        for kind in ("lagrange", "mayer"):
            for i, term in enumerate(getattr(self, kind)):
                yield f"{kind}[{i}].matrix", term.matrix, False
        for i, bound in enumerate(self.bounds):
            yield f"bounds[{i}].lb", bound.lb, True
            yield f"bounds[{i}].ub", bound.ub, True
        for kind in ("equality", "inequality"):
            for i, con in enumerate(getattr(self, kind)):
                for j, (_, coef) in enumerate(con.terms):
                    yield f"{kind}[{i}].terms[{j}].coef", coef, False
                yield f"{kind}[{i}].b", con.b, False

    def _check_finite(self) -> None:
        """Evaluate the time-varying data at :data:`SAMPLE_POINTS` times, so that bad values fail when the
        problem is built (the transcription's evaluations check every mesh it uses)."""
        t = np.linspace(self.t0, self.tf, SAMPLE_POINTS)
        for name, tm, infinite in self.time_matrices():
            if not tm.is_constant:
                tm.nonfinite_check(t, name, infinite)

    def check_mesh(self, t: NDArray[np.float64]) -> None:
        """Raise unless every interval of the mesh ``t`` spans at least :data:`MESH_RESOLUTION` rounding units
        ``eps · max(|t0|, |tf|)`` of the times (called by the transcription; at ``t0 = 1e15`` an
        equidistant mesh of 100 points on a 1-s horizon has only 9 distinct times)."""
        h = np.diff(t)
        shortest = MESH_RESOLUTION * np.finfo(float).eps * max(abs(self.t0), abs(self.tf))
        k = int(np.argmin(h))
        if not h[k] > shortest:
            raise ValidationError(
                f"mesh intervals must span at least {MESH_RESOLUTION:g} rounding units of the times "
                f"({shortest:.3g} with |t| up to {max(abs(self.t0), abs(self.tf)):.3g}); got an interval of "
                f"{h[k]:.3g} at t={float(t[k])!r} with nt={t.size}, t0={self.t0!r}, tf={self.tf!r}: use fewer "
                "points, or shift time so that t0 = 0")

    # -- conveniences ---------------------------------------------------------------------------------
    def check_size(self, n_points: int | None, midpoint_controls: bool = False) -> int | None:
        """``n_points`` after checking that transcribing on that many points fits the memory limit
        (:func:`transcription_memory` against :func:`memory_limit`), before anything is allocated."""
        if n_points is None or not isinstance(n_points, (int, np.integer)):
            return n_points
        need = transcription_memory(self.n_states, self.n_controls, self.n_params, int(n_points), midpoint_controls)
        limit = memory_limit()
        if need > limit:
            raise ValidationError(
                f"nt must keep the transcription within the memory limit of {limit / 2**30:.3g} GiB; got nt = "
                f"{int(n_points)}, which needs about {need / 2**30:.3g} GiB. Use fewer points, or raise the limit "
                "with dtqp.set_memory_limit(bytes) or the DTQP_MEMORY_LIMIT environment variable")
        return n_points

    @property
    def is_time_invariant(self) -> bool:
        """Whether ``A, B, G, d`` are all constant."""
        return all(getattr(self, n).is_constant for n in ("A", "B", "G", "d"))

    def derived(self, **changes: Any) -> LQProblem:
        """A copy with some fields replaced by values already in the validated forms of this class
        (:class:`TimeMatrix` data, :class:`Term` tuples, constraint objects of the same dimensions), not validated
        again: for problems derived from this one, such as the complex-step perturbations of its data."""
        other = object.__new__(LQProblem)
        other.__dict__.update(self.__dict__)
        other.__dict__.update(changes)
        return other

    def replace(self, **changes: Any) -> LQProblem:
        """A copy with some fields replaced (validated again)."""
        fields = {name: getattr(self, name) for name in (
            "t0", "tf", "A", "B", "G", "d", "n_states", "n_controls", "n_params", "lagrange", "mayer", "bounds",
            "equality", "inequality", "name", "metadata", "functions")}
        fields.update(changes)
        return LQProblem(**fields)


def _vector_entries(side: Any, n: int, argument: str, scalar_hint: str) -> NDArray:
    """The ``n`` entries of a bound side or right-hand side: a scalar is repeated, a list must have ``n``."""
    if not isinstance(side, (list, tuple, np.ndarray)) or np.ndim(side) == 0:
        return np.array([side.item() if isinstance(side, np.ndarray) else side] * n, dtype=object)
    try:
        entries = np.array(side, dtype=object)
    except ValueError as exc:
        raise ValidationError(f"{argument} must be a list of {n} entries; got {side!r}"[:400]) from exc
    if entries.ndim == 2 and entries.shape[1] == 1:  # a column [[a], [b]]
        entries = entries[:, 0]
    if entries.ndim != 1 or entries.size != n:
        raise ValidationError(f"{argument} must have {n} entries; got "
                              + (f"{entries.size}" if entries.ndim == 1 else f"shape {entries.shape}")
                              + f" {scalar_hint}")
    return entries


def _bound_number(entry: Any, argument: str) -> float:
    if isinstance(entry, bool):
        raise ValidationError(f"{argument} must be a number, None or an expression string; got {entry!r}")
    try:
        value = float(entry)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"{argument} must be a number, None or an expression string; got {entry!r}") from exc
    if np.isnan(value):
        raise ValidationError(f"{argument} must not be NaN (use None or ±inf for no bound); got nan")
    return value


def _symmetric_weight(W: TimeMatrix) -> TimeMatrix:
    """A time-varying weight ``W(t)`` whose values are checked to be symmetric wherever they are evaluated."""
    def evaluate(t: NDArray[np.float64]) -> NDArray:
        values = W(t)
        asym = ~np.isclose(values, np.swapaxes(values, 1, 2), rtol=1e-12, atol=0)
        if asym.any():
            k = int(np.argwhere(asym)[0][0])
            raise ValidationError(f"W must be symmetric at every time it is evaluated; got an asymmetric matrix at "
                                  f"t={t[k]:.10g}")
        return values
    return TimeMatrix(W.shape, None, evaluate)


def _output_factors(C: Any, D: Any, e: Any, W: Any, n_states: int, n_controls: int
                    ) -> tuple[TimeMatrix, TimeMatrix | None, TimeMatrix | None, NDArray | TimeMatrix]:
    C_tm = as_time_matrix(C, "C", None)
    ny = C_tm.shape[0]
    if C_tm.shape != (ny, n_states):
        raise ValidationError(f"C must have shape (ny, {n_states}); got {C_tm.shape}")
    D_tm = None if D is None or n_controls == 0 else as_time_matrix(D, "D", (ny, n_controls))
    e_tm = None if e is None else as_time_matrix(e, "e", (ny, 1), vector=True)
    if W is not None and (callable(W) or isinstance(W, TimeMatrix)
                          or any(isinstance(v, str) for v in np.asarray(W, dtype=object).flat)):
        W_tm = as_time_matrix(W, "W", (ny, ny))
        if not W_tm.is_constant:
            return C_tm, D_tm, e_tm, _symmetric_weight(W_tm)
        W = W_tm.value
    W_val = np.eye(ny) if W is None else np.asarray(W, dtype=float)
    if W_val.shape != (ny, ny):
        raise ValidationError(f"W must have shape ({ny}, {ny}); got {W_val.shape}")
    if not np.allclose(W_val, W_val.T, rtol=1e-12, atol=0):
        raise ValidationError("W must be symmetric; got an asymmetric matrix")
    return C_tm, D_tm, e_tm, W_val


def _product(a: TimeMatrix, b: TimeMatrix, W: NDArray | TimeMatrix, scale: float) -> TimeMatrix:
    """``scale · aᵀ W b`` as a time matrix (constant when all three factors are)."""
    shape = (a.shape[1], b.shape[1])
    if isinstance(W, TimeMatrix):
        def evaluate(t: NDArray[np.float64]) -> NDArray:
            left = np.swapaxes(a(t), 1, 2) if not a.is_constant else a.value.T
            right = b(t) if not b.is_constant else b.value
            return scale * (left @ (W(t) @ right))
        return TimeMatrix(shape, None, evaluate)
    if a.is_constant and b.is_constant:
        return as_time_matrix(scale * a.value.T @ W @ b.value, "term", shape)
    # batched matrix products with the constant factor folded in once (a three-operand einsum loops in C
    # over every (t, r, s, j): 10x slower for the rail outputs at nt = 1000)
    if b.is_constant:
        Wb = scale * (W @ b.value)
        return TimeMatrix(shape, None, lambda t: np.swapaxes(a(t), 1, 2) @ Wb)
    if a.is_constant:
        aW = scale * (a.value.T @ W)
        return TimeMatrix(shape, None, lambda t: aW @ b(t))
    return TimeMatrix(shape, None, lambda t: scale * (np.swapaxes(a(t), 1, 2) @ (W @ b(t))))


def _output_pairs(has_D: bool, has_e: bool) -> list[tuple[str, str, str, str, float]]:
    """``(left, right, factor_l, factor_r, scale)`` of the expanded output objective, in term order."""
    pairs = [("x", "x", "C", "C", 1.0)]
    if has_D:
        pairs += [("u", "u", "D", "D", 1.0), ("x", "u", "C", "D", 2.0)]
    if has_e:
        pairs += [("1", "x", "e", "C", 2.0), ("1", "1", "e", "e", 1.0)]
        if has_D:
            pairs.append(("1", "u", "e", "D", 2.0))
    return pairs


def output_objective(C: Any, D: Any = None, e: Any = None, W: Any = None, *, n_states: int,
                     n_controls: int = 0) -> list[Term]:
    r"""Lagrange terms of :math:`\int (C x + D u + e(t))^\top W (C x + D u + e(t))\,dt`.

    Parameters
    ----------
    C : ``(ny, nx)`` output map of the states (constant or time function).
    D : ``(ny, nu)`` feed-through of the controls; zero when omitted.
    e : ``(ny, 1)`` known output offset, e.g. the disturbance part of an acceleration; zero when omitted.
    W : ``(ny, ny)`` symmetric weight: a constant, or a time function (callable ``W(t)`` returning
        ``(n, ny, ny)``, expression entries, a time matrix), e.g. a window ``w(t) W_0`` that leaves a start-up
        interval out of the objective; identity when omitted. A time-varying ``W`` is checked to be symmetric
        wherever it is evaluated.
    n_states, n_controls : problem dimensions.

    Returns
    -------
    Terms ``x·CᵀWC·x``, ``u·DᵀWD·u``, ``2 x·CᵀWD·u``, ``2 eᵀWC·x``, ``eᵀWe`` and ``2 eᵀWD·u`` in this
    order (those without ``D`` or ``e`` omitted), ready for ``LQProblem(lagrange=...)``.

    Notes
    -----
    The quadrature integrates the product ``W(t) L(t)`` at its points, so a weight with a jump is integrated
    exactly only when the jump sits on a mesh node and ``W`` takes the mean of its one-sided values there: a
    window ``w = 0`` before ``t_a``, ``1/2`` at ``t_a`` and ``1`` after gives, with the composite trapezoid
    (or Simpson) rule on a mesh with a node at ``t_a``, exactly that rule over ``[t_a, t_f]``. A jump inside
    an interval costs a quadrature error of the order ``h max |L|`` (first order in the step).
    """
    C_tm, D_tm, e_tm, W_val = _output_factors(C, D, e, W, n_states, n_controls)
    factors = {"C": C_tm, "D": D_tm, "e": e_tm}
    return [Term(left, right, _product(factors[a], factors[b], W_val, scale))
            for left, right, a, b, scale in _output_pairs(D_tm is not None, e_tm is not None)]


def output_objective_derivative(C: Any, D: Any = None, e: Any = None, W: Any = None, *, dC: Any = None,
                                dD: Any = None, de: Any = None, n_states: int, n_controls: int = 0,
                                offset: int = 0) -> dict[int, TimeMatrix]:
    """Derivatives of the :func:`output_objective` term matrices for derivatives ``dC, dD, de`` of the factors.

    Returns ``{offset + term index: d(term matrix)}`` (product rule), the form
    :class:`dtqp.ProblemDerivative` takes for ``lagrange``; ``offset`` is the position of the first output
    term in the problem's Lagrange list.
    """
    C_tm, D_tm, e_tm, W_val = _output_factors(C, D, e, W, n_states, n_controls)
    factors = {"C": C_tm, "D": D_tm, "e": e_tm}
    d_factors = {"C": None if dC is None else as_time_matrix(dC, "dC", C_tm.shape),
                 "D": None if dD is None or D_tm is None else as_time_matrix(dD, "dD", D_tm.shape),
                 "e": None if de is None or e_tm is None else as_time_matrix(de, "de", e_tm.shape, vector=True)}
    out: dict[int, TimeMatrix] = {}
    for i, (_, _, a, b, scale) in enumerate(_output_pairs(D_tm is not None, e_tm is not None)):
        parts = []
        if d_factors[a] is not None:
            parts.append(_product(d_factors[a], factors[b], W_val, scale))
        if d_factors[b] is not None:
            parts.append(_product(factors[a], d_factors[b], W_val, scale))
        if parts:
            out[offset + i] = parts[0] if len(parts) == 1 else _sum(parts)
    return out


def _sum(parts: list[TimeMatrix]) -> TimeMatrix:
    if all(p.is_constant for p in parts):
        return as_time_matrix(sum(p.value for p in parts), "term", parts[0].shape)
    return TimeMatrix(parts[0].shape, None, lambda t: sum(p(t) for p in parts))


def evaluate_objective(problem: LQProblem, t: NDArray[np.float64], X: NDArray, U: NDArray,
                       P: NDArray) -> NDArray[np.float64]:
    """Integrand of the Lagrange terms at the times ``t`` for given trajectories (for plots and checks).

    Returns ``(n,)``; integrate it with any quadrature to compare with ``Solution.objective``.
    """
    values = {"u": U, "x": X, "p": np.broadcast_to(P, (t.size, problem.n_params)), "1": np.ones((t.size, 1))}
    out = np.zeros(t.size)
    for term in problem.lagrange:
        out += np.einsum("ni,nij,nj->n", values[term.left], term.matrix(t), values[term.right])
    return out
