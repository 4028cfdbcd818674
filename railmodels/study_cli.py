"""``rail-codesign study``: the Table 4.3 study (S1–S5) on the default car, with results.json and figures.

Registered into :mod:`railmodels.cli` on import. Figures (PNG, matplotlib imported lazily): the secondary
lateral damper forces of the leading and trailing bogie (thesis Fig. 4.10), the performance-index integrand
over time (Fig. 4.11), car-body lateral and yaw accelerations (Fig. 4.7) and the control trajectories.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

import dtqp

from .cli import Subcommand, _out_dir, _write_json, register
from .simultaneous import default_nlp_method
from .studies import CaseResult, LQCase, StudyConfig, check_orderings, secondary_study

QUICK = {"nt": 41, "horizon": 0.4}


def _configure(p: argparse.ArgumentParser, nlp: bool = True) -> None:
    """The options shared by ``study`` and the table / trade-off subcommands (``nlp``: those with NLP cases)."""
    p.add_argument("--nt", type=int, default=None, help="mesh points (default 101; 41 with --quick)")
    p.add_argument("--horizon", type=float, default=None, help="horizon T [s] (default 1; 0.4 with --quick)")
    p.add_argument("--speed", type=float, default=None, help="speed [m/s] (default: the study speed, 80)")
    p.add_argument("--track", default="periodic", help="'periodic' or a spectrum name (ore-high, fra-5, ...)")
    p.add_argument("--solver", default=None, help="dtqp backend for the QP cases (default: dtqp's choice)")
    p.add_argument("--force-bound", type=float, default=None, help="actuator force limit [N] (default none)")
    p.add_argument("--quick", action="store_true", help="a coarse mesh and short horizon (seconds)")
    if nlp:
        p.add_argument("--no-nlp", action="store_true",
                       help="skip the simultaneous NLP cases (S1 simultaneous, S2, S3): QP cases only")
        p.add_argument("--trust-constr", action="store_true",
                       help="run the NLP cases with scipy trust-constr when IPOPT is not installed (slow)")
    p.add_argument("--no-plot", action="store_true", help="do not write the PNG figures")


def config_from_args(args: argparse.Namespace) -> StudyConfig:
    nt = args.nt or (QUICK["nt"] if args.quick else StudyConfig.nt)
    horizon = args.horizon or (QUICK["horizon"] if args.quick else StudyConfig.horizon)
    return StudyConfig(model="17dof", speed=args.speed, track=args.track, horizon=horizon, nt=nt,
                       solver=args.solver, force_bound=args.force_bound)


def table(cases: dict[str, CaseResult]) -> str:
    """A study table (Table 4.3 analogue, or 4.1 / 4.2) as text; one column per plant variable."""
    plant = list(next(iter(cases.values())).plant) if cases else []
    lines = [f"{'case':18s} {'objective':>12s} " + " ".join(f"{n + ' [N/m]':>11s}" for n in plant)
             + f" {'status':>18s} {'time [s]':>8s}"]
    for name, c in cases.items():
        lines.append(f"{name:18s} {c.objective:12.4e} " + " ".join(f"{c.plant[n]:11.3e}" for n in plant)
                     + f" {c.status:>18s} {c.solve_time:8.2f}")
    return "\n".join(lines)


def _run(args: argparse.Namespace) -> dict[str, Any]:
    out = _out_dir(args)
    cfg = config_from_args(args)
    start = time.perf_counter()
    nlp, skipped = nlp_plan(args, ("S1_simultaneous", "S2", "S3"))
    cases = secondary_study(cfg, nlp=nlp, verbose=0 if args.quiet else 1)
    data = study_data(cfg, cases, "S", time.perf_counter() - start)
    data["cases"].update(skipped)
    orderings = data["orderings"]
    _write_json(out / "results.json", data)
    if not args.no_plot:
        write_figures(cfg, cases, out)
    if not args.quiet:
        print(table(cases))
        for o in orderings:
            print(f"  {o['ordering']:30s} {'holds' if o['holds'] else 'FAILS'}  ({o['reason']})")
    return data


def nlp_plan(args: argparse.Namespace, names: tuple[str, ...]) -> tuple[bool, dict[str, dict[str, Any]]]:
    """Whether to run the NLP cases, and the results.json entries of the ones skipped.

    Without IPOPT the NLPs are skipped (scipy trust-constr takes tens of minutes on the 17-DOF car) unless
    ``--trust-constr`` asks for them; a skipped case is recorded with status ``"skipped"`` and the reason.
    """
    if args.no_nlp or default_nlp_method() == "ipopt" or args.trust_constr:
        return not args.no_nlp, {}
    reason = ("IPOPT (cyipopt) is not installed: the simultaneous NLPs were skipped; install the [ipopt] extra "
              "(needs the system package coinor-libipopt-dev), or pass --trust-constr to run them with scipy "
              "trust-constr (much slower)")
    if not args.quiet:
        print(f"rail-codesign: {reason}")
    return False, {name: {"objective": None, "plant": None, "status": "skipped", "solve_time": 0.0,
                          "reason": reason} for name in names}


def study_data(cfg: StudyConfig, cases: dict[str, CaseResult], prefix: str, total_time: float) -> dict[str, Any]:
    """The JSON of a study table (``prefix`` ``"S"``, ``"P"`` or ``"G"``): cases, scenario, mesh, orderings and
    the improvement factors of the passive case (``<prefix>5``) over open-loop control and nested co-design."""
    passive = cases.get(f"{prefix}5")
    improvement = {}
    for other in (f"{prefix}4", f"{prefix}1_nested"):
        if passive is not None and other in cases:
            den = cases[other].objective
            improvement[f"{prefix}5/{other}"] = passive.objective / den if den > 0 else float("inf")
    return {"cases": {name: c.as_dict() for name, c in cases.items()},
            "vehicle": cfg.vehicle_model("active").vehicle.name, "speed": cfg.v, "track": cfg.track,
            "horizon": cfg.horizon, "mesh": {"nt": cfg.nt, "kind": "ED", "defects": "TR", "quadrature": "CTR"},
            "force_bound": cfg.force_bound, "orderings": check_orderings(cases), "improvement": improvement,
            "total_time": total_time}


def _kind(name: str, case: CaseResult) -> str:
    """``kind`` of a simultaneous case; otherwise a QP case without controls is the passive car."""
    if "kind" in case.extra:
        return case.extra["kind"]
    passive = name == "S5" or (case.solution is not None and case.solution.U.shape[1] == 0)
    return "passive" if passive else "active"


def _slot_forces(lq: LQCase, kind: str, sol: dtqp.Solution) -> np.ndarray:
    """Forces of the four slots along a solution: u (active), −c ∘ (R ξ) (damper), −F_MR (mr), none (passive)."""
    if kind == "damper":
        return -sol.U * (sol.X @ lq.model.damper_velocity_map().T)
    if kind == "mr":
        from .mr_codesign import mr_slot_forces
        return mr_slot_forces(lq.model, sol.X)
    return sol.U


def case_outputs(cfg: StudyConfig, name: str, case: CaseResult, outputs: list[str]) -> dict[str, np.ndarray]:
    """Named outputs (``acc:y_c``, ``damper:sy_t1_r``, ...) along a case's optimal trajectory."""
    kind = _kind(name, case)
    lq = LQCase(cfg, "passive" if kind == "passive" else "active", list(case.plant))
    sol = case.solution
    w, wd = lq.model.disturbance(lq.track, sol.t)
    forces = _slot_forces(lq, kind, sol)
    res = {}
    for out in outputs:
        om = lq.model.output(out, case.plant)
        C, D, F, Fd = (np.atleast_2d(m) for m in (om.C, om.D, om.F, om.F_d))
        u = forces if forces.shape[1] else np.zeros((sol.t.size, D.shape[1]))
        res[out] = sol.X[:, :C.shape[1]] @ C.T + u @ D.T + w @ F.T + wd @ Fd.T  # MR: damper states follow ξ
    return res


