r"""Co-design case studies of the thesis (chapter 4) on the railmodels vehicles, solved with :mod:`dtqp`.

Every case is posed on the same mesh so that the discrete optima can be ordered exactly:

* the vehicle runs at constant speed ``V`` over a track (default: the periodic track of eqs. 3.12–3.13),
  starting at rest in the track frame, ``ξ(0) = 0``, over ``[0, T]``;
* dynamics ``ξ' = A(θ) ξ + B u + d(t)`` with ``d = E_w w + E_wd w'`` (:meth:`LateralModel.state_disturbance`);
* objective = the performance index (eq. 4.2a for the car, eq. 4.1a for the bogie) in output form
  ``∫ (C ξ + D u + e)ᵀ W (C ξ + D u + e) dt`` with ``e = F w + F_d w'`` — body *accelerations* (comfort);
* trapezoidal defects, composite trapezoid quadrature (the thesis' choice), ``nt`` equidistant nodes.

Cases of Table 4.3 (plant ``θ = (k_sx, k_sy, k_sz)`` in the plant box of the configuration; the reference plant is
``THESIS_REFERENCE_SECONDARY``):

* **S5** passive reference: the passive car (lateral secondary dampers in place), no control — a QP with a
  single feasible point, i.e. the TR simulation of the passive car on the same mesh;
* **S4** optimal open-loop control of the four secondary lateral actuators on the reference plant (one QP);
* **S1 nested**: a log-grid stage over the plant box, then L-BFGS-B over ``log θ`` with exact envelope
  gradients from the reference plant and the best grid points; inner certified QP (:func:`nested_study`);
* **S1 simultaneous**, **S2** (linear semi-active dampers), **S3** (MR dampers): one NLP over states, controls
  and plant each, started from the reference plant and from the S1 nested plant; the better is kept. These
  solves are independent of one another and may run on an executor (a process pool: the ``--workers`` of
  ``rail-codesign``).

Orderings that hold on every mesh by construction (:mod:`railmodels.codesign.orderings`):

* ``S4 ≤ S5``: the active force set contains the passive damper forces ``u = −c_sy R ξ``, which reproduce
  the passive TR trajectory exactly (unless a force bound excludes them);
* ``S1 nested ≤ S4``: the reference plant is one start of the outer loop, which only accepts descent;
* ``S1 nested ≤ S1 simultaneous, S2, S3``: at the plant θ an NLP ends at, its slot forces are one admissible
  control of the certified inner QP on the same mesh, so ``V(θ) ≤ J_NLP``; when ``V(θ)`` is below the nested
  result the study polishes from θ and reports that (:func:`_reconcile`). It needs the NLP plant inside the
  box and its forces within a force bound, if one is given.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, replace
from collections.abc import Sequence
from concurrent.futures import Executor
from typing import Any

import numpy as np
from numpy.typing import NDArray

import dtqp

from ..vehicle.catalog import THESIS_REFERENCE_SECONDARY
from ..analysis.stability import max_real_part
from .cases import PRIMARY, SECONDARY, CaseResult, PlantProblem, StudyConfig, solve_qp_case
from .bounds import slot_strokes
from .evaluation import slot_element_forces
from .metrics import case_metrics
from .mr import RETRY_IPOPT_OPTIONS, run_mr
from .simultaneous import DAMPER_RANGE, SimultaneousProblem, default_nlp_method, run_simultaneous

#: log-spaced values per plant variable of the grid stage of :func:`nested_study`
GRID_POINTS = 3
#: grid points (besides the reference plant) that start a local polish
POLISH_STARTS = 2
#: optimizer tolerance of the re-solve of an NLP case that stopped at an acceptable point
POLISH_TOL = 1e-10
#: largest real part [1/s] the stability constraint allows is ``-STABILITY_MARGIN``
STABILITY_MARGIN = 1e-3
#: relative-velocity floor of the damper projection, as a fraction of each slot's RMS relative velocity
VELOCITY_FLOOR = 1e-2


def _progress(verbose: int, text: str) -> None:
    if verbose:
        print(text, file=sys.stderr, flush=True)


def _log_grid(lo: NDArray, hi: NDArray, points: int) -> NDArray:
    """``points`` log-spaced values per plant variable in ``[lo_i, hi_i]``, as the rows of a tensor grid."""
    axes = [np.geomspace(l, h, points) for l, h in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(axes))


def stability_constraint(cfg: StudyConfig, plant: Sequence[str], speed: float,
                         margin: float = STABILITY_MARGIN) -> dict[str, Any]:
    """The scipy constraint (in ``s = log θ``) that the designed plant with its actuators off is stable at
    ``speed``: ``g(s) = −max Re λ(A(e^s)) − margin ≥ 0`` over the oscillatory eigenvalues (those the critical
    speed tracks), with the exact eigenvalue-sensitivity gradient ``∂g/∂s_i = −θ_i ∂ Re λ / ∂θ_i``
    (:func:`~railmodels.analysis.stability.max_real_part`)."""
    model = cfg.vehicle_model("active")
    names = tuple(plant)

    def measure(s: NDArray) -> Any:
        return max_real_part(model, dict(zip(names, np.exp(s))), speed=speed, wrt=names, oscillatory=True)

    return {"type": "ineq", "fun": lambda s: np.array([-measure(s).value - margin]),
            "jac": lambda s: -(measure(s).gradient * np.exp(s))[None, :]}


def _stable(cfg: StudyConfig, plant: Sequence[str], theta: NDArray) -> bool:
    """Whether ``theta`` meets the stability constraint of ``cfg`` (always, without one)."""
    if cfg.min_critical_speed is None:
        return True
    con = stability_constraint(cfg, plant, cfg.min_critical_speed)
    return bool(con["fun"](np.log(theta))[0] >= -1e-9)


def _nested_run(cfg: StudyConfig, active: PlantProblem, starts: NDArray) -> Any:
    """Local nested co-design from ``starts``: L-BFGS-B over ``log θ`` in the plant box, or SLSQP with the
    stability constraint when ``cfg.min_critical_speed`` is set."""
    lo, hi = cfg.plant_box(active.plant)
    kwargs: dict[str, Any] = {}
    if cfg.min_critical_speed is not None:
        kwargs = {"method": "SLSQP", "constraints": [stability_constraint(cfg, active.plant, cfg.min_critical_speed)]}
    return dtqp.codesign.nested_codesign(
        active, starts[0], list(zip(lo, hi)), names=list(active.plant), log_scale=True,
        multistart=starts if len(starts) > 1 else None,
        transcription={"nt": cfg.nt, "defects": "TR", "quadrature": "CTR"}, solve_options={"solver": cfg.solver},
        **kwargs)


def nested_study(cfg: StudyConfig, active: PlantProblem, theta_ref: Sequence[float], name: str = "S1_nested",
                 grid_points: int = GRID_POINTS, polish: int = POLISH_STARTS, verbose: int = 0) -> CaseResult:
    """Nested co-design over the whole plant box: a log grid stage, then local polishes.

    The inner QP (certified) is evaluated at ``grid_points`` log-spaced values per plant variable over the
    plant box of ``cfg`` (:meth:`StudyConfig.plant_box`); L-BFGS-B over ``log θ`` with exact envelope gradients
    (SLSQP with :func:`stability_constraint` when ``cfg.min_critical_speed`` is set; then only grid points that
    meet it start a polish) then starts from the reference plant, clipped into the box, and from the
    ``polish`` best grid points, and the best local optimum is kept. Because the reference plant is one of the
    starts and the outer loop only accepts descent, the result is never worse than the open-loop control at
    the reference plant when that lies in the box (``S1 ≤ S4``).
    """
    start = time.perf_counter()
    lo, hi = cfg.plant_box(active.plant)
    theta_ref = np.clip(np.asarray(theta_ref, dtype=float), lo, hi)
    grid = _log_grid(lo, hi, grid_points)
    inner = dtqp.codesign.NestedCodesign(active, theta_ref, {"nt": cfg.nt, "defects": "TR", "quadrature": "CTR"},
                                         {"solver": cfg.solver})
    values = np.array([inner.evaluate(theta, gradient=False)[0] if _stable(cfg, active.plant, theta) else np.inf
                       for theta in grid])
    best = grid[np.argsort(values)[:polish]]
    best = best[np.isfinite(np.sort(values)[:polish])]
    _progress(verbose, f"{name}: grid stage, {grid.shape[0]} plants, best certified QP {np.min(values):.6e}")
    result = _nested_run(cfg, active, np.vstack([theta_ref, best]))
    extra: dict[str, Any] = {
        "device": "active", "solver": result.inner.backend if result.inner else cfg.solver,
        "inner_solves": result.n_inner_solves + int(np.isfinite(values).sum()),
        "iterations": sum(getattr(o, "nit", 0) for o in np.atleast_1d(result.outer)),
        "grid_points": int(grid.shape[0]), "outer_message": result.message,
        "plant_box": {n: [float(a), float(b)] for n, a, b in zip(active.plant, lo, hi)}}
    if cfg.min_critical_speed is not None:
        extra["stability_constraint"] = {"speed": cfg.min_critical_speed, "margin": STABILITY_MARGIN,
                                         "met": _stable(cfg, active.plant, result.theta)}
    return CaseResult(name, result.objective, result.plant(), result.status.value, time.perf_counter() - start,
                      bool(result.inner and result.inner.certificate and result.inner.certificate.certified),
                      result.inner, extra)


def _better(a: CaseResult | None, b: CaseResult) -> CaseResult:
    """The better of two results of one case: an optimal status beats any other, then the lower objective."""
    if a is None:
        return b
    rank = (lambda c: (c.status not in ("optimal",), c.objective if np.isfinite(c.objective) else np.inf))
    return b if rank(b) < rank(a) else a


def _nlp_starts(plant_ref: Sequence[float], nested: CaseResult | None) -> list[tuple[str, NDArray]]:
    """The starting plants of an NLP case: the reference plant and, when it differs, the nested optimum."""
    starts = [("reference", np.asarray(plant_ref, dtype=float))]
    if nested is not None and nested.status == "optimal":
        theta = np.array(list(nested.plant.values()))
        if not np.allclose(theta, starts[0][1], rtol=1e-9):
            starts.append(("nested optimum", theta))
    return starts


def _reconcile(cfg: StudyConfig, active: PlantProblem, cases: dict[str, CaseResult], nested_name: str,
               nlp_names: Sequence[str], verbose: int) -> None:
    """Make ``nested ≤ every NLP case`` hold by construction.

    At the plant θ that an NLP case ends at, the certified inner QP gives ``V(θ) ≤ J_NLP`` (the NLP's slot
    forces are one admissible control of the QP on the same mesh). When some ``V(θ)`` is below the nested
    result, a local nested polish from that θ replaces it (it can only descend from ``V(θ)``), and the result
    records the case whose plant it came from.
    """
    nested = cases[nested_name]
    lo, hi = cfg.plant_box(active.plant)
    for name in nlp_names:
        case = cases.get(name)
        if case is None or case.status != "optimal":
            continue
        theta = np.array(list(case.plant.values()))
        if not np.all((theta >= lo * (1 - 1e-9)) & (theta <= hi * (1 + 1e-9))):
            continue
        theta = np.clip(theta, lo, hi)
        if not _stable(cfg, active.plant, theta):
            continue
        inner = dtqp.codesign.NestedCodesign(active, theta, {"nt": cfg.nt, "defects": "TR", "quadrature": "CTR"},
                                             {"solver": cfg.solver})
        value = inner.evaluate(theta, gradient=False)[0]
        if not value < nested.objective * (1 - 1e-9):
            continue
        start = time.perf_counter()
        result = _nested_run(cfg, active, theta[None, :])
        _progress(verbose, f"{nested_name}: {value:.6e} at the plant of {name} (< {nested.objective:.6e}); "
                           f"polished to {result.objective:.6e}")
        extra = {**nested.extra, "improved_from_plant_of": name,
                 "inner_solves": nested.extra.get("inner_solves", 0) + result.n_inner_solves + 1}
        nested = CaseResult(nested_name, result.objective, result.plant(), result.status.value,
                            nested.solve_time + time.perf_counter() - start,
                            bool(result.inner and result.inner.certificate and result.inner.certificate.certified),
                            result.inner, extra)
        cases[nested_name] = nested


def plant_study(cfg: StudyConfig, plant: Sequence[str], theta_ref: Sequence[float], labels: dict[str, str],
                nlp: bool = True, metrics: bool = True, verbose: int = 0,
                executor: Executor | None = None) -> dict[str, CaseResult]:
    """One co-design table: passive reference, open-loop control, nested QP co-design and the simultaneous NLPs.

    ``labels`` maps the roles ``passive, olc, nested, simultaneous, damper, mr`` to case names (e.g. ``S5, S4,
    S1_nested, S1_simultaneous, S2, S3``); roles without a label are not run. The NLP roles (run when ``nlp``)
    are :class:`~railmodels.codesign.simultaneous.SimultaneousProblem` (``simultaneous``: active forces,
    ``damper``: linear semi-active dampers) and :class:`~railmodels.codesign.mr.MRProblem` (``mr``), each
    started from the reference plant and from the nested optimum (:func:`nested_study`), the better kept (an MR
    start that IPOPT does not end optimal is solved once more, :func:`_retry_mr`; one that ends at an acceptable
    point is polished, :func:`_polish`); then :func:`_reconcile` makes the nested result no worse than any of
    them. ``metrics``: the measures of
    :func:`~railmodels.codesign.metrics.case_metrics` for every solved case, in ``extra["metrics"]``.
    ``verbose``: 0 silent, 1 one line per case and the optimizers' progress on stderr. ``executor``: runs the
    NLP solves (every case from every start) as tasks, e.g. on a ``ProcessPoolExecutor``; the results are the
    same as in this process (the default).
    """
    cases = _plant_cases(cfg, plant, theta_ref, labels, nlp, verbose, executor)
    if metrics:
        for name, case in cases.items():
            if case.solution is not None and case.status in ("optimal", "optimal_inaccurate"):
                bounded = replace(cfg, force_bound=case.extra.get("force_bound", cfg.force_bound),
                                  stroke_bound=case.extra.get("stroke_bound", cfg.stroke_bound))
                case.extra["metrics"] = case_metrics(bounded, name, case)
    return cases


def _plant_cases(cfg: StudyConfig, plant: Sequence[str], theta_ref: Sequence[float], labels: dict[str, str],
                 nlp: bool, verbose: int, executor: Executor | None) -> dict[str, CaseResult]:
    cases: dict[str, CaseResult] = {}
    passive_cfg, passive = cfg, PlantProblem(cfg, "passive", plant)
    derive_bound = cfg.force_bound_factor is not None and cfg.force_bound is None
    derive_stroke = cfg.stroke_bound_factor is not None and cfg.stroke_bound is None
    if "passive" in labels or derive_bound or derive_stroke:
        reference = solve_qp_case(labels.get("passive", "passive"), passive, theta_ref, cfg)
    if "passive" in labels:
        cases[labels["passive"]] = reference
        _progress(verbose, f"{labels['passive']}: {reference.objective:.6e}")
    # the peaks over the objective's window: a start-up transient (before cfg.warmup) does not set the bounds
    window = cfg.objective_window(reference.solution.t) > 0 if derive_bound or derive_stroke else None
    if derive_bound:
        peak = float(np.max(np.abs(slot_element_forces(cfg, reference.name, reference)[window])))
        cfg = replace(cfg, force_bound=cfg.force_bound_factor * peak)
        _progress(verbose, f"actuator force bound {cfg.force_bound:.4g} N = {cfg.force_bound_factor:g} x the passive "
                           f"reference's peak slot-element force")
    if derive_stroke:
        strokes = slot_strokes(passive.model.damper_displacement_map(), reference.solution.X[window])
        peak = float(np.max(np.abs(strokes)))
        cfg = replace(cfg, stroke_bound=cfg.stroke_bound_factor * peak)
        _progress(verbose, f"slot stroke bound {cfg.stroke_bound:.4g} m = {cfg.stroke_bound_factor:g} x the passive "
                           f"reference's peak slot stroke")
    active = PlantProblem(cfg, "active", plant)
    olc = solve_qp_case(labels.get("olc", "olc"), active, theta_ref, cfg)
    if "olc" in labels:
        cases[labels["olc"]] = olc
        _progress(verbose, f"{labels['olc']}: {olc.objective:.6e}")
    nested = None
    if "nested" in labels:
        nested = cases[labels["nested"]] = nested_study(cfg, active, theta_ref, labels["nested"], verbose=verbose)
        lo, hi = cfg.plant_box(plant)
        if not np.all((np.asarray(theta_ref) >= lo) & (np.asarray(theta_ref) <= hi)) and "olc" in labels:
            nested.extra["not_comparable"] = {labels["olc"]: "the reference plant of the open-loop case lies "
                                                             f"outside the {cfg.bounds} plant box"}
        _progress(verbose, f"{nested.name}: {nested.objective:.6e} ({nested.extra['inner_solves']} certified QPs)")
    if not nlp:
        return _with_bounds(cases, cfg)
    nlp_roles = [role for role in ("simultaneous", "damper", "mr") if role in labels]
    starts = _nlp_starts(np.clip(theta_ref, *cfg.plant_box(plant)), nested)
    jobs = [_NLPJob(role, labels[role], label, theta) for role in nlp_roles for label, theta in starts]
    order = sorted(range(len(jobs)), key=lambda i: jobs[i].role != "mr")  # the longest (MR) first on a pool
    run = _NLPRun(passive_cfg, cfg, tuple(plant), nested, verbose)
    solved = dict(zip(order, dtqp.codesign.sweep(run, [jobs[i] for i in order], executor=executor,
                                                 verbose=int(verbose >= 1), label="NLP solves")))
    for role in nlp_roles:
        results = [solved[i] for i, job in enumerate(jobs) if job.role == role]
        best = None
        for result in results:
            _progress(verbose, f"{labels[role]} from the {result.extra['start']} plant: {result.objective:.6e} "
                               f"({result.status}, {result.solve_time:.1f} s)")
            best = _better(best, result)
        best.extra["other_starts"] = [_summary(r) for r in results if r is not best]
        cases[labels[role]] = best
    if nested is not None:
        _reconcile(cfg, active, cases, labels["nested"], [labels[r] for r in nlp_roles], verbose)
    return _with_bounds(cases, cfg)


@dataclass(frozen=True)
class _NLPJob:
    """One NLP solve of a study: the case's role and name, and the label and plant of its start."""

    role: str
    name: str
    start: str
    theta: NDArray


