r"""``solve_nlp``: NLProblem → sparse NLP transcription → scipy ``trust-constr`` (or IPOPT) → Solution.

The optimizer sees the NLP in user-scaled variables ``z = D z̃ + s`` (``D, s`` from the ``u, x, p`` scales
and shifts of a :class:`~dtqp.scaling.Scaling`; defect rows divided by the state scales)::

    min φ(z)   s.t.   ζ(z) = 0   (one NonlinearConstraint, sparse Jacobian)
                      A_eq z = b_eq,  A_in z ≤ b_in   (LinearConstraints from the LQ transcription)
                      lb ≤ z ≤ ub                      (Bounds)

Multipliers are returned in the convention of :mod:`dtqp.qp` (``∇φ + ∂ζᵀ ν + A_eqᵀ y + A_inᵀ λ + μ = 0``,
``λ ≥ 0``, ``μ > 0`` at active upper bounds) — scipy's ``trust-constr`` uses the same signs. The
``certificate`` holds the first-order KKT residuals of the NLP evaluated as for a QP on its linearization at the
solution (primal: defects and linear rows; dual: the Lagrangian gradient, also per component size; gap:
complementarity). It is never ``certified``: first-order conditions of a nonconvex NLP say nothing about global
optimality.

trust-constr's interior point starts every bound slack at ``max(1.5 × distance, 1)``, which leaves a feasible start
infeasible in its slack equations (by the whole slack where a variable sits on its bound) and spends iterations
walking back. Here the bounds are kept feasible (``Bounds(keep_feasible=True)``: the slacks are the distances to
the bounds at every iterate) and the start is moved inside them by :data:`BOUND_PUSH` — with the exact Hessian; a
quasi-Newton model sends trial steps across the bounds often enough (each rejected, as the objective is not evaluated
there) to collapse the trust region, so it keeps scipy's slacks. scipy stops on the Lagrangian gradient and the
constraint violation alone, whatever the barrier parameter, so a run can end with a complementarity gap of the
order of ``n_comp`` × barrier for ``n_comp`` bounds and inequality rows (each complementarity product of a barrier
subproblem's solution equals the barrier parameter; the gap sums them). When that gap exceeds ``KKT_TOL`` and the
barrier parameter is above ``0.1 KKT_TOL / n_comp``, a second phase restarts from that point with the barrier
sequence continued — from the smaller of ``barrier_tol`` (default ``tol``) and one decrease below the last barrier
parameter, not below ``0.1 KKT_TOL / n_comp`` — and stops only once scipy's test and the certificate (gap included)
hold together (from a start that good a small barrier parameter converges in a few iterations, where the first
phase would have spent them moving the bounded variables to the barrier's centre and back).
"""
from __future__ import annotations

import contextlib
import sys
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from types import ModuleType
from typing import Any

import numpy as np
import scipy.optimize as so
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from ..backends.base import SolverOptions, Status
from ..certificate import Certificate, Convexity, kkt_residuals
from ..residuals import component_ids, component_scale, user_residual
from ..errors import SolverNotInstalledError, ValidationError
from ..qp import QPData
from ..quadrature import Quadrature
from ..scaling import Scaling
from ..solution import Multipliers, Solution, method_description
from .problem import NLProblem
from .projections import band_factorization
from .transcription import NLPTranscription

METHODS = ("trust-constr", "ipopt")
#: ``progress(iteration, objective, constraint_violation, elapsed_seconds)``, called once per optimizer iteration.
Progress = Callable[[int, float, float, float], None]
HESSIANS = ("exact", "bfgs", "sr1")
#: Defaults of the NLP path (the QP defaults of SolverOptions are tighter than an NLP usually reaches).
NLP_DEFAULTS = {"tol": 1e-8, "max_iter": 3000}
#: Tolerance on the KKT residuals reported in the certificate.
KKT_TOL = 1e-6
#: trust-constr: a start within ``BOUND_PUSH × max(1, |bound|)`` of a bound (in the scaled variables) is moved that
#: far inside it (at most to the middle of the interval), as its kept-feasible bounds need a strictly interior start
BOUND_PUSH = 1e-3
#: trust-constr's first penalty weight on the constraint violation in its merit function (scipy's default is 1).
#: The weight only grows, to what each step needs for the merit function to decrease; a first weight above that
#: rejects steps along curved constraints (plant × state products in the defects) and keeps the trust radius small.
INITIAL_CONSTR_PENALTY = 1e-6
_TRUST_CONSTR_STATUS = {0: Status.MAX_ITERATIONS, 1: Status.OPTIMAL, 2: Status.OPTIMAL_INACCURATE,
                        3: Status.TIME_LIMIT, 4: Status.INFEASIBLE}
_IPOPT_STATUS = {0: Status.OPTIMAL, 1: Status.OPTIMAL_INACCURATE, 2: Status.INFEASIBLE,
                 3: Status.OPTIMAL_INACCURATE, 4: Status.UNBOUNDED, 5: Status.TIME_LIMIT,
                 6: Status.OPTIMAL_INACCURATE, -1: Status.MAX_ITERATIONS, -2: Status.NUMERICAL_ERROR,
                 -3: Status.NUMERICAL_ERROR, -4: Status.TIME_LIMIT, -5: Status.TIME_LIMIT,
                 -10: Status.SOLVER_ERROR, -11: Status.SOLVER_ERROR, -12: Status.SOLVER_ERROR,
                 -13: Status.NUMERICAL_ERROR, -100: Status.SOLVER_ERROR, -101: Status.SOLVER_ERROR,
                 -102: Status.SOLVER_ERROR, -199: Status.SOLVER_ERROR}


