"""MR-damper co-design (S3, G3, P3): derivatives, sign convention, feasibility, orderings, forward simulation."""
from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from scipy.integrate import trapezoid

from railmodels.codesign import (
    PRIMARY,
    SECONDARY,
    MRProblem,
    StudyConfig,
    check_orderings,
    mr_primary_case,
    mr_slot_forces,
    plant_study,
)
from railmodels.codesign.mr import EPS, smoothing_error_bound
from railmodels.devices import rail_damper
from railmodels.errors import RailModelsError
from railmodels.vehicle import THESIS_REFERENCE_SECONDARY

THETA_REF = [THESIS_REFERENCE_SECONDARY[n] for n in SECONDARY]
#: h = 2.5e-4 s: fine enough for the TR states, forces and index of the MR car to be within 1e-3 of the exact ones
SMALL = StudyConfig(nt=41, horizon=0.01)


@pytest.fixture(scope="module")
def case() -> MRProblem:
    return MRProblem(StudyConfig(nt=21, horizon=0.2), SECONDARY, THETA_REF)


def _central(fun, Z, rel=1e-6):
    cols = []
    for i in range(Z.shape[1]):
        h = rel * max(1e-3, np.abs(Z[:, i]).max())
        up, down = Z.copy(), Z.copy()
        up[:, i] += h
        down[:, i] -= h
        cols.append((fun(up) - fun(down)) / (2 * h))
    return np.stack(cols, axis=-1)


def test_jacobian_and_integrand_gradient_match_finite_differences(case, rng):
    n, N = 5, case.n_states
    t = np.linspace(0.0, 0.2, n)
    X = rng.normal(size=(n, N)) * 1e-3
    X[:, case.nx + 8:] = rng.uniform(0.0, case.v_max, (n, 4))
    U, P = rng.uniform(0.0, case.v_max, (n, 4)), rng.uniform(0.5, 2.0, 3)
    fx, fu, fp = case.jac(t, X, U, P)
    for exact, fd in ((fx, _central(lambda Z: case.f(t, Z, U, P), X)),
                      (fu, _central(lambda Z: case.f(t, X, Z, P), U)),
                      (fp, _central(lambda Z: case.f(t, X, U, Z[0]), P[None]))):
        np.testing.assert_allclose(exact, fd, rtol=0, atol=1e-6 * np.abs(exact).max())
    Lx, Lu, Lp = case.L_grad(t, X, U, P)
    np.testing.assert_allclose(Lx, _central(lambda Z: case.L(t, Z, U, P), X), rtol=0, atol=1e-6 * np.abs(Lx).max())
    np.testing.assert_allclose(Lp, _central(lambda Z: case.L(t, X, U, Z[0]), P[None], rel=1e-3), rtol=0,
                               atol=1e-6 * np.abs(Lp).max())
    assert not np.any(Lu)


def test_damper_dissipates_and_pushes_like_a_passive_damper(case):
    """F_s = −F: along a TR run at constant voltage the slot force works against the slot motion
    (∫ F_s x' dt < 0 on every slot), as a passive damper u = −c R ξ does; V_max holds the slots stiffer."""
    t = case.mesh()
    work, speed = [], []
    for v in (0.0, case.v_max):
        X = case.tr_simulate(t, np.full((t.size, 4), v))
        xdot = X[:, :case.nx] @ case.R.T
        work.append(trapezoid(case.slot_forces(X) * xdot, t, axis=0))
        speed.append(np.abs(xdot).max(axis=0))
    assert np.all(work[0] < 0) and np.all(work[1] < 0)
    assert np.all(speed[1] < 0.75 * speed[0])  # 0.52-0.57 with the Set B damper positions (was below 0.5)


def test_slot_forces_helper_and_smoothing_bound(case, rng):
    X = rng.normal(size=(4, case.n_states)) * 1e-3
    np.testing.assert_array_equal(case.slot_forces(X), mr_slot_forces(case.lq.model, X))
    p = rail_damper()
    bound = smoothing_error_bound(p, EPS, r_max=0.1)
    assert bound < 1e-3 * p.A * 0.1  # below 1e-3 of the A |r| scale of z' at 0.1 m/s (module docstring)
    assert case.params.x0 == 0.0 and case.v_max == p.v_max == 2.25


def test_tr_simulation_is_a_feasible_point(case):
    t = case.mesh()
    V = np.linspace(0.0, case.v_max, t.size)[:, None] * np.ones(4)
    X = case.tr_simulate(t, V)
    F = case.f(t, X, V, np.ones(3))
    defects = X[1:] - X[:-1] - np.diff(t)[:, None] / 2 * (F[1:] + F[:-1])
    assert np.max(np.abs(defects) / np.maximum(np.abs(X).max(axis=0), 1e-12)) < 1e-9


@pytest.fixture(scope="module")
def small_study():
    pytest.importorskip("cyipopt")  # trust-constr works too, but takes minutes here
    return plant_study(SMALL, SECONDARY, THETA_REF, {"nested": "S1_nested", "mr": "S3"})