@dataclass(frozen=True)
class _NLPRun:
    """Solves an :class:`_NLPJob` (picklable, so the solves of a study can run on a process pool): the passive
    car on ``passive_cfg`` (the configuration before the derived bounds), the active car and the NLP on
    ``cfg``."""

    passive_cfg: StudyConfig
    cfg: StudyConfig
    plant: tuple[str, ...]
    nested: CaseResult | None
    verbose: int

    def __call__(self, job: _NLPJob) -> CaseResult:
        cfg, plant = self.cfg, list(self.plant)
        passive, active = PlantProblem(self.passive_cfg, "passive", plant), PlantProblem(cfg, "active", plant)
        result = _solve_nlp_case(job.name, job.role, cfg, plant, job.theta, passive, active, self.nested,
                                 self.verbose)
        if job.role == "mr" and result.status not in ("optimal", "optimal_inaccurate") and \
                result.extra.get("solver") == "ipopt":
            result = _retry_mr(job.name, cfg, plant, job.theta, result, self.verbose)
        if result.status == "optimal_inaccurate":
            result = _polish(job.name, job.role, cfg, plant, result, self.verbose)
        result.extra["start"] = job.start
        return result


def _with_bounds(cases: dict[str, CaseResult], cfg: StudyConfig) -> dict[str, CaseResult]:
    """Record the actuator force bound the active cases and the stroke bound the controlled cases were solved
    with."""
    for case in cases.values():
        device = case.extra.get("device")
        if cfg.force_bound is not None and device == "active":
            case.extra["force_bound"] = cfg.force_bound
        if cfg.stroke_bound is not None and device not in (None, "passive"):
            case.extra["stroke_bound"] = cfg.stroke_bound
    return cases


