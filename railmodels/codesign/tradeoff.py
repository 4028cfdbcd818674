r"""Trade-off of the active suspension (thesis future work): performance versus actuator force and power.

**Force bound.** At the reference plant ``θ_ref`` (an S4-type QP), for a bound ``F`` on every actuator,

.. math::  J^*(F) = \min_{ξ, u}\; J(ξ, u) \quad\text{s.t. the dynamics},\; |u_i(t)| \le F,

with ``J`` the study index (4.2a). The feasible sets nest, so ``J^*`` is nonincreasing in ``F``; at
``F = ∞`` it is S4, and it equals S4 for every ``F`` at or above the unbounded optimum's peak force
``F_0``. The sweep runs from ``∞`` down to a small fraction of ``F_0``. Optionally each bound also gets the
nested co-design optimum over ``k_sx, k_sy, k_sz`` (an S1-type study with that bound).

**Power.** The actuator's mechanical power is ``P_i = u_i v_i`` with ``v = R ξ`` the relative velocity
across slot ``i``. A weight on ``∫ (u·v)²`` would make the objective quartic in ``(u, ξ)`` and non-convex —
no longer a QP, and no certificate. The proxy used here is the force effort ``E = ∫ uᵀu dt`` [N² s]: for an
electromagnetic (force-controlled) actuator the force is proportional to the current, so ``E`` is
proportional to the copper (I²R) loss, which dominates at the low speeds of suspension strokes; it keeps
every point a certified convex QP. The weighted sum

.. math::  \min\; J + λ E,\qquad λ \ge 0

gives one Pareto-optimal ``(E, J)`` pair per ``λ`` (for a convex problem the weighted-sum points lie on the
whole front). ``λ`` is swept in decades around ``λ_0 = J_{S4} / E_{S4}``. Each point also reports the
mechanical energy ``∫ Σ_i |u_i v_i| dt`` [J] and the peak force.

**Warm starts.** A chain of points is solved on one :class:`dtqp.transcription.Transcription`: ``update``
with the new bound or weight keeps the sparsity pattern and the backend objects (structure reuse), and
each solve is warm-started from the previous point (used by OSQP; interior-point backends ignore the
primal start). The gain is measured against cold solves of the same points (a new transcription each,
no warm start). With an ``executor`` the points are split into ``chunks`` contiguous chains, one per task.

**Backend.** dtqp's default: the Riccati stage sweep, and for the bounded points its interior point
method with Riccati Newton steps (timings against other backends: ``benchmarks/README.md``).
"""
from __future__ import annotations

import time
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

import dtqp
from dtqp.codesign import nested_codesign, sweep

from ..vehicle.catalog import THESIS_REFERENCE_SECONDARY
from .bounds import STIFFNESS_BOUNDS
from .cases import SECONDARY, PlantProblem, StudyConfig

#: Force bounds as fractions of the unbounded optimum's peak force (after ``inf``).
DEFAULT_FRACTIONS = (1.0, 0.7, 0.5, 0.35, 0.25, 0.15, 0.1, 0.05, 0.02)
#: Power weights as multiples of ``λ_0 = J_S4 / E_S4``.
DEFAULT_WEIGHTS = (0.0, 1e-3, 1e-2, 0.1, 0.3, 1.0, 3.0, 10.0, 100.0, 1e3)


@dataclass(frozen=True)
class TradeoffPoint:
    """One point of a trade-off curve.

    Attributes
    ----------
    parameter : force bound ``F`` [N] (``inf``: unbounded) or power weight ``λ`` [1/(N² s)].
    objective : the index ``J`` (without the power term).
    effort : ``E = ∫ uᵀu dt`` [N² s] (composite trapezoid on the mesh).
    mech_energy : ``∫ Σ |u_i v_i| dt`` [J].
    peak_force : ``max |u|`` [N].
    status, solve_time : inner QP status and wall time [s] (update + solve).
    certified : whether the certificate proves the point a global optimum (Clarabel's ``AlmostSolved`` maps to
        ``optimal_inaccurate``, and its points are still certified to the 1e-6 tolerance).
    nested_objective, nested_plant : the nested co-design optimum at this bound (when asked).
    """

    parameter: float
    objective: float
    effort: float
    mech_energy: float
    peak_force: float
    status: str
    solve_time: float
    certified: bool = False
    nested_objective: float | None = None
    nested_plant: dict[str, float] | None = None


