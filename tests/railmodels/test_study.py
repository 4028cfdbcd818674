"""The Table 4.3 study on a reduced mesh: orderings, exact plant gradients, results.json and figures."""
from __future__ import annotations

import json
import multiprocessing
import pickle
from concurrent.futures import Executor, ProcessPoolExecutor

import numpy as np
import pytest

import dtqp
from railmodels.cli import main
from railmodels.codesign import SECONDARY, PlantProblem, StudyConfig, check_orderings, secondary_study
from railmodels.vehicle import THESIS_REFERENCE_SECONDARY

CFG = StudyConfig(nt=41, horizon=0.4)
THETA_REF = np.array([THESIS_REFERENCE_SECONDARY[n] for n in SECONDARY])


@pytest.mark.parametrize("i", [0, 1, 2])
def test_secondary_stiffness_gradient_matches_finite_differences(i):
    case = PlantProblem(CFG, "active", SECONDARY)
    problem, derivatives = case(THETA_REF)
    tr = dtqp.transcribe(problem, nt=CFG.nt)
    sol = dtqp.solve(tr)
    grad = dtqp.objective_gradient(tr, sol, derivatives)[i]
    step = 1e-3 * THETA_REF[i]  # central differences: O(step²) truncation, far above rounding here
    up, down = THETA_REF.copy(), THETA_REF.copy()
    up[i] += step
    down[i] -= step
    fd = (dtqp.solve(case(up)[0], nt=CFG.nt).objective - dtqp.solve(case(down)[0], nt=CFG.nt).objective) / (2 * step)
    assert grad == pytest.approx(fd, rel=1e-5)


@pytest.mark.parametrize("nt, horizon", [(21, 0.2), (41, 0.4), (101, 1.0)])  # incl. --quick and the default
def test_qp_orderings_hold_on_every_study_mesh(nt, horizon):
    cases = secondary_study(StudyConfig(nt=nt, horizon=horizon), nlp=False)
    checks = check_orderings(cases)
    assert {c["ordering"] for c in checks} == {"S4 <= S5", "S1_nested <= S4"}
    assert all(c["holds"] for c in checks), checks
    assert cases["S4"].certified and cases["S1_nested"].certified
    assert cases["S1_nested"].extra["grid_points"] == 27


def test_nested_result_is_polished_from_a_better_nlp_plant():
    """The reconciliation that makes S1 nested <= every NLP case by construction: an NLP case ending at a plant
    whose certified inner QP beats the nested result makes the study polish from that plant."""
    from railmodels.codesign.cases import CaseResult
    from railmodels.codesign.studies import _reconcile
    cfg = StudyConfig(nt=21, horizon=0.2)
    active = PlantProblem(cfg, "active", SECONDARY)
    reference = dtqp.solve(active(THETA_REF)[0], nt=cfg.nt)
    better = np.array([1e8, 1e8, 1e5])
    v_better = dtqp.solve(active(better)[0], nt=cfg.nt).objective
    assert v_better < reference.objective / 10
    plant = dict(zip(SECONDARY, map(float, THETA_REF)))
    cases = {"S1_nested": CaseResult("S1_nested", reference.objective, plant, "optimal", 0.0, True, reference),
             "S2": CaseResult("S2", 1.5 * v_better, dict(zip(SECONDARY, map(float, better))), "optimal", 0.0)}
    _reconcile(cfg, active, cases, "S1_nested", ["S2"], verbose=0)
    nested = cases["S1_nested"]
    assert nested.objective <= v_better * (1 + 1e-9) and nested.certified
    assert nested.extra["improved_from_plant_of"] == "S2"
    assert all(c["holds"] for c in check_orderings(cases))


def test_orderings_are_not_checked_against_a_failed_case():
    from railmodels.codesign.cases import CaseResult
    cases = {"S1_nested": CaseResult("S1_nested", 1.0, {}, "optimal", 0.0),
             "S3": CaseResult("S3", 0.5, {}, "max_iterations", 0.0)}
    (check,) = check_orderings(cases)
    assert check["holds"] is None and "S3 is max_iterations" in check["reason"]


def test_s5_is_the_trapezoidal_simulation_of_the_passive_car():
    """S5 has no control: its only feasible point is the TR recursion of the passive car,
    (I − h/2 A) ξ_{k+1} = (I + h/2 A) ξ_k + h/2 (d_k + d_{k+1}), ξ_0 = 0; and it tends to the exact (FOH)
    simulation of the car as the mesh is refined (the wheelset modes are fast, so the mesh must be fine)."""
    from railmodels import simulate
    case = PlantProblem(CFG, "passive", SECONDARY)
    problem, _ = case(THETA_REF)
    sol = dtqp.solve(problem, nt=CFG.nt)
    A, h = problem.A.value, sol.t[1] - sol.t[0]
    d = problem.d(sol.t)[:, :, 0]
    I = np.eye(A.shape[0])
    X = np.zeros_like(sol.X)
    for k in range(sol.t.size - 1):
        X[k + 1] = np.linalg.solve(I - h / 2 * A, (I + h / 2 * A) @ X[k] + h / 2 * (d[k] + d[k + 1]))
    np.testing.assert_allclose(sol.X, X, rtol=1e-8, atol=1e-10 * np.abs(X).max())
    errors = []
    for nt in (201, 401):
        fine = dtqp.solve(case(THETA_REF)[0].replace(), nt=nt)
        sim = simulate(case.model, fine.t, case.track, theta=case.theta_dict(THETA_REF))
        errors.append(np.max(np.abs(fine.X - sim.X)))
    assert errors[1] < errors[0] / 3  # second order: halving h divides the error by about 4


