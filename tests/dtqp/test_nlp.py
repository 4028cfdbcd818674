"""The NLP extension (dtqp.nlp): LQ problems reproduced, nonlinear known answers and convergence orders, defects,
sparse grouped finite differences against analytic Jacobians, a plant parameter optimized (simultaneous
co-design) against the nested LQ solution, statuses, error messages and silence."""
from __future__ import annotations

import json
import sys

import numpy as np
import pytest
import scipy.optimize as so
import scipy.sparse as sp

import dtqp
from dtqp.errors import SolverNotInstalledError, UnknownNameError, ValidationError
from dtqp.nlp import NLProblem, NLPTranscription, fd_jacobian, group_columns, solve_nlp
from dtqp.nlp.solve import KKT_TOL
from tests.conftest import PEER_CASES

try:  # a broken install (library missing) counts as not installed
    import cyipopt  # noqa: F401
    HAS_IPOPT = True
except ImportError:
    HAS_IPOPT = False
METHODS = ["trust-constr", pytest.param("ipopt", marks=pytest.mark.skipif(not HAS_IPOPT,
                                                                          reason="cyipopt not installed"))]


# -- problems -----------------------------------------------------------------------------------------------
def exponential_problem(**changes) -> NLProblem:
    """min ∫ u² dt, x' = x u, x(0) = 1, x(1) = e: optimum u ≡ 1, x = eᵗ, J = 1 (ln x is a double integrator)."""
    fields = dict(t0=0.0, tf=1.0, n_states=1, n_controls=1,
                  f=lambda t, X, U, P: X * U,
                  jac=lambda t, X, U, P: (U[:, :, None], X[:, :, None], np.zeros((t.size, 1, 0))),
                  lagrange=[("u", "u", [[1.0]])], bounds=[("x0", [1.0], [1.0]), ("xf", [np.e], [np.e])])
    fields.update(changes)
    return NLProblem(**fields)


def pendulum(t, X, U, P):
    """A damped pendulum with a plant parameter: θ'' = −p₀ sin θ − 0.3 θ' + u cos θ."""
    return np.column_stack([X[:, 1], -P[0] * np.sin(X[:, 0]) - 0.3 * X[:, 1] + U[:, 0] * np.cos(X[:, 0])])


def pendulum_jac(t, X, U, P):
    n = t.size
    fx = np.zeros((n, 2, 2))
    fx[:, 0, 1] = 1.0
    fx[:, 1, 0] = -P[0] * np.cos(X[:, 0]) - U[:, 0] * np.sin(X[:, 0])
    fx[:, 1, 1] = -0.3
    fu = np.zeros((n, 2, 1))
    fu[:, 1, 0] = np.cos(X[:, 0])
    fp = np.zeros((n, 2, 1))
    fp[:, 1, 0] = -np.sin(X[:, 0])
    return fx, fu, fp


def pendulum_problem(**changes) -> NLProblem:
    fields = dict(t0=0.0, tf=2.0, f=pendulum, jac=pendulum_jac, n_states=2, n_controls=1, n_params=1,
                  L=lambda t, X, U, P: np.cos(X[:, 0]) ** 2 * U[:, 0] ** 2 + P[0] * X[:, 1] ** 2,
                  L_grad=lambda t, X, U, P: (
                      np.column_stack([-2 * np.sin(X[:, 0]) * np.cos(X[:, 0]) * U[:, 0] ** 2, 2 * P[0] * X[:, 1]]),
                      2 * np.cos(X[:, 0])[:, None] ** 2 * U, X[:, 1:2] ** 2),
                  lagrange=[("x", "x", np.eye(2)), ("u", "u", [[0.1]])],
                  bounds=[("x0", [1.0, 0.0], [1.0, 0.0]), ("p", [0.5], [3.0]), ("u", [-2.0], [2.0])])
    fields.update(changes)
    return NLProblem(**fields)


def _peer(name):
    path = PEER_CASES / f"{name}.json"
    return dtqp.load_problem(path), json.loads(path.read_text())["reference"]


