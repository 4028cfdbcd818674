"""Stroke bounds (the thesis' state bounds from the passive simulation): the relative displacement across every
slot stays within the bound in the QP and NLP cases, the study derives the bound from the passive reference,
the metrics report where it is active, and bad values are rejected."""
from __future__ import annotations

import numpy as np
import pytest

import dtqp
from railmodels.codesign import SECONDARY, PlantProblem, SimultaneousProblem, StudyConfig, secondary_study
from railmodels.codesign.bounds import slot_strokes
from railmodels.errors import RailModelsError

THETA = [3e5, 1.97e5, 6.87e5]


def _passive_peak(cfg: StudyConfig) -> tuple[float, np.ndarray]:
    problem, _ = PlantProblem(cfg, "passive", SECONDARY)(THETA)
    ref = dtqp.solve(problem, nt=cfg.nt, defects="TR", quadrature="CTR")
    S = PlantProblem(cfg, "active", SECONDARY).model.damper_displacement_map()
    return float(np.max(np.abs(slot_strokes(S, ref.X)))), S


def test_qp_strokes_stay_within_a_bound_that_binds():
    cfg = StudyConfig.steady_state(nt=41)
    peak, S = _passive_peak(cfg)
    free, _ = PlantProblem(cfg, "active", SECONDARY)(THETA)
    unbounded = dtqp.solve(free, nt=cfg.nt, defects="TR", quadrature="CTR")
    assert np.max(np.abs(slot_strokes(S, unbounded.X))) > peak      # the free optimum strokes beyond the passive car
    bounded_cfg = StudyConfig.steady_state(nt=41, stroke_bound=peak)
    problem, _ = PlantProblem(bounded_cfg, "active", SECONDARY)(THETA)
    sol = dtqp.solve(problem, nt=cfg.nt, defects="TR", quadrature="CTR")
    strokes = np.abs(slot_strokes(S, sol.X))
    assert sol.certificate.certified and np.max(strokes) <= peak * (1 + 1e-8)
    assert np.max(strokes) >= peak * (1 - 1e-6)                      # active: the bound costs index
    assert sol.objective > unbounded.objective


def test_nlp_strokes_stay_within_the_bound():
    """S2 with a stroke bound below its free optimum's strokes: optimal (the linear rows are scaled to their size,
    so IPOPT's bound relaxation does not leave them violated), strokes at the bound and not beyond."""
    cfg = StudyConfig.steady_state(nt=21, stroke_bound=5e-4)
    case = SimultaneousProblem(cfg, SECONDARY, THETA, cfg.plant_box(SECONDARY), "damper")
    assert len(case.problem().inequality) == 2
    passive, _ = PlantProblem(StudyConfig.steady_state(nt=21), "passive", SECONDARY)(THETA)
    sol = case.solve(dtqp.solve(passive, nt=21, defects="TR", quadrature="CTR"), c_ref=5e4)
    strokes = np.abs(slot_strokes(case.lq.model.damper_displacement_map(), sol.X))
    assert sol.status.value == "optimal"
    assert 5e-4 * (1 - 1e-6) <= np.max(strokes) <= 5e-4 * (1 + 1e-6)


def test_study_derives_the_bound_from_the_passive_car_and_reports_it():
    cfg = StudyConfig.steady_state(nt=21, stroke_bound_factor=1.0)
    peak, S = _passive_peak(StudyConfig.steady_state(nt=21))
    cases = secondary_study(cfg, nlp=False)
    for name in ("S4", "S1_nested"):
        case = cases[name]
        assert case.extra["stroke_bound"] == pytest.approx(peak, rel=1e-12)
        m = case.extra["metrics"]
        assert m["stroke_bound"] == pytest.approx(peak, rel=1e-12)
        assert max(m["peak_stroke"].values()) <= peak * (1 + 1e-8)
        assert set(m["stroke_bound_active"]) == set(m["peak_stroke"])
    assert "stroke_bound" not in cases["S5"].extra


@pytest.mark.parametrize("field, value", [("stroke_bound", 0.0), ("stroke_bound", -1e-3),
                                          ("stroke_bound_factor", float("nan")), ("stroke_bound", "1")])
def test_bad_stroke_bounds_are_rejected(field, value):
    with pytest.raises(RailModelsError, match=field):
        StudyConfig(**{field: value})
