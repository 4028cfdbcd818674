"""Issue 15: the certificate never certifies a wrong answer.

Each test is one reproducer of the issue: a point is certified only when the backend reports ``optimal`` and
its residuals pass on the equilibrated QP *and* constraint by constraint in the user's units; convex-on-the-
subspace problems (the DT QP Project's DTQP1) are solved by default; every Solution carries a Certificate.
"""
from __future__ import annotations

import numpy as np
import pytest

import dtqp
from dtqp.backends import available_backends
from dtqp.backends.base import Status
from dtqp.certificate import Certificate, user_residual
from dtqp.errors import ValidationError

INSTALLED = set(available_backends())
G_T = "sin(2*pi*t) + 0.5"


def badly_scaled(a: float = 1e-6, b: float = 1e6) -> dtqp.LQProblem:
    """Bryson–Denham in units where the state bound (a/9) is 1e-13 of the boundary values (b)."""
    return dtqp.LQProblem(0, 1, A=[[0, a / b], [0, 0]], B=[[0], [b]], lagrange=[("u", "u", [[0.5]])],
                          bounds=[("x0", [0, b], [0, b]), ("xf", [0, -b], [0, -b]), ("x", [None, None], [a / 9, None])])


def dtqp1() -> dtqp.LQProblem:
    """DTQP1 of the DT QP Project: the Hessian is indefinite in (u, x) (the cross term u1·(x1 + x2)) and convex
    only on the feasible subspace; one parameter, path inequalities, a boundary equality."""
    return dtqp.LQProblem(
        0, 1, A=[[-1, 2, 0, 0], [3, -4, 0, 0], [1, 2, -1, 0], [1, 0, 0, 0]], B=[[1, 0], [-1, 0], [0, 1 / 20], [0, 0]],
        G=[[0], [0], [0], [0]],
        lagrange=[("u", "u", [[0.1, 0], [0, 0.1]]), ("u", "x", [[1, 1, 0, 0], [0, 0, 0, 0]]),
                  ("x", "x", np.diag([0, 5, 0, 0]).tolist()), ("1", "x", [[0, f"-10*({G_T})", 0, 0]]),
                  ("1", "1", [[f"5*({G_T})**2"]])],
        mayer=[("1", "p", [[1]])],
        equality=[{"terms": [{"var": "x0", "coef": [0, 1, 0, 0]}, {"var": "xf", "coef": [0, -1, 0, 0]}], "b": 0}],
        inequality=[{"terms": [{"var": "x", "coef": [-1, 0, 0, 0]}, {"var": "u", "coef": [0, 1 / 12]}], "b": 0},
                    {"terms": [{"var": "x", "coef": [0, 0, 1, 0]}, {"var": "p", "coef": [-1]}], "b": 0}],
        bounds=[("x0", [2, None, 0.5, 0], [2, None, 0.5, 0]), ("xf", [None, None, None, 0], [None, None, None, 0]),
                ("u", [None, -10], [None, 10]), ("x", [None, None, None, None], [None, G_T, None, None])],
        name="DTQP1")


#: DTQP1 discrete optima (PIQP, clarabel with the augmented Lagrangian term and cvxpy agree to 1e-9)
DTQP1_REFERENCE = {("TR", 100): 6.391334231, ("TR", 1000): 6.368604095, ("HS", 1000): 6.368371507}


def test_badly_scaled_units_are_certified_only_when_feasible():
    """Was: optimal, certified, objective 2.0 with the state bound violated 2.25x (true optimum 4.0035)."""
    sol = dtqp.solve(badly_scaled(), nt=101)
    bound = 1e-6 / 9
    violation = (sol.X[:, 0].max() - bound) / bound
    if sol.certificate.certified:
        assert violation <= 1e-6
        assert sol.objective == pytest.approx(4.0035267, rel=1e-6)
    assert sol.certificate.user_primal_residual >= 0
    # the unit-free measure itself: the old point (the unconstrained transfer, x1 = a t (1 - t)) fails it
    tr = dtqp.Transcription(badly_scaled(), 101)
    U, X = np.full((101, 1), -2e6), np.column_stack([1e-6 * tr.t * (1 - tr.t), 1e6 * (1 - 2 * tr.t)])
    z = np.zeros(tr.qp.n)
    z[tr.layout.u], z[tr.layout.x] = U, X
    assert user_residual(tr.qp, z) > 0.5  # 56 % of the state magnitude (the bound is violated 2.25x)


@pytest.mark.skipif("kkt" not in INSTALLED, reason="kkt not installed")
def test_inaccurate_and_iteration_limited_points_are_never_certified():
    """Was: the kkt backend's optimal_inaccurate point of the rail S1 QP and an OSQP max_iterations point
    certified. Reproduced on the rail S4 QP (quick study mesh, reference plant)."""
    from railmodels.codesign import SECONDARY, PlantProblem, StudyConfig
    from railmodels.codesign.studies import THESIS_REFERENCE_SECONDARY

    cfg = StudyConfig(horizon=0.4, nt=41)
    problem, _ = PlantProblem(cfg, "active", SECONDARY).problem([THESIS_REFERENCE_SECONDARY[n] for n in SECONDARY])
    reference = dtqp.solve(problem, nt=41)
    assert reference.certificate.certified
    # kkt: a tolerance below its refined residual gives optimal_inaccurate
    sol = dtqp.solve(problem, nt=41, solver="kkt", options={"tol": 1e-20})
    assert sol.status is Status.OPTIMAL_INACCURATE
    assert not sol.certificate.certified and "did not report optimal" in sol.certificate.reason
    if "osqp" in INSTALLED:
        sol = dtqp.solve(problem, nt=41, solver="osqp", options={"max_iter": 25})
        assert sol.status is Status.MAX_ITERATIONS
        assert not sol.certificate.certified and np.isnan(sol.objective)


