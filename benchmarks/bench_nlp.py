"""The rail NLP cases S2 (linear semi-active dampers) and S3 (MR dampers): dtqp.nlp with IPOPT and with
trust-constr against a hand-written CasADi anchor, in one run.

    python benchmarks/bench_nlp.py --tc-time-limit 900  # S2 and S3 at nt = 101 and 401 (T = 1 s)
    python benchmarks/bench_nlp.py --nt 101 --cases S2 --no-trust-constr
    python benchmarks/bench_nlp.py --nt 41 --horizon 0.4      # the study's --quick mesh, with trust-constr
    python benchmarks/bench_nlp.py --nt 101 --initial periodic --start nested   # the study's default case
    python benchmarks/bench_nlp.py --nt 101 --initial periodic --start nested --perturb 4   # path sensitivity

Each mode (its arguments) writes its own section of ``benchmarks/README.md``.

The anchor writes each NLP directly with CasADi (``nlpsol``, exact AD Hessians, IPOPT + MUMPS from the CasADi
wheel) on the same transcription as dtqp.nlp: TR defects ``x_{k+1} − x_k − h/2 (f_k + f_{k+1})``, the CTR
quadrature of ``rᵀ W r``, the same mesh, the same model matrices (``A(p) = A_0 + Σ p_i ∂A/∂p_i``, ``B``, ``R``,
``C(p)``, ``D``, ``W``, ``d(t)``, ``e(t)`` taken from :class:`railmodels.codesign.SimultaneousProblem`; the
Spencer/Bouc–Wen law with the same smoothed ``|·|`` for S3), the same variable scaling (states by their size
along the start, controls by their range, plant ``p = θ/θ_ref``; defect rows by the state scales), the same
start and the same IPOPT options (``tol``, ``compl_inf_tol`` as dtqp.nlp sets it, and
``railmodels.codesign.simultaneous.ipopt_options`` for S2, ``railmodels.codesign.mr.IPOPT_OPTIONS`` for S3). Both
start from the reference plant (``--start nested``: the S1 nested optimum's plant, the study's second start) with
the case's own initial guess (S2: the passive car's trajectory at ``c = c_ref``; S3: the feasible
constant-voltage TR trajectory). The car starts from rest, ``x(0) = 0``, or (``--initial periodic``, the study's
default) is in its periodic steady state ``x(0) = x(T)`` over one track period. Printed per case and mesh: wall
time (build + solve; the anchor's build includes its AD graph), iterations, objective, status, and the ratios
dtqp IPOPT / anchor and trust-constr / dtqp IPOPT; objectives are compared at 1e-6 relative.

``--perturb K`` measures how much one timing says: dtqp.nlp with IPOPT from the case's start and from ``K`` starts
whose states are multiplied by ``1 + 1e-13 ξ`` (``ξ`` standard normal, seeds ``1..K``), a change at the level of a
different BLAS's rounding. A robust path gives the same iterations every time; the spread (min, median, max)
is the range a user on another machine may see.

``--tc-time-limit S`` stops each trust-constr run after ``S`` seconds of wall time (status ``time_limit``; its
objective is then the last iterate's), so that the whole table, nt 401 included, ends in bounded time.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

import dtqp
from dtqp.nlp.solve import KKT_TOL
from railmodels.codesign import (
    DAMPER_RANGE,
    SECONDARY,
    STIFFNESS_BOUNDS,
    MRProblem,
    PlantProblem,
    SimultaneousProblem,
    StudyConfig,
)
from railmodels.codesign.mr import IPOPT_OPTIONS as MR_IPOPT_OPTIONS
from railmodels.codesign.simultaneous import ipopt_options
from railmodels.codesign.studies import nested_study
from railmodels.vehicle import THESIS_REFERENCE_SECONDARY
from report import Report, add_report_argument

THETA_REF = [THESIS_REFERENCE_SECONDARY[n] for n in SECONDARY]
N_DAMPERS = 4
#: relative size of the start perturbations of ``--perturb``
PERTURBATION = 1e-13


def s2_case(cfg: StudyConfig, theta: list[float]) -> tuple[SimultaneousProblem, tuple, dtqp.Scaling, dict,
                                                           dtqp.Solution]:
    """The S2 case from the plant ``theta`` [N/m], its start ``(X, U, P)``, scaling and IPOPT options (as
    ``SimultaneousProblem.solve``), and the passive car's QP solution the start comes from."""
    case = SimultaneousProblem(cfg, SECONDARY, theta, STIFFNESS_BOUNDS, "damper")
    lq, _ = PlantProblem(cfg, "passive", SECONDARY)(theta)
    guess = dtqp.solve(lq, nt=cfg.nt, defects="TR", quadrature="CTR")
    c_ref = case.lq.model.vehicle.suspension.c_sy
    U0 = np.full((guess.t.size, N_DAMPERS), c_ref)
    scaling = dtqp.Scaling(x=np.maximum(np.max(np.abs(guess.X), axis=0), 1e-6), u=np.maximum(np.max(U0, axis=0), 1.0),
                           p=1.0)
    return case, (guess.X, U0, np.ones(3)), scaling, ipopt_options(cfg), guess


