"""``dtqp.solve``: problem → transcription → scaling → backend → certified :class:`~dtqp.solution.Solution`.

The default backend is chosen by problem class: the Riccati stage recursion (``riccati``) for transcribed
problems with a nonzero Hessian — it returns its own solution when the problem is equality-constrained or its
inequalities are inactive, solves problems with active bounds by an interior point method whose Newton steps
are the same recursion, and otherwise (inequality rows, couplings across stages) hands the QP, stated in the
result's message, to the generic choice: the direct sparse KKT solve for equality-constrained problems,
Clarabel when there are inequalities or bounds. Linear programs go to HiGHS (``linprog``: simplex, exact
vertices). When the default backend does not reach a certified optimum, the solve is repeated with the
installed :data:`FALLBACK_SOLVERS` in turn and the result's message says so (a named ``solver`` is never
replaced). A Hessian that is convex only on the feasible subspace (stage blocks not PSD) reaches the generic
backends with the augmented Lagrangian term ``½ρ‖A_eq z − b_eq‖²`` (same optimum, PSD Hessian). Every solve is
checked for convexity first (a problem whose Hessian is not PSD on the feasible subspace raises
:class:`~dtqp.errors.NonConvexError`) and certified afterwards: residuals on the equilibrated QP (unit-free)
and constraint by constraint in the user's units, certified only when the backend reports ``optimal``; a
point that fails only the latter is re-solved once with its variables scaled by their magnitudes. A status
other than optimal has a NaN objective.
"""
from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike

from .backends import Backend, available_backends
from .backends.base import BackendResult, SolverOptions, Status, WarmStart
from .backends.riccati import generic_backend
from .certificate import Certificate, Convexity, certify, check_convexity
from .claims import check_infeasible, check_unbounded
from .defects import DefectMethod
from .errors import NonConvexError, ValidationError
from .multiphase import MultiphaseProblem, MultiphaseTranscription
from .problem import LQProblem
from .qp import QPData
from .quadrature import Quadrature
from .residuals import component_ids, component_scale
from .scaling import ScaledQP, Scaling, scale_qp
from .solution import Multipliers, Solution, method_description
from .transcription import Transcription

logger = logging.getLogger("dtqp")
logger.addHandler(logging.NullHandler())

#: Certificate tolerance on relative residuals and gap.
CERTIFICATE_TOL = 1e-6


#: Backends tried in turn (those installed) when the default one does not reach a certified optimum (robust
#: interior points).
FALLBACK_SOLVERS = ("clarabel", "piqp")


def default_solver(transcription: Transcription) -> str:
    """The backend :func:`solve` uses when none is named (see the module docstring): ``riccati`` for a
    transcription with stage structure and a nonzero Hessian, else :func:`~dtqp.backends.riccati.generic_backend`
    (HiGHS through ``linprog`` for linear programs, ``kkt`` without inequalities, else Clarabel)."""
    qp = transcription.qp
    if qp.structure is not None and qp.H.nnz and np.any(qp.H.data):
        return "riccati"  # the Riccati recursion; it falls back (stated in the result) to the generic choice
    return generic_backend(qp)


def _options(options: SolverOptions | Mapping[str, Any] | None, verbose: int = 0) -> SolverOptions:
    """``options`` as :class:`SolverOptions` (``verbose >= 3`` turns the backend's log on)."""
    if options is None:
        options = SolverOptions()
    elif not isinstance(options, SolverOptions):
        if not isinstance(options, Mapping):
            raise ValidationError(f"options must be a SolverOptions or a dict; got {type(options).__name__}")
        known = set(SolverOptions.__dataclass_fields__)
        unknown = set(options) - known
        if unknown:
            raise ValidationError(f"options may have keys {sorted(known)} (backend-specific ones go in "
                                  f"options['native']); got unknown {sorted(unknown)}")
        options = SolverOptions(**options)
    if verbose >= 3 and not options.verbose:
        options = SolverOptions(options.tol, options.max_iter, options.time_limit, True, dict(options.native))
    return options


