r"""Nested co-design: an outer ``scipy.optimize`` loop over plant variables θ, one certified QP per candidate.

.. math::  \min_{θ \in Θ}\; V(θ),\qquad V(θ) = \min_{z}\; \{\tfrac12 z^\top H(θ) z + f(θ)^\top z + c_0(θ)
           : A_{eq}(θ) z = b_{eq}(θ), \dots\}

The inner problem is the DT QP of ``build(θ)``; it is convex, so ``V(θ)`` is its certified global optimum. The
outer gradient is exact, from the inner multipliers (envelope theorem, :func:`dtqp.objective_gradient`):
``dV/dθ_i = ∂L/∂θ_i`` with the user's ``dA/dθ_i`` etc. One :class:`~dtqp.transcription.Transcription` serves
every candidate (:meth:`~dtqp.transcription.Transcription.update` keeps the sparsity pattern; backend objects
reuse their structure), each inner solve is warm-started from the previous one, and repeated candidates are
answered from a cache. Plant variables may be optimized in log scale (``s = log θ``, ``dV/ds = θ dV/dθ``),
which suits stiffnesses spanning decades.

Outer methods: ``"L-BFGS-B"`` (bounds only), ``"SLSQP"`` and ``"trust-constr"`` (bounds and constraints on θ),
each with ``gradient="exact"`` or ``"fd"`` (finite differences, for comparison); ``multistart`` runs several
starts (on an executor if given) and keeps the best; ``global_stage="differential_evolution"`` or ``"shgo"``
runs a global search over the bounds first and polishes its best point locally.
"""
from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import scipy.optimize as opt
from numpy.typing import ArrayLike, NDArray

from ..backends.base import Status
from ..errors import ValidationError
from ..multiphase import MultiphaseProblem, MultiphaseTranscription
from ..problem import LQProblem
from ..sensitivity import objective_gradient
from ..solution import Solution
from ..solve import solve
from ..transcription import Transcription
from .sweep import sweep

#: ``θ -> problem`` or ``θ -> (problem, derivatives)``, the problem an LQProblem or a MultiphaseProblem
Build = Callable[[NDArray[np.float64]], Any]
OUTER_METHODS = ("L-BFGS-B", "SLSQP", "trust-constr")


@dataclass(frozen=True)
class HistoryRecord:
    """One inner solve: the candidate, its optimal value, gradient, status and wall time [s]."""

    theta: list[float]
    objective: float
    gradient: list[float] | None
    status: str
    time: float
    cached: bool = False


@dataclass
class CodesignResult:
    """Outcome of a nested co-design run.

    Attributes
    ----------
    theta : best plant vector (natural scale), with ``names``.
    objective : ``V(theta)``.
    status : :class:`~dtqp.backends.base.Status` — ``OPTIMAL`` when the outer optimizer converged and the
        inner solve at ``theta`` is certified.
    inner : the inner :class:`~dtqp.solution.Solution` at ``theta``.
    outer : the scipy ``OptimizeResult`` (or a list of them for multistart).
    history : one :class:`HistoryRecord` per inner evaluation, in order.
    """

    theta: NDArray[np.float64]
    names: list[str]
    objective: float
    status: Status
    message: str
    inner: Solution | None
    outer: Any
    history: list[HistoryRecord] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status is Status.OPTIMAL

    @property
    def n_inner_solves(self) -> int:
        return sum(not h.cached for h in self.history)

    def plant(self) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.names, self.theta)}

    def summary(self) -> str:
        plant = ", ".join(f"{n} = {v:.6g}" for n, v in self.plant().items())
        return (f"nested co-design: {self.status.value}, objective {self.objective:.10g} at {plant}; "
                f"{self.n_inner_solves} inner solves, {self.timings.get('total', 0.0):.2f} s. {self.message}")

    def save(self, path: str | Path) -> None:
        """Write the result (not the inner trajectories: save ``inner`` separately) as JSON."""
        data = {"theta": self.theta.tolist(), "names": self.names, "objective": self.objective,
                "status": self.status.value, "message": self.message, "timings": self.timings,
                "history": [asdict(h) for h in self.history]}
        Path(path).write_text(json.dumps(data, indent=1))

    @classmethod
    def load(cls, path: str | Path) -> CodesignResult:
        data = json.loads(Path(path).read_text())
        return cls(np.asarray(data["theta"], dtype=float), list(data["names"]), float(data["objective"]),
                   Status(data["status"]), data["message"], None, None,
                   [HistoryRecord(**h) for h in data["history"]], dict(data["timings"]))

    def plot_history(self, path: str | Path | None = None):
        """Objective and plant variables against the inner-solve count (matplotlib, imported lazily)."""
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1 + len(self.names), 1, sharex=True, figsize=(6, 2 + 1.6 * len(self.names)))
        k = np.arange(1, len(self.history) + 1)
        axes[0].semilogy(k, [h.objective for h in self.history], ".-")
        axes[0].set_ylabel("objective")
        for i, name in enumerate(self.names):
            axes[i + 1].plot(k, [h.theta[i] for h in self.history], ".-")
            axes[i + 1].set_ylabel(name)
        axes[-1].set_xlabel("inner solve")
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=120)
        return fig