def _options(options: SolverOptions | Mapping[str, Any] | None) -> SolverOptions:
    if isinstance(options, SolverOptions):
        return options
    if options is not None and not isinstance(options, Mapping):
        raise ValidationError(f"options must be a SolverOptions or a dict; got {type(options).__name__}")
    given = dict(options or {})
    known = set(SolverOptions.__dataclass_fields__)
    unknown = set(given) - known
    if unknown:
        raise ValidationError(f"options may have keys {sorted(known)} (optimizer-specific ones go in "
                              f"options['native']); got unknown {sorted(unknown)}")
    return SolverOptions(**{**NLP_DEFAULTS, **given})


@dataclass
class OptimizerRun:
    """What one optimizer run returns, in the scaled variables ``z̃`` of :class:`_Scaled`: status, point and
    multipliers (defects, linear equalities and inequalities, bounds), message and the optimizer's own result."""

    status: Status
    zt: NDArray | None
    y_def: NDArray | None = None
    y_eq: NDArray | None = None
    y_in: NDArray | None = None
    mu: NDArray | None = None
    message: str = ""
    info: Any = None
    iterations: int | None = None


class _Scaled:
    """The transcription's functions in scaled variables ``z̃`` (``z = D z̃ + s``, defect rows ``E ζ``), with every
    linear inequality row ``a z ≤ b`` divided by ``max(|b|, ‖a D‖_∞)`` (factors ``r_in``; 1 for an empty row), so
    that the optimizer's constraint values and bound relaxations are relative to the row's own size (a stroke
    bound of a few millimetres is otherwise within IPOPT's absolute ``bound_relax_factor``). Equality rows, which
    neither optimizer relaxes, keep their scale."""

    def __init__(self, tr: NLPTranscription, scaling: Scaling | None, objective_scale: float = 1.0) -> None:
        self.tr, self.sigma = tr, float(objective_scale)
        lay = tr.layout
        if scaling is None:
            self.d, self.s = np.ones(lay.n), np.zeros(lay.n)
        else:
            self.d, self.s = scaling.variable_scale(lay)
        self.e = np.tile(1.0 / self.d[lay.x[0]], tr.t.size - 1)
        self.D, self.E = sp.diags(self.d, format="csr"), sp.diags(self.e, format="csr")
        self.Aeq, self.beq = (tr.Aeq @ self.D).tocsr(), tr.beq - tr.Aeq @ self.s
        self.Aineq, self.bineq, self.r_in = _row_scaled((tr.Aineq @ self.D).tocsr(), tr.bineq - tr.Aineq @ self.s)
        self.lb, self.ub = (tr.lb - self.s) / self.d, (tr.ub - self.s) / self.d

    def z(self, zt: NDArray) -> NDArray:
        return self.d * zt + self.s

    def zt(self, z: NDArray) -> NDArray:
        return (z - self.s) / self.d

    def objective(self, zt):
        return self.sigma * self.tr.objective(self.z(zt))

    def gradient(self, zt):
        return self.sigma * self.d * self.tr.gradient(self.z(zt))

    def hessian_values(self, zt: NDArray, obj_factor: float, v: NDArray | None) -> NDArray:
        """Values of ``obj_factor ∇²(σ φ) + Σ_r v_r ∇²(E ζ)_r`` in ``z̃`` on the pattern of ``tr.hessian``."""
        hess = self.tr.hessian
        if not hasattr(self, "_hscale"):
            self._hscale = self.d[hess.rows] * self.d[hess.cols]
        nu = None if v is None else self.e * np.asarray(v, dtype=float)
        return self._hscale * hess.values(self.z(zt), self.sigma * obj_factor, nu)

    def objective_hessian(self, zt):
        return self.tr.hessian.matrix(self.hessian_values(zt, 1.0, None))

    def defects(self, zt):
        return self.e * self.tr.defects(self.z(zt))

    def defects_jacobian(self, zt):
        return (self.E @ self.tr.defects_jacobian(self.z(zt)) @ self.D).tocsr()

    def defects_hessian(self, zt, v):
        return self.tr.hessian.matrix(self.hessian_values(zt, 0.0, v))


def _row_scaled(A: sp.csr_matrix, b: NDArray) -> tuple[sp.csr_matrix, NDArray, NDArray]:
    """``(R A, R b, r)`` with ``r_i = 1 / max(|b_i|, ‖A_i‖_∞)`` (1 where both are zero)."""
    size = np.maximum(np.abs(b), abs(A).max(axis=1).toarray().ravel() if A.shape[0] else np.zeros(0))
    r = np.where(size > 0, 1.0 / np.where(size > 0, size, 1.0), 1.0)
    return (sp.diags(r) @ A).tocsr(), r * b, r


