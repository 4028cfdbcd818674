r"""The pieces every co-design case shares: the study configuration, the LQ problem of the vehicle as a
function of its plant, and the result of one case.

:class:`PlantProblem` poses, for a plant vector ``θ`` (e.g. ``k_sx, k_sy, k_sz`` [N/m]), the LQ problem

* dynamics ``ξ' = A(θ) ξ + B u + d(t)`` with ``d = E_w w + E_wd w'`` (:meth:`LateralModel.state_disturbance`),
  the vehicle at rest in the track frame at ``t = 0``, ``ξ(0) = 0``, over ``[0, T]``;
* objective = the performance index (eq. 4.2a for the car, eq. 4.1a for the bogie) in output form
  ``∫ (C ξ + D u + e)ᵀ W (C ξ + D u + e) dt`` with ``e = F w + F_d w'`` — body *accelerations* (comfort);
  with ``StudyConfig.index = "comfort"`` the EN 12299 / ISO 2631 ``W_d``-weighted floor and yaw accelerations
  plus a small force penalty, realized by appending the ``W_d`` filter states to ``ξ``
  (:func:`~railmodels.analysis.indices.index_system`), so the problem stays LQ;
* a start-up interval left out of the objective (``StudyConfig.warmup = t_w`` [s], for random tracks): the
  weight of every row but the slot forces becomes ``w(t) W_ii`` with the window ``w = 0`` before ``t_w``,
  ``1/2`` at ``t_w`` and ``1`` after; the window edge must be a node of the study mesh, so the composite
  trapezoid of those rows is exactly the trapezoid over ``[t_w, T]`` (:func:`dtqp.output_objective`). The
  slot-force rows (``damper:<slot>``, the control effort) keep their weight over the whole horizon: without
  them the controls of the warm-up would cost nothing, so the problem would have no unique solution (and no
  positive-definite control Hessian for the Riccati backend). The dynamics run from ``t = 0``;

and its exact derivatives with respect to ``θ`` (for the envelope-theorem gradients of nested co-design).
"""
from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import dtqp

from ..analysis.indices import IndexSystem, index_system, index_system_derivatives
from ..errors import RailModelsError
from ..excitation.track import PeriodicTrack, random_track
from ..vehicle.catalog import STUDY_SPEED
from ..vehicle.model import LateralModel, bogie_7dof, car_17dof
from .bounds import BOUND_SETS, plant_bounds, stroke_constraints

SECONDARY = ("k_sx", "k_sy", "k_sz")
PRIMARY = ("k_px", "k_py")
INITIAL_CONDITIONS = ("rest", "periodic")
#: ``StudyConfig.index`` values: ``thesis`` (eq. 4.2a for the car, 4.1a for the bogie), the thesis index by
#: its name (only for its model) or ``comfort`` (:mod:`railmodels.analysis.indices`)
STUDY_INDICES = ("thesis", "4.2a", "4.1a", "comfort")
_THESIS_INDEX = {"17dof": "4.2a", "7dof": "4.1a"}


def make_track(name: str, seed: int = 0):
    """``"periodic"`` (thesis eqs. 3.12–3.13 defaults) or a spectrum name (``"ore-high"``, ``"fra-5"``, ...)."""
    return PeriodicTrack() if name == "periodic" else random_track(name, rng=seed)