def _summary(case: CaseResult) -> dict[str, Any]:
    return {"start": case.extra.get("start"), "objective": case.objective, "plant": case.plant,
            "status": case.status, "solve_time": case.solve_time, "iterations": case.extra.get("iterations")}


def _retry_mr(name: str, cfg: StudyConfig, plant: Sequence[str], theta: NDArray, first: CaseResult,
              verbose: int) -> CaseResult:
    """Solve an MR start again from its own initial guess with IPOPT's adaptive barrier update
    (:data:`~railmodels.codesign.mr.RETRY_IPOPT_OPTIONS`) after a first attempt that did not end optimal (e.g.
    at its iteration limit: the MR NLP has many nearby local optima, and IPOPT's path from a start is sensitive to
    rounding; ``benchmarks/bench_nlp.py --perturb`` measures it). The better of the two is kept, with the time of
    both and a summary of each in ``extra["ipopt_attempts"]``."""
    _progress(verbose, f"{name}: IPOPT ended {first.status} after {first.extra.get('iterations')} iterations; "
                       f"solving again with {RETRY_IPOPT_OPTIONS}")
    again = run_mr(name, cfg, plant, theta, verbose=int(verbose >= 2), ipopt_options=RETRY_IPOPT_OPTIONS)
    attempts = [{"ipopt_options": options, **{k: v for k, v in _summary(case).items() if k != "start"}}
                for options, case in (({}, first), (RETRY_IPOPT_OPTIONS, again))]
    best = _better(first, again)
    best.solve_time = first.solve_time + again.solve_time
    best.extra["ipopt_attempts"] = attempts
    return best


