"""Benchmark: the ``riccati`` backend against the sparse KKT paths on the 34-state, 4-input LQ problem.

The problem is ``problems.lq34_problem`` (dense state weight, TR defects, CTR quadrature, fixed x0), in its
equality-constrained variant (the ``kkt`` backend takes no bounds). For each nt, in one run and side by side:

* ``riccati`` backend: cold (first solve on a transcription: builds the stage scatter map) and warm (same
  sparsity pattern again, as in a co-design loop) — stage extraction, Riccati recursion, multipliers and its
  residual check;
* the floor of the backward recursion: its dense stage products ``F_kᵀ P F_k`` alone, one BLAS product pair
  per stage (time, Gflop and the rate this machine's BLAS reaches at these sizes);
* ``kkt`` backend (qdldl LDLᵀ of the quasi-definite KKT matrix, iterative refinement, multipliers), warm;
* the bare sparse KKT solve of the same QP (one qdldl factorization and solve, nothing else);
* cvxpy + Clarabel written by hand, end to end (``problems.cvxpy_by_hand``);
* ``dtqp.solve`` end to end on a fresh problem (a new transcription every call) with the default (``riccati``)
  and with ``solver="kkt"``, with the breakdown (transcribe, convexity, setup, solve — for riccati its stage
  map, extraction and recursion — certify) and the ratio; the first default solve of the process on the
  structure (stage map built) separately from later ones (stage map found by structure);
* peak traced memory (``tracemalloc``) of one warm and one cold riccati solve, and per mesh point (linear growth
  shows as a constant per-point figure; qdldl's C allocations are invisible to tracemalloc, so no kkt column).

``--active-bounds`` runs only the problems with active bounds (the 34-state problem with ``|u| ≤ 1, 0.3`` at
``--nt``, rail S4 with 20 and 200 N force bounds at ``--s4-nt``): ``dtqp.solve`` end to end with the default —
the interior point method on Riccati steps — against PIQP and Clarabel, its iterations and time per
iteration, and the interior point method alone with one factorization per iteration (the predictor's, reused
for the corrector, as the backend runs it) against one per Newton step (factoring again for the corrector).

``--s4`` adds the 17-DOF rail car S4 problem (``problems.rail_s4_problem``: 34 states, 4 actuators, physical
units, TR/CTR) at ``--s4-nt`` points: riccati (warm, on the unscaled QP) against the ``kkt`` backend and the bare
KKT solve on the equilibrated QP that ``dtqp.solve`` hands them (unscaled, they lose all accuracy), and
``dtqp.solve`` end to end with riccati, kkt and cvxpy (+Clarabel); objectives against Clarabel at tol 1e-10.

Agreement: relative objective difference and max |Δz| of riccati against kkt. Ratios are against the warm
riccati time of the same nt; the results go to ``benchmarks/README.md`` (one section per mode). Run
``python benchmarks/bench_riccati.py`` (``--nt 250 1000``, ``--skip cvxpy``, ``--repeat 5``).
"""
from __future__ import annotations

import argparse
import tracemalloc

import numpy as np

import dtqp
from dtqp.backends import SolverOptions, get_backend
from dtqp.backends.riccati.stages import StageMap, clear_stage_maps
from dtqp.kernels import COMPILE_AFTER, compiled_available
from dtqp.scaling import scale_qp
from problems import NU, NX, bare_kkt, cvxpy_by_hand, lq34_problem, rail_s4_problem
from report import Report, add_report_argument, best_of


def peak_mb(fn) -> tuple[float, object]:
    tracemalloc.start()
    out = fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 2**20, out