def test_mr_nlp_solves_with_defects_satisfied(small_study):
    s3 = small_study["S3"]
    sol = s3.solution
    assert sol.status.is_optimal, s3.extra["nlp_message"]
    assert sol.certificate.primal_residual < 1e-6
    assert s3.extra["device"] == "mr" and s3.objective <= s3.extra["guess_objective"]
    assert np.all(sol.U >= -1e-8) and np.all(sol.U <= 2.25 + 1e-8)
    # the NLP states are the TR recursion of the coupled system for the optimal voltage
    case = MRProblem(SMALL, SECONDARY, THETA_REF)
    X = case.tr_simulate(sol.t, sol.U, sol.P)
    assert np.max(np.abs(sol.X - X) / (np.abs(X).max(axis=0) + 1e-12)) < 1e-6


def test_an_inaccurate_mr_result_is_polished_from_its_point(small_study):
    """An MR solve that stops at an acceptable but not optimal point is re-solved from that point (its plant,
    states and voltages) at the polish tolerance, and the better of the two kept (here the re-solve, optimal)."""
    import dataclasses

    from railmodels.codesign.studies import _polish
    s3 = small_study["S3"]
    inaccurate = dataclasses.replace(s3, status="optimal_inaccurate", extra=dict(s3.extra))
    polished = _polish("S3", "mr", SMALL, SECONDARY, inaccurate, verbose=0)
    assert polished is not inaccurate and polished.status == "optimal"
    assert polished.extra["guess_voltage"] is None  # started from the given point, not the constant-voltage guess
    assert polished.extra["guess_objective"] == pytest.approx(s3.objective, rel=1e-9)  # which is the first optimum
    assert polished.objective <= s3.objective * (1 + 1e-9)
    assert polished.solve_time > s3.solve_time


def test_an_mr_start_that_ipopt_does_not_end_optimal_is_solved_again_adaptively(monkeypatch):
    """A first attempt stopped at its iteration limit is solved again from the start's own guess with IPOPT's
    adaptive barrier update; the optimal second attempt is kept, with the time of both and the first recorded."""
    pytest.importorskip("cyipopt")
    import railmodels.codesign.studies as studies
    from railmodels.codesign.mr import RETRY_IPOPT_OPTIONS, run_mr
    first = run_mr("S3", SMALL, SECONDARY, THETA_REF, max_iter=2)
    assert first.status == "max_iterations" and first.extra["solver"] == "ipopt"
    first_time, first_objective = first.solve_time, first.objective
    options = []
    monkeypatch.setattr(studies, "run_mr", lambda *a, **k: options.append(k.get("ipopt_options")) or run_mr(*a, **k))
    again = studies._retry_mr("S3", SMALL, SECONDARY, np.array(THETA_REF), first, verbose=0)
    assert options == [RETRY_IPOPT_OPTIONS]
    assert again is not first and again.status == "optimal" and again.objective < first_objective
    tried, retried = again.extra["ipopt_attempts"]
    assert tried == {"ipopt_options": {}, "objective": first_objective, "plant": first.plant,
                     "status": "max_iterations", "solve_time": first_time, "iterations": 2}
    assert retried["ipopt_options"] == RETRY_IPOPT_OPTIONS and retried["status"] == "optimal"
    assert again.solve_time == pytest.approx(first_time + retried["solve_time"], rel=1e-12)
    assert again.extra["guess_voltage"] is not None  # from the start's own constant-voltage guess


def test_mr_ipopt_options_need_ipopt():
    with pytest.raises(RailModelsError, match="ipopt_options apply to method='ipopt' only"):
        MRProblem(SMALL, SECONDARY, THETA_REF).solve(method="trust-constr", ipopt_options={"mu_strategy": "adaptive"})


def test_the_study_retries_only_ipopt_mr_starts_that_did_not_end_optimal(monkeypatch):
    """:class:`_NLPRun` hands an MR start to :func:`_retry_mr` when IPOPT ended it neither optimal nor acceptable,
    and no other start (other roles, optimal results, trust-constr)."""
    import railmodels.codesign.studies as studies
    from railmodels.codesign.cases import CaseResult
    calls = []
    outcome = {}
    monkeypatch.setattr(studies, "_solve_nlp_case", lambda name, role, *a: CaseResult(
        name, 1.0, {}, outcome["status"], 1.0, None, None, {"solver": outcome["solver"]}))
    monkeypatch.setattr(studies, "_retry_mr", lambda name, cfg, plant, theta, first, verbose: calls.append(name)
                        or CaseResult(name, 0.5, {}, "optimal", 2.0, None, None, {}))
    run = studies._NLPRun(SMALL, SMALL, tuple(SECONDARY), None, 0)
    for role, status, solver, retried in [("mr", "max_iterations", "ipopt", True), ("mr", "optimal", "ipopt", False),
                                          ("mr", "max_iterations", "trust-constr", False),
                                          ("damper", "max_iterations", "ipopt", False)]:
        calls.clear()
        outcome.update(status=status, solver=solver)
        result = run(studies._NLPJob(role, "S3", "reference", np.array(THETA_REF)))
        assert (calls == ["S3"]) is retried, (role, status, solver)
        assert result.extra["start"] == "reference"
        assert (result.objective == 0.5) is retried