def solve_nlp(problem: NLProblem, nt: int | None = 100, defects: str = "TR",
              quadrature: str | Quadrature | None = None, mesh: str | ArrayLike = "ED", *,
              method: str = "trust-constr", hessian: str = "exact", jacobian: str = "auto",
              initial_guess: Any = None, scaling: Scaling | None = None, objective_scale: float = 1.0,
              options: SolverOptions | Mapping[str, Any] | None = None, ordering: str = "blocked",
              verbose: int = 0, progress: Progress | None = None) -> Solution:
    """Transcribe a nonlinear problem (TR or HS defects) and solve the sparse NLP.

    Parameters
    ----------
    problem : the :class:`~dtqp.nlp.problem.NLProblem`.
    nt, quadrature, mesh, ordering : as for :func:`dtqp.solve` (``mesh`` ``"ED"`` or user points).
    defects : ``"TR"`` (trapezoidal) or ``"HS"`` (compressed Hermite–Simpson, midpoint controls).
    method : ``"trust-constr"`` (scipy) or ``"ipopt"`` (cyipopt).
    hessian : ``"exact"`` (the sparse Lagrangian Hessian of :mod:`dtqp.nlp.hessian`: the model's ``hess`` /
        ``L_hess`` stage blocks, else the complex step of ``jac`` / ``L_grad``), ``"bfgs"`` or ``"sr1"`` (scipy
        quasi-Newton, dense ``n × n``: for small meshes; IPOPT uses its limited-memory BFGS for both).
    jacobian : ``"auto"`` (analytic when ``problem.jac`` is given), ``"analytic"`` or ``"fd"`` (grouped sparse
        central differences).
    initial_guess : ``None`` (bounds' midpoints, states linear between the fixed ends), a
        :class:`~dtqp.solution.Solution` (interpolated onto this mesh; e.g. from a coarser mesh or the LQ path)
        or a tuple ``(X (nt, n_states), U (nt, n_controls), P (n_params,))``.
    scaling : a :class:`~dtqp.scaling.Scaling` whose ``u, x, p`` scales and shifts are used (its automatic
        Ruiz equilibration is a QP device and is not applied here).
    objective_scale : factor ``σ`` the optimizer's objective is multiplied by (multipliers are returned for the
        unscaled problem). trust-constr's ``gtol`` is absolute: for an objective of size ``1e-6`` (physical
        units) give ``σ ≈ 1e6``, or it may stop early, far from the optimum.
    options : :class:`~dtqp.backends.base.SolverOptions` or a dict of its fields: ``tol`` (default 1e-8:
        ``gtol``/``barrier_tol`` of trust-constr, ``tol`` of IPOPT), ``max_iter`` (default 3000),
        ``time_limit`` [s], ``native`` (optimizer options passed unchanged).
    verbose : 0 silent, 1 one line at the end, 2 the optimizer's iteration table, 3 its full log.
    progress : called after every optimizer iteration as ``progress(iteration, objective, constraint_violation,
        elapsed)`` (objective unscaled, violation as the optimizer measures it, elapsed seconds of the solve);
        :func:`progress_printer` makes one that prints a line every few seconds.

    Returns
    -------
    Solution
        ``status`` from the optimizer (never an exception for a failed solve), ``objective`` (constants
        included), trajectories, ``multipliers`` (defects = costate estimates ``−ν``, linear rows, bounds),
        ``certificate`` with the first-order KKT residuals (``certified`` is always ``False`` for an NLP),
        ``timings`` and the optimizer's own result in ``info``.
    """
    start = time.perf_counter()
    if method not in METHODS:
        raise ValidationError(f"method must be one of {list(METHODS)}; got {method!r}")
    if hessian not in HESSIANS:
        raise ValidationError(f"hessian must be one of {list(HESSIANS)}; got {hessian!r}")
    if progress is not None and not callable(progress):
        raise ValidationError(f"progress must be a callable (iteration, objective, violation, elapsed) or None; "
                              f"got {type(progress).__name__}")
    if not isinstance(verbose, (int, np.integer)) or not 0 <= verbose <= 3:
        raise ValidationError(f"verbose must be an integer 0..3; got {verbose!r}")
    if not (isinstance(objective_scale, (int, float, np.integer, np.floating)) and np.isfinite(objective_scale)
            and objective_scale > 0):
        raise ValidationError(f"objective_scale must be a positive finite number; got {objective_scale!r}")
    if scaling is not None and not isinstance(scaling, Scaling):
        raise ValidationError(f"scaling must be a dtqp.Scaling or None; got {type(scaling).__name__}")
    opts = _options(options)
    tr = NLPTranscription(problem, nt, defects, quadrature, mesh, ordering, jacobian)
    timings = {"transcribe": tr.transcribe_time}
    t0 = time.perf_counter()
    z0 = tr.initial_point(initial_guess)
    tr.check_callables(z0)
    sc = _Scaled(tr, scaling, objective_scale)
    timings["setup"] = time.perf_counter() - t0
    name = method
    if tr.infeasible:
        return _failed(tr, Status.INFEASIBLE, "; ".join(tr.infeasible), name, timings, start)
    g0 = float(np.max(np.abs(sc.gradient(sc.zt(z0))), initial=0.0))
    if 0 < g0 < 1e2 * opts.tol:
        warnings.warn(f"dtqp.nlp: the objective gradient at the initial guess is {g0:.1e}, within 100x of tol="
                      f"{opts.tol:g}; the optimizer's stopping test may end far from the optimum. Give "
                      f"objective_scale ≈ 1/(typical objective) (e.g. {1 / g0:.0e})", stacklevel=2)
    run = _run_trust_constr if method == "trust-constr" else _run_ipopt
    t0 = time.perf_counter()
    out = run(sc, sc.zt(z0), opts, hessian, verbose, progress)
    timings["solve"] = time.perf_counter() - t0
    status, zt, message = out.status, out.zt, out.message
    if zt is None or not np.all(np.isfinite(zt)):
        status = status if status is not Status.OPTIMAL else Status.NUMERICAL_ERROR
        return _failed(tr, status, message or "the optimizer returned no finite point", name, timings, start,
                       out.info)
    t0 = time.perf_counter()
    certificate = _certificate(sc, zt, out.y_def, out.y_eq, out.y_in, out.mu)
    timings["certify"] = time.perf_counter() - t0
    if method == "trust-constr":
        _judge_violation(out, certificate)
        if _needs_final_phase(out, certificate, opts, sc):
            out, certificate = _final_phase(sc, out, certificate, opts, hessian, verbose, progress, timings)
        status, zt, message = out.status, out.zt, out.message
    y_def, y_eq, y_in, mu = out.y_def, out.y_eq, out.y_in, out.mu
    if status is Status.OPTIMAL and not _meets(certificate):
        status = Status.OPTIMAL_INACCURATE
        message += (f"; the optimizer stopped on its own test but the KKT residuals exceed {KKT_TOL:g} "
                    f"({certificate.summary().split(' (tol')[0]}): tighten options['tol'] or check the scaling")
    z = sc.z(zt)
    sigma = sc.sigma
    multipliers = _multipliers(tr, sc.e * y_def / sigma, y_eq / sigma, sc.r_in * y_in / sigma, mu / (sigma * sc.d))
    U, X, P, Um = tr.layout.unpack(z)
    timings["total"] = time.perf_counter() - start
    sol = Solution(status, tr.objective(z), tr.t.copy(), X, U, P, Um, multipliers, certificate, timings, name,
                   message, _method(tr, hessian), z, out.info, iterations=out.iterations)
    if verbose >= 1:
        print(f"dtqp.nlp: {status.value}, objective {sol.objective:.10g}, {name}, {out.iterations} iterations, "
              f"{timings['total'] * 1e3:.1f} ms, "
              f"KKT primal {certificate.primal_residual:.1e} dual {certificate.dual_residual:.1e}")
    return sol


