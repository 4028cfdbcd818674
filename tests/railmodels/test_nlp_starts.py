"""The start of the linear-damper NLP projected from the active forces (railmodels.codesign.studies.damper_start):
inside the damper range, a TR trajectory of the damped car (every defect and the initial condition met), the
active forces reproduced where the projection is not clipped, and the same optimum as from the passive car; and
a time limit ending both NLP cases (damper and MR) with its status."""
from __future__ import annotations

import importlib.util

import numpy as np
import pytest

import dtqp
from railmodels.codesign import DAMPER_RANGE, SECONDARY, MRProblem, PlantProblem, SimultaneousProblem, StudyConfig
from railmodels.codesign.cases import solve_qp_case
from railmodels.codesign.studies import damper_start
from railmodels.vehicle import THESIS_REFERENCE_SECONDARY

THETA = [THESIS_REFERENCE_SECONDARY[n] for n in SECONDARY]


def _start(cfg):
    case = SimultaneousProblem(cfg, SECONDARY, THETA, (1e5, 1e8), "damper")
    active = solve_qp_case("olc", PlantProblem(cfg, "active", SECONDARY), THETA, cfg).solution
    return case, active, damper_start(case, active)


@pytest.mark.parametrize("cfg", [StudyConfig(nt=21, horizon=0.2), StudyConfig.steady_state(nt=21)],
                         ids=["rest", "periodic"])
def test_damper_start_is_feasible(cfg):
    case, active, start = _start(cfg)
    assert start.U.shape == active.U.shape and start.X.shape == active.X.shape
    assert np.all(start.U >= DAMPER_RANGE[0]) and np.all(start.U <= DAMPER_RANGE[1])
    t, X, P = start.t, start.X, np.ones(3)
    F = case.f(t, X, start.U, P)
    h = np.diff(t)[:, None]
    defects = X[1:] - X[:-1] - h / 2 * (F[1:] + F[:-1])
    assert np.max(np.abs(defects)) <= 1e-9 * np.max(np.abs(X))
    if cfg.initial == "rest":
        assert np.all(X[0] == 0)
    else:
        np.testing.assert_allclose(X[0], X[-1], atol=1e-9 * np.max(np.abs(X)))


def test_projection_reproduces_the_forces_it_can():
    """Where ``c = −u/v`` is inside the range and ``|v|`` well above the floor, ``−c v`` is the active force."""
    case, active, start = _start(StudyConfig(nt=21, horizon=0.2))
    v = active.X @ case.R.T
    c = -active.U / np.where(v == 0, np.inf, v)
    rms = np.sqrt(np.mean(v ** 2, axis=0))
    free = (c > 0) & (c < DAMPER_RANGE[1]) & (np.abs(v) > 0.5 * rms)
    assert free.sum() > 10
    np.testing.assert_allclose(-start.U[free] * v[free], active.U[free], rtol=1e-3)


@pytest.mark.skipif(importlib.util.find_spec("cyipopt") is None, reason="cyipopt not installed")
def test_same_optimum_as_from_the_passive_car():
    cfg = StudyConfig(nt=11, horizon=0.1, nlp_solver="ipopt")
    case, _, start = _start(cfg)
    passive = solve_qp_case("passive", PlantProblem(cfg, "passive", SECONDARY), THETA, cfg).solution
    projected = case.solve(start)
    reference = case.solve(passive, c_ref=case.lq.model.vehicle.suspension.c_sy)
    assert projected.status.is_optimal and reference.status.is_optimal, (projected.message, reference.message)
    assert abs(projected.objective - reference.objective) <= 1e-6 * abs(reference.objective)


@pytest.mark.parametrize("method", ["trust-constr", pytest.param("ipopt", marks=pytest.mark.skipif(
    importlib.util.find_spec("cyipopt") is None, reason="cyipopt not installed"))])
def test_a_time_limit_ends_the_damper_and_mr_solves_with_its_status(method):
    """``time_limit`` reaches the optimizer of both NLP cases: a limit far below one iteration's time ends the
    solve with status ``time_limit``, not with a result presented as optimal."""
    cfg = StudyConfig(nt=21, horizon=0.2)
    case, _, start = _start(cfg)
    damper = case.solve(start, method=method, time_limit=1e-6)
    mr = MRProblem(cfg, SECONDARY, THETA).solve(method=method, time_limit=1e-6)
    for sol in (damper, mr):
        assert sol.status is dtqp.Status.TIME_LIMIT, sol.message