def _polish(name: str, role: str, cfg: StudyConfig, plant: Sequence[str], result: CaseResult,
            verbose: int) -> CaseResult:
    """Re-solve an NLP case that stopped at an acceptable but not optimal point, from that point (its plant,
    states and controls) with a tolerance ``POLISH_TOL`` (the certificate's complementarity gap is what usually
    stays above its limit); the better of the two is kept."""
    theta = np.clip(np.array(list(result.plant.values())), *cfg.plant_box(plant))
    if role == "mr":
        start = (result.solution.X, result.solution.U)
        again = run_mr(name, cfg, plant, theta, verbose=int(verbose >= 2), guess=start, tol=POLISH_TOL)
    else:
        case = SimultaneousProblem(cfg, plant, theta, cfg.plant_box(plant),
                                   "active" if role == "simultaneous" else "damper")
        again = run_simultaneous(name, case, result.solution, verbose=int(verbose >= 2), tol=POLISH_TOL)
    again.solve_time += result.solve_time
    return _better(result, again)


@dataclass(frozen=True)
class DamperStart:
    """A start of the linear-damper NLP: mesh ``t (nt,)``, states ``X (nt, n_x)``, damping coefficients
    ``U (nt, 4)`` [N s/m] (the fields :meth:`SimultaneousProblem.solve` reads from its ``guess``)."""

    t: NDArray
    X: NDArray
    U: NDArray