class NestedCodesign:
    """The inner-loop machinery of a nested co-design: ``value_and_gradient(θ)`` with reuse and caching.

    Parameters
    ----------
    build : ``θ -> LQProblem`` or ``θ -> (LQProblem, [ProblemDerivative per θ_i])``; the derivatives are
        needed for ``gradient="exact"``. All candidates must give problems of the same structure. A
        :class:`~dtqp.multiphase.MultiphaseProblem` works the same way (one
        :class:`~dtqp.multiphase.MultiphaseTranscription`, updated per candidate), with one
        ``{phase index: ProblemDerivative}`` dict per ``θ_i``.
    theta0 : start (natural scale) — its problem fixes the transcription structure.
    transcription : keyword arguments of :class:`~dtqp.transcription.Transcription` (``nt``, ``defects``, ...).
    solve_options : keyword arguments of :func:`dtqp.solve` (``solver``, ``options``, ``scaling``).
    """

    def __init__(self, build: Build, theta0: ArrayLike, transcription: dict[str, Any] | None = None,
                 solve_options: dict[str, Any] | None = None, warm_start: bool = True) -> None:
        self.build = build
        self.theta0 = np.asarray(theta0, dtype=float)
        problem, _ = self._problem(self.theta0)
        kind = MultiphaseTranscription if isinstance(problem, MultiphaseProblem) else Transcription
        self.transcription = kind(problem, **(transcription or {}))
        self.solve_options = dict(solve_options or {})
        self.warm_start = warm_start
        self.cache: dict[tuple[float, ...], tuple[float, NDArray | None, Solution]] = {}
        self.history: list[HistoryRecord] = []
        self._last: Solution | None = None

    def _problem(self, theta: NDArray) -> tuple[LQProblem | MultiphaseProblem, Sequence[Any] | None]:
        out = self.build(theta)
        if isinstance(out, (LQProblem, MultiphaseProblem)):
            return out, None
        problem, derivatives = out
        if not isinstance(problem, (LQProblem, MultiphaseProblem)) or len(derivatives) != theta.size:
            raise ValidationError(f"build must return an LQProblem or a MultiphaseProblem, or (problem, {theta.size} "
                                  f"derivatives); got {type(problem).__name__} with {len(derivatives)} derivatives")
        return problem, derivatives

    def evaluate(self, theta: ArrayLike, gradient: bool = True) -> tuple[float, NDArray | None, Solution]:
        """``V(θ)``, ``dV/dθ`` (exact, or ``None`` when not asked or not available) and the inner solution."""
        theta = np.asarray(theta, dtype=float)
        key = tuple(theta.tolist())
        hit = self.cache.get(key)
        if hit is not None and (hit[1] is not None or not gradient):
            self.history.append(HistoryRecord(list(key), hit[0], None if hit[1] is None else hit[1].tolist(),
                                              hit[2].status.value, 0.0, cached=True))
            return hit
        start = time.perf_counter()
        problem, derivatives = self._problem(theta)
        self.transcription.update(problem)
        warm = self._last if self.warm_start and self._last is not None and self._last.status.is_optimal else None
        sol = solve(self.transcription, warm_start=warm, **self.solve_options)
        value = sol.objective if sol.status.is_optimal else np.inf
        grad = None
        if gradient and derivatives is not None and sol.status.is_optimal:
            grad = objective_gradient(self.transcription, sol, derivatives)
        self._last = sol
        self.cache[key] = (value, grad, sol)
        self.history.append(HistoryRecord(list(key), float(value), None if grad is None else grad.tolist(),
                                          sol.status.value, time.perf_counter() - start))
        return value, grad, sol


