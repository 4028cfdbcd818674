r"""Co-design case studies of the thesis (chapter 4) on the railmodels vehicles, solved with :mod:`dtqp`.

Every case is posed on the same mesh so that the discrete optima can be ordered exactly:

* the vehicle runs at constant speed ``V`` over a track (default: the periodic track of eqs. 3.12–3.13),
  starting at rest in the track frame, ``ξ(0) = 0``, over ``[0, T]``;
* dynamics ``ξ' = A(θ) ξ + B u + d(t)`` with ``d = E_w w + E_wd w'`` (:meth:`LateralModel.state_disturbance`);
* objective = the performance index (eq. 4.2a for the car, eq. 4.1a for the bogie) in output form
  ``∫ (C ξ + D u + e)ᵀ W (C ξ + D u + e) dt`` with ``e = F w + F_d w'`` — body *accelerations* (comfort);
* trapezoidal defects, composite trapezoid quadrature (the thesis' choice), ``nt`` equidistant nodes.

Cases of Table 4.3 (plant ``θ = (k_sx, k_sy, k_sz)``; every case starts from the reference plant
``THESIS_REFERENCE_SECONDARY``):

* **S5** passive reference: the passive car (lateral secondary dampers in place), no control — a QP with a
  single feasible point, i.e. the TR simulation of the passive car on the same mesh;
* **S4** optimal open-loop control of the four secondary lateral actuators on the reference plant (one QP);
* **S1 nested**: outer L-BFGS-B over ``log θ`` with exact envelope gradients, inner certified QP.

Orderings that must hold on one mesh: ``S4 ≤ S5`` (the active force set contains the passive damper forces
``u = −c_sy R ξ``, which reproduce the passive TR trajectory exactly) and ``S1 ≤ S4`` (the outer loop
starts at the reference plant and only accepts descent).
"""
from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import dtqp

from .indices import index_derivatives, thesis_index
from .model import LateralModel, bogie_7dof, car_17dof
from .track import PeriodicTrack, random_track
from .vehicles import STUDY_SPEED, THESIS_REFERENCE_SECONDARY

SECONDARY = ("k_sx", "k_sy", "k_sz")
PRIMARY = ("k_px", "k_py")
#: Plant bounds [N/m] of the outer loop (the thesis' optima sit at about 1e8, its upper bound).
STIFFNESS_BOUNDS = (1e5, 1e8)


def make_track(name: str, seed: int = 0):
    """``"periodic"`` (thesis eqs. 3.12–3.13 defaults) or a spectrum name (``"ore-high"``, ``"fra-5"``, ...)."""
    return PeriodicTrack() if name == "periodic" else random_track(name, rng=seed)


@dataclass(frozen=True)
class StudyConfig:
    """Resolution and scenario of a study.

    Parameters
    ----------
    model : ``"17dof"`` (Tables 4.2, 4.3) or ``"7dof"`` (Table 4.1).
    speed : vehicle speed [m/s]; default the model's study speed (80 m/s car, 30 m/s bogie).
    track : ``"periodic"`` or a random-spectrum name.
    horizon : ``T`` [s].
    nt : mesh points.
    solver : dtqp backend name (default: dtqp's choice).
    force_bound : actuator force limit [N] (``None``: unbounded, the thesis' "liberal bounds").
    """

    model: str = "17dof"
    speed: float | None = None
    track: str = "periodic"
    horizon: float = 1.0
    nt: int = 101
    solver: str | None = None
    force_bound: float | None = None

    @property
    def v(self) -> float:
        return STUDY_SPEED[self.model] if self.speed is None else float(self.speed)

    def vehicle_model(self, variant: str) -> LateralModel:
        build = car_17dof if self.model == "17dof" else bogie_7dof
        return build(speed=self.v, variant=variant)

    @property
    def index_name(self) -> str:
        return "4.2a" if self.model == "17dof" else "4.1a"

    def describe(self) -> dict[str, Any]:
        return {"model": self.model, "speed": self.v, "track": self.track, "horizon": self.horizon,
                "nt": self.nt, "force_bound": self.force_bound, "defects": "TR", "quadrature": "CTR"}