#: numeric fields of :class:`StudyConfig` that must be positive and finite: name, unit, whether ``None`` is allowed
_POSITIVE_FIELDS = (("horizon", " [s]", False), ("speed", " [m/s]", True), ("force_bound", " [N]", True),
                    ("force_bound_factor", "", True), ("stroke_bound", " [m]", True), ("stroke_bound_factor", "", True),
                    ("min_critical_speed", " [m/s]", True))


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
    nlp_solver : ``"ipopt"`` or ``"trust-constr"`` for the NLP cases (default: IPOPT when installed).
    bounds : plant bounds, ``"thesis"`` (``STIFFNESS_BOUNDS``) or ``"physical"`` (:mod:`railmodels.codesign.bounds`).
    force_bound_factor : when given (and ``force_bound`` is not), the actuators of the active cases are bounded
        by this factor times the peak force of the slot elements (spring and damper) of the passive reference car
        on the study mesh after the ``warmup`` — the thesis' bounds "based on simulations of the passive system".
    stroke_bound : slot stroke limit [m]: the relative displacement across every slot of the controlled cases stays
        within ``±stroke_bound`` at every node (``None``: free; :func:`~railmodels.codesign.bounds.stroke_constraints`).
    stroke_bound_factor : when given (and ``stroke_bound`` is not), the stroke bound is this factor times the
        largest slot stroke of the passive reference car on the study mesh after the ``warmup`` — the thesis'
        state bounds "based on simulations of the passive system".
    min_critical_speed : when given [m/s], nested co-design keeps the designed plant stable with its actuators
        off at this speed: largest real part of its oscillatory eigenvalues ``≤ −STABILITY_MARGIN``.
    initial : ``"rest"`` — the vehicle at rest in the track frame at ``t = 0``, ``ξ(0) = 0`` (the thesis' start,
        with its start-up transient) — or ``"periodic"`` — the periodic steady state ``ξ(0) = ξ(T)`` on the
        periodic track, for a horizon of whole track periods (:meth:`steady_state`).
    index : the objective: ``"thesis"`` (default; eq. 4.2a for the car, 4.1a for the bogie), ``"4.2a"`` or
        ``"4.1a"`` (the same, named; each only for its model), or ``"comfort"`` — the ``W_d``-weighted lateral
        floor accelerations (weight ``1/(3 a_ref²)`` each, ``a_ref = 0.01 m/s²``) and yaw acceleration
        (``(0.2 m/rad / a_ref)²``) of the car body plus ``1e-6 1/N²`` on each slot force, in s
        (:mod:`railmodels.analysis.indices`).
    warmup : start-up interval [s] left out of the objective, ``0 ≤ warmup < horizon`` (default 0), for a run
        from rest on a random track: the weights of all rows but the slot forces are zero before it (module
        docstring). It must be a node of the study mesh, ``warmup · (nt − 1) / horizon`` a whole number; with
        ``initial="periodic"`` it must be 0.
    """

    model: str = "17dof"
    speed: float | None = None
    track: str = "periodic"
    horizon: float = 1.0
    nt: int = 101
    solver: str | None = None
    force_bound: float | None = None
    nlp_solver: str | None = None
    initial: str = "rest"
    bounds: str = "thesis"
    min_critical_speed: float | None = None
    force_bound_factor: float | None = None
    stroke_bound: float | None = None
    stroke_bound_factor: float | None = None
    index: str = "thesis"
    warmup: float = 0.0

    def __post_init__(self) -> None:
        if self.index not in STUDY_INDICES:
            raise RailModelsError(f"index must be one of {', '.join(STUDY_INDICES)}; got {self.index!r}")
        if self.index in _THESIS_INDEX.values() and self.index != _THESIS_INDEX.get(self.model):
            raise RailModelsError(f"index {self.index!r} is the index of the "
                                  f"{'17-DOF car' if self.index == '4.2a' else '7-DOF bogie'}; got model "
                                  f"{self.model!r} (use index 'thesis' for the model's own thesis index)")
        if isinstance(self.nt, bool) or not isinstance(self.nt, (int, np.integer)) or self.nt < 3:
            raise RailModelsError(f"nt must be an integer number of mesh points >= 3; got {self.nt!r}")
        for name, unit, optional in _POSITIVE_FIELDS:
            value = getattr(self, name)
            if value is None and optional:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                    or not (np.isfinite(value) and value > 0):
                raise RailModelsError(f"{name} must be a positive finite number{unit}"
                                      f"{' or None' if optional else ''}; got {value!r}")
        self._check_warmup()
        if self.bounds not in BOUND_SETS:
            raise RailModelsError(f"bounds must be one of {', '.join(BOUND_SETS)}; got {self.bounds!r}")
        if self.initial not in INITIAL_CONDITIONS:
            raise RailModelsError(f"initial must be one of {', '.join(INITIAL_CONDITIONS)}; got {self.initial!r}")
        if self.initial == "periodic":
            if self.track != "periodic":
                raise RailModelsError(f"initial='periodic' needs the periodic track; got track {self.track!r}")
            periods = self.horizon / self.track_period
            if abs(periods - round(periods)) > 1e-9 * max(1.0, periods) or round(periods) < 1:
                raise RailModelsError(f"horizon must be a whole number of track periods L/V = "
                                      f"{self.track_period:.6g} s for initial='periodic'; got {self.horizon:.6g} s "
                                      f"({periods:.6g} periods): use StudyConfig.steady_state(periods=...)")

    def _check_warmup(self) -> None:
        warmup = self.warmup
        if isinstance(warmup, bool) or not isinstance(warmup, (int, float)) or not np.isfinite(warmup):
            raise RailModelsError(f"warmup must be a finite time [s]; got {warmup!r}")
        if not 0.0 <= warmup < self.horizon:
            raise RailModelsError(f"warmup must satisfy 0 <= warmup < horizon = {self.horizon:g} s; got {warmup:g} s")
        if warmup and self.initial == "periodic":
            raise RailModelsError(f"warmup must be 0 for initial='periodic' (the steady state has no start-up "
                                  f"transient); got {warmup:g} s")
        node = warmup * (self.nt - 1) / self.horizon
        if abs(node - round(node)) > 1e-9 * max(1.0, node):
            h = self.horizon / (self.nt - 1)
            raise RailModelsError(f"warmup must be a node of the study mesh (a multiple of h = horizon / (nt - 1) = "
                                  f"{h:.6g} s) so that the window edge is integrated exactly; got {warmup:g} s "
                                  f"between the nodes {np.floor(node) * h:.6g} and {np.ceil(node) * h:.6g} s")

    def objective_window(self, t: np.ndarray) -> np.ndarray:
        """The window ``w(t)`` (n,) [-] that multiplies the objective weights: 1 without a warmup, else 0 before
        :attr:`warmup`, 1/2 at it (a mesh node) and 1 after."""
        t = np.asarray(t, dtype=float)
        if not self.warmup:
            return np.ones(t.shape)
        tol = 1e-9 * self.horizon
        return np.where(t > self.warmup + tol, 1.0, np.where(t < self.warmup - tol, 0.0, 0.5))

    def row_windows(self, t: np.ndarray, system: IndexSystem) -> np.ndarray:
        """(n, n_y) [-] the window of each objective row of ``system``: :meth:`objective_window` for the index
        rows, 1 for the slot-force rows (:attr:`IndexSystem.force_rows`, weighted over the whole horizon)."""
        return np.where(system.force_rows[None, :], 1.0, self.objective_window(t)[:, None])

    def objective_weight(self, system: IndexSystem) -> Any:
        """The objective weight as :func:`dtqp.output_objective` takes it: ``W`` itself without a warmup, else the
        time function ``diag(w_i(t)) W`` of the row windows (:meth:`row_windows`; ``W`` is diagonal)."""
        W = system.data.W
        if not self.warmup:
            return W
        if np.any(W - np.diag(np.diag(W))):
            raise RailModelsError(f"the weight of index {system.name!r} must be diagonal for a warmup window; got "
                                  f"off-diagonal entries")
        return lambda t: self.row_windows(t, system)[:, :, None] * W

    @classmethod
    def steady_state(cls, periods: int = 1, **kwargs: Any) -> StudyConfig:
        """The periodic steady state over ``periods`` periods of the periodic track (``kwargs``: other fields)."""
        probe = cls(**{k: v for k, v in kwargs.items() if k in ("model", "speed")})
        return cls(**kwargs, initial="periodic", horizon=periods * probe.track_period)

    def plant_box(self, plant: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)`` [N/m] of the plant variables ``plant`` under :attr:`bounds`."""
        return plant_bounds(self.bounds, self.vehicle_model("active").vehicle, plant)

    @property
    def track_period(self) -> float:
        """Period ``L / V`` [s] of the periodic track at the study speed."""
        return PeriodicTrack().wavelength / self.v

    def boundary_conditions(self, n_states: int) -> tuple[list[Any], list[Any]]:
        """``(bounds, equality)`` entries of the initial condition for a problem with ``n_states`` states:
        ``x0 = 0`` (``"rest"``) or ``x0 − xf = 0`` (``"periodic"``)."""
        if self.initial == "rest":
            return [("x0", np.zeros(n_states), np.zeros(n_states))], []
        eye = np.eye(n_states)
        return [], [{"terms": [{"var": "x0", "coef": eye}, {"var": "xf", "coef": -eye}], "b": np.zeros(n_states)}]

    @property
    def v(self) -> float:
        return STUDY_SPEED[self.model] if self.speed is None else float(self.speed)

    def vehicle_model(self, variant: str) -> LateralModel:
        build = car_17dof if self.model == "17dof" else bogie_7dof
        return build(speed=self.v, variant=variant)

    @property
    def index_name(self) -> str:
        """The index the study minimizes: ``"4.2a"`` (car) or ``"4.1a"`` (bogie) for ``index="thesis"``, else
        :attr:`index` (:func:`~railmodels.analysis.indices.index_system` takes it)."""
        return _THESIS_INDEX[self.model] if self.index == "thesis" else self.index

    def describe(self) -> dict[str, Any]:
        return {"model": self.model, "speed": self.v, "track": self.track, "horizon": self.horizon,
                "nt": self.nt, "force_bound": self.force_bound, "defects": "TR", "quadrature": "CTR",
                "nlp_solver": self.nlp_solver, "initial": self.initial, "bounds": self.bounds,
                "min_critical_speed": self.min_critical_speed, "force_bound_factor": self.force_bound_factor,
                "stroke_bound": self.stroke_bound, "stroke_bound_factor": self.stroke_bound_factor,
                "index": self.index_name, "warmup": self.warmup}