# -- (1) an LQ problem as an NLP reproduces dtqp.solve ---------------------------------------------------------
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("defects", ["TR", "HS"])
@pytest.mark.parametrize("case", ["lqr-scalar", "hager-1"])
def test_lq_problem_as_nlp_reproduces_qp(peer_case_dir, case, defects, method):
    lq, _ = _peer(case)
    ref = dtqp.solve(lq, nt=50, defects=defects)
    sol = solve_nlp(NLProblem.from_lq(lq), nt=50, defects=defects, method=method)
    assert sol.status is dtqp.Status.OPTIMAL, sol.message
    assert abs(sol.objective - ref.objective) <= 1e-6 * abs(ref.objective)
    np.testing.assert_allclose(sol.X, ref.X, atol=1e-6 * np.max(np.abs(ref.X)))
    np.testing.assert_allclose(sol.U, ref.U, atol=1e-6 * np.max(np.abs(ref.U)))
    # the same multiplier convention as the QP path (defect multipliers = −costates)
    np.testing.assert_allclose(sol.multipliers.defects, ref.multipliers.defects,
                               atol=1e-5 * np.max(np.abs(ref.multipliers.defects)))
    assert sol.certificate.certified is False and sol.certificate.dual_residual < 1e-6


@pytest.mark.filterwarnings("ignore:delta_grad == 0.0")  # quasi-Newton on linear defects: skipped updates
def test_lq_problem_with_path_bound_and_quasi_newton(peer_case_dir):
    lq, _ = _peer("bryson-denham")  # active state bound x1 ≤ 1/9, fixed ends
    ref = dtqp.solve(lq, nt=30)
    sol = solve_nlp(NLProblem.from_lq(lq), nt=30, hessian="sr1")
    assert sol.status.is_optimal, sol.message
    assert abs(sol.objective - ref.objective) <= 1e-6 * ref.objective
    active = sol.multipliers.bounds[np.asarray(ref.multipliers.bounds) > 1e-3]
    assert active.size and np.all(active > 0)  # upper bounds active with positive multipliers, as in the QP


# -- (2) a nonlinear problem with a known optimum: convergence orders ----------------------------------------
@pytest.mark.parametrize("defects, order", [("TR", 2), ("HS", 4)])
def test_nonlinear_known_optimum_convergence(defects, order):
    problem = exponential_problem()
    errors, steps = [], []
    for nt in (6, 11, 21, 41):
        sol = solve_nlp(problem, nt=nt, defects=defects)
        assert sol.status is dtqp.Status.OPTIMAL, sol.message
        errors.append(abs(sol.objective - 1.0))
        steps.append(1.0 / (nt - 1))
    slope = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert abs(slope - order) < 0.25, (slope, errors)
    if defects == "HS":
        assert errors[-1] < 1e-9
        np.testing.assert_allclose(sol.X[:, 0], np.exp(sol.t), rtol=1e-6)
        np.testing.assert_allclose(sol.U[:, 0], 1.0, atol=1e-4)


def test_nonlinear_integrand_equals_lq_term():
    """∫u² as the nonlinear integrand L (with and without L_grad) gives the LQ term's optimum, HS + CQHS."""
    base = solve_nlp(exponential_problem(), nt=11, defects="HS")
    for grad in (lambda t, X, U, P: (np.zeros_like(X), 2 * U, np.zeros((t.size, 0))), None):
        sol = solve_nlp(exponential_problem(lagrange=(), L=lambda t, X, U, P: U[:, 0] ** 2, L_grad=grad),
                        nt=11, defects="HS")
        assert sol.status is dtqp.Status.OPTIMAL
        assert abs(sol.objective - base.objective) < 1e-10


# -- (3) defects hold at the solution -------------------------------------------------------------------------
@pytest.mark.parametrize("defects", ["TR", "HS"])
def test_defects_satisfied_at_solution(defects):
    problem = pendulum_problem()
    sol = solve_nlp(problem, nt=31, defects=defects)
    assert sol.status is dtqp.Status.OPTIMAL, sol.message
    t, X, U, P = sol.t, sol.X, sol.U, sol.P
    h = np.diff(t)[:, None]
    F = pendulum(t, X, U, P)
    if defects == "TR":
        zeta = X[1:] - X[:-1] - h / 2 * (F[:-1] + F[1:])
    else:  # written out independently of dtqp.nlp.transcription
        Xm = (X[:-1] + X[1:]) / 2 + h / 8 * (F[:-1] - F[1:])
        Fm = pendulum(sol.tm, Xm, sol.Um, P)
        zeta = X[1:] - X[:-1] - h / 6 * (F[:-1] + 4 * Fm + F[1:])
    assert np.max(np.abs(zeta)) < 1e-8
    assert np.all(U >= -2 - 1e-8) and np.all(U <= 2 + 1e-8) and 0.5 - 1e-8 <= P[0] <= 3 + 1e-8
    np.testing.assert_allclose(X[0], [1.0, 0.0], atol=1e-10)