def damper_start(case: SimultaneousProblem, active: dtqp.Solution, floor: float = VELOCITY_FLOOR) -> DamperStart:
    """The damping coefficients that come closest to the active slot forces ``u`` of ``active`` (a QP solution on
    the study mesh at the plant of ``case``), and the states they give.

    Per node and slot, ``c = −u v / (v² + δ²)`` with ``v = R ξ`` the relative velocity along ``active`` (the
    least-squares ``c`` of ``u ≈ −c v``, regularized where ``|v|`` is small: ``δ = floor × RMS(v)`` per slot),
    clipped to :data:`DAMPER_RANGE`. The states are the TR recursion of the damped car
    ``ξ' = (A(θ) − B diag(c) R) ξ + d(t)`` on the same mesh (from rest, or the periodic solution ``ξ(0) = ξ(T)``
    for a periodic configuration), so the start satisfies every defect and bound of the NLP."""
    t, v = active.t, active.X @ case.R.T
    delta = floor * np.sqrt(np.mean(v ** 2, axis=0)) + np.finfo(float).tiny
    C = np.clip(-active.U * v / (v ** 2 + delta ** 2), *DAMPER_RANGE)
    A = case._A(np.ones(len(case.plant)))[None] - np.einsum("ij,nj,jk->nik", case.B, C, case.R)
    d = case._track_terms(t)[0]
    nx = A.shape[1]
    eye, h = np.eye(nx), np.diff(t)[:, None, None]
    # the TR step x_{k+1} = S_k [x_k; 1] of every interval, (N, nx, nx + 1), in one batched solve
    steps = np.linalg.solve(eye - h / 2 * A[1:], np.concatenate([eye + h / 2 * A[:-1],
                                                                 h / 2 * (d[:-1] + d[1:])[:, :, None]], axis=2))

    def run(x0: NDArray) -> NDArray:
        X = np.empty((t.size, nx))
        X[0] = x0
        for k, S in enumerate(steps):
            X[k + 1] = S[:, :nx] @ X[k] + S[:, nx]
        return X

    x0 = np.zeros(nx)
    if case.cfg.initial == "periodic":  # x_N = Φ x_0 + r; the periodic start solves (I − Φ) x_0 = r
        Phi = np.linalg.multi_dot([S[:, :nx] for S in reversed(steps)]) if len(steps) > 1 else steps[0][:, :nx]
        x0 = np.linalg.solve(eye - Phi, run(x0)[-1])
    return DamperStart(t.copy(), run(x0), C)


