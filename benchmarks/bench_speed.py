"""The speed targets of the NLP cases and the one-shot QP solves, measured in one run, and a scorecard.

    python benchmarks/bench_speed.py                     # the whole set (the NLP table at nt 401 takes longest)
    python benchmarks/bench_speed.py --tc-time-limit 60  # shorter: each trust-constr run stopped after 60 s

One process runs, in turn (the other scripts' functions, with the same output):

1. the one-shot QP breakdown (``bench_riccati.py``): the 34-state problem at nt 1000, ``dtqp.solve`` on a fresh
   problem with the default (riccati) and with ``solver="kkt"``, the stage map cold, warm and from the cache, cvxpy
   by hand (first, so that its first solve is the first of the process);
2. the transcription of HS and RK4 against TR (``bench_lq34.py --transcription``) at nt 1000;
3. the interior point method's time per iteration with one factorization per Newton step against one per
   iteration (``bench_riccati.py --active-bounds``) on the bounded 34-state problem (nt 250) and rail S4
   (nt 101);
4. the NLP table (``bench_nlp.py``): S2 and S3 from rest on the reference plant at nt 101 and 401, dtqp.nlp with
   IPOPT and with trust-constr against the hand-written CasADi anchor;
5. the study's own NLP cases (``bench_nlp.py --initial periodic --start nested --no-trust-constr``): S2 and S3 in
   the periodic steady state from the S1 nested optimum's plant at nt 101, as ``rail-codesign study`` solves them.

It ends with one line per target: the target, the figure measured above and whether it holds. The times of one
run are compared with each other only (the machine's speed varies between runs).
"""
from __future__ import annotations

import argparse

import bench_lq34
import bench_nlp
import bench_riccati
from report import Report, add_report_argument

NT_ONE_SHOT = 1000


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tc-time-limit", type=float, default=900.0, metavar="S",
                        help="stop each trust-constr run of the NLP table after S seconds (status time_limit)")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many one-shot and transcription runs")
    add_report_argument(parser)
    args = parser.parse_args(argv)
    with Report("bench_speed", args, "The speed targets of the NLP cases and of the one-shot QP solves in one run, "
                "with a scorecard."):
        run(args)


def run(args: argparse.Namespace) -> None:
    one_shot = ["--nt", str(NT_ONE_SHOT), "--repeat", str(args.repeat)]
    print(f"=== 1. one-shot QP solves: 34 states, 4 inputs, nt = {NT_ONE_SHOT} ===")
    qp = bench_riccati.equality_constrained(bench_riccati.build_parser().parse_args(one_shot))[0]
    print(f"\n=== 2. transcription: HS and RK4 against TR, nt = {NT_ONE_SHOT} ===")
    tr = bench_lq34.transcription(bench_lq34.build_parser().parse_args(["--transcription", *one_shot]))[NT_ONE_SHOT]
    print("\n=== 3. the interior point method: one factorization per iteration against one per Newton step ===")
    ipm = bench_riccati.active_bounds([250], [101])
    nlp = bench_nlp.build_parser()
    print("\n=== 4. the NLP table: S2 and S3 from rest, reference plant ===")
    table = bench_nlp.run(nlp.parse_args(["--tc-time-limit", str(args.tc_time_limit)]))
    print("\n=== 5. the study's NLP cases: periodic steady state, from the S1 nested optimum's plant ===")
    study = bench_nlp.run(nlp.parse_args(["--nt", "101", "--initial", "periodic", "--start", "nested",
                                          "--no-trust-constr"]))
    scorecard(table, study, qp, tr, ipm)


def _row(rows: list[dict], solver: str) -> dict | None:
    """The row of ``rows`` whose solver name starts with ``solver`` (``None`` when that solver did not run)."""
    return next((r for r in rows if r["solver"].startswith(solver)), None)


def scorecard(table: dict, study: dict, qp: dict, tr: dict, ipm: dict) -> None:
    """One line per target of the speed issue: the target, what this run measured, and whether it holds."""
    lines = []

    def check(target: str, measured: str, holds: bool) -> None:
        lines.append(f"{target:70s} {measured:46s} {'holds' if holds else 'NOT MET'}")

    for label, rows_of in (("from rest", table), ("study case", study)):
        for name, limit in (("S2", 3.0), ("S3", 15.0)):
            if (name, 101) in rows_of:
                r = _row(rows_of[name, 101], "dtqp.nlp ipopt")
                check(f"{name} nt 101 ({label}), dtqp.nlp IPOPT <= {limit:g} s",
                      f"{r['time']:.2f} s, {r['iterations']} iterations, {r['status']}",
                      r["time"] <= limit and r["status"] == "optimal")
    for (name, nt), rows in sorted(table.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        anchor, ipopt = _row(rows, "CasADi"), _row(rows, "dtqp.nlp ipopt")
        rel = abs(ipopt["objective"] - anchor["objective"]) / abs(anchor["objective"])
        check(f"{name} nt {nt}: dtqp.nlp IPOPT <= 1.5x the CasADi anchor, same optimum",
              f"{ipopt['time'] / anchor['time']:.2f}x, objectives {rel:.1e} apart",
              ipopt["time"] <= 1.5 * anchor["time"] and rel <= 1e-6)
        tc = _row(rows, "dtqp.nlp trust-constr")
        if tc is not None:
            check(f"{name} nt {nt}: trust-constr optimal in <= 3x dtqp.nlp IPOPT",
                  f"{tc['time'] / ipopt['time']:.2f}x, {tc['status']}",
                  tc["time"] <= 3 * ipopt["time"] and tc["status"] == "optimal")
    one_shot = qp["solve_kkt"] / qp["solve"]
    check(f"one-shot dtqp.solve, nt {NT_ONE_SHOT}: >= 8x faster than solver='kkt'", f"{one_shot:.1f}x "
          f"(default {qp['solve'] * 1e3:.0f} ms, kkt {qp['solve_kkt'] * 1e3:.0f} ms)", one_shot >= 8)
    check(f"riccati cold (stage map from the cache) <= 2x warm, nt {NT_ONE_SHOT}",
          f"{qp['cached'] / qp['riccati']:.2f}x (built: {qp['cold'] / qp['riccati']:.2f}x)",
          qp["cached"] <= 2 * qp["riccati"])
    check(f"stretch: warm riccati <= 25 ms at nt {NT_ONE_SHOT}", f"{qp['riccati'] * 1e3:.1f} ms",
          qp["riccati"] <= 0.025)
    for method in ("HS", "RK4"):
        ratio = tr[method] / tr["TR"]
        check(f"{method} transcription <= 2x TR, nt {NT_ONE_SHOT}", f"{ratio:.2f}x", ratio <= 2)
    for label, ratio in ipm.items():
        check(f"IPM, {label}: one factorization per iteration is faster", f"per-iteration ratio {ratio:.2f}x",
              ratio > 1)
    print("\n=== scorecard (this run) ===")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