def test_hs_converges_to_a_fine_mesh():
    """A genuinely nonlinear problem without closed form: HS at nt = 21 against HS at nt = 161."""
    fine = solve_nlp(pendulum_problem(), nt=161, defects="HS")
    coarse = solve_nlp(pendulum_problem(), nt=21, defects="HS", initial_guess=fine)
    assert fine.status is dtqp.Status.OPTIMAL and coarse.status is dtqp.Status.OPTIMAL
    assert abs(coarse.objective - fine.objective) < 1e-5 * abs(fine.objective)


# -- (4) analytic vs grouped finite-difference derivatives ------------------------------------------------------
@pytest.mark.parametrize("quadrature", [None, "CQHS"])
@pytest.mark.parametrize("defects", ["TR", "HS"])
def test_analytic_jacobians_match_grouped_differences(rng, defects, quadrature):
    problem = pendulum_problem()
    tr_a = NLPTranscription(problem, 15, defects, quadrature)
    tr_d = NLPTranscription(problem, 15, defects, quadrature, jacobian="fd")
    for _ in range(3):
        z = rng.normal(size=tr_a.n)
        Ja, Jd = tr_a.defects_jacobian(z), tr_d.defects_jacobian(z)
        assert sp.issparse(Ja) and sp.issparse(Jd)
        np.testing.assert_allclose(Jd.toarray(), Ja.toarray(), rtol=1e-7, atol=1e-8)
        ga = tr_a.gradient(z)
        gd = fd_jacobian(lambda x: np.atleast_1d(tr_a.objective(x)), z, np.ones((1, z.size)),
                         np.arange(z.size)).toarray().ravel()
        np.testing.assert_allclose(ga, gd, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(tr_d.gradient(z), ga, rtol=1e-6, atol=1e-7)
    # the number of column groups does not grow with the mesh (stage structure)
    n_groups = [int(group_columns(NLPTranscription(problem, nt, defects).defect_structure.pattern).max()) + 1
                for nt in (15, 60)]
    assert n_groups[0] == n_groups[1] <= 3 * (2 + 1 + 1) + 1 + 2


def test_group_columns_never_share_a_row(rng):
    A = sp.random(60, 80, density=0.05, random_state=np.random.RandomState(1), format="csc")
    groups = group_columns(A)
    P = (A != 0).astype(int)
    for g in np.unique(groups):
        assert P[:, groups == g].sum(axis=1).max() <= 1
    z = rng.normal(size=80)
    J = fd_jacobian(lambda x: A @ np.sin(x), z, A, groups)
    np.testing.assert_allclose(J.toarray(), (A @ sp.diags(np.cos(z))).toarray(), atol=1e-9)


def test_exact_and_quasi_newton_hessians_agree():
    problem = pendulum_problem()
    sols = {h: solve_nlp(problem, nt=21, defects="HS", hessian=h) for h in ("exact", "bfgs")}
    assert all(s.status.is_optimal for s in sols.values())
    assert abs(sols["exact"].objective - sols["bfgs"].objective) < 1e-7 * abs(sols["exact"].objective)
    tr = NLPTranscription(problem, 11, "HS")
    z = tr.initial_point() + 0.1
    H = tr.lagrangian_hessian(z, 1.0, np.ones(tr.n_defects))
    assert abs(H - H.T).max() == 0


# -- (5) a plant parameter optimized: simultaneous = nested ---------------------------------------------------------
def _plant_lq(p: float) -> dtqp.LQProblem:
    return dtqp.LQProblem(t0=0, tf=2, A=[[-p]], B=[[1.0]], lagrange=[("x", "x", [[1.0]]), ("u", "u", [[1.0]])],
                          bounds=[("x0", [1.0], [1.0])])


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("defects", ["TR", "HS"])
def test_parameter_in_dynamics_matches_nested_codesign(defects, method):
    """x' = −p x + u with plant cost 0.05 p²: the simultaneous NLP in (x, u, p) equals min over p of the QP."""
    plant_cost = 0.05
    nt = 21

    def nested_value(p):
        return dtqp.solve(_plant_lq(p), nt=nt, defects=defects).objective + plant_cost * p ** 2

    outer = so.minimize_scalar(nested_value, bounds=(0.0, 5.0), method="bounded", options={"xatol": 1e-9})
    problem = NLProblem(t0=0, tf=2, n_states=1, n_controls=1, n_params=1,
                        f=lambda t, X, U, P: -P[0] * X + U,
                        jac=lambda t, X, U, P: (np.full((t.size, 1, 1), -P[0]), np.ones((t.size, 1, 1)),
                                                -X[:, :, None]),
                        lagrange=[("x", "x", [[1.0]]), ("u", "u", [[1.0]])], mayer=[("p", "p", [[plant_cost]])],
                        bounds=[("x0", [1.0], [1.0]), ("p", [0.0], [5.0])])
    sol = solve_nlp(problem, nt=nt, defects=defects, method=method)
    assert sol.status is dtqp.Status.OPTIMAL, sol.message
    assert 0.1 < sol.P[0] < 4.9  # interior optimum
    assert abs(sol.P[0] - outer.x) < 1e-5
    assert abs(sol.objective - outer.fun) < 1e-8 * abs(outer.fun)


@pytest.mark.parametrize("defects", ["TR", "HS"])
def test_parameter_exact_discrete_answer(defects):
    """min ∫u² s.t. x' = −p x + u, x(0) = 1, x(1) = e⁻²: u = 0 and p solves the scheme's one-step map."""
    nt = 21
    problem = NLProblem(t0=0, tf=1, n_states=1, n_controls=1, n_params=1, f=lambda t, X, U, P: -P[0] * X + U,
                        lagrange=[("u", "u", [[1.0]])],
                        bounds=[("x0", [1.0], [1.0]), ("xf", [np.exp(-2)], [np.exp(-2)]), ("p", [0.1], [10.0])])
    sol = solve_nlp(problem, nt=nt, defects=defects)  # no jac: grouped finite differences
    h, r = 1.0 / (nt - 1), np.exp(-2.0 / (nt - 1))
    if defects == "TR":
        step = lambda p: (1 - p * h / 2) / (1 + p * h / 2)
    else:
        step = lambda p: (1 - p * h / 2 + (p * h) ** 2 / 12) / (1 + p * h / 2 + (p * h) ** 2 / 12)
    p_exact = so.brentq(lambda p: step(p) - r, 0.1, 10.0, xtol=1e-14)
    assert sol.status is dtqp.Status.OPTIMAL, sol.message
    assert abs(sol.P[0] - p_exact) < 1e-6 and abs(sol.objective) < 1e-8
    assert sol.method["jacobian"].startswith("finite")


# -- (6) statuses, errors, output ---------------------------------------------------------------------------------
def test_iteration_limit_is_a_status():
    sol = solve_nlp(pendulum_problem(), nt=21, options={"max_iter": 3})
    assert sol.status is dtqp.Status.MAX_ITERATIONS and not sol.success
    assert "3 iterations" in sol.message and np.all(np.isfinite(sol.X))


def test_time_limit_is_a_status():
    sol = solve_nlp(pendulum_problem(), nt=21, options={"time_limit": 1e-6})
    assert sol.status is dtqp.Status.TIME_LIMIT


def test_empty_bound_intersection_is_infeasible():
    problem = exponential_problem(bounds=[("x0", [1.0], [1.0]), ("x", [2.0], [3.0])])
    sol = solve_nlp(problem, nt=5)
    assert sol.status is dtqp.Status.INFEASIBLE and "empty set" in sol.message and np.isnan(sol.objective)


@pytest.mark.filterwarnings("ignore:Singular Jacobian matrix")
def test_unreachable_target_is_not_reported_optimal():
    """x' = u² cannot decrease: x(0) = 0, x(1) = −1 is infeasible."""
    problem = NLProblem(t0=0, tf=1, n_states=1, n_controls=1, f=lambda t, X, U, P: U ** 2,
                        lagrange=[("u", "u", [[1.0]])], bounds=[("x0", [0.0], [0.0]), ("xf", [-1.0], [-1.0])])
    sol = solve_nlp(problem, nt=11, options={"max_iter": 300})
    assert not sol.status.is_optimal, sol.message


@pytest.mark.parametrize("size", [1.0, 1e8])
def test_optimal_does_not_depend_on_the_units_of_a_state(size):
    """x' = x u from x(0) = s to x(1) = e s has the same optimal controls for every s. Unscaled, with s = 1e8,
    trust-constr stops on its gradient test 0.5 % above the optimum: the Lagrangian gradient in x is small only
    because x is large (its multipliers are of size 1/s). The certificate measures it per component size as well,
    so that stop is not reported optimal; with the state scaled by s the same problem solves to optimal."""
    def problem():
        return exponential_problem(bounds=[("x0", [size], [size]), ("xf", [np.e * size], [np.e * size])])
    scaled = solve_nlp(problem(), nt=21, scaling=dtqp.Scaling(x=[size], u=[1.0]))
    assert scaled.status is dtqp.Status.OPTIMAL, scaled.message
    unscaled = solve_nlp(problem(), nt=21)
    if unscaled.status is dtqp.Status.OPTIMAL:
        assert abs(unscaled.objective - scaled.objective) <= 1e-6 * (1 + abs(scaled.objective))
    else:
        assert unscaled.certificate.dual_residual > KKT_TOL and "KKT residuals" in unscaled.message
    if size == 1e8:  # the stop this test is about: it must be there, and not be called optimal
        assert abs(unscaled.objective - scaled.objective) > 1e-3
        assert unscaled.status is dtqp.Status.OPTIMAL_INACCURATE


def test_a_violation_above_gtol_at_a_feasible_point_is_not_called_infeasible():
    """scipy ends trust-constr with its status 4 when the constraint violation is above gtol after the gradient or
    the step-size test; with gtol = 0 every stop is one, here at a violation of 1e-16. The problem is not
    infeasible: the run is optimal_inaccurate, and says why (an unreachable target stays not optimal: above)."""
    sol = solve_nlp(pendulum_problem(), nt=21, options={"native": {"gtol": 0.0}})
    assert sol.info.status == 4
    assert sol.status is dtqp.Status.OPTIMAL_INACCURATE and "KKT primal residual" in sol.message, sol.message
    assert sol.certificate.primal_residual <= KKT_TOL


def test_inaccurate_stop_is_flagged(peer_case_dir):
    """trust-constr stops the LP bryson-ho-116 on its gradient test with a complementarity gap above KKT_TOL. With
    iterations left the second phase closes it (optimal, at the QP's objective within the gaps); with none left the
    stop is reported optimal_inaccurate with the residuals, not optimal."""
    lq, _ = _peer("bryson-ho-116")
    problem = NLProblem.from_lq(lq)
    ref = dtqp.solve(lq, nt=40)
    sol = solve_nlp(problem, nt=40)
    assert sol.status is dtqp.Status.OPTIMAL and "second phase" in sol.message, sol.message
    assert abs(sol.objective - ref.objective) <= 2e-6 * (1 + abs(ref.objective))
    first = sol.iterations - sol.info.nit  # the first phase's iterations
    cut = solve_nlp(problem, nt=40, options={"max_iter": first})
    assert cut.status is dtqp.Status.OPTIMAL_INACCURATE and "KKT residuals" in cut.message, cut.message
    assert cut.certificate.gap > KKT_TOL


def bounded_plant_problem() -> NLProblem:
    """A plant parameter in the dynamics and a saturating bounded control (the study NLPs' structure, small)."""
    return NLProblem(t0=0, tf=2, n_states=2, n_controls=1, n_params=1,
                     f=lambda t, X, U, P: np.column_stack([X[:, 1], -P[0] * X[:, 0] - 0.2 * X[:, 1] + U[:, 0]]),
                     lagrange=[("x", "x", np.eye(2)), ("u", "u", [[0.1]])], mayer=[("p", "p", [[0.05]])],
                     bounds=[("x0", [1.0, 0.0], [1.0, 0.0]), ("p", [0.1], [5.0]), ("u", [-0.5], [0.5])])


@pytest.mark.parametrize("nt", [41, 201, 401])
def test_trust_constr_second_phase_closes_the_gap(nt):
    """trust-constr stops on its gradient test with a complementarity gap above KKT_TOL here; the second phase (from
    that point, the barrier sequence continued down to 0.1 KKT_TOL / (number of bounds), run until its gradient
    test and the certificate hold together) ends optimal, iterations counted over both. On the finer meshes
    scipy's test alone stopped the second phase with the gap still above KKT_TOL; IPOPT's objective agrees within
    both gaps. The residual in the user's units measures x(0) = 0 (met to rounding) by the state's magnitude over
    the mesh, not by the rounding error itself (which made it 1)."""
    sol = solve_nlp(bounded_plant_problem(), nt=nt)
    assert sol.status is dtqp.Status.OPTIMAL and "second phase" in sol.message, sol.message
    assert sol.certificate.gap <= 1e-6 and sol.iterations > sol.info.nit
    assert sol.certificate.user_primal_residual <= 1e-6
    if HAS_IPOPT:
        ref = solve_nlp(bounded_plant_problem(), nt=nt, method="ipopt")
        assert ref.status is dtqp.Status.OPTIMAL and ref.certificate.user_primal_residual <= 1e-6
        # each certificate's gap is at most 1e-6 (1 + |objective|): so far apart at most, on this convex-like problem
        assert abs(sol.objective - ref.objective) <= 2e-6 * (1 + abs(ref.objective))


def test_trust_constr_start_on_active_bounds_stays_there():
    """From its own solution, with controls on their bounds, and a small first barrier parameter trust-constr ends
    at the same point in far fewer iterations than from the default start: the bounds are kept feasible from a
    start moved just inside them."""
    problem = bounded_plant_problem()
    sol = solve_nlp(problem, nt=41)
    assert np.any(np.isclose(np.abs(sol.U), 0.5, atol=1e-6))
    small = {"initial_barrier_parameter": 1e-8, "initial_barrier_tolerance": 1e-8}
    again = solve_nlp(problem, nt=41, initial_guess=sol, options={"native": small})
    assert again.status is dtqp.Status.OPTIMAL and again.iterations < sol.iterations / 2, again.message
    assert abs(again.objective - sol.objective) <= 1e-7 * abs(sol.objective)


def test_silent_by_default_and_verbose_levels(capsys):
    solve_nlp(exponential_problem(), nt=6)
    assert capsys.readouterr().out == ""
    solve_nlp(exponential_problem(), nt=6, verbose=1)
    assert capsys.readouterr().out.count("\n") == 1
    solve_nlp(exponential_problem(), nt=6, verbose=2)
    assert "niter" in capsys.readouterr().out


def test_solution_round_trip(tmp_path):
    sol = solve_nlp(pendulum_problem(), nt=11, defects="HS")
    sol.save(tmp_path / "s.npz")
    back = dtqp.Solution.load(tmp_path / "s.npz")
    np.testing.assert_array_equal(back.X, sol.X)
    assert back.status is sol.status and back.certificate.certified is False


def test_initial_guess_forms():
    coarse = solve_nlp(pendulum_problem(), nt=11)
    warm = solve_nlp(pendulum_problem(), nt=21, initial_guess=coarse)
    tup = solve_nlp(pendulum_problem(), nt=11, initial_guess=(coarse.X, coarse.U, coarse.P))
    assert warm.status.is_optimal and tup.status.is_optimal
    # trust-constr stops on its gradient test with the barrier parameter within a few decay steps of barrier_tol,
    # so two starts agree to about (active bounds) x barrier in the objective
    assert abs(tup.objective - coarse.objective) < 1e-7 * abs(coarse.objective)


@pytest.mark.parametrize("kwargs, error, match", [
    ({"defects": "EF"}, ValidationError, "defects must be 'TR' or 'HS'"),
    ({"defects": "nope"}, UnknownNameError, "defects must be one of"),
    ({"method": "slsqp"}, ValidationError, r"method must be one of \['trust-constr', 'ipopt'\]"),
    ({"hessian": "newton"}, ValidationError, "hessian must be one of"),
    ({"jacobian": "complex"}, ValidationError, "jacobian must be 'auto', 'analytic' or 'fd'"),
    ({"options": {"gtol": 1e-3}}, ValidationError, r"options may have keys .* got unknown \['gtol'\]"),
    ({"options": {"tol": 2.0}}, ValidationError, r"tol must be a number in \(0, 1\)"),
    ({"verbose": 7}, ValidationError, "verbose must be an integer 0..3"),
    ({"scaling": {"x": 1}}, ValidationError, "scaling must be a dtqp.Scaling or None"),
    ({"initial_guess": "zeros"}, ValidationError, "initial_guess must be None, a Solution or a tuple"),
    ({"initial_guess": (np.zeros((3, 1)), np.zeros((6, 1)), np.zeros(0))}, ValidationError,
     r"initial_guess X must have shape \(6, 1\); got \(3, 1\)"),
    ({"mesh": [0.0, 0.5, 0.4, 1.0], "nt": None}, ValidationError, "mesh points must increase strictly"),
])
def test_argument_errors(kwargs, error, match):
    args = {"nt": 6, **kwargs}
    with pytest.raises(error, match=match):
        solve_nlp(exponential_problem(), **args)


@pytest.mark.parametrize("changes, match", [
    ({"f": "x*u"}, "f must be a callable"),
    ({"jac": np.eye(1)}, "jac must be a callable .* or None; got ndarray"),
    ({"L_grad": lambda t, X, U, P: (X, U, P)}, "L_grad must come with L"),
    ({"n_states": 0}, "n_states must be a positive integer; got 0"),
    ({"bounds": [("q", [0], [1])]}, r"bounds\[0\].var must be one of"),
    ({"lagrange": [("u", "x", [[1.0, 2.0]])]}, r"lagrange\[0\].matrix must have shape \(1, 1\)"),
])
def test_problem_errors(changes, match):
    with pytest.raises(ValidationError, match=match):
        exponential_problem(**changes)


@pytest.mark.parametrize("changes, match", [
    ({"f": lambda t, X, U, P: (X * U).ravel()}, r"f must return an array of shape \(n, n_states\) = \(6, 1\)"),
    ({"jac": lambda t, X, U, P: (U, X, None)}, r"jac fx must return an array of shape \(n, n_states, n_states\)"),
    ({"jac": lambda t, X, U, P: U}, r"jac must return a tuple \(fx, fu, fp\)"),
    ({"f": lambda t, X, U, P: np.log(X - 5.0)}, "f must return finite values"),
    ({"L": lambda t, X, U, P: U}, r"L must return an array of shape \(n,\) = \(6,\)"),
])
@pytest.mark.filterwarnings("ignore:invalid value encountered")
def test_callable_shape_errors(changes, match):
    with pytest.raises(ValidationError, match=match):
        solve_nlp(exponential_problem(**changes), nt=6)


def test_ipopt_missing_raises_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "cyipopt", None)
    with pytest.raises(SolverNotInstalledError, match="coinor-libipopt-dev"):
        solve_nlp(exponential_problem(), nt=6, method="ipopt")


