r"""Plant bounds of the co-design studies: the thesis box and bounds derived from what a car must do.

``"thesis"``: every stiffness in ``STIFFNESS_BOUNDS = [1e5, 1e8]`` N/m (thesis chapter 4).

``"physical"`` (secondary plant ``k_sx, k_sy, k_sz``, per spring; the car body of mass ``m_c`` rests on four
secondary springs, two per bogie, at lateral semi-spacing ``d_s``; bogie centres ``±l``; wheelbase ``2b``;
static wheel load ``Q_0``), from the limits of :class:`PhysicalLimits`:

* ``k_sz`` — static sag ``δ = m_c g / (4 k_sz)`` within ``[δ_min, δ_max]``:
  ``k_sz ∈ [m_c g / (4 δ_max),  m_c g / (4 δ_min)]``;
* ``k_sy`` — lower: under the quasi-static lateral acceleration ``a_q`` of a curve with cant deficiency the
  car body stays inside its lateral clearance ``c_y``, ``m_c a_q / (4 k_sy) ≤ c_y``; upper: the car body's
  lateral suspension frequency ``sqrt(4 k_sy / m_c) / (2π) ≤ f_y,max`` keeps it isolated from the bogies
  (a rigid connection, the thesis' 1e8, passes every bogie motion to the body);
* ``k_sx`` — upper: in a curve of radius ``R`` a bogie yaws by ``ψ = l / R`` against the car body, and the
  secondary springs resist with ``M = 2 k_sx d_s² ψ``; the bogie rotational-resistance factor
  ``X = M / (2b Q_0)`` must not exceed ``X_max``, so ``k_sx ≤ X_max 2b Q_0 R / (2 d_s² l)``; lower: the thesis'
  ``1e5`` N/m (longitudinal forces are assumed carried by traction rods, so no stiffness is needed for them).

Stroke bounds (the thesis' state bounds "based on simulations of the passive system"): the relative displacement
``x_s = P_s ξ`` across every slot (actuator or damper stroke, :meth:`LateralModel.damper_displacement_map`) is
held within ``|x_s| ≤ s_max`` at every node by two linear path inequalities, :func:`stroke_constraints`; the
study derives ``s_max`` as a factor times the largest stroke of the passive reference car on the study mesh.

The limits' provenance follows ``rail-params.md``: [R] recalled engineering practice, [A] an assumption; each
is a field of :class:`PhysicalLimits` so that a study can use its own.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from ..errors import RailModelsError
from ..vehicle.parameters import STANDARD_GRAVITY, Vehicle

__all__ = ["BOUND_SETS", "STIFFNESS_BOUNDS", "PhysicalLimits", "physical_bounds", "plant_bounds", "slot_strokes",
           "stroke_constraints"]

BOUND_SETS = ("thesis", "physical")
#: Plant bounds [N/m] of the thesis (its optima sit at about 1e8, its upper bound).
STIFFNESS_BOUNDS = (1e5, 1e8)


@dataclass(frozen=True)
class PhysicalLimits:
    """Limits the ``"physical"`` plant bounds are derived from (module docstring)."""

    sag: tuple[float, float] = (0.05, 0.25)
    """static secondary sag window δ_min, δ_max [m] ([R]: coil and air-spring passenger bogies)"""
    lateral_acceleration: float = 1.0
    """quasi-static lateral acceleration a_q of a curve with cant deficiency [m/s²] ([R]: ~150 mm deficiency)"""
    lateral_clearance: float = 0.04
    """car-body lateral clearance to the bump stops c_y [m] ([A])"""
    sway_frequency: float = 1.5
    """largest car-body lateral suspension frequency f_y,max [Hz] ([A]: below the 0.5-2 Hz band of the W_d peak)"""
    curve_radius: float = 250.0
    """reference curve radius R [m] ([A])"""
    rotational_resistance: float = 0.1
    """largest bogie rotational-resistance factor X_max [-] ([R]: the EN 14363 / UIC 530-2 limit)"""


def physical_bounds(vehicle: Vehicle, limits: PhysicalLimits | None = None) -> dict[str, tuple[float, float]]:
    """``{k_sx, k_sy, k_sz: (lo, hi)}`` [N/m] of the car ``vehicle`` (module docstring)."""
    lim = limits or PhysicalLimits()
    m, g = vehicle.inertia.m_c, STANDARD_GRAVITY
    geo = vehicle.geometry
    q0 = vehicle.contact.axle_load / 2
    k_sx_max = lim.rotational_resistance * 2 * geo.b * q0 * lim.curve_radius / (2 * geo.d_s ** 2 * geo.l)
    bounds = {"k_sx": (STIFFNESS_BOUNDS[0], k_sx_max),
              "k_sy": (m * lim.lateral_acceleration / (4 * lim.lateral_clearance),
                       m * (2 * np.pi * lim.sway_frequency) ** 2 / 4),
              "k_sz": (m * g / (4 * lim.sag[1]), m * g / (4 * lim.sag[0]))}
    empty = {k: v for k, v in bounds.items() if not v[0] < v[1]}
    if empty:
        raise RailModelsError(f"the physical limits must leave a non-empty box; got {empty} from {asdict(lim)}")
    return {k: (float(lo), float(hi)) for k, (lo, hi) in bounds.items()}


def plant_bounds(bounds: str, vehicle: Vehicle, plant: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` arrays [N/m] of the plant variables ``plant`` under the bound set ``bounds``."""
    if bounds not in BOUND_SETS:
        raise RailModelsError(f"bounds must be one of {', '.join(BOUND_SETS)}; got {bounds!r}")
    if bounds == "thesis":
        return np.full(len(plant), STIFFNESS_BOUNDS[0]), np.full(len(plant), STIFFNESS_BOUNDS[1])
    table = physical_bounds(vehicle)
    missing = [p for p in plant if p not in table]
    if missing:
        raise RailModelsError(f"bounds='physical' is derived for the secondary plant {', '.join(table)}; got plant "
                              f"variables {missing} (use bounds='thesis')")
    return np.array([table[p][0] for p in plant]), np.array([table[p][1] for p in plant])