@pytest.mark.skipif("kkt" not in INSTALLED, reason="kkt not installed")
def test_kkt_on_the_rail_s4_qp_is_certified_not_infeasible():
    """Was: ``solver="kkt"`` on the rail S4 QP at nt 301 returned ``infeasible``: the LDLᵀ factors (no pivoting)
    of its KKT matrix left a relative residual of 7e-3 in the equality rows after refinement, and a residual in
    the equality rows was read as inconsistent rows. The feasible QP is solved (pivoting LU after the stalled
    LDLᵀ), and certified; its objective agrees with the default backend's to the certificate's tolerance (the
    KKT matrix is ill-conditioned: residuals within the certificate move the objective by more than 1e-9)."""
    from railmodels.codesign import SECONDARY, PlantProblem, StudyConfig
    from railmodels.codesign.studies import THESIS_REFERENCE_SECONDARY

    problem, _ = PlantProblem(StudyConfig(), "active", SECONDARY).problem(
        [THESIS_REFERENCE_SECONDARY[n] for n in SECONDARY])
    reference = dtqp.solve(problem, nt=301, defects="TR", quadrature="CTR")
    assert reference.certificate.certified
    sol = dtqp.solve(problem, nt=301, defects="TR", quadrature="CTR", solver="kkt")
    assert sol.status is Status.OPTIMAL, sol.message
    assert sol.certificate.certified, sol.certificate.summary()
    assert sol.objective == pytest.approx(reference.objective, rel=1e-6)


@pytest.mark.parametrize("defects, nt", list(DTQP1_REFERENCE))
def test_dtqp1_solved_by_default(defects, nt):
    """Was: TR nt 100 numerical_error with objective -4.9e36, HS at every nt numerical_error."""
    sol = dtqp.solve(dtqp1(), nt=nt, defects=defects)
    assert sol.status is Status.OPTIMAL, sol.message
    assert sol.certificate.certified, sol.certificate.summary()
    assert sol.objective == pytest.approx(DTQP1_REFERENCE[defects, nt], rel=1e-8)


@pytest.mark.parametrize("name", sorted(INSTALLED - {"linprog", "kkt"}))
def test_every_solution_has_a_certificate(name):
    """Was: certificate None on failed solves (the cvxpy backend on DTQP1 raised AttributeError); a finite
    objective with a failure status."""
    sol = dtqp.solve(dtqp1(), nt=40, solver=name)
    assert isinstance(sol.certificate, Certificate)
    if not sol.status.is_optimal:
        assert np.isnan(sol.objective) and not sol.certificate.certified and sol.certificate.reason
    if sol.certificate.certified:
        assert sol.objective == pytest.approx(dtqp.solve(dtqp1(), nt=40, solver="clarabel").objective, rel=1e-6)
    assert "certificate: " in sol.summary()


def test_failed_solution_certificate_round_trips(tmp_path):
    infeasible = dtqp.LQProblem(0, 1, A=[[0]], B=[[1]], lagrange=[("u", "u", [[1]])],
                                bounds=[("x0", [0], [0]), ("xf", [1], [1]), ("u", [-0.5], [0.5])])
    sol = dtqp.solve(infeasible, nt=11)
    assert sol.status is Status.INFEASIBLE and not sol.certificate.certified
    sol.save(tmp_path / "s.json")
    back = dtqp.Solution.load(tmp_path / "s.json")
    assert not back.certificate.certified and back.certificate.reason == sol.certificate.reason


def test_warm_start_must_be_a_solution():
    problem = dtqp.load_problem("examples/problems/bryson-denham.json")
    with pytest.raises(ValidationError, match=r"warm_start must be a Solution of a problem with the same structure, "
                                              r"or None; got str"):
        dtqp.solve(problem, nt=11, warm_start="x")


def test_nlp_certificate_measures_violations_in_user_units():
    """An NLP solution's certificate carries the largest relative violation of its defects, rows and bounds in
    the user's units: tiny at an optimum, large where the optimizer was stopped after one iteration."""
    from dtqp.nlp import solve_nlp
    from tests.dtqp.test_nlp import pendulum_problem

    done = solve_nlp(pendulum_problem(), nt=21, defects="HS")
    assert done.status.value == "optimal" and done.certificate.user_primal_residual <= 1e-9
    assert "user units nan" not in done.certificate.summary()
    stopped = solve_nlp(pendulum_problem(), nt=21, defects="HS", options={"max_iter": 1})
    assert stopped.status.value == "max_iterations" and stopped.certificate.user_primal_residual > 1e-6
