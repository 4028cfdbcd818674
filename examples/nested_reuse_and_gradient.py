"""Re-solving one transcription with new plant values, and the envelope-theorem gradient.

A mass–spring–damper (stiffness k [N/m]) is driven to rest by a bounded force; the optimal cost V(k) is
evaluated on a grid of k by updating one transcription (same sparsity pattern, warm-started OSQP), and
dV/dk from the multipliers is compared with a central difference. Run ``python examples/nested_reuse_and_gradient.py``.
"""
from __future__ import annotations

import numpy as np

import dtqp

M, C = 1.0, 0.4  # mass [kg], damping [N s/m]


def problem(k: float) -> dtqp.LQProblem:
    return dtqp.LQProblem(
        t0=0.0, tf=4.0, A=[[0, 1], [-k / M, -C / M]], B=[[0], [1 / M]],
        lagrange=[("x", "x", np.diag([10.0, 1.0])), ("u", "u", [[0.1]])],
        bounds=[("x0", [0.1, 0.0], [0.1, 0.0]), ("u", [-0.5], [0.5])])


def main() -> None:
    tr = dtqp.transcribe(problem(1.0), nt=400)
    previous = None
    for k in np.linspace(1.0, 4.0, 7):
        tr.update(problem(k))
        sol = dtqp.solve(tr, warm_start=previous)
        dk = dtqp.ProblemDerivative(A=[[0, 0], [-1 / M, 0]])
        grad = dtqp.objective_gradient(tr, sol, [dk])[0]
        eps = 1e-5 * k
        fd = (dtqp.solve(problem(k + eps), nt=400).objective - dtqp.solve(problem(k - eps), nt=400).objective) / (2 * eps)
        print(f"k = {k:4.2f} N/m  V = {sol.objective:.8f}  dV/dk = {grad:+.8f} (central difference {fd:+.8f})  "
              f"certified: {sol.certificate.certified}")
        previous = sol


if __name__ == "__main__":
    main()