class _TimeMemo:
    """``fn(t)`` remembered for the last few time vectors (by value), returned read-only.

    A nested co-design evaluates the same track inputs on the same mesh for every candidate plant, every
    objective term and every gradient; the track sums cost ~1 ms per call at nt = 1000.
    """

    def __init__(self, fn: Any, size: int = 4) -> None:
        self.fn, self.size = fn, size
        self._values: dict[bytes, Any] = {}

    def __call__(self, t: Any) -> Any:
        t = np.asarray(t, dtype=float)
        key = t.shape.__repr__().encode() + t.tobytes()
        value = self._values.get(key)
        if value is None:
            value = self.fn(t)
            for array in value if isinstance(value, tuple) else (value,):
                array.setflags(write=False)
            if len(self._values) >= self.size:
                self._values.pop(next(iter(self._values)))
            self._values[key] = value
        return value


class LQCase:
    """The LQ problem of an active (or uncontrolled passive) vehicle for plant vectors θ, with derivatives.

    Parameters
    ----------
    cfg : the study configuration.
    variant : ``"active"`` (actuators in the slots) or ``"passive"`` (dampers, no control input).
    plant : names of the plant variables that ``θ`` holds, in order.
    """

    def __init__(self, cfg: StudyConfig, variant: str, plant: Sequence[str]) -> None:
        self.cfg = cfg
        self.model = cfg.vehicle_model(variant)
        self.controlled = variant == "active"
        self.plant = tuple(plant)
        self.track = make_track(cfg.track)
        model, track = self.model, self.track
        # the track inputs depend on t only: every candidate plant (and every term) samples the same meshes
        self._inputs = _TimeMemo(lambda t: model.disturbance(track, t))
        self.disturbance = _TimeMemo(lambda t: model.state_disturbance(track, t)[:, :, None])

    def theta_dict(self, theta: Sequence[float]) -> dict[str, float]:
        return dict(zip(self.plant, map(float, theta)))

    def _offset(self, F: np.ndarray, Fd: np.ndarray):
        inputs = self._inputs

        def e(t: np.ndarray) -> np.ndarray:
            w, wd = inputs(t)
            return (w @ F.T + wd @ Fd.T)[:, :, None]
        return e

    def problem(self, theta: Sequence[float]) -> tuple[dtqp.LQProblem, list[dtqp.ProblemDerivative]]:
        th = self.theta_dict(theta)
        ss = self.model.state_space(th)
        index = thesis_index(self.model, self.cfg.index_name, th)
        data = index.stacked()
        nx = ss.A.shape[0]
        nu = ss.B.shape[1] if self.controlled else 0
        e = self._offset(data.F, data.F_d)
        lagrange = dtqp.output_objective(data.C, data.D if nu else None, e, data.W, n_states=nx, n_controls=nu)
        bounds: list[Any] = [("x0", np.zeros(nx), np.zeros(nx))]
        if nu and self.cfg.force_bound is not None:
            fb = float(self.cfg.force_bound)
            bounds.append(("u", [-fb] * nu, [fb] * nu))
        problem = dtqp.LQProblem(0.0, self.cfg.horizon, A=ss.A, B=ss.B if nu else None, d=self.disturbance,
                                 n_states=nx, n_controls=nu, lagrange=lagrange, bounds=bounds,
                                 name=f"{self.cfg.model}-{'active' if nu else 'passive'}")
        ders = self.model.derivatives(th)
        dindex = index_derivatives(self.model, index, th)
        derivatives = []
        for name in self.plant:
            dC, dD, dF, dFd = dindex[name]
            lag = dtqp.output_objective_derivative(
                data.C, data.D if nu else None, e, data.W, dC=dC, dD=dD if nu else None,
                de=self._offset(dF, dFd) if (np.any(dF) or np.any(dFd)) else None, n_states=nx, n_controls=nu)
            derivatives.append(dtqp.ProblemDerivative(A=ders[name].A, B=ders[name].B if nu else None,
                                                      lagrange=lag))
        return problem, derivatives

    def __call__(self, theta: Sequence[float]) -> tuple[dtqp.LQProblem, list[dtqp.ProblemDerivative]]:
        return self.problem(theta)


