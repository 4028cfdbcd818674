"""Benchmark: the 34-state, 4-input LQ problem of ``problems.lq34_problem`` with every backend, end to end.

Times, in one run and side by side, for each ``--nt``:

* transcription alone (vectorized assembly into the sparse QP);
* ``dtqp.solve`` end to end with every installed backend (bounded problem, ``|u| ≤ 5``, inactive at the optimum);
* the same problem written by hand in cvxpy (+ Clarabel) and in CasADi + IPOPT, where installed;
* on the equality-constrained variant (no input bounds): the default ``dtqp.solve`` path against the bare
  sparse KKT solve of the same QP (one factorization, no scaling or certificate).

Ratios are printed against the fastest dtqp backend of the same nt; the results go to ``benchmarks/README.md``.
Run ``python benchmarks/bench_lq34.py`` (``--nt 250 1000`` to choose sizes, ``--skip osqp highs`` to leave slow
backends out, ``--repeat 3``).

``--transcription`` times instead the transcription alone with each defect method on the bounded problem, HS
and RK4 (CQHS quadrature, whose midpoint Hessian blocks of neighbouring intervals overlap and are summed per node
into stencils) against TR (CTR) at every ``--nt``, interleaved in one process (best of ``--repeat``), with the
ratios to TR; its own report section.
"""
from __future__ import annotations

import argparse

import dtqp
from problems import NU, NX, bare_kkt, casadi_by_hand, cvxpy_by_hand, lq34_problem
from report import Report, add_report_argument, best_of


def build_parser() -> argparse.ArgumentParser:
    """The command-line options (also used by ``bench_speed.py``)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nt", type=int, nargs="+", default=[250, 1000, 4000])
    parser.add_argument("--skip", nargs="*", default=["highs", "scs"], help="backends to leave out")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--transcription", action="store_true",
                        help="time the transcription of HS and RK4 against TR instead")
    add_report_argument(parser)
    return parser


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    if args.transcription:
        with Report("bench_lq34 --transcription", args, "34 states, 4 inputs: transcription time of HS and RK4 "
                    "(CQHS) against TR (CTR), side by side in one process; ratios to TR of the same nt."):
            transcription(args)
        return
    with Report("bench_lq34", args, "34 states, 4 inputs, TR/CTR, `dtqp.solve` end to end with every backend; "
                "ratios against the fastest dtqp backend of the same nt."):
        run(args)


def transcription(args: argparse.Namespace) -> dict[int, dict[str, float]]:
    """Transcription time per defect method; the methods take turns, so that load changes hit all of them.
    Returns the best time [s] per method for every nt."""
    problem, _ = lq34_problem(True)
    methods = ("TR", "HS", "RK4")
    print(f"transcription of the bounded problem, best of {args.repeat} rounds (methods in turn within a round)")
    print(f"{'nt':>6s} " + " ".join(f"{m:>10s}" for m in methods) + "   HS/TR  RK4/TR   H nnz HS/TR")
    times = {}
    for nt in args.nt:
        best = dict.fromkeys(methods, float("inf"))
        nnz = {}
        for _ in range(max(1, args.repeat)):
            for m in methods:
                t, tr = best_of(lambda m=m: dtqp.transcribe(problem, nt=nt, defects=m), 1)
                best[m] = min(best[m], t)
                nnz[m] = tr.qp.H.nnz
        print(f"{nt:6d} " + " ".join(f"{best[m] * 1e3:7.1f} ms" for m in methods)
              + f"   {best['HS'] / best['TR']:5.2f}  {best['RK4'] / best['TR']:6.2f}   {nnz['HS'] / nnz['TR']:11.2f}")
        times[nt] = best
    return times


def run(args: argparse.Namespace) -> None:
    backends = [b for b in dtqp.available_backends()
                if b not in args.skip and b != "kkt" and dtqp.get_backend(b).supports_quadratic]
    problem, data = lq34_problem(True)
    eq_problem, eq_data = lq34_problem(False)
    for nt in args.nt:
        print(f"\n=== nt = {nt}: {NX} states, {NU} inputs, z has {nt * (NX + NU)} entries ===")
        t_tr, tr = best_of(lambda: dtqp.transcribe(problem, nt=nt), args.repeat)
        print(f"transcription                 {t_tr * 1e3:9.1f} ms")
        rows = []
        for name in backends:
            repeat = 1 if name in ("osqp", "cvxpy") else args.repeat
            t, sol = best_of(lambda: dtqp.solve(problem, nt=nt, solver=name), repeat)
            rows.append((f"dtqp solver={name}", t, sol.objective, sol.status.value))
        for label, fn, mod in (("cvxpy+Clarabel by hand", cvxpy_by_hand, "cvxpy"),
                               ("CasADi+IPOPT by hand", casadi_by_hand, "casadi")):
            try:
                __import__(mod)
            except ImportError:
                print(f"{label:30s} (not installed)")
                continue
            t, val = best_of(lambda: fn(data, nt), 1)
            rows.append((label, t, val, "-"))
        base = min(t for label, t, _, _ in rows if label.startswith("dtqp"))
        ref = rows[0][2]
        for label, t, val, status in rows:
            print(f"{label:30s} {t * 1e3:9.1f} ms  x{t / base:7.2f}  objective {val:.10g}  "
                  f"(rel diff {abs(val - ref) / abs(ref):.1e}) {status}")
        eq_tr = dtqp.transcribe(eq_problem, nt=nt)
        t_def, sol = best_of(lambda: dtqp.solve(eq_problem, nt=nt), args.repeat)
        t_bare, val = best_of(lambda: bare_kkt(eq_tr.qp), args.repeat)
        t_cvx, _ = best_of(lambda: cvxpy_by_hand(eq_data, nt), 1)
        print(f"equality-constrained: default dtqp.solve ({sol.backend}) {t_def * 1e3:.1f} ms end to end, "
              f"bare KKT solve {t_bare * 1e3:.1f} ms -> ratio {t_def / t_bare:.2f}; cvxpy by hand "
              f"{t_cvx * 1e3:.1f} ms -> dtqp {t_cvx / t_def:.1f}x faster; rel diff "
              f"{abs(sol.objective - val) / abs(val):.1e}")


if __name__ == "__main__":
    main()