@pytest.mark.skipif(not HAS_IPOPT, reason="cyipopt not installed")
@pytest.mark.parametrize("hessian", ["exact", "bfgs"])
def test_ipopt_nonlinear_agrees_with_trust_constr(hessian):
    ref = solve_nlp(pendulum_problem(), nt=21, defects="HS")
    sol = solve_nlp(pendulum_problem(), nt=21, defects="HS", method="ipopt", hessian=hessian)
    assert sol.status is dtqp.Status.OPTIMAL, sol.message
    assert abs(sol.objective - ref.objective) < 1e-6 * abs(ref.objective)
    np.testing.assert_allclose(sol.multipliers.defects, ref.multipliers.defects, atol=1e-4)


@pytest.mark.skipif(not HAS_IPOPT, reason="cyipopt not installed")
def test_ipopt_optimum_meets_the_certificate_gap():
    """The certificate sums the complementarity products over the bounds (2 nt + 6 here); IPOPT's compl_inf_tol (its
    largest product) is set from it, so IPOPT's optimum is certified also at a loose tol. With IPOPT's own compl_inf_tol
    the same solve ends with a gap above KKT_TOL (optimal_inaccurate), above the certified optimum by no more than
    that gap bounds."""
    problem, loose = bounded_plant_problem(), {"tol": 1e-6}
    sol = solve_nlp(problem, nt=201, method="ipopt", options=loose)
    assert sol.status is dtqp.Status.OPTIMAL and sol.certificate.gap <= KKT_TOL, sol.message
    own = solve_nlp(problem, nt=201, method="ipopt", options={**loose, "native": {"compl_inf_tol": 1e-4}})
    assert own.status is dtqp.Status.OPTIMAL_INACCURATE and own.certificate.gap > KKT_TOL
    assert 0 < own.objective - sol.objective <= own.certificate.gap * (1 + abs(own.objective))


