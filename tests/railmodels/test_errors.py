"""Validation of parameters and names (one check per message)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from railmodels import (
    Inertia,
    RailModelsError,
    UnknownNameError,
    bogie_7dof,
    build_model,
    car_17dof,
    composite_car,
)
from railmodels.codesign import StudyConfig


def test_errors_subclass_value_error():
    assert issubclass(RailModelsError, ValueError) and issubclass(UnknownNameError, LookupError)


def test_non_positive_physical_parameters_are_rejected():
    inertia = composite_car().inertia
    with pytest.raises(RailModelsError, match=r"Inertia.m_c must be a finite positive number \[kg\]; got -1"):
        dataclasses.replace(inertia, m_c=-1.0)
    with pytest.raises(RailModelsError, match=r"Inertia.I_tz must be a finite positive number \[kg m\^2\]"):
        Inertia(**{**dataclasses.asdict(inertia), "I_tz": 0.0})
    with pytest.raises(RailModelsError, match=r"Suspension.k_sy must be a finite positive number \[N/m\]"):
        composite_car().with_suspension(k_sy=0.0)
    with pytest.raises(RailModelsError, match=r"Suspension.c_py must be a finite number >= 0 \[N s/m\]"):
        composite_car().with_suspension(c_py=-5.0)
    with pytest.raises(RailModelsError, match=r"Contact.lam must be a finite positive number"):
        composite_car().with_contact(lam=0.0)
    geometry = composite_car().geometry
    with pytest.raises(RailModelsError, match=r"Geometry.d_yd must be a finite positive number \[m\]; got -1"):
        dataclasses.replace(geometry, d_yd=-1.0)
    with pytest.raises(RailModelsError, match=r"Geometry.h_cf must be a finite number \[m\]; got nan"):
        dataclasses.replace(geometry, h_cf=float("nan"))
    with pytest.raises(RailModelsError, match=r"speed must be a finite positive number \[m/s\]; got 0"):
        car_17dof(speed=0.0)


def test_plant_variables_are_validated_by_name_and_sign():
    m = bogie_7dof()
    with pytest.raises(UnknownNameError, match="theta keys must be among k_px, k_py, k_pz, c_px, c_py"):
        m.state_space({"k_sy": 1e5})
    with pytest.raises(RailModelsError, match=r"theta\['k_px'\] must be a finite positive number"):
        m.state_space({"k_px": -1.0})
    assert m.plant({"k_px": 2e6})["k_px"] == 2e6


def test_unknown_names_are_rejected_with_the_valid_ones():
    m = car_17dof()
    with pytest.raises(UnknownNameError, match="state name must be one of y_c, theta_c"):
        m.state_index("z_c")
    with pytest.raises(UnknownNameError, match="output name must be '<quantity>:<target>'"):
        m.output("acc:z_c")
    with pytest.raises(UnknownNameError, match="element must be one of"):
        m.element_row("sy_t3_r")
    with pytest.raises(UnknownNameError, match="part must be one of 'spring', 'damper'"):
        m.element_row("sy_t1_r", part="bump stop")
    with pytest.raises(UnknownNameError, match="variant must be one of 'passive', 'active'"):
        car_17dof(variant="semi")
    with pytest.raises(UnknownNameError, match="name must be one of '7dof', '17dof'"):
        build_model("9dof")
    assert build_model("7dof", speed=20.0).speed == 20.0


def test_comfort_records_are_validated():
    import numpy as np

    from railmodels import sperling_lateral, weighted_rms_lateral

    with pytest.raises(RailModelsError, match="t must be a 1-D array of at least 4 times"):
        sperling_lateral(np.zeros(3), np.zeros(3))
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(RailModelsError, match="a must be finite"):
        weighted_rms_lateral(t, np.full(11, np.inf))


@pytest.mark.parametrize("field, value, match", [
    ("nt", True, r"nt must be an integer number of mesh points >= 3; got True"),
    ("nt", 40.5, r"nt must be an integer number of mesh points >= 3; got 40.5"),
    ("nt", 2, r"nt must be an integer number of mesh points >= 3; got 2"),
    ("horizon", True, r"horizon must be a positive finite number \[s\]; got True"),
    ("horizon", 0.0, r"horizon must be a positive finite number \[s\]; got 0.0"),
    ("speed", -80.0, r"speed must be a positive finite number \[m/s\] or None; got -80.0"),
    ("force_bound", float("inf"), r"force_bound must be a positive finite number \[N\] or None; got inf"),
    ("force_bound_factor", True, r"force_bound_factor must be a positive finite number or None; got True"),
    ("stroke_bound", "1e-3", r"stroke_bound must be a positive finite number \[m\] or None; got '1e-3'"),
    ("stroke_bound_factor", -1, r"stroke_bound_factor must be a positive finite number or None; got -1"),
    ("min_critical_speed", float("nan"), r"min_critical_speed must be a positive finite number \[m/s\] or None"),
])
def test_study_configuration_numbers_are_validated(field, value, match):
    with pytest.raises(RailModelsError, match=match):
        StudyConfig(**{field: value})
    assert StudyConfig(nt=np.int64(41), horizon=np.float64(0.4), speed=80).nt == 41  # numpy and int values pass