def _solve_nlp_case(name: str, role: str, cfg: StudyConfig, plant: Sequence[str], theta_start: NDArray,
                    passive: PlantProblem, active: PlantProblem, nested: CaseResult | None,
                    verbose: int) -> CaseResult:
    """One NLP case from ``theta_start`` (its scale and start): S1 simultaneous from the certified QP solution
    at that plant, the linear-damper case with trust-constr from the damping coefficients projected from those
    active forces (:func:`damper_start`) and with IPOPT from the passive car there, the MR case from its own
    feasible constant-voltage trajectory."""
    if role == "mr":
        return run_mr(name, cfg, plant, theta_start, verbose=int(verbose >= 2))
    at_nested = nested is not None and np.allclose(list(nested.plant.values()), theta_start, rtol=1e-12)
    if role == "simultaneous":
        guess = nested.solution if at_nested else solve_qp_case("olc", active, theta_start, cfg).solution
        case = SimultaneousProblem(cfg, plant, theta_start, cfg.plant_box(plant), "active")
        return run_simultaneous(name, case, guess, verbose=int(verbose >= 2))
    case = SimultaneousProblem(cfg, plant, theta_start, cfg.plant_box(plant), "damper")
    if (cfg.nlp_solver or default_nlp_method()) == "trust-constr":
        forces = nested.solution if at_nested else solve_qp_case("olc", active, theta_start, cfg).solution
        return run_simultaneous(name, case, damper_start(case, forces), verbose=int(verbose >= 2))
    # IPOPT: from the passive car (the projected start saves IPOPT iterations from the reference plant and costs
    # as many from the nested optimum's: benchmarks/README.md)
    guess = solve_qp_case("passive", passive, theta_start, cfg).solution
    suspension = case.lq.model.vehicle.suspension
    c_ref = suspension.c_sy if cfg.model == "17dof" else suspension.c_py
    return run_simultaneous(name, case, guess, c_ref=c_ref, verbose=int(verbose >= 2))