def test_user_scaling_changes_nothing_but_the_conditioning():
    """Scales and a shift per variable block give the same optimum and multipliers (to the barrier tolerance)."""
    base = solve_nlp(pendulum_problem(), nt=21, defects="HS")
    scaled = solve_nlp(pendulum_problem(), nt=21, defects="HS",
                       scaling=dtqp.Scaling(x=[2.0, 0.5], u=4.0, p=0.25, x_shift=[1.0, 0.0]))
    assert scaled.status is dtqp.Status.OPTIMAL
    assert abs(scaled.objective - base.objective) < 1e-6 * abs(base.objective)
    np.testing.assert_allclose(scaled.X, base.X, atol=1e-5)
    np.testing.assert_allclose(scaled.multipliers.defects, base.multipliers.defects, atol=1e-4)
    np.testing.assert_allclose(scaled.multipliers.bounds, base.multipliers.bounds, atol=1e-4)


def test_user_mesh_matches_qp_on_the_same_points(peer_case_dir):
    lq, _ = _peer("hager-1")
    points = np.linspace(0, 1, 31) ** 1.5
    ref = dtqp.solve(lq, nt=None, mesh=points)
    sol = solve_nlp(NLProblem.from_lq(lq), nt=None, mesh=points)
    np.testing.assert_array_equal(sol.t, points)
    assert abs(sol.objective - ref.objective) < 1e-8 * ref.objective