@dataclass
class TradeoffResult:
    """Force-bound and power trade-off curves, with the warm-start measurements."""

    config: dict[str, Any]
    s4_objective: float
    s4_peak_force: float
    force: list[TradeoffPoint] = field(default_factory=list)
    power: list[TradeoffPoint] = field(default_factory=list)
    power_weight_scale: float = float("nan")
    timings: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"config": self.config, "s4_objective": self.s4_objective, "s4_peak_force": self.s4_peak_force,
                "power_proxy": "E = integral of u^T u dt [N^2 s] (force effort ~ actuator copper loss)",
                "power_weight_scale": self.power_weight_scale,
                "force": [asdict(p) for p in self.force], "power": [asdict(p) for p in self.power],
                "timings": self.timings}

    def summary(self) -> str:
        lines = [f"S4 (unbounded, reference plant): J = {self.s4_objective:.6e}, peak force "
                 f"{self.s4_peak_force:.4g} N",
                 f"{'bound [N]':>11s} {'J':>12s} {'J/J_S4':>8s} {'E [N^2 s]':>11s} {'peak [N]':>9s} {'cert':>5s}"
                 + (f" {'J nested':>12s}" if any(p.nested_objective is not None for p in self.force) else "")]
        for p in self.force:
            nested = f" {p.nested_objective:12.4e}" if p.nested_objective is not None else ""
            lines.append(f"{p.parameter:11.4g} {p.objective:12.4e} {p.objective / self.s4_objective:8.3f} "
                         f"{p.effort:11.4e} {p.peak_force:9.4g} {str(p.certified):>5s}{nested}")
        lines.append(f"{'lambda/l0':>11s} {'J':>12s} {'J/J_S4':>8s} {'E [N^2 s]':>11s} {'mech [J]':>9s} {'cert':>5s}")
        for p in self.power:
            lines.append(f"{p.parameter / self.power_weight_scale:11.4g} {p.objective:12.4e} "
                         f"{p.objective / self.s4_objective:8.3f} {p.effort:11.4e} {p.mech_energy:9.4g} "
                         f"{str(p.certified):>5s}")
        t = self.timings
        if "force_chain" in t and "force_cold" in t:
            lines.append(f"warm-started chain {t['force_chain']:.3f} s vs cold {t['force_cold']:.3f} s "
                         f"(gain {t['force_cold'] / t['force_chain']:.2f}x) for {len(self.force)} force points")
        return "\n".join(lines)


def _problem(case: PlantProblem, theta: Sequence[float], axis: str, value: float) -> dtqp.LQProblem:
    """The S4-type problem with force bound ``value`` (``axis="force"``) or power weight ``value`` (``"power"``)."""
    problem, _ = case.problem(theta)
    nu = problem.n_controls
    if axis == "force":
        bounds = [b for b in problem.bounds if b.var != "u"]
        if np.isfinite(value):
            bounds.append(("u", [-value] * nu, [value] * nu))
        return problem.replace(bounds=bounds)
    return problem.replace(lagrange=[*problem.lagrange, ("u", "u", value * np.eye(nu))])