def case_integrand(cfg: StudyConfig, name: str, case: CaseResult) -> np.ndarray:
    """The performance-index integrand along a case's trajectory (thesis Fig. 4.11)."""
    from .indices import thesis_index

    kind = _kind(name, case)
    lq = LQCase(cfg, "passive" if kind == "passive" else "active", list(case.plant))
    sol = case.solution
    index = thesis_index(lq.model, cfg.index_name, case.plant)
    w, wd = lq.model.disturbance(lq.track, sol.t)
    forces = _slot_forces(lq, kind, sol)
    data = index.stacked()
    u = forces if forces.shape[1] else np.zeros((sol.t.size, data.D.shape[1]))
    r = sol.X[:, :data.C.shape[1]] @ data.C.T + u @ data.D.T + w @ data.F.T + wd @ data.F_d.T
    return np.einsum("ni,ij,nj->n", r, data.W, r)


def _label(ax: Any, ylabel: str) -> None:
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)


def _save_figure(fig: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_figures(cfg: StudyConfig, cases: dict[str, CaseResult], out: Path) -> None:
    import matplotlib
    import matplotlib.pyplot as plt

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo"):
        plt.switch_backend("Agg")
    slots = ["sy_t1_r", "sy_t2_r"]
    figs = {"fig4_10_damper_forces.png": ([f"damper:{s}" for s in slots], "secondary lateral force [N]"),
            "fig4_7_carbody_accelerations.png": (["acc:y_c", "acc:psi_c"], "car-body acceleration")}
    for filename, (names, ylabel) in figs.items():
        fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(8, 2.6 * len(names)))
        for name, c in cases.items():
            if c.solution is None or not c.solution.status.is_optimal:
                continue
            values = case_outputs(cfg, name, c, names)
            for ax, nm in zip(axes, names):
                ax.plot(c.solution.t, values[nm][:, 0], label=name)
                ax.set_ylabel(nm)
        axes[0].legend(fontsize=8)
        axes[-1].set_xlabel("t [s]")
        fig.suptitle(ylabel)
        _save_figure(fig, out / filename)
    fig, ax = plt.subplots(figsize=(8, 3))
    for name, c in cases.items():
        if c.solution is None or not c.solution.status.is_optimal:
            continue
        ax.semilogy(c.solution.t, np.maximum(case_integrand(cfg, name, c), 1e-16), label=name)
    _label(ax, "index integrand")
    _save_figure(fig, out / "fig4_11_index_integrand.png")
    fig, ax = plt.subplots(figsize=(8, 3))
    vax = None
    for name, c in cases.items():
        if c.solution is not None and c.solution.status.is_optimal and c.solution.U.size:
            if _kind(name, c) == "mr":  # voltages on their own axis
                vax = ax.twinx() if vax is None else vax
                vax.plot(c.solution.t, c.solution.U[:, 0], "k--", label=f"{name}: v [V], slot sy_t1_r")
                vax.set_ylabel("MR voltage [V]")
                vax.legend(fontsize=8, loc="lower right")
                continue
            label = "c [N s/m]" if _kind(name, c) == "damper" else "u [N]"
            ax.plot(c.solution.t, c.solution.U[:, 0], label=f"{name}: {label}, slot sy_t1_r")
    _label(ax, "control")
    _save_figure(fig, out / "controls.png")


register(Subcommand("study", "the S1-S5 co-design study of the 17-DOF car (thesis Table 4.3)", _configure, _run))
