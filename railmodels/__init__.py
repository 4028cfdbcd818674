"""railmodels: linearized lateral rail-vehicle models for suspension co-design.

Layers, each using only those before it (``docs/architecture.md``):

* :mod:`railmodels.excitation` — periodic and random track inputs; :mod:`railmodels.devices` — the Spencer MR
  damper;
* :mod:`railmodels.vehicle` — parameters, catalog, topology, contact, the 7-DOF bogie and 17-DOF car models
  (:func:`bogie_7dof`, :func:`car_17dof`) with exact plant derivatives and named outputs;
* :mod:`railmodels.analysis` — performance indices, passive simulation, stability, plots;
* :mod:`railmodels.codesign` — the thesis co-design studies (nested QP and simultaneous NLP cases);
* :mod:`railmodels.cli` — the ``rail-codesign`` command line.

This module re-exports the public names of the model layers; the co-design API is
:mod:`railmodels.codesign`. See ``docs/railmodels.md``.
"""

from __future__ import annotations

from .analysis import (
    CriticalSpeed,
    EigenvalueSensitivity,
    IndexData,
    IndexSystem,
    Modes,
    PerformanceIndex,
    Simulation,
    SpeedSweep,
    critical_speed,
    index_derivatives,
    index_system,
    index_system_derivatives,
    index_terms,
    max_real_part,
    min_damping_ratio,
    modes,
    simulate,
    speed_sweep,
    sperling_lateral,
    sperling_weighting,
    thesis_index,
    wd_state_space,
    wd_weighting,
    weighted_lateral,
    weighted_rms_lateral,
)
from .devices import (
    MRDamperParameters,
    MRLoop,
    MRSimulation,
    bouc_wen_jacobian,
    bouc_wen_rhs,
    mr_force,
    mr_force_gradient,
    mr_parameters,
    rail_damper,
    simulate_mr,
    simulate_mr_batch,
    smooth_abs,
    smooth_abs_error_bound,
    spencer_1997,
    steady_loop,
    steady_loops,
)
from .errors import RailModelsError, UnknownNameError
from .excitation import SPECTRA, PeriodicTrack, RandomTrack, TrackSpectrum, disturbance, random_track, track_spectrum
from .vehicle import (
    PLANT_VARIABLES,
    STUDY_SPEED,
    THESIS_REFERENCE_SECONDARY,
    Contact,
    Geometry,
    Inertia,
    LateralModel,
    OutputMap,
    SecondOrderSystem,
    StateSpace,
    Suspension,
    Vehicle,
    bogie_7dof,
    build_model,
    car_17dof,
    composite_car,
    cooperrider_vehicle,
    default_vehicle,
    klingel_wavelength,
    rigid_bogie_wavelength,
    stack_outputs,
)

__all__ = [
    "RailModelsError", "UnknownNameError",
    "Inertia", "Geometry", "Suspension", "Contact", "Vehicle", "PLANT_VARIABLES",
    "composite_car", "cooperrider_vehicle", "default_vehicle", "STUDY_SPEED", "THESIS_REFERENCE_SECONDARY",
    "LateralModel", "SecondOrderSystem", "StateSpace", "bogie_7dof", "car_17dof", "build_model",
    "OutputMap", "stack_outputs", "PerformanceIndex", "IndexData", "thesis_index", "index_terms",
    "index_derivatives", "IndexSystem", "index_system", "index_system_derivatives",
    "klingel_wavelength", "rigid_bogie_wavelength",
    "Modes", "modes", "SpeedSweep", "speed_sweep", "CriticalSpeed", "critical_speed",
    "EigenvalueSensitivity", "max_real_part", "min_damping_ratio",
    "sperling_lateral", "sperling_weighting", "wd_state_space", "wd_weighting", "weighted_lateral",
    "weighted_rms_lateral",
    "TrackSpectrum", "track_spectrum", "SPECTRA", "PeriodicTrack", "RandomTrack", "random_track",
    "disturbance",
    "MRDamperParameters", "spencer_1997", "rail_damper", "mr_parameters", "bouc_wen_rhs",
    "bouc_wen_jacobian", "mr_force", "mr_force_gradient", "smooth_abs", "smooth_abs_error_bound",
    "MRSimulation", "simulate_mr", "simulate_mr_batch", "MRLoop", "steady_loop", "steady_loops",
    "Simulation", "simulate",
]
