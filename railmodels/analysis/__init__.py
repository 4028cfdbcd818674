"""Analysis of a vehicle model: the thesis performance indices, passive simulation, modes, critical speed and
the eigenvalue stability measures with their exact plant gradients, ride comfort (Sperling, W_d), and plotting
helpers (layer: uses :mod:`railmodels.vehicle`, :mod:`railmodels.excitation`,
:mod:`railmodels.devices`)."""
from __future__ import annotations

from .comfort import (
    sperling_lateral,
    sperling_weighting,
    wd_state_space,
    wd_weighting,
    weighted_lateral,
    weighted_rms_lateral,
)
from .indices import (
    IndexData,
    IndexSystem,
    PerformanceIndex,
    index_derivatives,
    index_system,
    index_system_derivatives,
    index_terms,
    thesis_index,
)
from .simulate import Simulation, simulate
from .stability import (
    CriticalSpeed,
    EigenvalueSensitivity,
    Modes,
    SpeedSweep,
    critical_speed,
    max_real_part,
    min_damping_ratio,
    modes,
    speed_sweep,
)

__all__ = ["CriticalSpeed", "EigenvalueSensitivity", "IndexData", "IndexSystem", "Modes", "PerformanceIndex",
           "Simulation", "SpeedSweep", "critical_speed", "index_derivatives", "index_system",
           "index_system_derivatives", "index_terms", "max_real_part", "min_damping_ratio", "modes", "simulate",
           "speed_sweep", "sperling_lateral", "sperling_weighting", "thesis_index", "wd_state_space",
           "wd_weighting", "weighted_lateral", "weighted_rms_lateral"]