def test_docs_code_block_runs(capsys):
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "nlp.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.DOTALL)
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "docs/nlp.md", "exec"), namespace)  # noqa: S102 - our own documentation
    sol = namespace["sol"]
    assert sol.status is dtqp.Status.OPTIMAL
    assert abs(sol.objective - 0.67080882) < 1e-7
    np.testing.assert_allclose(sol.P, [2.3493, 0.7724], atol=1e-4)


@pytest.mark.skipif(not HAS_IPOPT, reason="cyipopt not installed")
def test_ipopt_statuses_and_silence(capsys):
    assert solve_nlp(pendulum_problem(), nt=21, method="ipopt",
                     options={"max_iter": 2}).status is dtqp.Status.MAX_ITERATIONS
    assert solve_nlp(pendulum_problem(), nt=21, method="ipopt",
                     options={"time_limit": 1e-4}).status is dtqp.Status.TIME_LIMIT
    assert capsys.readouterr().out == ""
    with pytest.raises(ValidationError, match="IPOPT rejected nonsense=3"):
        solve_nlp(pendulum_problem(), nt=6, method="ipopt", options={"native": {"nonsense": 3}})


def test_objective_scale_for_tiny_objectives():
    """An objective in tiny units: warned about, and solved like the unit-scaled one with objective_scale."""
    unit = pendulum_problem(lagrange=[("x", "x", np.eye(2)), ("u", "u", [[0.1]])], L=None, L_grad=None)
    tiny = unit.replace(lagrange=[("x", "x", 1e-6 * np.eye(2)), ("u", "u", [[1e-7]])])
    ref = solve_nlp(unit, nt=21)
    with pytest.warns(UserWarning, match="objective_scale"):
        solve_nlp(tiny, nt=21, options={"max_iter": 5})
    sol = solve_nlp(tiny, nt=21, objective_scale=1e6)
    assert sol.status is dtqp.Status.OPTIMAL
    assert abs(sol.objective * 1e6 - ref.objective) < 1e-9 * ref.objective
    np.testing.assert_allclose(sol.multipliers.defects * 1e6, ref.multipliers.defects, atol=1e-8)
    with pytest.raises(ValidationError, match="objective_scale must be a positive finite number; got 0"):
        solve_nlp(tiny, nt=21, objective_scale=0)