def s3_case(cfg: StudyConfig, theta: list[float]) -> tuple[MRProblem, tuple, dtqp.Scaling, dict, None]:
    """The S3 case from the plant ``theta`` [N/m], its start, scaling and IPOPT options (as ``MRProblem.solve``)."""
    case = MRProblem(cfg, SECONDARY, theta)
    X, V, P, _ = case.initial_guess()
    x_scale = np.maximum(np.max(np.abs(X), axis=0), 1e-6)
    x_scale[case.nx + 2 * N_DAMPERS:] = case.v_max
    return case, (X, V, P), dtqp.Scaling(x=x_scale, u=np.full(N_DAMPERS, case.v_max), p=1.0), \
        dict(MR_IPOPT_OPTIONS), None


def run_dtqp(name: str, cfg: StudyConfig, theta: list[float], method: str, seed: int | None = None,
             time_limit: float | None = None) -> dict:
    """One dtqp.nlp solve; ``seed``: the start's states multiplied by ``1 + PERTURBATION ξ`` (``ξ`` standard normal
    from that seed); ``time_limit``: the solve's wall-clock limit [s]."""
    case, guess, _, _, qp = (s2_case if name == "S2" else s3_case)(cfg, theta)
    if seed is not None:
        factor = 1 + PERTURBATION * np.random.default_rng(seed).standard_normal(guess[0].shape)
        guess = (guess[0] * factor, *guess[1:])
        qp = None if qp is None else dataclasses.replace(qp, X=qp.X * factor)
    start = time.perf_counter()
    if name == "S2":
        sol = case.solve(qp, c_ref=float(guess[1][0, 0]), method=method, time_limit=time_limit)
    else:
        sol = case.solve(guess, method=method, time_limit=time_limit)
    return {"solver": f"dtqp.nlp {method}", "time": time.perf_counter() - start, "iterations": sol.iterations,
            "objective": float(sol.objective), "status": sol.status.value, "P": sol.P}