def _scaling(scaling: Scaling | bool | None) -> Scaling:
    if scaling is None or scaling is True:
        return Scaling()
    if scaling is False:
        return Scaling(auto=False)
    if not isinstance(scaling, Scaling):
        raise ValidationError(f"scaling must be a Scaling, True, False or None; got {type(scaling).__name__}")
    return scaling


def solve(problem: LQProblem | MultiphaseProblem | Transcription | MultiphaseTranscription, nt: int | None = 100,
          defects: str | DefectMethod = "TR",
          quadrature: str | Quadrature | None = None, mesh: str | ArrayLike | None = None, *,
          solver: str | None = None, options: SolverOptions | Mapping[str, Any] | None = None,
          scaling: Scaling | bool | None = None, warm_start: Solution | None = None, ordering: str = "blocked",
          convexity_check: bool = True, verbose: int = 0) -> Solution:
    """Transcribe and solve an LQDO problem.

    Parameters
    ----------
    problem : an :class:`~dtqp.problem.LQProblem`, or a :class:`~dtqp.transcription.Transcription` to
        (re-)solve (then ``nt, defects, quadrature, mesh, ordering`` are taken from it and backend objects are
        reused between calls: OSQP and KKT keep their factorization structure); or a
        :class:`~dtqp.multiphase.MultiphaseProblem` / :class:`~dtqp.multiphase.MultiphaseTranscription`
        (``nt, defects, quadrature, mesh`` are the defaults of phases that set none; the solution holds the
        concatenated view and ``phases``).
    nt, defects, quadrature, mesh, ordering : see :class:`~dtqp.transcription.Transcription`.
    solver : backend name (``dtqp.backends.backend_names()``); default from :func:`default_solver`.
    options : :class:`~dtqp.backends.base.SolverOptions` or a dict of its fields.
    scaling : :class:`~dtqp.scaling.Scaling`; ``True``/``None`` automatic, ``False`` none.
    warm_start : a previous solution of the same structure.
    convexity_check : check the Hessian on the feasible subspace before solving (needed for a certificate).
    verbose : 0 silent, 1 one summary line, 3 also the backend's log.

    Returns
    -------
    Solution
        Whose ``status`` says whether it is optimal and ``certificate.certified`` whether it is a certified
        global optimum. Infeasible, unbounded or failed solves are statuses, not exceptions.
    """
    start = time.perf_counter()
    # problem -> transcription
    tr = _transcription(problem, nt, defects, quadrature, mesh, ordering)
    opts, scaling = _options(options, verbose), _scaling(scaling)
    name = solver or default_solver(tr)
    backend = _backend(tr, name)
    timings = {"transcribe": tr.transcribe_time}
    convexity = _convexity(tr, convexity_check, timings)
    if tr.qp.infeasible:
        return _failed(tr, Status.INFEASIBLE, "; ".join(tr.qp.infeasible), name, timings, start,
                       convexity=convexity)
    if warm_start is not None and not isinstance(warm_start, Solution):
        raise ValidationError(f"warm_start must be a Solution of a problem with the same structure, or None; got "
                              f"{type(warm_start).__name__}")
    if warm_start is not None and warm_start.z.size != tr.qp.n:
        raise ValidationError(f"warm_start must come from a problem with {tr.qp.n} decision variables; got "
                              f"{warm_start.z.size}")
    # -> scaling -> backend
    scaled, result, name, checked = _scaled_solve(tr, scaling, backend, name, opts, warm_start, convexity, timings,
                                                  fall_back=solver is None)
    timings["solve"] = result.solve_time
    if result.status in (Status.INFEASIBLE, Status.UNBOUNDED):
        _check_claim(scaled.qp, result, name, convexity, timings)
    if result.z is None or not np.all(np.isfinite(result.z)):
        status = result.status if result.status is not Status.OPTIMAL else Status.NUMERICAL_ERROR
        return _failed(tr, status, result.message or "the backend returned no finite point", name, timings,
                       start, result.info, convexity)
    # -> solution
    sol = _certified_solution(tr, scaled, result, scaling, convexity, name, timings, start, checked)
    if verbose >= 1:
        print(f"dtqp: {sol.status.value}, objective {sol.objective:.10g}, {name}, "
              f"{timings['total'] * 1e3:.1f} ms, certified: {sol.certificate.certified}")
    return sol