def _starts(theta0: NDArray, multistart: int | ArrayLike | None, bounds: NDArray | None,
            rng: np.random.Generator) -> NDArray:
    if multistart is None:
        return theta0[None, :]
    if np.ndim(multistart) == 0:
        n = int(multistart)
        if bounds is None or not np.all(np.isfinite(bounds)):
            raise ValidationError("multistart given as a count needs finite bounds to draw starts from")
        lo, hi = bounds[:, 0], bounds[:, 1]
        draws = lo + (hi - lo) * rng.random((max(n - 1, 0), theta0.size))
        return np.vstack([theta0, draws])
    starts = np.atleast_2d(np.asarray(multistart, dtype=float))
    if starts.shape[1] != theta0.size:
        raise ValidationError(f"multistart points must have {theta0.size} columns; got shape {starts.shape}")
    return starts


def nested_codesign(build: Build, theta0: ArrayLike, bounds: Sequence[tuple[float, float]] | None = None, *,
                    names: Sequence[str] | None = None, method: str = "L-BFGS-B", gradient: str = "exact",
                    constraints: Any = (), log_scale: bool = False, multistart: int | ArrayLike | None = None,
                    global_stage: str | None = None, executor: Executor | None = None,
                    transcription: dict[str, Any] | None = None, solve_options: dict[str, Any] | None = None,
                    outer_options: dict[str, Any] | None = None, seed: int = 0, verbose: int = 0
                    ) -> CodesignResult:
    """Nested co-design (see the module docstring).

    Parameters
    ----------
    build : ``θ -> LQProblem`` or ``θ -> (LQProblem, derivatives)`` (natural scale θ).
    theta0 : starting plant vector.
    bounds : ``[(lo, hi)]`` per plant variable (natural scale; positive when ``log_scale``).
    names : plant variable names (for results and plots).
    method : ``"L-BFGS-B"``, ``"SLSQP"`` or ``"trust-constr"``.
    gradient : ``"exact"`` (envelope theorem) or ``"fd"`` (scipy finite differences of ``V``).
    constraints : scipy constraints on θ (SLSQP / trust-constr), in the optimizer's variable (log θ when
        ``log_scale``).
    log_scale : optimize ``log θ``.
    multistart : number of starts (drawn uniformly in the bounds; the first is ``theta0``) or an array of starts.
    global_stage : ``"differential_evolution"`` or ``"shgo"`` before the local stage.
    executor : runs multistart starts in parallel (``build`` must then be picklable).
    transcription, solve_options : passed to :class:`Transcription` and :func:`dtqp.solve`.
    outer_options : ``options`` of ``scipy.optimize.minimize``.
    verbose : 0 silent, 1 one line at the end, 2 a row per inner solve.
    """
    start = time.perf_counter()
    if method not in OUTER_METHODS:
        raise ValidationError(f"method must be one of {list(OUTER_METHODS)}; got {method!r}")
    if gradient not in ("exact", "fd"):
        raise ValidationError(f"gradient must be 'exact' or 'fd'; got {gradient!r}")
    if global_stage not in (None, "differential_evolution", "shgo"):
        raise ValidationError(f"global_stage must be None, 'differential_evolution' or 'shgo'; got {global_stage!r}")
    theta0 = np.asarray(theta0, dtype=float).ravel()
    names = list(names) if names is not None else [f"theta[{i}]" for i in range(theta0.size)]
    if len(names) != theta0.size:
        raise ValidationError(f"names must have {theta0.size} entries; got {len(names)}")
    bnds = None if bounds is None else np.asarray(bounds, dtype=float).reshape(theta0.size, 2)
    if bnds is not None and np.any(bnds[:, 0] > bnds[:, 1]):
        raise ValidationError(f"bounds must have lo <= hi; got {bnds.tolist()}")
    if log_scale and (np.any(theta0 <= 0) or (bnds is not None and np.any(bnds <= 0))):
        raise ValidationError("log_scale needs a positive theta0 and positive bounds")
    starts = _starts(theta0, multistart, bnds, np.random.default_rng(seed))
    run = _LocalRun(build, names, bnds, method, gradient, constraints, log_scale, global_stage, transcription,
                    solve_options, outer_options, verbose)
    if len(starts) == 1:
        results = [run(starts[0])]
    else:
        run.portable = executor is not None
        results = sweep(run, starts, executor=executor, verbose=int(verbose >= 1), label="multistart")
    best = min(results, key=lambda r: r.objective if np.isfinite(r.objective) else np.inf)
    if len(results) > 1:
        best.outer = [r.outer for r in results]
        best.history = [h for r in results for h in r.history]
        best.message += f" Best of {len(results)} starts."
    best.timings["total"] = time.perf_counter() - start
    if verbose >= 1:
        print(best.summary())
    return best