def test_study_command_writes_results_and_figures(tmp_path, capsys):
    assert main(["study", "--nt", "41", "--horizon", "0.4", "--no-nlp", "--out", str(tmp_path)]) in (0, None)
    data = json.loads((tmp_path / "results.json").read_text())
    assert {"S1_nested", "S4", "S5"} <= set(data["cases"])
    for case in data["cases"].values():
        assert set(case) >= {"objective", "plant", "status", "solve_time"}
        assert case["status"] == "skipped" or set(case["plant"]) == {"k_sx", "k_sy", "k_sz"}
    assert data["speed"] == 80.0 and data["mesh"]["nt"] == 41
    for png in ("fig4_10_damper_forces.png", "fig4_11_index_integrand.png", "fig4_7_carbody_accelerations.png"):
        assert (tmp_path / png).stat().st_size > 0
    assert "S1_nested" in capsys.readouterr().out


def test_no_nlp_records_the_skipped_cases_with_a_reason(tmp_path):
    assert main(["study", "--nt", "21", "--horizon", "0.2", "--no-nlp", "--no-plot", "--quiet",
                 "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "results.json").read_text())
    for name in ("S1_simultaneous", "S2", "S3"):
        assert data["cases"][name]["status"] == "skipped" and "--no-nlp" in data["cases"][name]["reason"]
    assert data["cases"]["S1_nested"]["status"] == "optimal"


def test_study_exits_nonzero_when_a_requested_case_fails(tmp_path, monkeypatch, capsys):
    import railmodels.codesign.studies as studies

    def failing(*args, **kwargs):
        result = real(*args, **kwargs)
        result.status = "max_iterations"
        return result
    real = studies.solve_qp_case
    monkeypatch.setattr(studies, "solve_qp_case", failing)
    assert main(["study", "--nt", "21", "--horizon", "0.2", "--no-nlp", "--no-plot", "--out", str(tmp_path)]) == 1
    assert "did not reach 'optimal': S5 (max_iterations), S4 (max_iterations)" in capsys.readouterr().err
    assert json.loads((tmp_path / "results.json").read_text())["cases"]["S5"]["status"] == "max_iterations"


def test_nlp_solver_option_is_checked(tmp_path, monkeypatch, capsys):
    import railmodels.cli.options as options
    monkeypatch.setattr(options, "default_nlp_method", lambda: "trust-constr")
    with pytest.raises(SystemExit) as exc:
        main(["study", "--quick", "--nlp-solver", "ipopt", "--out", str(tmp_path)])
    assert exc.value.code == 2 and "--nlp-solver ipopt needs cyipopt" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["study", "--quick", "--nlp-solver", "knitro", "--out", str(tmp_path)])
    assert exc.value.code == 2


def _full_study_orderings(cfg: StudyConfig, executor: Executor | None = None) -> None:
    pytest.importorskip("cyipopt")
    cases = secondary_study(cfg, executor=executor)
    assert set(cases) == {"S5", "S4", "S1_nested", "S1_simultaneous", "S2", "S3"}
    assert all(c.status == "optimal" for c in cases.values()), {n: c.status for n, c in cases.items()}
    checks = check_orderings(cases)
    assert len(checks) == 5 and all(c["holds"] for c in checks), checks
    for name in ("S1_simultaneous", "S2", "S3"):
        assert cases[name].extra["start"] in ("reference", "nested optimum")
        assert cases[name].extra["iterations"] is not None
        # the start not kept is recorded beside the kept one, whichever of the two wins
        starts = [cases[name].extra["start"], *(other["start"] for other in cases[name].extra["other_starts"])]
        assert sorted(starts) == ["nested optimum", "reference"], starts


def test_every_case_solves_and_every_ordering_holds_on_a_small_steady_state():
    """On a pool of two processes, as ``rail-codesign study`` runs the NLP solves."""
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        _full_study_orderings(StudyConfig.steady_state(nt=21), pool)


def test_an_nlp_solve_of_the_study_is_the_same_in_a_worker_process():
    pytest.importorskip("cyipopt")
    from railmodels.codesign.studies import _NLPJob, _NLPRun
    cfg = StudyConfig(nt=21, horizon=0.2)
    theta = np.array([THESIS_REFERENCE_SECONDARY[n] for n in SECONDARY])
    job, run = _NLPJob("simultaneous", "S1_simultaneous", "reference", theta), _NLPRun(cfg, cfg, SECONDARY, None, 0)
    here = run(job)
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        there = pool.submit(pickle.loads(pickle.dumps(run)), pickle.loads(pickle.dumps(job))).result()
    assert there.status == here.status == "optimal" and there.extra["start"] == "reference"
    assert there.objective == here.objective and there.plant == here.plant
    assert np.array_equal(there.solution.X, here.solution.X)


@pytest.mark.slow
@pytest.mark.parametrize("cfg", [StudyConfig.steady_state(nt=41), StudyConfig.steady_state(nt=101),
                                 StudyConfig(nt=41, horizon=0.4)], ids=["quick", "default", "rest-quick"])
def test_every_case_solves_and_every_ordering_holds(cfg):
    _full_study_orderings(cfg)
