"""A study without the start-up transient on random tracks: a warmup interval left out of the index
(``StudyConfig.warmup``), the window edge on a mesh node, the slot-force rows weighted over the whole horizon."""
from __future__ import annotations

import argparse

import numpy as np
import pytest
from scipy.integrate import trapezoid

import dtqp
from railmodels.analysis.indices import index_system
from railmodels.cli import main
from railmodels.cli.options import add_study_options, config_from_args, study_data
from railmodels.codesign import SECONDARY, PlantProblem, StudyConfig, plant_study
from railmodels.errors import RailModelsError
from railmodels.vehicle import THESIS_REFERENCE_SECONDARY

THETA_REF = np.array([THESIS_REFERENCE_SECONDARY[n] for n in SECONDARY])


@pytest.mark.parametrize("index", ["thesis", "comfort"])
@pytest.mark.parametrize("variant", ["active", "passive"])
def test_objective_is_the_integral_over_the_window(index, variant):
    """``J = Σ_index rows ρ_i ∫_{t_w}^T r_i² dt + Σ_slot forces ρ_j ∫_0^T r_j² dt`` by the trapezoid rule on the
    nodes, computed from the solution (the rows ``r = C ξ + D u + F w + F_d w'`` of the index system)."""
    cfg = StudyConfig(track="ore-high", horizon=1.0, nt=51, warmup=0.2, index=index)
    case = PlantProblem(cfg, variant, SECONDARY)
    sol = dtqp.solve(case(THETA_REF)[0], nt=cfg.nt, defects="TR", quadrature="CTR")
    assert sol.success
    system = index_system(case.model, cfg.index_name, case.theta_dict(THETA_REF))
    w, wd = case.model.disturbance(case.track, sol.t)
    U = sol.U if sol.U.shape[1] else np.zeros((sol.t.size, system.data.D.shape[1]))
    d = system.data
    r = sol.X @ d.C.T + U @ d.D.T + w @ d.F.T + wd @ d.F_d.T
    after = sol.t >= cfg.warmup - 1e-12
    rho = np.diag(d.W)
    expected = sum(rho[i] * (trapezoid(r[:, i] ** 2, sol.t) if force else
                             trapezoid(r[after, i] ** 2, sol.t[after])) for i, force in enumerate(system.force_rows))
    assert sol.objective == pytest.approx(expected, rel=1e-9)
    # the window matters: the index rows over the warm-up are left out
    full = sum(rho[i] * trapezoid(r[:, i] ** 2, sol.t) for i in range(r.shape[1]))
    assert full > expected * (1 + 1e-6)


def test_a_random_track_case_runs_over_ten_seconds_without_its_first_two():
    cfg = StudyConfig(track="ore-high", horizon=10.0, nt=51, warmup=2.0, index="comfort")
    cases = plant_study(cfg, SECONDARY, THETA_REF, {"passive": "S5", "olc": "S4"}, nlp=False)
    for name, case in cases.items():
        assert case.status == "optimal", name
        m = case.extra["metrics"]
        assert sum(m["terms"].values()) == pytest.approx(case.objective, rel=1e-9)
        assert all(v > 0 for v in m["weighted_rms_lateral"].values())
    assert cases["S4"].objective < cases["S5"].objective
    data = study_data(cfg, cases, "S", 0.0)
    assert data["warmup"] == 2.0 and data["horizon"] == 10.0 and data["index"]["name"] == "comfort"
    assert data["index"]["weights"]["damper:sy_t1_r"] == pytest.approx(1e-6, rel=1e-12)


def test_cli_options_reach_the_configuration():
    parser = argparse.ArgumentParser()
    add_study_options(parser)
    args = parser.parse_args(["--track", "ore-high", "--horizon", "10", "--warmup", "2", "--index", "comfort"])
    cfg = config_from_args(args)
    assert (cfg.warmup, cfg.horizon, cfg.initial, cfg.index_name) == (2.0, 10.0, "rest", "comfort")
    assert config_from_args(parser.parse_args([])).index_name == "4.2a"
    assert config_from_args(parser.parse_args([]), model="7dof").index_name == "4.1a"


@pytest.mark.parametrize("kwargs, match", [
    ({"warmup": -1.0}, r"warmup must satisfy 0 <= warmup < horizon = 1 s; got -1 s"),
    ({"warmup": 1.0}, r"warmup must satisfy 0 <= warmup < horizon = 1 s; got 1 s"),
    ({"warmup": float("nan")}, r"warmup must be a finite time \[s\]; got nan"),
    ({"warmup": 0.105}, r"warmup must be a node of the study mesh \(a multiple of h = horizon / \(nt - 1\) = 0.01 s\)"
                        r".*got 0.105 s between the nodes 0.1 and 0.11 s"),
    ({"warmup": 0.1, "initial": "periodic", "horizon": 0.3125},
     r"warmup must be 0 for initial='periodic' \(the steady state has no start-up transient\); got 0.1 s"),
])
def test_warmup_is_validated(kwargs, match):
    with pytest.raises(RailModelsError, match=match):
        StudyConfig(**kwargs)


def test_an_off_node_warmup_is_refused_on_the_command_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["study", "--track", "ore-high", "--horizon", "1", "--nt", "11", "--warmup", "0.15", "--quiet",
              "--out", str(tmp_path / "out")])
    assert exc.value.code == 2 and "warmup must be a node of the study mesh" in capsys.readouterr().err


def test_derived_bounds_come_from_the_passive_peaks_after_the_warmup():
    """The force and stroke bounds scale the passive reference's peaks over the objective's window: the start-up
    transient from rest (before the warmup) does not set them."""
    from railmodels.codesign.bounds import slot_strokes
    from railmodels.codesign.evaluation import slot_element_forces
    cfg = StudyConfig(horizon=2.0, nt=81, warmup=1.0, initial="rest", force_bound_factor=1.0,
                      stroke_bound_factor=2.0)  # the periodic track from rest: the first second peaks higher
    cases = plant_study(cfg, SECONDARY, THETA_REF, {"passive": "S5", "olc": "S4"}, nlp=False, metrics=False)
    reference = cases["S5"]
    after = reference.solution.t >= cfg.warmup - 1e-12
    forces = np.abs(slot_element_forces(cfg, "S5", reference))
    strokes = np.abs(slot_strokes(PlantProblem(cfg, "passive", SECONDARY).model.damper_displacement_map(),
                                  reference.solution.X))
    assert cases["S4"].extra["force_bound"] == pytest.approx(forces[after].max(), rel=1e-12)
    assert cases["S4"].extra["stroke_bound"] == pytest.approx(2.0 * strokes[after].max(), rel=1e-12)
    assert forces.max() > forces[after].max() * (1 + 1e-2)  # the transient's peaks would have set other bounds
    assert strokes.max() > strokes[after].max() * (1 + 1e-2)
