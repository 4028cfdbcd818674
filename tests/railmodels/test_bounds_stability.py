"""Physical plant bounds and the stability constraint of nested co-design (issue 13)."""
from __future__ import annotations

import numpy as np
import pytest

from railmodels.codesign import (
    SECONDARY,
    MRProblem,
    StudyConfig,
    check_orderings,
    secondary_study,
)
from railmodels.codesign.bounds import PhysicalLimits, physical_bounds, plant_bounds
from railmodels.codesign.studies import stability_constraint
from railmodels.errors import RailModelsError
from railmodels.vehicle import composite_car
from railmodels.vehicle.parameters import STANDARD_GRAVITY


def test_physical_bounds_follow_their_derivation():
    car = composite_car()
    lim = PhysicalLimits()
    b = physical_bounds(car, lim)
    m = car.inertia.m_c
    # the car body sags between the window's ends on four springs, and its lateral offset under a_q fills c_y
    assert m * STANDARD_GRAVITY / (4 * b["k_sz"][0]) == pytest.approx(lim.sag[1])
    assert m * STANDARD_GRAVITY / (4 * b["k_sz"][1]) == pytest.approx(lim.sag[0])
    assert m * lim.lateral_acceleration / (4 * b["k_sy"][0]) == pytest.approx(lim.lateral_clearance)
    assert np.sqrt(4 * b["k_sy"][1] / m) / (2 * np.pi) == pytest.approx(lim.sway_frequency)
    g = car.geometry
    torque = 2 * b["k_sx"][1] * g.d_s ** 2 * g.l / lim.curve_radius
    assert torque / (2 * g.b * car.contact.axle_load / 2) == pytest.approx(lim.rotational_resistance)
    with pytest.raises(RailModelsError, match="derived for the secondary plant"):
        plant_bounds("physical", car, ("k_px", "k_py"))
    with pytest.raises(RailModelsError, match="bounds must be one of thesis, physical"):
        StudyConfig(bounds="loose")


def test_physical_study_gives_bound_limited_plants_with_finite_critical_speeds():
    cfg = StudyConfig.steady_state(nt=41, bounds="physical")
    cases = secondary_study(cfg, nlp=False)
    lo, hi = cfg.plant_box(SECONDARY)
    theta = np.array(list(cases["S1_nested"].plant.values()))
    assert np.all(theta >= lo * (1 - 1e-9)) and np.all(theta <= hi * (1 + 1e-9))
    assert cases["S1_nested"].certified and np.isfinite(cases["S1_nested"].extra["metrics"]["critical_speed"])
    check = {c["ordering"]: c for c in check_orderings(cases)}
    assert check["S1_nested <= S4"]["holds"] is None and "outside the physical plant box" in check["S1_nested <= S4"]["reason"]


@pytest.mark.parametrize("bounds", ["thesis", "physical"])
def test_the_mr_case_is_bounded_by_the_study_box(bounds):
    """The MR case (S3) takes its plant bounds from the study's box by default (as the study passes the box to
    S1 simultaneous and S2): with ``--bounds physical`` an MR design in the thesis box would be a plant no one can
    build."""
    cfg = StudyConfig.steady_state(nt=11, bounds=bounds)
    lo, hi = cfg.plant_box(SECONDARY)
    theta = np.array([3e5, 3e5, 7e5])
    case = MRProblem(cfg, SECONDARY, theta)
    assert np.allclose(case.p_bounds[0] * theta, lo) and np.allclose(case.p_bounds[1] * theta, hi)


def test_stability_constraint_gradient_matches_finite_differences():
    cfg = StudyConfig()
    con = stability_constraint(cfg, SECONDARY, 120.0)
    s = np.log([3.0e5, 1.97e5, 6.87e5])
    grad = con["jac"](s)[0]
    step = 1e-4  # in log θ: central differences, truncation O(step²) far below the eigenvalue rounding / step
    fd = np.array([(con["fun"](s + h)[0] - con["fun"](s - h)[0]) / (2 * step) for h in step * np.eye(3)])
    assert grad == pytest.approx(fd, rel=1e-5, abs=1e-9 * np.max(np.abs(fd)))


def test_nested_codesign_meets_the_stability_constraint():
    cfg = StudyConfig.steady_state(nt=41, min_critical_speed=150.0)
    nested = secondary_study(cfg, nlp=False)["S1_nested"]
    assert nested.extra["stability_constraint"]["met"] and nested.certified
    assert nested.extra["metrics"]["critical_speed"] >= 150.0