def _check_claim(qp: QPData, result: BackendResult, name: str, convexity: Convexity,
                 timings: dict[str, float]) -> None:
    """Check the backend's ``infeasible`` / ``unbounded`` claim on the equilibrated ``qp`` (:mod:`dtqp.claims`):
    a refuted claim becomes ``SOLVER_ERROR``, and the message says what was found."""
    t0 = time.perf_counter()
    claim = result.status
    if claim is Status.INFEASIBLE:
        verdict, why = check_infeasible(qp)
    else:
        verdict, why = check_unbounded(qp, psd=convexity.method == "stage blocks PSD")
    timings["claim_check"] = time.perf_counter() - t0
    if verdict is False:
        result.status = Status.SOLVER_ERROR
        result.z = None
        result.message = (f"{name} reported {claim.value}, but {why}: the claim is wrong (try another solver); "
                          f"{name}: {result.message}")
    else:
        result.message += f"; {'confirmed' if verdict else 'not confirmed'}: {why}"


def _transcription(problem: LQProblem | MultiphaseProblem | Transcription | MultiphaseTranscription,
                   nt: int | None, defects: str | DefectMethod, quadrature: str | Quadrature | None,
                   mesh: str | ArrayLike | None, ordering: str) -> Transcription | MultiphaseTranscription:
    """``problem`` itself when it is a transcription, else its (multiphase) transcription."""
    if isinstance(problem, (Transcription, MultiphaseTranscription)):
        return problem
    if isinstance(problem, MultiphaseProblem):  # phases stacked into one QP (dtqp.multiphase)
        return MultiphaseTranscription(problem, nt, defects, quadrature, mesh, ordering)
    return Transcription(problem, nt, defects, quadrature, mesh, ordering)


def _backend(tr: Transcription | MultiphaseTranscription, name: str) -> Backend:
    """The transcription's backend object for ``name``, which must take the QP's inequalities."""
    backend = tr.backend(name)
    if not backend.supports_inequalities and tr.qp.has_inequalities:
        raise ValidationError(f"solver {name!r} handles equality-constrained problems only, and this problem has "
                              f"bounds or inequality constraints; use one of {available_backends()} instead")
    return backend


def _convexity(tr: Transcription | MultiphaseTranscription, check: bool, timings: dict[str, float]) -> Convexity:
    """The convexity check (raises :class:`~dtqp.errors.NonConvexError` for a non-convex QP)."""
    t0 = time.perf_counter()
    convexity = check_convexity(tr) if check else Convexity(None, "not checked", float("nan"))
    if convexity.convex is False:
        raise NonConvexError(
            f"the transcribed Hessian must be positive semidefinite on the feasible subspace; got least "
            f"eigenvalue {convexity.min_eigenvalue:.3e} ({convexity.method}). A QP solver cannot certify such a "
            "problem: solve it as a nonlinear program (e.g. scipy.optimize.minimize(method='trust-constr'))")
    timings["convexity"] = time.perf_counter() - t0
    return convexity


