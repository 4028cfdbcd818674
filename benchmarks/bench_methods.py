"""Convergence orders of every mesh × defects × quadrature pairing, PS convergence, refinement, orderings, LPs.

Prints, in one run:

1. the order of every supported pairing on the 2-state LQR ``dtqp.reference_problems.TWO_STATE_LQR`` (Riccati
   reference): the log–log slope of the objective error against h for the one-step methods and PS-MI
   (against the interval length), and for PS on LGL / CGL the semi-log slope ``d log10(error) / d nt``
   (spectral convergence);
2. PS on the smooth peer cases (semi-log slopes, and the nt that reaches 1e-10);
3. the 10 000 s transfer ``dtqp.reference_problems.long_transfer``: points needed for 1e-4 relative by error
   equidistribution and by uniform doubling;
4. blocked vs time-interleaved variable ordering: time of ``dtqp.solve`` with the ``kkt`` backend (the
   ordering changes the sparse factorization's fill) and with ``clarabel``, for the 2-state LQR and the
   34-state problem of ``problems.lq34_problem``, as ratios interleaved / blocked in the same process;
5. the bang-bang LP bryson-ho-116 (TR, ``--lp-nt``): ``linprog`` (HiGHS) against Clarabel, time and objective
   error against the reference;
6. a state constraint (bryson-denham): multi-interval PS against global PS, objective error.

The peer cases are read from ``$DTQP_SHARED/peer-cases`` (default: the ``shared`` folder next to the
repository); sections 2, 5 and 6 are skipped without them. ``--figure PATH`` writes the semi-log PS convergence
plot (matplotlib, only then imported). The results go to ``benchmarks/README.md``. Run
``python benchmarks/bench_methods.py``.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

import dtqp
from dtqp.reference_problems import TWO_STATE_LQR, long_transfer, long_transfer_cost
from problems import lq34_problem
from report import Report, add_report_argument, best_of

PEER = Path(os.environ.get("DTQP_SHARED", Path(__file__).resolve().parents[2] / "shared")) / "peer-cases"

ONE_STEP = [("ED", "EF", "CEF", [81, 161, 321, 641]), ("ED", "EF", "CTR", [81, 161, 321, 641]),
            ("ED", "TR", "CTR", [41, 81, 161, 321]), ("ED", "TR", "CQHS", [41, 81, 161, 321]),
            ("ED", "HS", "CQHS", [11, 21, 41, 81]), ("ED", "RK4", "CQHS", [11, 21, 41, 81]),
            ("ED", "ZO", "CEF", [81, 161, 321, 641]), ("ED", "ZO", "CTR", [81, 161, 321, 641]),
            ("ED", "FO", "CTR", [41, 81, 161, 321]), ("ED", "FO", "CQHS", [11, 21, 41, 81]),
            ("LGL-MI", "PS-MI", "G-MI", [9, 17, 33])]
SPECTRAL = [("LGL", "PS", "G", [4, 6, 8, 10, 12]), ("CGL", "PS", "CC", [6, 10, 14, 18, 22, 26])]


def orders() -> None:
    prob, exact, T = TWO_STATE_LQR.problem(), TWO_STATE_LQR.cost(), TWO_STATE_LQR.T
    print("1. orders on the 2-state LQR (objective error)")
    for mesh, defects, quad, nts in ONE_STEP:
        err = [abs(dtqp.solve(prob, nt=n, defects=defects, quadrature=quad, mesh=mesh).objective - exact)
               for n in nts]
        order = np.polyfit(np.log([T / (n - 1) for n in nts]), np.log(err), 1)[0]
        print(f"   {mesh:7s} {defects:6s} {quad:5s} order {order:5.2f}   errors {err[0]:.1e} .. {err[-1]:.1e}")
    for mesh, defects, quad, nts in SPECTRAL:
        err = [abs(dtqp.solve(prob, nt=n, defects=defects, quadrature=quad, mesh=mesh).objective - exact) / exact
               for n in nts]
        slope = np.polyfit(nts, np.log10(err), 1)[0]
        print(f"   {mesh:7s} {defects:6s} {quad:5s} semi-log slope {slope:5.2f} decades/point, "
              f"relative errors {' '.join(f'{e:.0e}' for e in err)}")


def peer_cases_found() -> bool:
    """Whether the shared peer cases are there (else say so in the report)."""
    if not PEER.is_dir():
        print("   (peer cases not found: set DTQP_SHARED)")
    return PEER.is_dir()


def peer_case(name: str) -> tuple[dtqp.LQProblem, float]:
    """A shared peer case and its reference objective."""
    problem = dtqp.load_problem(PEER / f"{name}.json")
    return problem, problem.metadata["reference"]["objective"]


def spectral(figure: str | None) -> None:
    print("2. PS on smooth peer cases: semi-log slope of the relative objective error, nt reaching 1e-10")
    if not peer_cases_found():
        return
    curves = {}
    for case in ("lqr-scalar", "hager-1", "jaddu-shimemura-0", "anderson-moore-64", "cart"):
        problem, ref = peer_case(case)
        for mesh in ("LGL", "CGL"):
            nts = np.arange(4, 31, 2)
            err = np.array([abs(dtqp.solve(problem, nt=int(n), defects="PS", mesh=mesh).objective - ref) / abs(ref)
                            for n in nts])
            err = np.maximum(err, 1e-16)
            fit = err > 1e-13  # the pre-asymptotic and the rounding floor left out of the fit
            slope = np.polyfit(nts[fit], np.log10(err[fit]), 1)[0] if fit.sum() > 1 else float("nan")
            reach = nts[np.argmax(err < 1e-10)] if np.any(err < 1e-10) else None
            curves[(case, mesh)] = (nts, err)
            print(f"   {case:18s} {mesh}: slope {slope:6.2f} decades/point, 1e-10 at nt = {reach}")
    if figure:
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        for (case, mesh), (nts, err) in curves.items():
            ax.semilogy(nts, err, "o-" if mesh == "LGL" else "s--", label=f"{case} {mesh}", ms=3)
        ax.set_xlabel("nt")
        ax.set_ylabel("relative objective error")
        ax.legend(fontsize=6)
        fig.tight_layout()
        fig.savefig(figure, dpi=150)
        print(f"   figure: {figure}")


def refinement() -> None:
    ref = long_transfer_cost()
    print("3. 10 000 s LQR transfer (HS/CQHS), 1e-4 relative on the objective")
    for strategy in ("equidistribute", "double"):
        start = time.perf_counter()
        result = dtqp.refine(long_transfer(), 1e-4, defects="HS", nt=21, strategy=strategy)
        err = abs(result.solution.objective - ref) / ref
        print(f"   {strategy:15s} {result.n_points:6d} points, {len(result.history)} iterations, true error "
              f"{err:.1e}, {time.perf_counter() - start:.2f} s")


def orderings() -> None:
    print("4. interleaved / blocked ordering (best of 5, same process)")
    cases = [("2-state LQR, nt 4001, HS", TWO_STATE_LQR.problem(), 4001, "HS"),
             ("34-state, nt 250, TR, no bounds", lq34_problem(bounded=False)[0], 250, "TR")]
    for label, prob, nt, defects in cases:
        for solver in ("kkt", "clarabel"):
            times = {}
            for ordering in ("blocked", "interleaved"):
                tr = dtqp.transcribe(prob, nt=nt, defects=defects, ordering=ordering)
                times[ordering], _ = best_of(lambda tr=tr, solver=solver: dtqp.solve(tr, solver=solver), 5)
            print(f"   {label:32s} {solver:9s} blocked {times['blocked'] * 1e3:7.1f} ms, interleaved "
                  f"{times['interleaved'] * 1e3:7.1f} ms, ratio {times['interleaved'] / times['blocked']:.2f}")


def linear_program(nts: list[int]) -> None:
    print("5. the bang-bang LP bryson-ho-116 (TR/CTR): linprog (HiGHS) against Clarabel, best of 3")
    if not peer_cases_found():
        return
    problem, ref = peer_case("bryson-ho-116")
    for nt in nts:
        tr = dtqp.transcribe(problem, nt=nt)
        cells = []
        for solver in ("linprog", "clarabel"):
            t, sol = best_of(lambda: dtqp.solve(tr, solver=solver), 3)
            certified = sol.certificate.certified if sol.certificate else False
            cells.append(f"{solver} {t * 1e3:.1f} ms ({sol.status.value}, certified {certified}, "
                         f"objective error {abs(sol.objective - ref) / abs(ref):.1e})")
        print(f"   nt = {nt}: " + "; ".join(cells))


def state_constrained() -> None:
    print("6. a state constraint (bryson-denham): multi-interval PS against global PS")
    if not peer_cases_found():
        return
    problem, ref = peer_case("bryson-denham")
    for label, nt, defects in (("PS-MI, 15 intervals", 61, "PS-MI"), ("PS", 30, "PS"), ("PS", 61, "PS")):
        sol = dtqp.solve(problem, nt=nt, defects=defects)
        print(f"   {label:20s} nt = {nt:3d}: relative objective error {abs(sol.objective - ref) / abs(ref):.1e}, "
              f"certified {sol.certificate.certified}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figure", help="write the PS convergence plot to this path")
    parser.add_argument("--lp-nt", type=int, nargs="+", default=[1000])
    add_report_argument(parser)
    args = parser.parse_args()
    with Report("bench_methods", args, "Convergence orders, pseudospectral convergence, mesh refinement, "
                "variable orderings and the LP backend."):
        orders()
        spectral(args.figure)
        refinement()
        orderings()
        linear_program(args.lp_nt)
        state_constrained()


if __name__ == "__main__":
    main()
