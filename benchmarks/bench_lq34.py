"""Benchmark: a 34-state, 4-input LQ problem (dense state weight, TR defects, fixed x0, loose input bounds).

Times, in one run and side by side, for nt = 250, 1000, 4000:

* transcription alone (vectorized assembly into the sparse QP);
* ``dtqp.solve`` end to end with every installed backend (bounded problem);
* the same problem written by hand in cvxpy (+ Clarabel) and in CasADi + IPOPT, where installed;
* on the equality-constrained variant (no input bounds): the default ``dtqp.solve`` path against the bare
  sparse KKT solve of the same QP (one qdldl / SuperLU factorization, no scaling or certificate).

Ratios are printed against the fastest dtqp backend of the same nt. Run ``python benchmarks/bench_lq34.py``
(``--nt 250 1000`` to choose sizes, ``--skip osqp highs`` to leave slow backends out).
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.sparse as sp

import dtqp

NX, NU, T = 34, 4, 10.0


def make_problem(bounded: bool = True, seed: int = 0) -> tuple[dtqp.LQProblem, dict]:
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(NX, NX)) / np.sqrt(NX)
    A = M - 1.1 * np.eye(NX) * np.max(np.real(np.linalg.eigvals(M)))
    B = rng.normal(size=(NX, NU))
    L = rng.normal(size=(NX, NX))
    Q = L @ L.T / NX + 0.1 * np.eye(NX)
    R = np.diag(rng.uniform(0.5, 2.0, NU))
    x0 = rng.normal(size=NX)
    bounds = [("x0", x0, x0)]
    if bounded:
        bounds.append(("u", [-5.0] * NU, [5.0] * NU))
    data = dict(A=A, B=B, Q=Q, R=R, x0=x0, umax=5.0 if bounded else None)
    return dtqp.LQProblem(0, T, A=A, B=B, lagrange=[("x", "x", Q), ("u", "u", R)], bounds=bounds), data


def best_of(fn, repeat: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def cvxpy_by_hand(data: dict, nt: int) -> float:
    import cvxpy as cp
    h = T / (nt - 1)
    X = cp.Variable((nt, NX))
    U = cp.Variable((nt, NU))
    w = np.full(nt, h)
    w[[0, -1]] = h / 2
    Lq = np.linalg.cholesky(data["Q"])
    cost = cp.sum(cp.multiply(w[:, None], cp.square(X @ Lq))) + cp.sum(
        cp.multiply(w[:, None], cp.square(U @ np.sqrt(data["R"]))))
    cons = [X[0] == data["x0"],
            X[1:] == X[:-1] + h / 2 * ((X[:-1] + X[1:]) @ data["A"].T + (U[:-1] + U[1:]) @ data["B"].T)]
    if data["umax"] is not None:
        cons += [U <= data["umax"], U >= -data["umax"]]
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver=cp.CLARABEL)
    return float(prob.value)


def casadi_by_hand(data: dict, nt: int) -> float:
    import casadi as ca
    h = T / (nt - 1)
    opti = ca.Opti()
    X = opti.variable(NX, nt)
    U = opti.variable(NU, nt)
    A, B, Q, R = (ca.DM(data[k]) for k in "ABQR")
    w = np.full(nt, h)
    w[[0, -1]] = h / 2
    cost = 0
    for k in range(nt):
        cost += w[k] * (ca.mtimes([X[:, k].T, Q, X[:, k]]) + ca.mtimes([U[:, k].T, R, U[:, k]]))
    opti.minimize(cost)
    opti.subject_to(X[:, 0] == data["x0"])
    F = ca.mtimes(A, X) + ca.mtimes(B, U)
    opti.subject_to(X[:, 1:] == X[:, :-1] + h / 2 * (F[:, 1:] + F[:, :-1]))
    if data["umax"] is not None:
        opti.subject_to(opti.bounded(-data["umax"], ca.vec(U), data["umax"]))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
    sol = opti.solve()
    return float(sol.value(cost))


def bare_kkt(qp) -> float:
    """One factorization of [H Aᵀ; A −δI] and a solve, nothing else (qdldl when installed, else SuperLU)."""
    K = sp.bmat([[qp.H, qp.Aeq.T], [qp.Aeq, -1e-12 * sp.eye(qp.Aeq.shape[0])]], format="csc")
    rhs = np.concatenate([-qp.f, qp.beq])
    try:
        import qdldl
        sol = qdldl.Solver(K).solve(rhs)
    except ImportError:
        import scipy.sparse.linalg as spla
        sol = spla.splu(K).solve(rhs)
    return qp.objective(sol[:qp.n])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nt", type=int, nargs="+", default=[250, 1000, 4000])
    parser.add_argument("--skip", nargs="*", default=["highs", "scs"], help="backends to leave out")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    backends = [b for b in dtqp.available_backends() if b not in args.skip and b != "kkt"]
    problem, data = make_problem(True)
    eq_problem, eq_data = make_problem(False)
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