def _scaled_solve(tr: Transcription | MultiphaseTranscription, scaling: Scaling, backend: Backend, name: str,
                  opts: SolverOptions, warm_start: Solution | None, convexity: Convexity,
                  timings: dict[str, float], fall_back: bool
                  ) -> tuple[ScaledQP, BackendResult, str, Certificate | None]:
    """Scale the QP and solve it: the scaled QP, the backend's result, the name of the backend that gave it and
    the certificate of that result when it was computed here (:func:`_checked`; ``None`` otherwise).

    A re-solve of the same transcription (a co-design loop) first reuses the last equilibration; when that
    solve does not certify, it is repeated once with a fresh equilibration (the reused one is suspected
    first). With ``fall_back`` (no solver named) a result that does not certify is repeated with the
    :data:`FALLBACK_SOLVERS`. A point that passes on the equilibrated QP but not in the user's units (a
    constraint tiny beside the others) is solved once more with every variable component scaled by its own
    magnitude (:func:`_magnitude_scale`), which makes that constraint's residual visible to the backend.
    """
    qp = tr.qp
    components = component_ids(tr.layout, qp.n)
    reuse = tr.scaling_cache.get(repr(scaling))
    if reuse is not None and (reuse.d.size, reuse.e_eq.size, reuse.e_ineq.size) != (qp.n, qp.Aeq.shape[0],
                                                                                     qp.Aineq.shape[0]):
        reuse = None
    chosen = name
    user_scale, user_shift = scaling.variable_scale(tr.layout)
    attempts: list[tuple[ScaledQP | None, np.ndarray]] = [(reuse, user_scale)] if reuse is not None else []
    attempts.append((None, user_scale))
    k = 0
    while k < len(attempts):
        attempt, scale = attempts[k]
        k += 1
        t0 = time.perf_counter()
        scaled = scale_qp(qp, scale, user_shift, scaling.auto, scaling.iterations, reuse=attempt)
        warm = None if warm_start is None else WarmStart(scaled.scale_point(warm_start.z))
        timings["setup"] = time.perf_counter() - t0
        result = _backend_solve(backend, name, scaled, opts, warm, convexity)
        timings["solve"] = result.solve_time
        t0 = time.perf_counter()
        name, checked = chosen, _checked(scaled, result, convexity, components)
        timings["certify"] = time.perf_counter() - t0
        stale = attempt is not None and result.status.is_optimal  # suspect the reused equilibration first
        if fall_back and not _passes(checked) and not stale:
            result, name, checked = _fall_back(tr, scaled, result, name, opts, convexity, components)
        if _passes(checked):
            break
        if attempt is not None:
            logger.info("dtqp: the reused equilibration did not certify; re-solving with a fresh one")
        elif k == len(attempts) and scale is user_scale and _units_fail(scaled, result, convexity, components):
            logger.info("dtqp: the point passes on the equilibrated QP but not in the user's units; re-solving "
                        "with the variables scaled by their magnitudes")
            attempts.append((None, user_scale * _magnitude_scale(qp, scaled, result, components)))
    tr.scaling_cache[repr(scaling)] = scaled
    return scaled, result, name, checked


def _units_fail(scaled: ScaledQP, result: BackendResult, convexity: Convexity, components: np.ndarray) -> bool:
    """Whether an optimal ``result`` passes every check but the one in the user's units."""
    if result.z is None or not result.status.is_optimal or not np.all(np.isfinite(result.z)):
        return False
    cert = _result_certificate(scaled, result, convexity, components)
    return (cert.primal_residual <= CERTIFICATE_TOL and not cert.user_primal_residual <= CERTIFICATE_TOL)


def _magnitude_scale(qp: QPData, scaled: ScaledQP, result: BackendResult, components: np.ndarray) -> np.ndarray:
    """Powers of two near the magnitude of every variable component (its largest ``|z|``, finite ``|lb|``,
    ``|ub|`` at ``result``), 1 for components that are zero."""
    z = scaled.d * result.z + scaled.shift
    s = component_scale(qp, z, components)
    return np.where(s > 0, np.exp2(np.round(np.log2(np.where(s > 0, s, 1.0)))), 1.0)


def _backend_solve(backend: Backend, name: str, scaled: ScaledQP, opts: SolverOptions, warm: WarmStart | None,
                   convexity: Convexity) -> BackendResult:
    """``backend.solve`` on the scaled QP; with the augmented Lagrangian term (:func:`augmented_qp`) when the
    Hessian is convex only on the feasible subspace and the backend is a generic one."""
    rho = augmentation(scaled.qp, convexity) if name not in NO_AUGMENTATION else 0.0
    if rho == 0.0:
        return backend.solve(scaled.qp, opts, warm)
    result = backend.solve(augmented_qp(scaled.qp, rho), opts, warm)
    if result.z is not None and result.y_eq is not None and np.all(np.isfinite(result.z)):
        qp = scaled.qp
        result.y_eq = result.y_eq + rho * (qp.Aeq @ result.z - qp.beq)  # back to multipliers of the QP itself
    result.message = "; ".join(filter(None, [result.message, f"augmented Lagrangian term rho = {rho:.3g} (the "
                                             "Hessian is convex only on the feasible subspace)"]))
    return result


