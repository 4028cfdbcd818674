r"""Measures of a solved co-design case beside its index: ride comfort, forces and power, stroke, stability.

For a case solved on the study mesh ``t_0 .. t_N`` (outputs along its optimal trajectory from
:mod:`railmodels.codesign.evaluation`):

* ``terms`` — each term ``ρ_i ∫ w_i(t) r_i² dt`` of the index (eq. 4.2a / 4.1a, or the comfort index's rows
  ``wd:<acceleration>`` and ``damper:<slot>``) by the composite trapezoid rule, the quadrature of the study, so
  the terms sum to the objective (``w_i`` the row's warmup window, ``StudyConfig.row_windows``);
* ``rms_lateral_acceleration`` / ``peak_lateral_acceleration`` [m/s²] — car-body lateral acceleration at the
  floor over each bogie centre and at the car centre (``acc:y_floor_t1, y_floor_c, y_floor_t2``; the truck
  frame ``acc:y_t1`` for the 7-DOF bogie), RMS ``sqrt(∫ a² dt / T)`` by the trapezoid rule;
* ``sperling_lateral`` [-] — Sperling's ``W_z`` and ``weighted_rms_lateral`` [m/s²] — the ISO 2631-1 / EN 12299
  ``W_d``-weighted RMS of the same accelerations (:mod:`railmodels.analysis.comfort`; the record is one
  period when the study is a periodic steady state);
* ``force_bound`` [N] and ``force_bound_active`` (per actuator, the fraction of mesh nodes at the bound) when the
  actuators are bounded;
* ``peak_stroke`` [m] of each slot (the relative displacement across it); ``stroke_bound`` [m] and
  ``stroke_bound_active`` (per slot, the fraction of mesh nodes at the bound) when the strokes are bounded;
* ``peak_force`` [N] and ``rms_power`` [W] of each slot force ``F_s`` (actuator, semi-active or MR damper),
  the power ``F_s · v`` with ``v = R ξ`` the relative velocity across the slot;
* ``peak_secondary_deflection`` [m] — the largest secondary lateral spring deflection (17-DOF car);
* ``critical_speed`` [m/s] and ``min_damping_ratio`` [-] at the study speed of the designed vehicle with its
  passive elements only: actuators off for the active cases, and for the semi-active and MR cases passive
  dampers of the mean coefficient — ``c̄ = mean c(t)`` for linear dampers, the energy-equivalent
  ``c̄ = −∫ Σ F_s v dt / ∫ Σ v² dt`` for MR dampers.

With a warmup (``StudyConfig.warmup``) the measures of the record (accelerations, comfort, forces, power,
deflection) are taken over ``[warmup, T]``, the part of the horizon the index counts.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.integrate import trapezoid

from ..analysis.comfort import sperling_lateral, weighted_rms_lateral
from ..analysis.stability import critical_speed, min_damping_ratio
from .bounds import slot_strokes
from .cases import CaseResult, PlantProblem, StudyConfig
from .evaluation import case_device, case_outputs, index_rows, slot_forces

__all__ = ["FLOOR_POINTS", "case_metrics"]

#: speed range [m/s] searched for the critical speed of a designed vehicle
CRITICAL_SPEED_RANGE = (1.0, 500.0)
#: lateral acceleration outputs at the car-body floor (17-DOF car) or the frame (7-DOF bogie)
FLOOR_POINTS = {"17dof": ("acc:y_floor_t1", "acc:y_floor_c", "acc:y_floor_t2"), "7dof": ("acc:y_t1",)}


def _rms(t: np.ndarray, values: np.ndarray) -> np.ndarray:
    return np.sqrt(trapezoid(values ** 2, t, axis=0) / (t[-1] - t[0]))


def _passive_equivalent(cfg: StudyConfig, device: str, case: CaseResult, forces: np.ndarray,
                        velocity: np.ndarray, keep: np.ndarray) -> tuple[Any, dict[str, float]]:
    """The designed vehicle with passive elements only, and its plant values (see the module docstring), from the
    record ``keep`` (nt,) of the mesh nodes (``forces``, ``velocity`` on those nodes)."""
    plant = dict(case.plant)
    if device in ("active", "passive"):
        return cfg.vehicle_model("active" if device == "active" else "passive"), plant
    model = cfg.vehicle_model("passive")
    slot_damping = "c_sy" if cfg.model == "17dof" else "c_py"
    t = case.solution.t[keep]
    if device == "damper":
        plant[slot_damping] = float(np.mean(trapezoid(case.solution.U[keep], t, axis=0)) / (t[-1] - t[0]))
    else:
        plant[slot_damping] = float(-trapezoid(np.sum(forces * velocity, axis=1), t)
                                    / max(trapezoid(np.sum(velocity ** 2, axis=1), t), 1e-300))
    return model, plant


def _bound_measures(name: str, bound: float, values: np.ndarray, slots: Sequence[str]) -> dict[str, Any]:
    """``{name: bound, name_active: per slot, the fraction of nodes where |value| is at the bound}``."""
    at_bound = np.abs(values) >= bound * (1 - 1e-6)
    return {name: bound, f"{name}_active": dict(zip(slots, map(float, np.mean(at_bound, axis=0))))}


def case_metrics(cfg: StudyConfig, name: str, case: CaseResult) -> dict[str, Any]:
    """The measures of the module docstring for one solved case (``case.solution`` must be set)."""
    sol = case.solution
    t = sol.t
    device = case_device(case)
    lq = PlantProblem(cfg, "passive" if device == "passive" else "active", list(case.plant))
    system, rows = index_rows(cfg, name, case)
    window, row_windows = cfg.objective_window(t), cfg.row_windows(t, system)
    floor = FLOOR_POINTS[cfg.model]
    slots = lq.model.control_names if device != "passive" else ()
    deflections = tuple(n for n in lq.model.output_names if n.startswith("defl:sy_")) if cfg.model == "17dof" else ()
    outputs = case_outputs(cfg, name, case, [*floor, *deflections])
    periodic = cfg.initial == "periodic"
    keep = window > 0                                  # the record the index counts: [warmup, T]
    t_all, t = t, t[keep]
    acc = np.column_stack([outputs[o][keep, 0] for o in floor])
    metrics: dict[str, Any] = {
        "terms": {o: float(w * trapezoid(row_windows[:, i] * rows[:, i] ** 2, t_all))
                  for i, (o, w) in enumerate(zip(system.row_names, np.diag(system.data.W)))},
        "rms_lateral_acceleration": dict(zip(floor, map(float, _rms(t, acc)))),
        "peak_lateral_acceleration": dict(zip(floor, map(float, np.max(np.abs(acc), axis=0)))),
        "sperling_lateral": dict(zip(floor, map(float, np.atleast_1d(sperling_lateral(t, acc, periodic=periodic))))),
        "weighted_rms_lateral": dict(zip(floor, map(float, np.atleast_1d(
            weighted_rms_lateral(t, acc, periodic=periodic))))),
    }
    forces = velocity = np.zeros((t.size, 0))
    if slots:
        velocity = sol.X[keep, :lq.model.n_states] @ lq.model.damper_velocity_map().T
        forces = slot_forces(lq, device, sol)[keep]
        metrics["peak_force"] = dict(zip(slots, map(float, np.max(np.abs(forces), axis=0))))
        metrics["rms_power"] = dict(zip(slots, map(float, _rms(t, forces * velocity))))
        if cfg.force_bound is not None and device == "active":
            metrics.update(_bound_measures("force_bound", cfg.force_bound, forces, slots))
        strokes = slot_strokes(lq.model.damper_displacement_map(), sol.X[keep])
        metrics["peak_stroke"] = dict(zip(slots, map(float, np.max(np.abs(strokes), axis=0))))
        if cfg.stroke_bound is not None:
            metrics.update(_bound_measures("stroke_bound", cfg.stroke_bound, strokes, slots))
    if deflections:
        metrics["peak_secondary_deflection"] = float(max(np.max(np.abs(outputs[d][keep])) for d in deflections))
    model, plant = _passive_equivalent(cfg, device, case, forces, velocity, keep)
    crit = critical_speed(model, plant, v_max=CRITICAL_SPEED_RANGE[1], v_min=CRITICAL_SPEED_RANGE[0])
    metrics["critical_speed"] = crit.speed if crit.found else None
    metrics["critical_speed_message"] = crit.message
    metrics["min_damping_ratio"] = min_damping_ratio(model, plant).value
    metrics["stability_model"] = {"variant": model.variant, "plant": plant}
    return metrics