def case_labels(prefix: str) -> dict[str, str]:
    """The case names of one table by role: ``S`` (Table 4.3), ``P`` (4.1) or ``G`` (4.2) gives
    ``passive: S5, olc: S4, nested: S1_nested, simultaneous: S1_simultaneous, damper: S2, mr: S3``."""
    p = prefix
    return {"passive": f"{p}5", "olc": f"{p}4", "nested": f"{p}1_nested", "simultaneous": f"{p}1_simultaneous",
            "damper": f"{p}2", "mr": f"{p}3"}


#: case-name prefix of the primary-plant tables: Table 4.1 (the 7-DOF bogie) and Table 4.2 (the 17-DOF car)
PRIMARY_TABLE_PREFIX = {"7dof": "P", "17dof": "G"}


def secondary_study(cfg: StudyConfig | None = None, nlp: bool = True, metrics: bool = True,
                    verbose: int = 0, executor: Executor | None = None) -> dict[str, CaseResult]:
    """Table 4.3 (plant ``k_sx, k_sy, k_sz``): S5, S4, S1 nested, S1 simultaneous, S2 and S3, from the reference
    plant (``executor``: see :func:`plant_study`)."""
    cfg = cfg or StudyConfig()
    theta_ref = [THESIS_REFERENCE_SECONDARY[n] for n in SECONDARY]
    return plant_study(cfg, SECONDARY, theta_ref, case_labels("S"), nlp=nlp, metrics=metrics, verbose=verbose,
                       executor=executor)