def progress_printer(label: str = "dtqp.nlp", every: float = 5.0, stream: Any = None) -> Progress:
    """A ``progress`` callable for :func:`solve_nlp` that writes ``label: iteration i, objective, violation,
    elapsed`` to ``stream`` (default ``sys.stderr``) at most once every ``every`` seconds (and at iteration 0)."""
    last = [-np.inf]

    def report(iteration: int, objective: float, violation: float, elapsed: float) -> None:
        if iteration == 0 or elapsed - last[0] >= every:
            last[0] = elapsed
            print(f"{label}: iteration {iteration}, objective {objective:.6e}, constraint violation {violation:.1e}, "
                  f"{elapsed:.1f} s", file=stream or sys.stderr, flush=True)

    return report


# -- scipy trust-constr -------------------------------------------------------------------------------------
def _failed(tr: NLPTranscription, status: Status, message: str, name: str, timings: dict[str, float],
            start: float, info: Any = None) -> Solution:
    """The NaN-filled Solution of a solve without a usable point (the method entry of the LQ transcription)."""
    timings["total"] = time.perf_counter() - start
    return Solution.failed(status, message, tr.lq.t, tr.lq.layout, name, method_description(tr.lq), timings, info)


def _complementarity_count(sc: _Scaled) -> int:
    """The number of complementarity products: finite bounds and inequality rows."""
    return int(np.isfinite(sc.lb).sum() + np.isfinite(sc.ub).sum()) + sc.Aineq.shape[0]


def _gap_barrier(sc: _Scaled) -> float:
    """``0.1 KKT_TOL / n_comp``: the barrier parameter at which the complementarity products (each equal to it at a
    barrier subproblem's solution) sum to within the certificate's gap tolerance."""
    return 0.1 * KKT_TOL / max(_complementarity_count(sc), 1)


def _second_barrier(first: OptimizerRun, opts: SolverOptions, sc: _Scaled) -> float:
    """The first barrier parameter of trust-constr's second phase: the barrier sequence continued — the smaller
    of ``barrier_tol`` (``opts.native``'s, else ``opts.tol``) and one decrease (scipy's factor 0.2) below the first
    phase's last — but not below :func:`_gap_barrier`."""
    last = float(getattr(first.info, "barrier_parameter", 0.0))
    return max(min(float(opts.native.get("barrier_tol", opts.tol)), 0.2 * last), _gap_barrier(sc))