@dataclass
class CaseResult:
    """One row of a study table."""

    name: str
    objective: float
    plant: dict[str, float]
    status: str
    solve_time: float
    certified: bool | None = None
    solution: dtqp.Solution | None = field(default=None, repr=False)
    extra: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"objective": self.objective, "plant": self.plant, "status": self.status,
                "solve_time": self.solve_time, "certified": self.certified, **self.extra}


def _solve_case(name: str, case: LQCase, theta: Sequence[float], cfg: StudyConfig) -> CaseResult:
    start = time.perf_counter()
    problem, _ = case.problem(theta)
    sol = dtqp.solve(problem, nt=cfg.nt, defects="TR", quadrature="CTR", solver=cfg.solver)
    return CaseResult(name, sol.objective, case.theta_dict(theta), sol.status.value, time.perf_counter() - start,
                      sol.certificate.certified if sol.certificate else False, sol)


def _progress(verbose: int, text: str) -> None:
    if verbose:
        print(text, flush=True)


def plant_study(cfg: StudyConfig, plant: Sequence[str], theta_ref: Sequence[float], labels: dict[str, str],
                nlp: bool = True, verbose: int = 0) -> dict[str, CaseResult]:
    """One co-design table: passive reference, open-loop control, nested QP co-design and the simultaneous NLPs.

    ``labels`` maps the roles ``passive, olc, nested, simultaneous, damper, mr`` to case names (e.g. ``S5, S4,
    S1_nested, S1_simultaneous, S2, S3``); roles without a label are not run. ``mr`` is the MR-damper NLP of
    :mod:`railmodels.mr_codesign` (run when ``nlp``).
    """
    from .simultaneous import SimultaneousCase, run_simultaneous

    cases: dict[str, CaseResult] = {}
    if "passive" in labels:
        cases[labels["passive"]] = _solve_case(labels["passive"], LQCase(cfg, "passive", plant), theta_ref, cfg)
        _progress(verbose, f"{labels['passive']}: {cases[labels['passive']].objective:.4e}")
    active = LQCase(cfg, "active", plant)
    olc = _solve_case(labels.get("olc", "olc"), active, theta_ref, cfg)
    if "olc" in labels:
        cases[labels["olc"]] = olc
        _progress(verbose, f"{labels['olc']}: {olc.objective:.4e}")
    if "nested" in labels:
        start = time.perf_counter()
        result = dtqp.codesign.nested_codesign(
            active, theta_ref, [STIFFNESS_BOUNDS] * len(plant), names=list(plant), log_scale=True,
            transcription={"nt": cfg.nt, "defects": "TR", "quadrature": "CTR"},
            solve_options={"solver": cfg.solver}, verbose=2 if verbose >= 2 else 0)
        name = labels["nested"]
        cases[name] = CaseResult(
            name, result.objective, result.plant(), result.status.value, time.perf_counter() - start,
            result.inner.certificate.certified if result.inner and result.inner.certificate else False,
            result.inner, {"inner_solves": result.n_inner_solves, "outer_message": result.message})
        _progress(verbose, f"{name}: {result.objective:.4e} ({result.n_inner_solves} inner QPs)")
    if nlp and "simultaneous" in labels:
        case = SimultaneousCase(cfg, plant, theta_ref, STIFFNESS_BOUNDS, "active")
        cases[labels["simultaneous"]] = run_simultaneous(labels["simultaneous"], case, olc.solution)
        _progress(verbose, f"{labels['simultaneous']}: {cases[labels['simultaneous']].objective:.4e}")
    if nlp and "damper" in labels:
        passive = cases.get(labels.get("passive", ""))
        guess = passive.solution if passive else _solve_case("passive", LQCase(cfg, "passive", plant), theta_ref,
                                                             cfg).solution
        case = SimultaneousCase(cfg, plant, theta_ref, STIFFNESS_BOUNDS, "damper")
        c_ref = case.lq.model.vehicle.suspension.c_sy if cfg.model == "17dof" else \
            case.lq.model.vehicle.suspension.c_py
        cases[labels["damper"]] = run_simultaneous(labels["damper"], case, guess, c_ref=c_ref)
        _progress(verbose, f"{labels['damper']}: {cases[labels['damper']].objective:.4e}")
    if nlp and "mr" in labels:
        from .mr_codesign import run_mr
        cases[labels["mr"]] = run_mr(labels["mr"], cfg, plant, theta_ref)
        _progress(verbose, f"{labels['mr']}: {cases[labels['mr']].objective:.4e}")
    return cases


