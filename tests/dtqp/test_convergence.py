"""Measured convergence orders of the defect methods and quadratures (log–log slope of error vs h)."""
from __future__ import annotations

import numpy as np
import pytest

import dtqp
from tests.dtqp.test_known_answers import lqr_problem, riccati_cost

A = np.array([[0.0, 1.0], [-1.0, -0.2]])
B = np.array([[0.0], [1.0]])
Q, R, F = np.diag([2.0, 1.0]), np.array([[0.5]]), np.eye(2)
X0 = np.array([1.0, 0.0])
T = 4.0


@pytest.fixture(scope="module")
def exact():
    return riccati_cost(A, B, Q, R, F, X0, T)


def observed_order(exact, defects, quadrature, nts):
    prob = lqr_problem(A, B, Q, R, F, X0, T)
    h = np.array([T / (n - 1) for n in nts])
    err = np.array([abs(dtqp.solve(prob, nt=n, defects=defects, quadrature=quadrature).objective - exact)
                    for n in nts])
    return np.polyfit(np.log(h), np.log(err), 1)[0]


@pytest.mark.parametrize("defects, quadrature, order, nts", [
    ("EF", "CEF", 1, [81, 161, 321, 641]),
    ("TR", "CTR", 2, [41, 81, 161, 321]),
    ("HS", "CQHS", 4, [11, 21, 41, 81]),
    ("RK4", "CQHS", 4, [11, 21, 41, 81]),
])
def test_convergence_order(exact, defects, quadrature, order, nts):
    assert observed_order(exact, defects, quadrature, nts) == pytest.approx(order, abs=0.25)