#: Backends that receive the QP as it is (their own structure or elimination; see :func:`_backend_solve`).
NO_AUGMENTATION = frozenset({"riccati", "kkt", "linprog"})


def augmentation(qp: QPData, convexity: Convexity) -> float:
    """The weight ``ρ`` of the augmented Lagrangian term for ``qp`` (0 when its Hessian is PSD on the whole space,
    when convexity was not checked, or without equality rows): ``ρ = max|H| / max_j ‖A_eq[:, j]‖²`` on the
    equilibrated data, which puts the term on the scale of the Hessian."""
    if convexity.method in ("stage blocks PSD", "not checked") or qp.Aeq.shape[0] == 0 or not qp.H.nnz:
        return 0.0
    h = float(np.max(np.abs(qp.H.data), initial=0.0))
    a = float(np.max(np.asarray(qp.Aeq.multiply(qp.Aeq).sum(axis=0)).ravel(), initial=0.0))
    return h / a if h > 0 and a > 0 else 0.0


def augmented_qp(qp: QPData, rho: float) -> QPData:
    """``qp`` with ``½ρ‖A_eq z − b_eq‖²`` added to the objective (``H + ρ A_eqᵀA_eq``, ``f − ρ A_eqᵀ b_eq``,
    ``c0 + ½ρ‖b_eq‖²``): zero on the feasible set, so the same optimum and objective; the Hessian becomes PSD
    for large enough ``ρ`` when it is PSD on the null space of ``A_eq``. Multipliers: ``y = y_ρ + ρ(A_eq z −
    b_eq)``."""
    H = sp.csc_matrix(qp.H + rho * (qp.Aeq.T @ qp.Aeq))
    return dataclasses.replace(qp, H=H, f=qp.f - rho * (qp.Aeq.T @ qp.beq), c0=qp.c0 + 0.5 * rho * float(qp.beq @ qp.beq))


def _certified_solution(tr: Transcription | MultiphaseTranscription, scaled: ScaledQP, result: BackendResult,
                        scaling: Scaling, convexity: Convexity, name: str, timings: dict[str, float],
                        start: float, checked: Certificate | None = None) -> Solution:
    """The backend's point unscaled, its certificate, and the Solution. ``checked``: the certificate
    :func:`_checked` gave this result; with automatic scaling it is the one :func:`_certificate` would compute,
    so it is taken as it is."""
    t0 = time.perf_counter()
    qp = tr.qp
    multipliers_scaled = (_or_zeros(result.y_eq, qp.Aeq.shape[0]), _or_zeros(result.y_ineq, qp.Aineq.shape[0]),
                          _or_zeros(result.mu, qp.n))
    z, y_eq, y_in, mu = scaled.unscale(result.z, *multipliers_scaled)
    if checked is not None and scaling.auto and scaled.qp.unscaled is qp:
        certificate, spent = checked, timings.get("certify", 0.0)
    else:
        certificate, spent = _certificate(qp, scaled, result.z, multipliers_scaled, (z, y_eq, y_in, mu), scaling,
                                          convexity, result.status, component_ids(tr.layout, qp.n)), 0.0
    timings["certify"] = spent + time.perf_counter() - t0
    timings["total"] = time.perf_counter() - start
    sol = _solution(tr, result.status, z, y_eq, y_in, mu, certificate, timings, name, result.message, result.info)
    if result.status is Status.OPTIMAL and not certificate.certified:
        logger.warning("dtqp: %s reports optimal but the certificate fails: %s", name, certificate.summary())
    return sol