def secondary_study(cfg: StudyConfig | None = None, nlp: bool = True, verbose: int = 0) -> dict[str, CaseResult]:
    """Table 4.3 (plant ``k_sx, k_sy, k_sz``): S5, S4, S1 nested, S1 simultaneous, S2 and S3, from the reference
    plant."""
    cfg = cfg or StudyConfig()
    theta_ref = [THESIS_REFERENCE_SECONDARY[n] for n in SECONDARY]
    return plant_study(cfg, SECONDARY, theta_ref,
                       {"passive": "S5", "olc": "S4", "nested": "S1_nested", "simultaneous": "S1_simultaneous",
                        "damper": "S2", "mr": "S3"}, nlp=nlp, verbose=verbose)


def ordering_rules(prefix: str) -> list[tuple[str, str, str, str]]:
    """``(label, left, right, reason)`` of the orderings of one table: ``"S"`` (Table 4.3), ``"P"`` (4.1: the
    7-DOF bogie) or ``"G"`` (4.2: the car with primary plant); ``<prefix>4`` / ``<prefix>5`` are the open-loop
    control and passive cases at the reference plant, ``<prefix>1``–``<prefix>3`` active, linear damper, MR."""
    p = prefix
    rules = [(f"{p}4", f"{p}5", "the active force set contains the passive damper forces"),
             (f"{p}1_nested", f"{p}4", "the outer loop starts at the reference plant (descent only)"),
             (f"{p}1_nested", f"{p}1_simultaneous", "the inner QP is a global optimum at every plant; the outer "
              "plant search of both is local, so it holds when both end in the same plant basin"),
             (f"{p}1_nested", f"{p}2", "a semi-active force is one admissible active force at the same plant; the "
              "plant searches are local, so it can fail if the NLP ends in a better plant basin"),
             (f"{p}1_nested", f"{p}3", "an MR damper force is one admissible active force at the same plant; the "
              "plant searches are local, so it can fail if the NLP ends in a better plant basin")]
    return [(f"{a} <= {b}", a, b, reason) for a, b, reason in rules]


def check_orderings(cases: dict[str, CaseResult], rtol: float = 1e-6,
                    prefixes: Sequence[str] = ("S", "P", "G")) -> list[dict[str, Any]]:
    """The orderings that must hold, each with whether it does and, if not, why it may not.

    Rules of :func:`ordering_rules` for every table prefix; only those whose two cases are present are
    checked. ``left <= right (1 + rtol) + 1e-12`` counts as holding (solver tolerance; the 1e-12 absolute
    slack covers objectives that are zero to rounding, e.g. a perfectly isolated bogie frame).
    """
    rules = [rule for prefix in prefixes for rule in ordering_rules(prefix)]
    out = []
    for label, a, b, reason in rules:
        if a in cases and b in cases:
            va, vb = cases[a].objective, cases[b].objective
            out.append({"ordering": label, "holds": bool(va <= vb * (1 + rtol) + 1e-12), "left": va, "right": vb,
                        "reason": reason})
    return out
