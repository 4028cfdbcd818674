"""railmodels: linearized lateral rail-vehicle models for suspension co-design.

Models (:func:`bogie_7dof`, :func:`car_17dof`) give the second-order and state-space forms, exact
plant derivatives, named output maps and the thesis performance indices; :mod:`railmodels.stability`
finds critical speeds; :mod:`railmodels.track` builds periodic and random track inputs;
:mod:`railmodels.mr_damper` and :mod:`railmodels.mr_loops` model the Spencer MR damper. See
``docs/railmodels.md``.
"""

from __future__ import annotations

from .contact import klingel_wavelength, rigid_bogie_wavelength
from .errors import RailModelsError, UnknownNameError
from .indices import IndexData, PerformanceIndex, index_derivatives, index_terms, thesis_index
from .model import LateralModel, SecondOrderSystem, StateSpace, bogie_7dof, build_model, car_17dof
from .mr_damper import (
                        MRDamperParameters,
                        bouc_wen_jacobian,
                        bouc_wen_rhs,
                        mr_force,
                        mr_force_gradient,
                        mr_parameters,
                        rail_damper,
                        smooth_abs,
                        smooth_abs_error_bound,
                        spencer_1997,
)
from .mr_loops import MRLoop, MRSimulation, simulate_mr, simulate_mr_batch, steady_loop, steady_loops
from .outputs import OutputMap, stack_outputs
from .parameters import PLANT_VARIABLES, Contact, Geometry, Inertia, Suspension, Vehicle
from .simulate import Simulation, simulate
from .spectra import SPECTRA, TrackSpectrum, track_spectrum
from .stability import CriticalSpeed, Modes, SpeedSweep, critical_speed, modes, speed_sweep
from .track import PeriodicTrack, RandomTrack, disturbance, random_track
from .vehicles import (
                        STUDY_SPEED,
                        THESIS_REFERENCE_SECONDARY,
                        composite_car,
                        cooperrider_vehicle,
                        default_vehicle,
)

__all__ = [
    "RailModelsError", "UnknownNameError",
    "Inertia", "Geometry", "Suspension", "Contact", "Vehicle", "PLANT_VARIABLES",
    "composite_car", "cooperrider_vehicle", "default_vehicle", "STUDY_SPEED", "THESIS_REFERENCE_SECONDARY",
    "LateralModel", "SecondOrderSystem", "StateSpace", "bogie_7dof", "car_17dof", "build_model",
    "OutputMap", "stack_outputs", "PerformanceIndex", "IndexData", "thesis_index", "index_terms",
    "index_derivatives",
    "klingel_wavelength", "rigid_bogie_wavelength",
    "Modes", "modes", "SpeedSweep", "speed_sweep", "CriticalSpeed", "critical_speed",
    "TrackSpectrum", "track_spectrum", "SPECTRA", "PeriodicTrack", "RandomTrack", "random_track",
    "disturbance",
    "MRDamperParameters", "spencer_1997", "rail_damper", "mr_parameters", "bouc_wen_rhs",
    "bouc_wen_jacobian", "mr_force", "mr_force_gradient", "smooth_abs", "smooth_abs_error_bound",
    "MRSimulation", "simulate_mr", "simulate_mr_batch", "MRLoop", "steady_loop", "steady_loops",
    "Simulation", "simulate",
]