@pytest.mark.parametrize("method", METHODS)
def test_linear_inequality_rows_and_their_multipliers_match_the_qp(method):
    """Bryson–Denham with its state bound x₁ ≤ 1/9 as the linear path inequality row 9 x₁ ≤ 1: the NLP path (which
    divides such rows by their size, here 9, for the optimizer) returns the QP's optimum and, unscaled, the QP's
    row multipliers."""
    lq = dtqp.LQProblem(0.0, 1.0, A=[[0, 1], [0, 0]], B=[[0], [1]], lagrange=[("u", "u", [[0.5]])],
                        bounds=[("x0", [0, 1], [0, 1]), ("xf", [0, -1], [0, -1])],
                        inequality=[{"terms": [{"var": "x", "coef": [[9.0, 0.0]]}], "b": [[1.0]]}])
    ref = dtqp.solve(lq, nt=40)
    sol = solve_nlp(NLProblem.from_lq(lq), nt=40, method=method)
    assert sol.status is dtqp.Status.OPTIMAL, sol.message
    assert abs(sol.objective - ref.objective) <= 1e-6 * ref.objective
    y, y_ref = sol.multipliers.inequality["inequality[0]"], ref.multipliers.inequality["inequality[0]"]
    assert np.max(y_ref) > 0.1                              # the row is active somewhere
    # trust-constr stops with its barrier parameter near 1e-6, which leaves the multipliers less exact
    tol = 1e-4 if method == "ipopt" else 1e-3
    np.testing.assert_allclose(y, y_ref, atol=tol * np.max(np.abs(y_ref)))