def build_parser() -> argparse.ArgumentParser:
    """The command-line options (also used by ``bench_speed.py``)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nt", type=int, nargs="+", default=[250, 1000, 4000, 16000])
    parser.add_argument("--skip", nargs="*", default=[], help="columns to leave out: cvxpy, bare, kkt, solve")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--s4", action="store_true", help="also the 17-DOF rail S4 problem")
    parser.add_argument("--s4-nt", type=int, nargs="+", default=[301, 1000])
    parser.add_argument("--active-bounds", action="store_true",
                        help="only the problems with active bounds: the interior point method on Riccati steps "
                             "against PIQP and Clarabel (34-state |u| <= 1, 0.3; rail S4 at 20 and 200 N)")
    add_report_argument(parser)
    return parser


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    if args.active_bounds:
        with Report("bench_riccati --active-bounds", args, "`dtqp.solve` end to end with active bounds: the "
                    "riccati interior point method against PIQP and Clarabel on the same transcription."):
            active_bounds(args.nt, args.s4_nt)
        return
    name = "bench_riccati --s4" if args.s4 else "bench_riccati"
    with Report(name, args, "The riccati backend against the sparse KKT paths and cvxpy on the 34-state "
                "problem (TR, equality-constrained)" + (" and on rail S4." if args.s4 else ".")):
        equality_constrained(args)  # first: its one-shot solves include the first dtqp.solve of the process
        if args.s4:
            rail_s4(args.s4_nt, args.repeat)


def equality_constrained(args: argparse.Namespace) -> list[dict]:
    """The equality-constrained 34-state problem at every ``args.nt``: the riccati backend warm, cold and with its
    stage map from the cache, the KKT paths, cvxpy by hand and the one-shot solves; returns a row of times [s]
    per nt."""
    problem, data = lq34_problem(False)
    bounded, _ = lq34_problem(True)
    opts = SolverOptions()
    rows = []
    for nt in args.nt:
        print(f"\n=== nt = {nt}: {NX} states, {NU} inputs, z has {nt * (NX + NU)} entries ===", flush=True)
        t_tr, tr = best_of(lambda: dtqp.transcribe(problem, nt=nt), 1)
        qp = tr.qp
        ric = get_backend("riccati")
        t_cold, r = best_of(lambda: ric.solve(qp, opts), 1)  # builds the scatter map
        t_warm, r = best_of(lambda: ric.solve(qp, opts), args.repeat)
        # a fresh transcription and backend: the stage map comes from the cache of recent maps, the buffers are new
        others = [dtqp.transcribe(problem, nt=nt).qp for _ in range(args.repeat)]
        t_cached = min(best_of(lambda: get_backend("riccati").solve(other, opts), 1)[0] for other in others)
        parts = r.info["riccati"]
        mem_warm, _ = peak_mb(lambda: ric.solve(qp, opts))
        mem_cold, _ = peak_mb(lambda: get_backend("riccati").solve(qp, opts))
        row = {"nt": nt, "riccati": t_warm, "cold": t_cold, "cached": t_cached, "mem": mem_warm, "mem_cold": mem_cold}
        print(f"transcription {t_tr * 1e3:.0f} ms; riccati warm {t_warm * 1e3:.1f} ms (extract "
              f"{parts['extract'] * 1e3:.1f}, recursion + multipliers + check {parts['sweep'] * 1e3:.1f}), cold "
              f"{t_cold * 1e3:.1f} ms (its stage map built), cold with the map from the cache {t_cached * 1e3:.1f} "
              f"ms; {r.status.value}, residual {parts['relative_residual']:.1e}", flush=True)
        t_floor, gflop = stage_product_floor(StageMap(qp.structure, qp).dims, args.repeat)
        print(f"floor: the dense stage products F_k' P F_k alone (one BLAS matrix product pair per stage, the "
              f"recursion's shapes): {t_floor * 1e3:.1f} ms for {gflop:.3f} Gflop ({gflop / t_floor:.1f} Gflop/s)",
              flush=True)
        if "kkt" not in args.skip:
            kkt = get_backend("kkt")
            kkt.solve(qp, opts)
            row["kkt"], rk = best_of(lambda: kkt.solve(qp, opts), max(1, args.repeat // 2))
            obj, obj_k = qp.objective(r.z), qp.objective(rk.z)
            row["agree"] = (abs(obj - obj_k) / abs(obj_k), float(np.abs(r.z - rk.z).max()),
                            float(np.abs(r.y_eq - rk.y_eq).max() / np.abs(rk.y_eq).max()))
            print(f"kkt backend {row['kkt'] * 1e3:.1f} ms; riccati vs kkt: objective rel diff {row['agree'][0]:.1e}, "
                  f"max |dz| {row['agree'][1]:.1e}, max |dy|/max|y| {row['agree'][2]:.1e}", flush=True)
        if "bare" not in args.skip:
            row["bare"], _ = best_of(lambda: bare_kkt(qp), max(1, args.repeat // 2))
            print(f"bare sparse KKT {row['bare'] * 1e3:.1f} ms", flush=True)
        if "cvxpy" not in args.skip:
            row["cvxpy"], val = best_of(lambda: cvxpy_by_hand(data, nt), 1)
            print(f"cvxpy+Clarabel by hand {row['cvxpy'] * 1e3:.0f} ms (objective rel diff "
                  f"{abs(val - qp.objective(r.z)) / abs(val):.1e})", flush=True)
        if "solve" not in args.skip:
            one_shot(problem, nt, row, args.repeat, first_in_process=not rows)
            tb, sol_b = best_of(lambda: dtqp.solve(bounded, nt=nt), 1)
            print(f"  bounded variant (|u| <= 5), default: {tb * 1e3:.0f} ms, certified {sol_b.certificate.certified}: "
                  f"{sol_b.message[:150]}", flush=True)
        rows.append(row)
    print("\n=== summary: times in ms, ratios against warm riccati of the same nt ===")
    head = (f"{'nt':>6} {'riccati':>8} {'cold':>7} {'cached':>7} {'kkt':>8} {'bare KKT':>9} {'cvxpy':>8} | "
            f"{'cold/r':>6} {'cache/r':>7} {'kkt/r':>6} {'bare/r':>7} {'cvxpy/r':>8} | {'peak MB':>8} {'KB/pt':>6} "
            f"{'cold MB':>8}")
    print(head)
    for row in rows:
        r = row["riccati"]
        cell = (lambda key: f"{row[key] * 1e3:8.1f}" if key in row else f"{'-':>8}")
        ratio = (lambda key: f"{row[key] / r:6.1f}x" if key in row else f"{'-':>7}")
        print(f"{row['nt']:>6} {r * 1e3:8.1f} {row['cold'] * 1e3:7.0f} {row['cached'] * 1e3:7.0f} {cell('kkt')} "
              f"{cell('bare'):>9} {cell('cvxpy')} | {ratio('cold')} {ratio('cached'):>7} {ratio('kkt')} "
              f"{ratio('bare'):>7} {ratio('cvxpy'):>8} | {row['mem']:8.1f} "
              f"{row['mem'] * 1024 / row['nt']:6.1f} {row['mem_cold']:8.1f}")
    if len(rows) > 1:
        a, b = rows[0], rows[-1]
        print(f"growth {a['nt']} -> {b['nt']} (x{b['nt'] / a['nt']:.0f} points): riccati time x{b['riccati'] / a['riccati']:.1f}, "
              f"peak memory x{b['mem'] / a['mem']:.1f}")
    return rows


def stage_product_floor(d, repeat: int) -> tuple[float, float]:
    """Best time [s] and Gflop of the products ``M_k = F_kᵀ (P F_k)`` alone for the stage dimensions ``d``
    (``F_k (n_s, n_w)``, ``P (n_s, n_s)``; what every backward recursion step computes, whatever its other work).
    The Riccati sweep cannot run faster than this with one BLAS product pair per stage."""
    rng = np.random.default_rng(0)
    F = rng.standard_normal((d.N, d.ns, d.nw))
    P = rng.standard_normal((d.ns, d.ns))
    P = P @ P.T

    def sweep():
        for k in range(d.N):
            F[k].T @ (P @ F[k])

    t, _ = best_of(sweep, repeat)
    return t, 2 * d.N * (d.ns * d.ns * d.nw + d.nw * d.ns * d.nw) / 1e9


def one_shot(problem: dtqp.LQProblem, nt: int, row: dict, repeat: int, first_in_process: bool) -> None:
    """``dtqp.solve`` on a fresh problem (a new transcription every call) with the default and with
    ``solver="kkt"``, best of ``repeat``, and the breakdown of each; separately the first default solve of the
    process and the first of this structure (its stage map built, not found in the cache of recent maps)."""
    def fresh(**kw):
        return dtqp.solve(problem.replace(), nt=nt, **kw)

    runs = []
    if first_in_process:
        clear_stage_maps()
        t, s = best_of(fresh, 1)
        runs.append(("default, first of the process", t, s))
        print(f"compiled kernels (dtqp.kernels) {'available' if compiled_available() else 'absent'}: "
              f"they take over once the NumPy twins have spent {COMPILE_AFTER:g} s on large matrices", flush=True)
    clear_stage_maps()
    t_first, first = best_of(fresh, 1)
    row["solve"], sol = best_of(fresh, repeat)
    row["solve_kkt"], sol_k = best_of(lambda: fresh(solver="kkt"), max(1, repeat // 2))
    runs += [("default, first of its structure", t_first, first), ("default", row["solve"], sol),
             ("solver='kkt'", row["solve_kkt"], sol_k)]
    for label, t, s in runs:
        ric = s.info.get("riccati", {}) if isinstance(s.info, dict) else {}
        inner = (f" (stage map {ric['stage_map'] * 1e3:.1f}, extract {ric['extract'] * 1e3:.1f}, recursion + "
                 f"multipliers + check {ric['sweep'] * 1e3:.1f})" if "stage_map" in ric else "")
        parts = ", ".join(f"{k} {v * 1e3:.1f}" + (inner if k == "solve" else "") for k, v in s.timings.items()
                          if k != "total")
        print(f"dtqp.solve end to end, {label}: {t * 1e3:.0f} ms [{parts}], objective {s.objective:.12g}, "
              f"certified {s.certificate.certified}", flush=True)
    print(f"  one-shot ratio kkt / default {row['solve_kkt'] / row['solve']:.1f}x (first of its structure "
          f"{row['solve_kkt'] / t_first:.1f}x); objectives differ by "
          f"{abs(sol.objective - sol_k.objective) / abs(sol_k.objective):.1e}", flush=True)


def rail_s4(nts: list[int], repeat: int) -> None:
    problem = rail_s4_problem()
    opts = SolverOptions()
    for nt in nts:
        print(f"\n=== rail S4 (17-DOF car, {problem.n_states} states, {problem.n_controls} actuators), nt = {nt} ===")
        tr = dtqp.transcribe(problem, nt=nt, defects="TR", quadrature="CTR")
        scaled = scale_qp(tr.qp, np.ones(tr.qp.n), np.zeros(tr.qp.n)).qp
        ric, kkt = get_backend("riccati"), get_backend("kkt")
        ric.solve(tr.qp, opts)
        kkt.solve(scaled, opts)
        t_r, r = best_of(lambda: ric.solve(tr.qp, opts), repeat)
        t_k, rk = best_of(lambda: kkt.solve(scaled, opts), max(1, repeat // 2))
        t_b, _ = best_of(lambda: bare_kkt(scaled), max(1, repeat // 2))
        ref = dtqp.solve(tr, solver="clarabel", options={"tol": 1e-10}).objective
        line = []
        for name in ("riccati", "kkt", "cvxpy"):
            t, sol = best_of(lambda: dtqp.solve(problem, nt=nt, defects="TR", quadrature="CTR", solver=name), 1)
            certified = sol.certificate.certified if sol.certificate else False
            line.append(f"{name} {t * 1e3:.0f} ms ({sol.status.value}, rel. err. {abs(sol.objective - ref) / abs(ref):.1e}, "
                        f"certified {certified})")
        print(f"backend: riccati {t_r * 1e3:.1f} ms, kkt {t_k * 1e3:.1f} ms (x{t_k / t_r:.1f}), bare KKT "
              f"{t_b * 1e3:.1f} ms (x{t_b / t_r:.1f}); riccati objective rel. err. {abs(tr.qp.objective(r.z) - ref) / abs(ref):.1e}")
        print("dtqp.solve end to end: " + "; ".join(line), flush=True)


def active_bounds(nts: list[int], s4_nts: list[int]) -> dict[str, float]:
    """``dtqp.solve`` end to end with active bounds: the default (riccati: interior point method with Riccati
    Newton steps) against PIQP and Clarabel on the same transcription; objectives against the default's.
    Returns, per case, the IPM's time per iteration with one factorization per Newton step over that with one
    per iteration (:func:`ipm_factorizations`)."""
    problem, _ = lq34_problem(False)
    cases = [(f"34-state, |u| <= {umax:g}, nt = {nt}",
              problem.replace(bounds=[*problem.bounds, ("u", [-umax] * NU, [umax] * NU)]), nt)
             for umax in (1.0, 0.3) for nt in nts]
    cases += [(f"rail S4, |u| <= {fb:g} N, nt = {nt}", rail_s4_problem(fb), nt)
              for fb in (20.0, 200.0) for nt in s4_nts]
    print("\n=== active bounds: dtqp.solve end to end (ms), objective rel. diff. against the default ===")
    ratios = {}
    for label, prob, nt in cases:
        tr = dtqp.transcribe(prob, nt=nt)
        cells = []
        base = None
        for solver in (None, "piqp", "clarabel"):
            t, sol = best_of(lambda: dtqp.solve(tr, solver=solver), 1)
            if base is None:
                base = sol
                ipm = sol.info.get("riccati", {}).get("ipm", {}) if isinstance(sol.info, dict) else {}
                it = ipm.get("iterations", 0)
                cells.append(f"default {t * 1e3:.0f} ms ({sol.status.value}, {it or '-'} IPM it."
                             + (f", {ipm['time'] * 1e3 / it:.1f} ms/it." if it else "")
                             + f", certified {sol.certificate.certified if sol.certificate else False})")
                continue
            diff = abs(sol.objective - base.objective) / abs(base.objective) if sol.status.is_optimal else float("nan")
            cells.append(f"{solver} {t * 1e3:.0f} ms ({sol.status.value}, {diff:.1e})")
        print(f"{label:34s} " + "; ".join(cells), flush=True)
        ratios[label] = ipm_factorizations(tr)
    return ratios


def ipm_factorizations(tr: dtqp.Transcription) -> float:
    """The interior point method on the equilibrated QP of ``tr`` (as the default runs it), with one
    factorization per iteration (the predictor's, reused by the corrector) against one per Newton step (a
    factorization for the predictor and another for the corrector): iterations, ms per iteration, and the ratio
    of the times per iteration (returned)."""
    from dataclasses import replace

    from dtqp.backends.riccati.backend import single_thread_blas
    from dtqp.backends.riccati.ipm import interior_point
    from dtqp.backends.riccati.recursion import StageFactorization, riccati_sweep
    from dtqp.scaling import scale_qp

    qp = scale_qp(tr.qp, np.ones(tr.qp.n), np.zeros(tr.qp.n)).qp
    smap = StageMap(qp.structure, qp)
    z0, y0, _ = riccati_sweep(smap.extract(qp), smap, qp)

    def once(sigma):
        fact = StageFactorization(smap.extract(qp, diagonal=sigma), smap, keep=True)
        return lambda g, r_p: fact.solve(qp, g, -r_p, sigma)

    def twice(sigma):
        def step(g, r_p):
            rhs = replace(qp, f=g, beq=-r_p)
            return riccati_sweep(smap.extract(rhs, diagonal=sigma), smap, rhs, check=False, diagonal=sigma)[:2]
        return step

    cells, per_it = [], {}
    with single_thread_blas():
        for name, newton in (("one factorization per iteration", once), ("one per Newton step", twice)):
            t, res = best_of(lambda: interior_point(qp, newton, z0, y0, tol=1e-8), 1)
            per_it[name] = t / max(res.iterations, 1)
            cells.append(f"{name}: {res.iterations} it., {t * 1e3:.0f} ms, {per_it[name] * 1e3:.1f} ms/it., "
                         f"objective {qp.objective(res.z):.12g}")
    ratio = per_it["one per Newton step"] / per_it["one factorization per iteration"]
    print(f"{'':34s} IPM alone: " + "; ".join(cells) + f"; time per iteration ratio {ratio:.2f}x", flush=True)
    return ratio


if __name__ == "__main__":
    main()