def _needs_final_phase(out: OptimizerRun, certificate: Certificate, opts: SolverOptions, sc: _Scaled) -> bool:
    """Whether a trust-constr run stopped on its own test with the primal and dual residuals within ``KKT_TOL`` but
    the complementarity gap above it, its barrier parameter above :func:`_gap_barrier`, and iterations left."""
    return (out.status in (Status.OPTIMAL, Status.OPTIMAL_INACCURATE) and certificate.gap > KKT_TOL
            and max(certificate.primal_residual, certificate.dual_residual) <= KKT_TOL
            and getattr(out.info, "barrier_parameter", 0.0) > _gap_barrier(sc)
            and (out.iterations or 0) < opts.max_iter)


def _final_phase(sc: _Scaled, first: OptimizerRun, certificate: Certificate, opts: SolverOptions, hessian: str,
                 verbose: int, progress: Progress | None, timings: dict[str, float]
                 ) -> tuple[OptimizerRun, Certificate]:
    """trust-constr again from the point of ``first``, with the first barrier parameter and tolerance
    :func:`_second_barrier`, until its gradient test and the certificate hold together, in the iterations and the
    time that ``first`` left (its time added to ``timings["solve"]``; iterations and ``progress`` counted on from
    ``first``'s); the run with the smaller largest KKT residual and its certificate."""
    target = _second_barrier(first, opts, sc)
    native = {**opts.native, "initial_barrier_parameter": target, "initial_barrier_tolerance": target}
    time_limit = None if opts.time_limit is None else max(opts.time_limit - timings["solve"], 0.0)
    second = replace(opts, max_iter=opts.max_iter - first.iterations, time_limit=time_limit, native=native)
    t0, done = time.perf_counter(), first.iterations
    shifted = None if progress is None else (lambda i, f, v, t: progress(done + i, f, v, timings["solve"] + t))
    out = _run_trust_constr(sc, first.zt, second, hessian, verbose, shifted, until_certified=True)
    timings["solve"] += time.perf_counter() - t0
    if out.zt is None or not np.all(np.isfinite(out.zt)):
        return first, certificate
    final = _certificate(sc, out.zt, out.y_def, out.y_eq, out.y_in, out.mu)
    _judge_violation(out, final)
    if _residual(final) > _residual(certificate):
        return first, certificate
    out.iterations = first.iterations + (out.iterations or 0)
    out.message += f"; second phase with barrier parameter {target:g} after {first.iterations} iterations"
    return out, final


def _judge_violation(out: OptimizerRun, certificate: Certificate) -> None:
    """Status and message of a trust-constr run that scipy ended with its constraint violation above ``gtol``
    (its status 4, after the gradient or the step-size test; here ``INFEASIBLE``), judged by the certificate: a
    point whose KKT primal residual is within ``KKT_TOL`` is feasible as far as dtqp measures, and the run is
    ``OPTIMAL_INACCURATE``; otherwise the constraints were not met (locally infeasible, or a stalled run)."""
    if out.status is not Status.INFEASIBLE or getattr(out.info, "status", None) != 4:
        return
    if certificate.primal_residual <= KKT_TOL:
        out.status = Status.OPTIMAL_INACCURATE
        out.message += (f"; the constraint violation is above gtol but the KKT primal residual "
                        f"({certificate.primal_residual:.1e}) within {KKT_TOL:g}")
    else:
        out.message += "; the constraints could not be satisfied (locally infeasible, or try another initial guess)"


def _residual(certificate: Certificate) -> float:
    return max(certificate.primal_residual, certificate.dual_residual, certificate.gap)


def _interior(zt: NDArray, lb: NDArray, ub: NDArray, push: float = BOUND_PUSH) -> NDArray:
    """``zt`` moved at least ``push × max(1, |bound|)`` inside every finite bound (to the middle of intervals narrower
    than twice that)."""
    with np.errstate(invalid="ignore"):
        lo = np.where(np.isfinite(lb), lb + push * np.maximum(1.0, np.abs(lb)), -np.inf)
        hi = np.where(np.isfinite(ub), ub - push * np.maximum(1.0, np.abs(ub)), np.inf)
        return np.where(lo > hi, 0.5 * (lb + ub), np.clip(zt, lo, hi))