def _certificate(qp: QPData, scaled: ScaledQP, z_scaled: np.ndarray, multipliers_scaled: tuple, point: tuple,
                 scaling: Scaling, convexity: Convexity, status: Status = Status.OPTIMAL,
                 components: np.ndarray | None = None) -> Certificate:
    """Residuals on an equilibrated QP (unit-free: every KKT column and row has norm ~1), also when the solve
    itself ran unscaled (then on a fresh equilibration of ``qp``, with the unscaled ``point``), and the
    constraint-by-constraint check of the unscaled ``point`` in the user's units
    (:func:`~dtqp.certificate.user_residual`)."""
    user = (qp, point[0], components)
    optimal = status is Status.OPTIMAL
    if scaling.auto:
        return certify(scaled.qp, z_scaled, *multipliers_scaled, convexity, CERTIFICATE_TOL, user, optimal)
    measure = scale_qp(qp, np.ones(qp.n), np.zeros(qp.n), True, scaling.iterations)
    return certify(measure.qp, *measure.scale_solution(*point), convexity, CERTIFICATE_TOL, user, optimal)


def _fall_back(tr: Transcription | MultiphaseTranscription, scaled: ScaledQP, result: BackendResult, name: str,
               opts: SolverOptions, convexity: Convexity, components: np.ndarray
               ) -> tuple[BackendResult, str, Certificate | None]:
    """Repeat a default-backend solve that is not certified (failed, or optimal by its own criteria but not
    by the certificate) with each installed :data:`FALLBACK_SOLVERS` entry in turn until one certifies; keep the
    first result unless a fallback does better."""
    what = result.status.value if not result.status.is_optimal else f"{result.status.value} but not certified"
    tried = []
    best, best_name = result, name
    for other_name in FALLBACK_SOLVERS:
        if other_name == name or other_name not in available_backends():
            continue
        tried.append(other_name)
        logger.info("dtqp: default backend %s returned %s; falling back to %s", name, what, other_name)
        other = _backend_solve(tr.backend(other_name), other_name, scaled, opts, None, convexity)
        checked = _checked(scaled, other, convexity, components)
        if _passes(checked):
            other.message = "; ".join(filter(None, [f"default backend {name} returned {what}; fell back to "
                                                    f"{other_name}", other.message]))
            return other, other_name, checked
        if not best.status.is_optimal and (other.status.is_optimal or best.z is None):
            best, best_name = other, other_name
    if not tried:
        return result, name, None
    note = (f"default backend {name} returned {what}; fell back to {', '.join(tried)}, which did not certify "
            f"either")
    best.message = "; ".join(filter(None, [note, best.message]))
    return best, best_name, None


def _result_certificate(scaled: ScaledQP, result: BackendResult, convexity: Convexity,
                        components: np.ndarray | None = None) -> Certificate:
    """The certificate of a backend result with a finite point: residuals on its (scaled) QP and, unscaled, in
    the user's units; certified only when the status is optimal."""
    qp = scaled.qp
    multipliers = (_or_zeros(result.y_eq, qp.Aeq.shape[0]), _or_zeros(result.y_ineq, qp.Aineq.shape[0]),
                   _or_zeros(result.mu, qp.n))
    z = scaled.d * result.z + scaled.shift
    return certify(qp, result.z, *multipliers, convexity, CERTIFICATE_TOL, (qp.unscaled or qp, z, components),
                   result.status is Status.OPTIMAL)


def _checked(scaled: ScaledQP, result: BackendResult, convexity: Convexity,
             components: np.ndarray | None = None) -> Certificate | None:
    """The certificate of a backend result that reports optimal at a finite point (see
    :func:`_result_certificate`); ``None`` for any other result, which cannot certify."""
    if result.z is None or result.status is not Status.OPTIMAL or not np.all(np.isfinite(result.z)):
        return None
    return _result_certificate(scaled, result, convexity, components)


def _passes(checked: Certificate | None) -> bool:
    return checked is not None and checked.certified


