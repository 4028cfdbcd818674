"""A backend's claim that a QP is infeasible or unbounded is checked by linear programs (dtqp.claims) before
dtqp.solve returns it: confirmed claims say so, refuted ones become solver errors."""
from __future__ import annotations

import numpy as np

import dtqp
from dtqp.backends.base import BackendResult, Status
from dtqp.backends.clarabel_ import ClarabelBackend


def double_integrator(**changes) -> dtqp.LQProblem:
    fields = dict(t0=0, tf=1, A=[[0, 1], [0, 0]], B=[[0], [1]], lagrange=[("u", "u", [[1.0]])],
                  bounds=[("x0", [0, 0], [0, 0]), ("xf", [1, 0], [1, 0])])
    fields.update(changes)
    return dtqp.LQProblem(**fields)


def claiming(status: Status):
    """A ClarabelBackend.solve that claims ``status`` without solving."""
    def solve(self, qp, options, warm_start=None):
        return BackendResult(status=status, z=None, message=f"pretends {status.value}")
    return solve


def test_a_true_infeasibility_claim_is_confirmed():
    # reaching x = 1 at rest in 1 s needs |u| up to 4 (bang-bang); |u| <= 2 cannot
    sol = dtqp.solve(double_integrator(bounds=[("x0", [0, 0], [0, 0]), ("xf", [1, 0], [1, 0]), ("u", [-2], [2])]),
                     nt=41, solver="clarabel")
    assert sol.status is Status.INFEASIBLE, sol.message
    assert "confirmed: HiGHS proves the constraints infeasible" in sol.message


def test_a_false_infeasibility_claim_is_refuted(monkeypatch):
    problem = double_integrator(bounds=[("x0", [0, 0], [0, 0]), ("xf", [1, 0], [1, 0]), ("u", [-10], [10])])
    monkeypatch.setattr(ClarabelBackend, "solve", claiming(Status.INFEASIBLE))
    sol = dtqp.solve(problem, nt=41, solver="clarabel")
    assert sol.status is Status.SOLVER_ERROR and np.isnan(sol.objective)
    assert "clarabel reported infeasible, but HiGHS found a point satisfying every constraint" in sol.message
    assert "the claim is wrong" in sol.message and not sol.certificate.certified


def test_a_true_unboundedness_claim_is_confirmed():
    # min ∫ x dt with x' = u, x(0) = 0 and u free: x can go to -inf
    problem = dtqp.LQProblem(0, 1, A=[[0]], B=[[1]], lagrange=[("1", "x", [[1.0]])], bounds=[("x0", [0], [0])])
    sol = dtqp.solve(problem, nt=21, solver="clarabel")
    assert sol.status is Status.UNBOUNDED, sol.message
    assert "confirmed: a recession direction of zero curvature" in sol.message


def test_a_false_unboundedness_claim_is_refuted(monkeypatch):
    monkeypatch.setattr(ClarabelBackend, "solve", claiming(Status.UNBOUNDED))
    sol = dtqp.solve(double_integrator(), nt=41, solver="clarabel")
    assert sol.status is Status.SOLVER_ERROR, sol.message
    assert "clarabel reported unbounded, but no recession direction of zero curvature descends" in sol.message