# -- the CasADi anchor -------------------------------------------------------------------------------------------
def run_casadi(name: str, cfg: StudyConfig, theta: list[float]) -> dict:
    import casadi as ca

    case, (X0, U0, P0), scaling, native, _ = (s2_case if name == "S2" else s3_case)(cfg, theta)
    start = time.perf_counter()
    t = np.linspace(0.0, cfg.horizon, cfg.nt)
    h = np.diff(t)
    w = np.zeros(t.size)                                    # CTR weights
    w[:-1] += h / 2
    w[1:] += h / 2
    d, e = case._track_terms(t)
    nt, n_p = t.size, 3
    nx = case.n_states if name == "S3" else case.B.shape[0]
    nu = N_DAMPERS
    lay = dtqp.Transcription(case.problem().lq, cfg.nt, "TR", "CTR").layout
    d_scale, _ = scaling.variable_scale(lay)
    xs, us, ps = d_scale[lay.x[0]], d_scale[lay.u[0]], d_scale[lay.p]

    x, u, p, dk, ek = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("p", n_p), ca.SX.sym("d", case.B.shape[0]), \
        ca.SX.sym("e", e.shape[1])
    A = ca.DM(case.A0) + sum(p[i] * ca.DM(case.dA[i]) for i in range(n_p))
    C = ca.DM(case.C0) + sum(p[i] * ca.DM(case.dC[i]) for i in range(n_p))
    B, D, W, R = ca.DM(case.B), ca.DM(case.D), ca.DM(case.W), ca.DM(case.R)
    if name == "S2":
        xi = x
        Fs = -u * ca.mtimes(R, x)
        rhs = ca.mtimes(A, x) + ca.mtimes(B, Fs) + dk
    else:
        pr, eps, m = case.params, case.eps, N_DAMPERS
        xi = x[:case.nx]
        y, z, uf = x[case.nx:case.nx + m], x[case.nx + m:case.nx + 2 * m], x[case.nx + 2 * m:]
        xp, xd = ca.mtimes(ca.DM(case.Pm), xi), ca.mtimes(R, xi)
        alpha, c0, c1 = pr.alpha_a + pr.alpha_b * uf, pr.c0a + pr.c0b * uf, pr.c1a + pr.c1b * uf
        yd = (alpha * z + c0 * xd + pr.k0 * (xp - y)) / (c0 + c1)
        r = xd - yd
        ar, az = ca.sqrt(r * r + eps ** 2), ca.sqrt(z * z + eps ** 2)
        zd = -pr.gamma * ar * z * az ** (pr.n - 1) - pr.beta * r * az ** pr.n + pr.A * r
        F = c1 * yd + pr.k1 * xp                            # x0 = 0 (the preload is in the static equilibrium)
        Fs = -F
        rhs = ca.vertcat(ca.mtimes(A, xi) - ca.mtimes(B, F) + dk, yd, zd, -pr.eta * (uf - u))
    res = ca.mtimes(C, xi) + ca.mtimes(D, Fs) + ek
    stage = ca.Function("stage", [x, u, p, dk, ek], [rhs, ca.mtimes(res.T, ca.mtimes(W, res))])
    Xt, Ut, Pt = ca.MX.sym("X", nx, nt), ca.MX.sym("U", nu, nt), ca.MX.sym("P", n_p)
    Xp = ca.DM(xs) * Xt                                     # physical = scale * scaled (no shifts here)
    Up, Pp = ca.DM(us) * Ut, ca.DM(ps) * Pt
    Fk, Lk = stage.map(nt)(Xp, Up, ca.repmat(Pp, 1, nt), ca.DM(d.T), ca.DM(e.T))
    defects = (Xp[:, 1:] - Xp[:, :-1] - (Fk[:, :-1] + Fk[:, 1:]) * ca.repmat(ca.DM(h / 2).T, nx, 1)) / ca.DM(xs)
    objective = ca.mtimes(Lk, ca.DM(w))
    zvar = ca.vertcat(ca.vec(Xt), ca.vec(Ut), Pt)
    lo_x, hi_x = np.full((nx, nt), -np.inf), np.full((nx, nt), np.inf)
    if cfg.initial == "periodic":                           # x(0) = x(T), scaled like the defects
        defects = ca.vertcat(ca.vec(defects), (Xp[:, 0] - Xp[:, -1]) / ca.DM(xs))
    else:                                                   # x(0) = 0
        lo_x[:, 0] = hi_x[:, 0] = 0.0
    u_lo, u_hi = (DAMPER_RANGE if name == "S2" else (0.0, case.v_max))
    lo = np.concatenate([lo_x.ravel("F"), np.full(nu * nt, u_lo) / np.tile(us, nt), case.p_bounds[0] / ps])
    hi = np.concatenate([hi_x.ravel("F"), np.full(nu * nt, u_hi) / np.tile(us, nt), case.p_bounds[1] / ps])
    z0 = np.concatenate([(X0 / xs).T.ravel("F"), (U0 / us).T.ravel("F"), P0 / ps])
    n_comp = int(np.isfinite(lo).sum() + np.isfinite(hi).sum())  # compl_inf_tol as dtqp.nlp sets it
    opts = {"ipopt": {"tol": 1e-8, "max_iter": 3000, "print_level": 0, "sb": "yes",
                      "compl_inf_tol": 0.1 * KKT_TOL / n_comp, **native}, "print_time": False}
    solver = ca.nlpsol("anchor", "ipopt", {"x": zvar, "f": objective, "g": ca.vec(defects)}, opts)
    out = solver(x0=z0, lbx=lo, ubx=hi, lbg=0.0, ubg=0.0)
    elapsed = time.perf_counter() - start
    stats = solver.stats()
    P = np.asarray(out["x"][-n_p:]).ravel() * ps
    return {"solver": "CasADi anchor (ipopt)", "time": elapsed, "iterations": int(stats["iter_count"]),
            "objective": float(out["f"]), "status": "optimal" if stats["success"] else stats["return_status"], "P": P}