def _run_trust_constr(sc: _Scaled, zt0: NDArray, opts: SolverOptions, hessian: str, verbose: int,
                      progress: Progress | None, until_certified: bool = False) -> OptimizerRun:
    """One scipy trust-constr run from ``zt0``. It stops on scipy's own test (Lagrangian gradient and constraint
    violation below ``gtol``) or, with ``until_certified``, only once that test holds together with the
    certificate's (:func:`_certificate` within ``KKT_TOL``, complementarity gap included) at an iterate."""
    tr = sc.tr
    quasi = {"bfgs": so.BFGS, "sr1": so.SR1}.get(hessian)
    if quasi is None:
        obj_hess, con_hess = sc.objective_hessian, sc.defects_hessian
    else:
        # the quadratic part alone has an exact constant Hessian; quasi-Newton only where something is nonlinear
        H0 = None if tr.has_samples else sc.objective_hessian(zt0)
        obj_hess = quasi() if tr.has_samples else (lambda zt: H0)
        con_hess = quasi()
    constraints = [so.NonlinearConstraint(sc.defects, 0.0, 0.0, jac=sc.defects_jacobian, hess=con_hess)]
    n_eq, n_in = sc.Aeq.shape[0], sc.Aineq.shape[0]
    if n_eq:
        constraints.append(so.LinearConstraint(sc.Aeq, sc.beq, sc.beq))
    if n_in:
        constraints.append(so.LinearConstraint(sc.Aineq, -np.inf, sc.bineq))
    has_bounds = bool(np.any(np.isfinite(sc.lb)) or np.any(np.isfinite(sc.ub)))
    keep_feasible = has_bounds and quasi is None
    bounds = so.Bounds(sc.lb, sc.ub, keep_feasible=keep_feasible) if has_bounds else None
    if keep_feasible:
        zt0 = _interior(zt0, sc.lb, sc.ub)
    native = {"gtol": opts.tol, "xtol": opts.tol * 1e-2, "barrier_tol": opts.tol, "maxiter": opts.max_iter,
              "verbose": {0: 0, 1: 0, 2: 2, 3: 3}[verbose], "sparse_jacobian": True,
              "initial_constr_penalty": INITIAL_CONSTR_PENALTY}
    native.update(opts.native)
    gtol = native["gtol"]
    if until_certified:
        native["gtol"] = 0.0  # scipy's test alone never stops the run: the callback applies it with the certificate's
    start = time.perf_counter()
    certified = [False]

    def callback(intermediate_result):
        r = intermediate_result
        if progress is not None:
            progress(int(r.nit), float(r.fun) / sc.sigma, float(r.constr_violation), time.perf_counter() - start)
        if until_certified and r.optimality < gtol and r.constr_violation < gtol:
            certified[0] = _meets(_certificate(sc, r.x, *_split_multipliers(r.v, n_eq, n_in, has_bounds, tr.n)))
            if certified[0]:
                return True
        if opts.time_limit is not None and time.perf_counter() - start > opts.time_limit:
            raise StopIteration
        return False

    banded = "factorization_method" not in native  # an explicit one is scipy's own
    try:
        with band_factorization() if banded else contextlib.nullcontext():
            res = so.minimize(sc.objective, zt0, method="trust-constr", jac=sc.gradient, hess=obj_hess,
                              constraints=constraints, bounds=bounds, options=native, callback=callback)
    except (np.linalg.LinAlgError, FloatingPointError, RuntimeError) as exc:
        return OptimizerRun(Status.NUMERICAL_ERROR, None, message=f"trust-constr failed: {type(exc).__name__}: {exc}")
    status = Status.OPTIMAL if certified[0] else _TRUST_CONSTR_STATUS.get(res.status, Status.SOLVER_ERROR)
    y_def, y_eq, y_in, mu = _split_multipliers(res.v, n_eq, n_in, has_bounds, tr.n)
    stop = (f"the gradient test (gtol={gtol:g}) and the KKT residuals within {KKT_TOL:g}" if certified[0]
            else res.message)
    message = (f"trust-constr: {stop} ({res.nit} iterations, optimality {res.optimality:.2e}, "
               f"constraint violation {res.constr_violation:.2e})")
    if status is Status.OPTIMAL_INACCURATE:
        message += f"; stopped on a trust radius below xtol before reaching gtol={opts.tol:g}"
    return OptimizerRun(status, res.x, y_def, y_eq, y_in, mu, message, res, int(res.nit))