def test_mr_objective_is_above_s1_nested(small_study):
    checks = {c["ordering"]: c for c in check_orderings(small_study)}
    assert checks["S1_nested <= S3"]["holds"], checks


def test_mr_nlp_reproduces_a_forward_simulation_of_its_voltage(small_study):
    """Radau (rtol 1e-10) of the vehicle + MR ODE driven by the optimal voltage (linear between nodes, as the
    TR defects imply): vehicle states, Bouc–Wen z and slot forces agree to 1e-3 at h = 2.5e-4 s. (At the study
    mesh, h = 1e-2 s, they do not: see the ``slow`` refinement test below.) The index is not compared here:
    over 10 ms the optimum nearly cancels the residual r = C ξ + D F_s + e (index ~2e-5), so its relative
    error magnifies the state error; the refinement test compares it on a longer horizon."""
    sol = small_study["S3"].solution
    check = MRProblem(SMALL, SECONDARY, THETA_REF).forward_check(sol)
    assert max(check["states"], check["z"], check["forces"]) < 1e-3, check


@pytest.mark.slow
def test_forward_simulation_error_shrinks_under_mesh_refinement():
    pytest.importorskip("cyipopt")
    errors = []
    for nt in (21, 41, 81, 161):
        cfg = StudyConfig(nt=nt, horizon=0.05)
        case = MRProblem(cfg, SECONDARY, THETA_REF)
        sol = case.solve()
        assert sol.status.is_optimal
        errors.append(case.forward_check(sol))
    for key in ("states", "forces", "index"):
        values = [e[key] for e in errors]
        assert values[3] < values[1] / 4, (key, values)  # second order: about 16x over two halvings
    assert max(errors[-1]["states"], errors[-1]["forces"], errors[-1]["index"]) < 1e-3, errors[-1]


@pytest.mark.slow
@pytest.mark.parametrize("model", ["7dof", "17dof"])
def test_primary_mr_cases_solve_above_the_nested_optimum(model):
    """G3 / P3 through plant_study (plant k_px, k_py from the vehicle's values), with the nested S1 analogue."""
    pytest.importorskip("cyipopt")
    cfg = StudyConfig(model=model, nt=21, horizon=0.05)
    p = "P" if model == "7dof" else "G"
    suspension = cfg.vehicle_model("active").vehicle.suspension
    cases = plant_study(cfg, PRIMARY, [suspension.k_px, suspension.k_py], {"nested": f"{p}1_nested", "mr": f"{p}3"})
    mr = cases[f"{p}3"]
    assert mr.solution.status.is_optimal and set(mr.plant) == set(PRIMARY)
    assert mr.solution.certificate.primal_residual < 1e-6
    assert cases[f"{p}1_nested"].objective <= mr.objective * (1 + 1e-6) + 1e-12
    assert mr_primary_case(cfg).objective == pytest.approx(mr.objective, rel=1e-6)


@pytest.mark.slow
def test_study_command_writes_s3(tmp_path):
    pytest.importorskip("cyipopt")
    import json

    from railmodels.cli import main
    assert main(["study", "--nt", "21", "--horizon", "0.05", "--quiet", "--out", str(tmp_path)]) in (0, None)
    data = json.loads((tmp_path / "results.json").read_text())
    s3 = data["cases"]["S3"]
    assert set(s3["plant"]) == set(SECONDARY) and s3["device"] == "mr" and s3["v_max"] == 2.25
    assert {o["ordering"]: o["holds"] for o in data["orderings"]}["S1_nested <= S3"]
    for png in ("fig4_10_damper_forces.png", "controls.png"):
        assert (tmp_path / png).stat().st_size > 0


def test_trust_constr_path_without_ipopt():
    """The scipy path (what default_nlp_method picks without cyipopt), objective scaled to O(1) at the start:
    it reaches IPOPT's optimum (50 iterations here from the first barrier parameter of mr.IPOPT_OPTIONS, with the
    complementarity gap below 1e-6)."""
    case = MRProblem(StudyConfig(nt=11, horizon=0.01), SECONDARY, THETA_REF)
    X, V, P, _ = case.initial_guess()
    sol = case.solve((X, V, P), method="trust-constr", max_iter=300)
    assert sol.status.is_optimal and sol.certificate.primal_residual < 1e-6
    if importlib.util.find_spec("cyipopt") is not None:
        assert sol.objective == pytest.approx(case.solve((X, V, P), method="ipopt").objective, rel=1e-2)
    assert sol.objective < 0.75 * case.index(sol.t, X)  # 0.56 of the best constant voltage with Set B positions