def _or_zeros(v: np.ndarray | None, n: int) -> np.ndarray:
    return np.zeros(n) if v is None else np.asarray(v, dtype=float)


def _solution(tr: Transcription | MultiphaseTranscription, status: Status, z: np.ndarray, y_eq: np.ndarray,
              y_in: np.ndarray, mu: np.ndarray, certificate: Any, timings: dict[str, float], backend: str,
              message: str, info: Any) -> Solution:
    """The Solution of a point of ``tr``'s QP; for a multiphase transcription with one Solution per phase
    (same status and certificate: the stacked QP is solved and certified as a whole)."""
    U, X, P, Um = tr.layout.unpack(z)
    phases: tuple[Solution, ...] = ()
    if isinstance(tr, MultiphaseTranscription):
        phases = tuple(_solution(phase, status, *tr.split(k, z, y_eq, y_in, mu), certificate, {}, backend, "", None)
                       for k, phase in enumerate(tr.phases))
        multipliers = _multiphase_multipliers(tr, phases, y_eq, y_in, mu)
    else:
        multipliers = _split_multipliers(tr, y_eq, y_in, mu)
    return Solution(status, tr.qp.objective(z) if status.is_optimal else float("nan"), tr.t.copy(), X, U, P, Um, multipliers, certificate, timings,
                    backend, message, method_description(tr), z, info, phases)


def _multiphase_multipliers(tr: MultiphaseTranscription, phases: tuple[Solution, ...], y_eq: np.ndarray,
                            y_in: np.ndarray, mu: np.ndarray) -> Multipliers:
    parts = [p.multipliers for p in phases]
    same = len({m.defects.shape[1] for m in parts}) == 1
    defects = np.vstack([m.defects for m in parts]) if same else np.zeros((0, 0))
    groups: dict[str, dict[str, np.ndarray]] = {"equality": {}, "inequality": {}}
    for k, m in enumerate(parts):
        groups["equality"].update({f"phase[{k}].{key}": v for key, v in m.equality.items()})
        groups["inequality"].update({f"phase[{k}].{key}": v for key, v in m.inequality.items()})
    for j, link in enumerate(tr.problem.linkage):
        kind, y = ("equality", y_eq) if link.kind == "eq" else ("inequality", y_in)
        rows = (tr.qp.eq_groups if link.kind == "eq" else tr.qp.ineq_groups)[f"linkage[{j}]"]
        groups[kind][f"linkage[{j}]"] = y[rows]
    return Multipliers(defects, groups["equality"], groups["inequality"], mu, y_eq, y_in)


def _split_multipliers(tr: Transcription, y_eq: np.ndarray, y_in: np.ndarray, mu: np.ndarray) -> Multipliers:
    qp, prob = tr.qp, tr.problem
    equality = {"fixed": y_eq[qp.eq_groups["fixed"]]}
    for i, con in enumerate(prob.equality):
        equality[f"equality[{i}]"] = y_eq[qp.eq_groups[f"equality[{i}]"]].reshape(-1, con.n_rows)
    inequality = {f"inequality[{i}]": y_in[qp.ineq_groups[f"inequality[{i}]"]].reshape(-1, con.n_rows)
                  for i, con in enumerate(prob.inequality)}
    defects = y_eq[qp.eq_groups["defects"]].reshape(-1, prob.n_states)
    return Multipliers(defects, equality, inequality, mu, y_eq, y_in)


def _failed(tr: Transcription | MultiphaseTranscription, status: Status, message: str, backend: str,
            timings: dict[str, float], start: float, info: Any = None, convexity: Convexity | None = None
            ) -> Solution:
    """A Solution for a solve without a usable point (see :meth:`Solution.failed`), with a certificate that
    says why it certifies nothing."""
    timings["total"] = time.perf_counter() - start
    certificate = Certificate.failed(f"no point to certify: {status.value}", convexity, CERTIFICATE_TOL)
    return Solution.failed(status, message, tr.t, tr.layout, backend, method_description(tr), timings, info,
                           certificate)