def build_parser() -> argparse.ArgumentParser:
    """The command-line options (also used by ``bench_speed.py``)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nt", type=int, nargs="+", default=[101, 401])
    parser.add_argument("--horizon", type=float, default=1.0, help="T [s] of a run from rest")
    parser.add_argument("--initial", choices=["rest", "periodic"], default="rest",
                        help="from rest over --horizon, or the study's periodic steady state over one track period")
    parser.add_argument("--start", choices=["reference", "nested"], default="reference",
                        help="the start plant: the reference car's, or the nested co-design optimum's (S1 nested)")
    parser.add_argument("--cases", nargs="+", default=["S2", "S3"], choices=["S2", "S3"])
    parser.add_argument("--no-trust-constr", action="store_true", help="skip the trust-constr runs")
    parser.add_argument("--tc-time-limit", type=float, default=None, metavar="S",
                        help="stop each trust-constr run after S seconds (status time_limit)")
    parser.add_argument("--perturb", type=int, default=0, metavar="K",
                        help="instead of the comparison: dtqp.nlp IPOPT from the start and K starts perturbed by "
                             f"{PERTURBATION:g} relative")
    add_report_argument(parser)
    return parser


def main() -> None:
    args = build_parser().parse_args()
    # one section per mode: the default run and, e.g., the quick mesh with trust-constr
    mode = " ".join(a for a in sys.argv[1:] if a != "--no-report")
    title = (f"How far one timing of the NLP cases holds: dtqp.nlp IPOPT from the case's start and from starts "
             f"{PERTURBATION:g} apart (relative)." if args.perturb else "The NLP cases S2 and S3: dtqp.nlp (IPOPT, "
             "trust-constr) against a hand-written CasADi anchor on the same transcription.")
    with Report(f"bench_nlp {mode}".strip(), args, title):
        run(args)


def run(args: argparse.Namespace) -> dict[tuple[str, int], list[dict]]:
    """The comparison table of ``args``; returns the rows (anchor, dtqp IPOPT, trust-constr) per (case, nt)."""
    table: dict[tuple[str, int], list[dict]] = {}
    print(f"{'case':4s} {'nt':>4s} {'solver':26s} {'time [s]':>9s} {'iter':>5s} {'objective':>16s} {'status':18s} "
          f"{'ratio':>14s}")
    for nt in args.nt:
        cfg = (StudyConfig.steady_state(periods=1, nt=nt) if args.initial == "periodic"
               else StudyConfig(nt=nt, horizon=args.horizon))
        theta = THETA_REF
        if args.start == "nested":  # not timed: the study solves it before the NLP cases
            nested = nested_study(cfg, PlantProblem(cfg, "active", SECONDARY), THETA_REF)
            theta = [nested.plant[n] for n in SECONDARY]
            print(f"start plant (S1 nested, nt {nt}): " + ", ".join(f"{n} {v:.4g}" for n, v in nested.plant.items()))
        for name in args.cases:
            if args.perturb:
                sensitivity(name, cfg, theta, args.perturb)
                continue
            rows = [run_casadi(name, cfg, theta), run_dtqp(name, cfg, theta, "ipopt")]
            if not args.no_trust_constr:
                rows.append(run_dtqp(name, cfg, theta, "trust-constr", time_limit=args.tc_time_limit))
            table[name, nt] = rows
            anchor, ipopt = rows[0], rows[1]
            for r in rows:
                ratio = "" if r is anchor else (f"{r['time'] / anchor['time']:.2f}x anchor" if r is ipopt
                                                else f"{r['time'] / ipopt['time']:.2f}x ipopt")
                print(f"{name:4s} {nt:4d} {r['solver']:26s} {r['time']:9.2f} {r['iterations']!s:>5s} "
                      f"{r['objective']:16.10e} {r['status']:18s} {ratio:>14s}")
            for r in rows[1:]:
                rel = abs(r["objective"] - anchor["objective"]) / abs(anchor["objective"])
                verdict = "same optimum" if rel <= 1e-6 else "DIFFERENT"
                print(f"     {r['solver']} vs anchor: objective {rel:.1e} relative ({verdict}), plant "
                      f"{np.max(np.abs(r['P'] - anchor['P']) / np.abs(anchor['P'])):.1e} relative")
    return table


def sensitivity(name: str, cfg: StudyConfig, theta: list[float], k: int) -> None:
    """dtqp.nlp IPOPT on one case from its start and from ``k`` perturbed starts: a row each and the spread."""
    rows = []
    for seed in [None, *range(1, k + 1)]:
        r = run_dtqp(name, cfg, theta, "ipopt", seed)
        rows.append(r)
        print(f"{name:4s} {cfg.nt:4d} {'dtqp.nlp ipopt, ' + ('start' if seed is None else f'seed {seed}'):26s} "
              f"{r['time']:9.2f} {r['iterations']!s:>5s} {r['objective']:16.10e} {r['status']}", flush=True)
    its, times = np.array([r["iterations"] for r in rows]), np.array([r["time"] for r in rows])
    obj = np.array([r["objective"] for r in rows])
    optimal = sum(r["status"] == "optimal" for r in rows)
    print(f"     {name} over {len(rows)} starts ({PERTURBATION:g} apart): iterations {its.min()} / {np.median(its):.0f} / "
          f"{its.max()} (min / median / max), time {times.min():.2f} / {np.median(times):.2f} / {times.max():.2f} s, "
          f"{optimal} of {len(rows)} optimal, objectives within {np.ptp(obj) / np.min(np.abs(obj)):.1e} relative",
          flush=True)


if __name__ == "__main__":
    main()