def stroke_constraints(stroke_map: np.ndarray, n_states: int, bound: float) -> list[dict]:
    """The linear path inequalities ``±S ξ ≤ s_max`` of an LQ or NLP problem with ``n_states`` states whose first
    ``stroke_map.shape[1]`` are the vehicle's (``S`` = ``stroke_map`` padded with zero columns for the states after
    them, e.g. filter or damper states), in the problem-file form of :class:`dtqp.LQProblem`.

    Parameters
    ----------
    stroke_map : ``(n_slots, n_vehicle_states)`` slot strokes ``x_s = P_s ξ`` [m]
        (:meth:`~railmodels.vehicle.model.LateralModel.damper_displacement_map`).
    n_states : states of the problem (``≥ n_vehicle_states``).
    bound : ``s_max`` [m], positive.
    """
    if not (np.isfinite(bound) and bound > 0):
        raise RailModelsError(f"the stroke bound must be a positive length [m]; got {bound!r}")
    m, nv = stroke_map.shape
    if n_states < nv:
        raise RailModelsError(f"n_states must be at least the {nv} vehicle states of the stroke map; got {n_states}")
    S = np.hstack([stroke_map, np.zeros((m, n_states - nv))])
    b = np.full((m, 1), float(bound))
    return [{"terms": [{"var": "x", "coef": S}], "b": b}, {"terms": [{"var": "x", "coef": -S}], "b": b}]


def slot_strokes(stroke_map: np.ndarray, X: np.ndarray) -> np.ndarray:
    """``(nt, n_slots)`` strokes [m] along states ``X (nt, ≥ n_vehicle_states)`` (the vehicle's states first)."""
    return X[:, :stroke_map.shape[1]] @ stroke_map.T