def reference_primary(cfg: StudyConfig) -> list[float]:
    """The vehicle's own primary stiffnesses ``[k_px, k_py]`` [N/m] (the start of every primary-plant case)."""
    suspension = cfg.vehicle_model("active").vehicle.suspension
    return [float(getattr(suspension, name)) for name in PRIMARY]


def primary_table(cfg: StudyConfig, nlp: bool = True, mr: bool = True, metrics: bool = True,
                  verbose: int = 0, executor: Executor | None = None) -> dict[str, CaseResult]:
    """The Table 4.1 (``cfg.model == "7dof"``) or 4.2 (``"17dof"``) cases, from the vehicle's primary plant.

    ``nlp=False`` skips the simultaneous NLPs (P1/G1 simultaneous, P2/G2, P3/G3); ``mr=False`` only the MR one;
    ``executor``: see :func:`plant_study`.
    """
    labels = case_labels(PRIMARY_TABLE_PREFIX[cfg.model])
    if not mr:
        labels.pop("mr")
    return plant_study(cfg, PRIMARY, reference_primary(cfg), labels, nlp=nlp, metrics=metrics, verbose=verbose,
                       executor=executor)


def mr_secondary_case(cfg: StudyConfig | None = None, verbose: int = 0) -> CaseResult:
    """S3 alone (Table 4.3: 17-DOF car, plant ``k_sx, k_sy, k_sz`` from the thesis reference)."""
    cfg = cfg or StudyConfig()
    return plant_study(cfg, SECONDARY, [THESIS_REFERENCE_SECONDARY[n] for n in SECONDARY], {"mr": "S3"},
                       verbose=verbose)["S3"]


def mr_primary_case(cfg: StudyConfig | None = None, verbose: int = 0) -> CaseResult:
    """G3 (``cfg.model = "17dof"``, Table 4.2) or P3 (``"7dof"``, Table 4.1) alone: plant ``k_px, k_py`` from
    the vehicle's own values (as :func:`primary_table`, which runs them with the other cases)."""
    cfg = cfg or StudyConfig()
    name = f"{PRIMARY_TABLE_PREFIX[cfg.model]}3"
    return plant_study(cfg, PRIMARY, reference_primary(cfg), {"mr": name}, verbose=verbose)[name]