def _split_multipliers(v: list[NDArray], n_eq: int, n_in: int, has_bounds: bool, n: int
                       ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """trust-constr's multipliers ``v`` (one array per constraint object, in the order of
    :func:`_run_trust_constr`) as ``(y_def, y_eq, y_in, mu)``."""
    v = list(v)
    y_def = np.asarray(v.pop(0))
    y_eq = np.asarray(v.pop(0)) if n_eq else np.zeros(0)
    y_in = np.asarray(v.pop(0)) if n_in else np.zeros(0)
    mu = np.asarray(v.pop(0)) if has_bounds else np.zeros(n)
    return y_def, y_eq, y_in, mu


# -- IPOPT (cyipopt) --------------------------------------------------------------------------------------------
def _values_on(M: sp.spmatrix, rows: NDArray, cols: NDArray, n_cols: int) -> NDArray:
    """Values of ``M`` at the row-major sorted positions ``(rows, cols)`` (zeros where ``M`` has none)."""
    C = sp.coo_matrix(M)
    keys = rows.astype(np.int64) * n_cols + cols
    pos = np.searchsorted(keys, C.row.astype(np.int64) * n_cols + C.col)
    out = np.zeros(keys.size)
    np.add.at(out, pos, C.data)
    return out


def _run_ipopt(sc: _Scaled, zt0: NDArray, opts: SolverOptions, hessian: str, verbose: int,
               progress: Progress | None) -> OptimizerRun:
    cyipopt = _import_cyipopt()
    exact = hessian == "exact"
    callbacks, cl, cu = _ipopt_callbacks(sc, exact, progress)
    nlp = cyipopt.Problem(n=sc.tr.n, m=cl.size, problem_obj=callbacks, lb=sc.lb, ub=sc.ub, cl=cl, cu=cu)
    _set_ipopt_options(nlp, cyipopt, opts, verbose, exact, _complementarity_count(sc))
    zt, info = nlp.solve(zt0)
    status = _IPOPT_STATUS.get(int(info["status"]), Status.SOLVER_ERROR)
    y = np.asarray(info["mult_g"])
    n_def, n_eq = sc.tr.n_defects, sc.Aeq.shape[0]
    mu = np.asarray(info["mult_x_U"]) - np.asarray(info["mult_x_L"])
    message = f"ipopt: {info['status_msg'].decode() if isinstance(info['status_msg'], bytes) else info['status_msg']}"
    return OptimizerRun(status, zt, y[:n_def], y[n_def:n_def + n_eq], y[n_def + n_eq:], mu, message, info,
                        callbacks.iterations)


def _import_cyipopt() -> ModuleType:
    try:
        import cyipopt
    except ImportError as exc:
        raise SolverNotInstalledError(
            "method 'ipopt' needs cyipopt, which is not installed; install the system library and the package: "
            "`apt-get install coinor-libipopt-dev && pip install cyipopt` (or `conda install -c conda-forge "
            "cyipopt`), or use method='trust-constr'") from exc
    return cyipopt


def _ipopt_callbacks(sc: _Scaled, exact: bool, progress: Progress | None) -> tuple[Any, NDArray, NDArray]:
    """IPOPT's problem object (objective, constraints ``(ζ, A_eq z̃, A_in z̃)``, their sparse Jacobian and, with
    ``exact``, the lower triangle of the Lagrangian Hessian on fixed sparsity patterns) and the constraint bounds
    ``cl ≤ g(z̃) ≤ cu``."""
    tr, n = sc.tr, sc.tr.n
    A_lin = sp.vstack([sc.Aeq, sc.Aineq], format="csr")
    jac_pattern = sp.vstack([tr.defect_structure.pattern, sp.csr_matrix(A_lin != 0, dtype=float)],
                            format="coo")
    jr, jc = _sorted_pattern(jac_pattern)
    structure = tr.defect_structure
    in_place = tr.analytic and structure.fixed
    if in_place:  # the defect values land on fixed positions of IPOPT's pattern, scaled there
        keys = jr * n + jc
        d_rows = np.repeat(np.arange(structure.shape[0]), np.diff(structure.indptr))
        pos_def = np.searchsorted(keys, d_rows.astype(np.int64) * n + structure.indices)
        d_scale = sc.e[d_rows] * sc.d[structure.indices]
        L = sp.coo_matrix(A_lin)
        pos_lin = np.searchsorted(keys, (L.row.astype(np.int64) + tr.n_defects) * n + L.col)
        jac_values = np.zeros(keys.size)
        np.add.at(jac_values, pos_lin, L.data)
    if exact:
        lower = tr.hessian.lower
        hr, hc = tr.hessian.rows[lower].astype(np.int64), tr.hessian.cols[lower].astype(np.int64)
    n_def = tr.n_defects
    start = time.perf_counter()

    class _Problem:
        iterations = 0

        def objective(self, zt):
            return sc.objective(zt)

        def gradient(self, zt):
            return sc.gradient(zt)

        def constraints(self, zt):
            return np.concatenate([sc.defects(zt), A_lin @ zt])

        def jacobianstructure(self):
            return jr, jc

        def jacobian(self, zt):
            if in_place:
                jac_values[pos_def] = d_scale * structure.data(tr._defect_blocks(sc.z(zt)))
                return jac_values.copy()
            J = sp.vstack([sc.defects_jacobian(zt), A_lin], format="csr")
            return _values_on(J, jr, jc, n)

        if exact:
            def hessianstructure(self):
                return hr, hc

            def hessian(self, zt, lagrange, obj_factor):
                return sc.hessian_values(zt, obj_factor, lagrange[:n_def])[lower]

        def intermediate(self, alg_mod, iter_count, obj_value, inf_pr, inf_du, mu, d_norm, regularization_size,
                         alpha_du, alpha_pr, ls_trials):
            self.iterations = int(iter_count)
            if progress is not None:
                progress(int(iter_count), float(obj_value) / sc.sigma, float(inf_pr), time.perf_counter() - start)
            return True

    cl = np.concatenate([np.zeros(n_def), sc.beq, np.full(sc.Aineq.shape[0], -np.inf)])
    cu = np.concatenate([np.zeros(n_def), sc.beq, sc.bineq])
    return _Problem(), cl, cu


def _set_ipopt_options(nlp: Any, cyipopt: ModuleType, opts: SolverOptions, verbose: int, exact: bool,
                       n_comp: int) -> None:
    """The dtqp options in IPOPT's names, then ``opts.native`` unchanged.

    IPOPT's ``compl_inf_tol`` bounds the largest complementarity product of the ``n_comp`` bounds and inequality
    rows; the certificate's gap sums them (over ``1 + |objective|``), so it is ``0.1 KKT_TOL / n_comp``: an
    optimum IPOPT accepts then meets the certificate's gap tolerance."""
    settings = {"tol": opts.tol, "max_iter": int(opts.max_iter), "print_level": {0: 0, 1: 0, 2: 5, 3: 8}[verbose],
                "sb": "yes", "compl_inf_tol": 0.1 * KKT_TOL / max(n_comp, 1)}
    if not exact:
        settings["hessian_approximation"] = "limited-memory"
    settings.update(opts.native)
    for key, value in settings.items():
        try:
            nlp.add_option(key, value)
        except TypeError as exc:
            raise ValidationError(f"options['native'] must hold IPOPT options of the right type; IPOPT rejected "
                                  f"{key}={value!r}") from exc
    if opts.time_limit is not None:  # a wall-clock limit from IPOPT 3.14 on, CPU time before
        wall = tuple(getattr(cyipopt, "IPOPT_VERSION", (0,))) >= (3, 14)
        nlp.add_option("max_wall_time" if wall else "max_cpu_time", float(opts.time_limit))


def _sorted_pattern(M: sp.spmatrix) -> tuple[NDArray, NDArray]:
    C = sp.csr_matrix(M)
    C.sum_duplicates()
    C.sort_indices()
    rows = np.repeat(np.arange(C.shape[0]), np.diff(C.indptr))
    return rows.astype(np.int64), C.indices.astype(np.int64)


# -- results --------------------------------------------------------------------------------------------------
def _meets(certificate: Certificate) -> bool:
    return max(certificate.primal_residual, certificate.dual_residual, certificate.gap) <= certificate.tolerance


def _certificate(sc: _Scaled, zt: NDArray, y_def: NDArray, y_eq: NDArray, y_in: NDArray, mu: NDArray
                 ) -> Certificate:
    """First-order KKT residuals of the (scaled) NLP, evaluated on its linearization at ``zt``.

    The dual residual is the larger of the one in the optimizer's variables ``z̃`` and the one in the variables
    ``w = z̃ / m``, ``m`` each component's largest ``|z̃|`` over the mesh (:func:`dtqp.residuals.component_scale`
    without the bounds, which may be loose; ``1`` for a component that is zero throughout). The second is unchanged
    when the user measures a variable in other units: a Lagrangian gradient ``r`` that looks small only because
    its variable is large (``|r_j| m_j``, the first-order change of the Lagrangian when the component moves by its
    own size, is not small) is not taken for stationarity."""
    tr, z, n = sc.tr, sc.z(zt), zt.size
    J_user, zeta = tr.defects_jacobian(z), tr.defects(z)  # in the user's units, once; scaled below
    J = (sc.E @ J_user @ sc.D).tocsr()
    grad = sc.gradient(zt)
    ids = component_ids(tr.lq.layout, n)
    A_eq = sp.vstack([J, sc.Aeq], format="csc")
    y = np.concatenate([y_def, y_eq])
    lin = QPData(sp.csc_matrix((n, n)), grad, sc.objective(zt) - grad @ zt, A_eq,
                 np.concatenate([J @ zt - sc.e * zeta, sc.beq]), sc.Aineq.tocsc(), sc.bineq, sc.lb, sc.ub)
    primal, dual, gap = kkt_residuals(lin, zt, y, y_in, mu)
    m = component_scale(lin, zt, ids, bounds=False)
    m = np.where(m > 0, m, 1.0)
    M = sp.diags(m, format="csc")
    per_size = QPData(lin.H, grad * m, lin.c0, (A_eq @ M).tocsc(), lin.beq, (lin.Aineq @ M).tocsc(), lin.bineq,
                      sc.lb / m, sc.ub / m)
    dual = max(dual, kkt_residuals(per_size, zt / m, y, y_in, mu * m)[1])
    convexity = Convexity(None, "not checked (nonlinear program: first-order conditions only)", float("nan"))
    return Certificate(primal, dual, gap, KKT_TOL, convexity, False, _user_residual(tr, z, J_user, zeta, ids))


def _user_residual(tr: NLPTranscription, z: NDArray, J: sp.spmatrix, zeta: NDArray, ids: NDArray) -> float:
    """The largest relative violation of the defects, linear rows and bounds at ``z`` in the user's units
    (:func:`dtqp.residuals.user_residual` of the linearization at ``z``, whose defect rows are ``J z = J z − ζ``
    for the defects ``ζ`` and their Jacobian ``J`` at ``z``, each variable measured by the magnitude of its
    component ``ids`` over the mesh, as for a QP)."""
    n = z.size
    lin = QPData(sp.csc_matrix((n, n)), np.zeros(n), 0.0, sp.vstack([J, tr.Aeq], format="csc"),
                 np.concatenate([J @ z - zeta, tr.beq]), tr.Aineq.tocsc(), tr.bineq, tr.lb, tr.ub)
    return user_residual(lin, z, ids)


def _multipliers(tr: NLPTranscription, y_def: NDArray, y_eq: NDArray, y_in: NDArray, mu: NDArray) -> Multipliers:
    prob = tr.problem
    equality = {"fixed": y_eq[tr.eq_groups["fixed"]]}
    for i, con in enumerate(prob.equality):
        equality[f"equality[{i}]"] = y_eq[tr.eq_groups[f"equality[{i}]"]].reshape(-1, con.n_rows)
    inequality = {f"inequality[{i}]": y_in[tr.ineq_groups[f"inequality[{i}]"]].reshape(-1, con.n_rows)
                  for i, con in enumerate(prob.inequality)}
    return Multipliers(y_def.reshape(-1, prob.n_states), equality, inequality, mu, np.concatenate([y_def, y_eq]),
                       y_in)


def _method(tr: NLPTranscription, hessian: str) -> dict[str, str]:
    return {"defects": tr.method.name, "quadrature": tr.quadrature.name, "ordering": tr.layout.ordering,
            "jacobian": "analytic" if tr.analytic else "finite differences (grouped)", "hessian": hessian}
