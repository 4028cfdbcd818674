"""Nested S1 co-design (17-DOF car, plant k_sx, k_sy, k_sz): exact envelope gradients vs finite differences
vs the simultaneous NLP, in one run.

    python benchmarks/bench_codesign.py                 # the study mesh (nt = 101) and nt = 1000, T = 1 s
    python benchmarks/bench_codesign.py --nt 101 --no-nlp

For each mesh: the nested study with ``gradient="exact"`` (L-BFGS-B over log θ, one certified QP per candidate,
the gradient from the QP multipliers), the same with ``gradient="fd"`` (scipy's forward differences of the
inner optimal value: one extra QP per plant variable and iterate), and the simultaneous NLP
(:mod:`railmodels.codesign.simultaneous`, IPOPT when cyipopt is installed, started from the S4 trajectories).
Printed: outer iterations, inner solves, wall time, the objective reached, and each time's ratio to the
exact-gradient run; the results go to ``benchmarks/README.md``.

``--plant full`` runs the same comparison on ten plant variables (primary and secondary stiffnesses and the
passive dampings, :data:`FULL`). With ``n`` plant variables forward differences cost ``n + 1`` QPs per gradient,
so for equal iteration counts the fd run can be at most ``inner QPs (fd) / inner QPs (exact)`` times slower than a
free exact gradient;
the exact gradient is one complex-step evaluation of the Lagrangian per plant variable, cheaper than a QP. When the
two runs stop at different objectives, the time each took to reach the same objective (the higher final value) is
printed as well: the comparison at the same optimum. The
NLP is a local method on the joint problem and may stop in another corner of the plant box than the nested
loop.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import dtqp
from railmodels.codesign import (
    SECONDARY,
    STIFFNESS_BOUNDS,
    PlantProblem,
    SimultaneousProblem,
    StudyConfig,
    default_nlp_method,
)
from railmodels.vehicle import THESIS_REFERENCE_SECONDARY
from report import Report, add_report_argument

THETA_REF = [THESIS_REFERENCE_SECONDARY[n] for n in SECONDARY]
#: the ten-variable plant of ``--plant full``: primary and secondary stiffnesses and the passive dampings
FULL = ("k_px", "k_py", "k_pz", "c_py", "c_pz", "k_sx", "k_sy", "k_sz", "c_sx", "c_sz")


def plant_setup(which: str) -> tuple[tuple[str, ...], list[float], list[tuple[float, float]]]:
    """``(names, reference values, bounds)``: the secondary stiffnesses in the thesis box, or :data:`FULL`
    from the car's own values (secondary stiffnesses from the thesis reference), stiffnesses in the thesis box
    and dampings within a factor 10 of their values."""
    if which == "secondary":
        return SECONDARY, THETA_REF, [STIFFNESS_BOUNDS] * 3
    own = StudyConfig().vehicle_model("active").vehicle.suspension.as_dict()
    ref = [THESIS_REFERENCE_SECONDARY.get(n, own[n]) for n in FULL]
    bounds = [STIFFNESS_BOUNDS if n.startswith("k_") else (v / 10, v * 10) for n, v in zip(FULL, ref)]
    return FULL, ref, bounds


def nested(cfg: StudyConfig, gradient: str, which: str = "secondary") -> dict:
    names, ref, bounds = plant_setup(which)
    start = time.perf_counter()
    result = dtqp.codesign.nested_codesign(
        PlantProblem(cfg, "active", names), ref, bounds, names=list(names), log_scale=True,
        gradient=gradient, transcription={"nt": cfg.nt, "defects": "TR", "quadrature": "CTR"},
        solve_options={"solver": cfg.solver})
    elapsed = time.perf_counter() - start
    inner = [h.time for h in result.history if not h.cached]
    return {"case": f"nested ({len(names)} plant), gradient={gradient}", "time": elapsed, "objective": result.objective,
            "history": [(h.objective, 0.0 if h.cached else h.time) for h in result.history],
            "outer_iterations": int(getattr(result.outer, "nit", -1)), "inner_solves": result.n_inner_solves,
            "inner_time": float(np.sum(inner)), "status": result.status.value, "plant": result.plant()}


def simultaneous(cfg: StudyConfig) -> dict:
    start = time.perf_counter()
    problem, _ = PlantProblem(cfg, "active", SECONDARY)(THETA_REF)
    guess = dtqp.solve(problem, nt=cfg.nt, defects="TR", quadrature="CTR", solver=cfg.solver)
    case = SimultaneousProblem(cfg, SECONDARY, THETA_REF, STIFFNESS_BOUNDS, "active")
    sol = case.solve(guess)
    elapsed = time.perf_counter() - start
    iters = sol.info.get("iterations", sol.info.get("nit", -1)) if isinstance(sol.info, dict) else -1
    return {"case": f"simultaneous NLP ({default_nlp_method()})", "time": elapsed, "objective": float(sol.objective),
            "outer_iterations": int(iters) if iters is not None else -1, "inner_solves": 0, "inner_time": 0.0,
            "status": sol.status.value,
            "plant": dict(zip(SECONDARY, (sol.P * np.asarray(THETA_REF)).tolist()))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nt", type=int, nargs="+", default=[101, 1000])
    parser.add_argument("--horizon", type=float, default=1.0)
    parser.add_argument("--solver", default=None, help="inner QP backend (default: dtqp's choice)")
    parser.add_argument("--no-nlp", action="store_true", help="skip the simultaneous NLP")
    parser.add_argument("--plant", choices=("secondary", "full", "both"), default="both",
                        help="plant variables: k_sx, k_sy, k_sz; the ten of FULL; or both (default)")
    add_report_argument(parser)
    args = parser.parse_args()
    with Report("bench_codesign", args, "Nested S1 co-design of the 17-DOF car: exact envelope gradients "
                "against finite differences and the simultaneous NLP."):
        run(args)


def run(args: argparse.Namespace) -> None:
    # warm-up (imports, first factorizations) outside the timings
    nested(StudyConfig(nt=21, horizon=0.2, solver=args.solver), "exact")
    for nt in args.nt:
        cfg = StudyConfig(nt=nt, horizon=args.horizon, solver=args.solver)
        if args.plant in ("full", "both"):
            report(cfg, [nested(cfg, "exact", "full"), nested(cfg, "fd", "full")], f"{len(FULL)} plant variables")
        if args.plant in ("secondary", "both"):
            rows = [nested(cfg, "exact"), nested(cfg, "fd")]
            if not args.no_nlp:
                rows.append(simultaneous(cfg))
            report(cfg, rows, "plant k_sx, k_sy, k_sz")


def report(cfg: StudyConfig, rows: list[dict], what: str) -> None:
    """One table: each run's outer iterations, inner QPs, times and objective, and its time ratio to the first."""
    base = rows[0]["time"]
    print(f"\nnested S1 ({what}), 17-DOF car at {cfg.v:g} m/s, periodic track, T = {cfg.horizon:g} s, "
          f"nt = {cfg.nt} (TR/CTR)")
    print(f"{'case':36s} {'outer it':>8s} {'inner QPs':>9s} {'inner [s]':>9s} {'total [s]':>9s} {'ratio':>7s} "
          f"{'objective':>14s}  {'status':s}")
    for r in rows:
        its = str(r["outer_iterations"]) if r["outer_iterations"] >= 0 else "n/a"  # cyipopt reports none
        print(f"{r['case']:36s} {its:>8s} {r['inner_solves']:9d} {r['inner_time']:9.2f} "
              f"{r['time']:9.2f} {r['time'] / base:7.2f} {r['objective']:14.8e}  {r['status']}")
    for r in rows[1:]:
        print(f"  {r['case']} / exact: {r['time'] / base:.2f}x; objective difference "
              f"{(r['objective'] - rows[0]['objective']) / abs(rows[0]['objective']):+.2e} relative; plant "
              + ", ".join(f"{k} = {v:.3e}" for k, v in r["plant"].items()))
    print("  nested exact plant: " + ", ".join(f"{k} = {v:.3e}" for k, v in rows[0]["plant"].items()))
    fd = next((r for r in rows[1:] if "history" in r), None)
    if fd is not None:
        target = max(fd["objective"], rows[0]["objective"])
        t_exact, t_fd = time_to(rows[0]["history"], target), time_to(fd["history"], target)
        print(f"  time to the same objective ({target:.8e}, the higher of the two final values), inner solves: "
              f"exact {t_exact:.2f} s, fd {t_fd:.2f} s -> fd / exact {t_fd / t_exact:.2f}x")


def time_to(history: list[tuple[float, float]], target: float) -> float:
    """Cumulative inner-solve time [s] until the first candidate whose objective is within 1e-9 of ``target``."""
    spent = 0.0
    for objective, seconds in history:
        spent += seconds
        if objective <= target * (1 + 1e-9):
            return spent
    return float("inf")


if __name__ == "__main__":
    main()