@dataclass
class _LocalRun:
    """One local (optionally globally seeded) outer optimization from a start; picklable for executors."""

    build: Build
    names: list[str]
    bounds: NDArray | None
    method: str
    gradient: str
    constraints: Any
    log_scale: bool
    global_stage: str | None
    transcription: dict[str, Any] | None
    solve_options: dict[str, Any] | None
    outer_options: dict[str, Any] | None
    verbose: int
    #: drop the backend's native output from the result (it may not pickle back from a worker process)
    portable: bool = False

    def __call__(self, theta_start: NDArray) -> CodesignResult:
        start = time.perf_counter()
        inner = NestedCodesign(self.build, theta_start, self.transcription, self.solve_options)
        to_opt = np.log if self.log_scale else (lambda t: t)

        def to_nat(s: NDArray) -> NDArray:
            if not self.log_scale:
                return s
            theta = np.exp(s)  # exp(log θ) can round past a bound: the plant stays in its box
            return theta if self.bounds is None else np.clip(theta, self.bounds[:, 0], self.bounds[:, 1])
        exact = self.gradient == "exact"
        if self.verbose >= 2:
            print(f"{'solve':>5} {'objective':>16} " + " ".join(f"{n:>12}" for n in self.names) + "  status")

        def fun(s: NDArray) -> float | tuple[float, NDArray]:
            theta = to_nat(np.asarray(s, dtype=float))
            value, grad, sol = inner.evaluate(theta, gradient=exact)
            if self.verbose >= 2:
                print(f"{len(inner.history):5d} {value:16.10g} " + " ".join(f"{v:12.5g}" for v in theta)
                      + f"  {sol.status.value}")
            if not exact:
                return value
            if grad is None:
                if np.isfinite(value):
                    raise ValidationError("gradient='exact' needs build to return (problem, derivatives)")
                grad = np.zeros_like(theta)
            return value, (grad * theta if self.log_scale else grad)

        obounds = None if self.bounds is None else [tuple(to_opt(b)) for b in self.bounds]
        s0 = to_opt(theta_start)
        if self.global_stage is not None:
            if obounds is None:
                raise ValidationError("global_stage needs bounds")
            scalar = (lambda s: fun(s)[0]) if exact else fun
            g = (opt.differential_evolution(scalar, obounds, seed=0, polish=False, maxiter=20, tol=1e-6)
                 if self.global_stage == "differential_evolution" else opt.shgo(scalar, obounds))
            s0 = g.x
        kwargs: dict[str, Any] = {"jac": True} if exact else {}
        if self.method != "L-BFGS-B" and self.constraints:
            kwargs["constraints"] = self.constraints
        outer = opt.minimize(fun, s0, method=self.method, bounds=obounds, options=self.outer_options or {},
                             **kwargs)
        theta = to_nat(np.asarray(outer.x, dtype=float))
        value, _, sol = inner.evaluate(theta, gradient=False)
        certified = sol.certificate is not None and sol.certificate.certified
        if outer.success and certified:
            status, message = Status.OPTIMAL, f"outer {self.method}: {outer.message}"
        elif not sol.status.is_optimal:
            status, message = sol.status, f"inner solve at the final candidate: {sol.status.value} {sol.message}"
        else:
            status = Status.MAX_ITERATIONS if "ITERATION" in str(outer.message).upper() else Status.OPTIMAL_INACCURATE
            message = f"outer {self.method}: {outer.message}; inner certified: {certified}"
        if self.portable:
            sol = replace(sol, info=repr(sol.info))
        return CodesignResult(theta, list(self.names), float(value), status, message, sol, outer, inner.history,
                              {"total": time.perf_counter() - start})