def _point(case: PlantProblem, sol: dtqp.Solution, axis: str, value: float, elapsed: float) -> TradeoffPoint:
    t, U, X = sol.t, sol.U, sol.X
    if not sol.status.is_optimal:
        nan = float("nan")
        return TradeoffPoint(float(value), nan, nan, nan, nan, sol.status.value, elapsed)
    effort = float(np.trapezoid(np.sum(U * U, axis=1), t))
    v = X @ case.model.damper_velocity_map().T
    mech = float(np.trapezoid(np.sum(np.abs(U * v), axis=1), t))
    objective = sol.objective - (value * effort if axis == "power" else 0.0)
    return TradeoffPoint(float(value), float(objective), effort, mech, float(np.max(np.abs(U))),
                         sol.status.value, elapsed, bool(sol.certificate and sol.certificate.certified))


@dataclass(frozen=True)
class _Chain:
    """Solve ``values`` in order on one transcription (picklable: built from the config in the worker)."""

    cfg: StudyConfig
    theta: tuple[float, ...]
    axis: str
    warm: bool = True

    def __call__(self, values: Sequence[float]) -> list[TradeoffPoint]:
        case = PlantProblem(self.cfg, "active", SECONDARY)
        tr, last, points = None, None, []
        for value in values:
            start = time.perf_counter()
            problem = _problem(case, self.theta, self.axis, value)
            if tr is None:
                tr = dtqp.Transcription(problem, nt=self.cfg.nt, defects="TR", quadrature="CTR")
            else:
                tr.update(problem)
            warm = last if self.warm and last is not None and last.status.is_optimal else None
            sol = dtqp.solve(tr, solver=self.cfg.solver, warm_start=warm)
            last = sol
            points.append(_point(case, sol, self.axis, value, time.perf_counter() - start))
        return points


def _cold(cfg: StudyConfig, theta: Sequence[float], axis: str, values: Sequence[float]) -> float:
    """Wall time [s] of solving every point from scratch (new transcription, no warm start)."""
    case = PlantProblem(cfg, "active", SECONDARY)
    start = time.perf_counter()
    for value in values:
        dtqp.solve(_problem(case, theta, axis, value), nt=cfg.nt, defects="TR", quadrature="CTR",
                   solver=cfg.solver)
    return time.perf_counter() - start


def _nested_chain(cfg: StudyConfig, theta: tuple[float, ...], bounds: Sequence[float]
                  ) -> list[tuple[float, dict[str, float]]]:
    """Nested co-design optima (plant ``k_sx, k_sy, k_sz``) for the force bounds in order, largest first.

    The outer problem is not convex: each bound starts from the reference plant *and* from the previous
    bound's optimum (continuation) and keeps the better local optimum."""
    out, previous = [], None
    for bound in bounds:
        c = replace(cfg, force_bound=None if not np.isfinite(bound) else float(bound))
        starts = np.array([theta] if previous is None else [theta, previous])
        result = nested_codesign(PlantProblem(c, "active", SECONDARY), theta, [STIFFNESS_BOUNDS] * len(theta),
                                 names=list(SECONDARY), log_scale=True, multistart=starts,
                                 transcription={"nt": c.nt, "defects": "TR", "quadrature": "CTR"},
                                 solve_options={"solver": c.solver})
        previous = tuple(result.theta)
        out.append((float(result.objective), result.plant()))
    return out


def _chunks(values: Sequence[float], n: int) -> list[list[float]]:
    return [list(c) for c in np.array_split(np.asarray(values, dtype=float), max(1, min(n, len(values)))) if c.size]