class _TimeMemo:
    """``fn(t)`` remembered for the last few time vectors (by value), returned read-only.

    A nested co-design evaluates the same track inputs on the same mesh for every candidate plant, every
    objective term and every gradient; the track sums over many waves are the costly part of a candidate.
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


class PlantProblem:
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

    def disturbance_of(self, system: IndexSystem) -> Any:
        """The state disturbance ``d(t)`` (n, n_states, 1) of an index system: the model's
        (:meth:`LateralModel.state_disturbance`) and, below it, the filter rows ``E_w,f w + E_wd,f w'``."""
        if system.n_filter == 0:
            return self.disturbance
        n = self.model.n_states
        E_f, Ed_f = system.E_w[n:], system.E_wd[n:]
        inputs, vehicle = self._inputs, self.disturbance

        def d(t: np.ndarray) -> np.ndarray:
            w, wd = inputs(t)
            return np.concatenate([vehicle(t), (w @ E_f.T + wd @ Ed_f.T)[:, :, None]], axis=1)
        return d

    def _disturbance_derivative(self, der: IndexSystem) -> Any:
        """``∂d/∂θ`` of an index-system derivative, or ``None`` when it is zero (the track inputs enter through
        plant-independent matrices in every model of the package)."""
        if not (np.any(der.E_w) or np.any(der.E_wd)):
            return None
        inputs, E, Ed = self._inputs, der.E_w, der.E_wd
        return lambda t: (inputs(t)[0] @ E.T + inputs(t)[1] @ Ed.T)[:, :, None]

    def problem(self, theta: Sequence[float]) -> tuple[dtqp.LQProblem, list[dtqp.ProblemDerivative]]:
        th = self.theta_dict(theta)
        system = index_system(self.model, self.cfg.index_name, th)
        ders = index_system_derivatives(self.model, self.cfg.index_name, th)
        data = system.data
        nx = system.n_states
        nu = system.B.shape[1] if self.controlled else 0
        offsets = [data.F, data.F_d, *(a for p in self.plant for a in (ders[p].data.F, ders[p].data.F_d))]
        e = self._offset(data.F, data.F_d) if any(np.any(a) for a in offsets) else None
        W = self.cfg.objective_weight(system)
        lagrange = dtqp.output_objective(data.C, data.D if nu else None, e, W, n_states=nx, n_controls=nu)
        bounds, equality = self.cfg.boundary_conditions(nx)
        if nu and self.cfg.force_bound is not None:
            fb = float(self.cfg.force_bound)
            bounds.append(("u", [-fb] * nu, [fb] * nu))
        inequality = stroke_constraints(self.model.damper_displacement_map(), nx, self.cfg.stroke_bound) \
            if nu and self.cfg.stroke_bound is not None else []
        problem = dtqp.LQProblem(0.0, self.cfg.horizon, A=system.A, B=system.B if nu else None,
                                 d=self.disturbance_of(system), n_states=nx, n_controls=nu, lagrange=lagrange,
                                 bounds=bounds, equality=equality, inequality=inequality,
                                 name=f"{self.cfg.model}-{'active' if nu else 'passive'}")
        derivatives = []
        for name in self.plant:
            der = ders[name].data
            lag = dtqp.output_objective_derivative(
                data.C, data.D if nu else None, e, W, dC=der.C, dD=der.D if nu else None,
                de=self._offset(der.F, der.F_d) if (np.any(der.F) or np.any(der.F_d)) else None, n_states=nx,
                n_controls=nu)
            derivatives.append(dtqp.ProblemDerivative(A=ders[name].A, B=ders[name].B if nu else None,
                                                      d=self._disturbance_derivative(ders[name]), lagrange=lag))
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


def solve_qp_case(name: str, case: PlantProblem, theta: Sequence[float], cfg: StudyConfig) -> CaseResult:
    """One QP case: the LQ problem of ``case`` at plant ``theta`` solved on the study mesh (TR/CTR)."""
    start = time.perf_counter()
    problem, _ = case.problem(theta)
    sol = dtqp.solve(problem, nt=cfg.nt, defects="TR", quadrature="CTR", solver=cfg.solver)
    return CaseResult(name, sol.objective, case.theta_dict(theta), sol.status.value, time.perf_counter() - start,
                      sol.certificate.certified if sol.certificate else False, sol,
                      {"device": "active" if case.controlled else "passive", "solver": sol.backend,
                       "iterations": getattr(sol, "iterations", None)})