def tradeoff_study(cfg: StudyConfig | None = None, fractions: Sequence[float] = DEFAULT_FRACTIONS,
                   weights: Sequence[float] = DEFAULT_WEIGHTS, nested: bool = False,
                   theta: Sequence[float] | None = None, executor: Executor | None = None, chunks: int = 1,
                   compare_cold: bool = True, verbose: int = 0) -> TradeoffResult:
    """Performance versus actuator force bound and versus the force effort (see the module docstring).

    Parameters
    ----------
    cfg : study configuration (17-DOF car; ``cfg.force_bound`` is ignored — the sweep sets it).
    fractions : force bounds as fractions of the unbounded peak force (``inf`` is always the first point).
    weights : power weights ``λ`` as multiples of ``λ_0 = J_S4 / E_S4`` (empty: no power curve).
    nested : also run the nested co-design (plant ``k_sx, k_sy, k_sz``) at every force bound (serial:
        a continuation from the largest bound down).
    theta : plant ``(k_sx, k_sy, k_sz)`` [N/m] (default the thesis reference plant).
    executor : runs the warm-started chains as tasks; default serial.
    chunks : number of contiguous warm-started chains the force and power sweeps are split into.
    compare_cold : also time cold solves of the force points, for the warm-start gain.
    verbose : 0 silent, 1 progress lines.
    """
    cfg = replace(cfg or StudyConfig(), force_bound=None)
    if cfg.model != "17dof":
        raise ValueError(f"cfg.model must be '17dof' (the secondary-plant study); got {cfg.model!r}")
    if any(not (f > 0) for f in fractions):
        raise ValueError(f"fractions must be positive; got {list(fractions)}")
    if any(w < 0 for w in weights):
        raise ValueError(f"weights must be nonnegative; got {list(weights)}")
    theta = tuple(float(v) for v in (theta if theta is not None else
                                     [THESIS_REFERENCE_SECONDARY[n] for n in SECONDARY]))
    start = time.perf_counter()
    s4 = _Chain(cfg, theta, "force")([np.inf])[0]
    bounds = [np.inf, *(f * s4.peak_force for f in sorted(fractions, reverse=True))]
    t0 = time.perf_counter()
    force = [p for part in sweep(_Chain(cfg, theta, "force"), _chunks(bounds, chunks), executor=executor,
                                 verbose=verbose, label="force bounds") for p in part]
    timings = {"force_chain": time.perf_counter() - t0}
    if compare_cold:
        timings["force_cold"] = _cold(cfg, theta, "force", bounds)
    if nested:
        t0 = time.perf_counter()
        optima = _nested_chain(cfg, theta, bounds)
        force = [replace(p, nested_objective=o, nested_plant=pl) for p, (o, pl) in zip(force, optima)]
        timings["nested"] = time.perf_counter() - t0
    result = TradeoffResult(cfg.describe(), s4.objective, s4.peak_force, force, timings=timings)
    if weights:
        result.power_weight_scale = s4.objective / s4.effort
        lams = [w * result.power_weight_scale for w in sorted(weights)]
        t0 = time.perf_counter()
        result.power = [p for part in sweep(_Chain(cfg, theta, "power"), _chunks(lams, chunks), executor=executor,
                                            verbose=verbose, label="power weights") for p in part]
        timings["power_chain"] = time.perf_counter() - t0
    timings["total"] = time.perf_counter() - start
    return result


def plot_tradeoff(result: TradeoffResult, path: Any = None):
    """Index against force bound, and the Pareto front of index against force effort (matplotlib, lazily)."""
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    label = f"index J ({result.config.get('index', '4.2a')})"
    finite = [p for p in result.force if np.isfinite(p.parameter) and np.isfinite(p.objective)]
    ax1.semilogx([p.parameter for p in finite], [p.objective for p in finite], "o-", label="S4-type (reference plant)")
    if any(p.nested_objective is not None for p in finite):
        ax1.semilogx([p.parameter for p in finite], [p.nested_objective for p in finite], "s--",
                     label="nested co-design (k_s)")
    ax1.axhline(result.s4_objective, color="k", lw=0.8, ls=":", label="unbounded (S4)")
    ax1.set_xlabel("actuator force bound F [N]")
    ax1.set_ylabel(label)
    ax1.legend(fontsize=8)
    pts = [p for p in result.power if np.isfinite(p.objective)]
    if pts:
        ax2.loglog([p.effort for p in pts], [p.objective for p in pts], "o-")
        ax2.set_xlabel("force effort E = ∫ uᵀu dt [N² s]")
        ax2.set_ylabel(label)
        ax2.set_title("weighted-sum Pareto front J + λE", fontsize=9)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
