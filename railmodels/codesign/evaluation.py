"""Outputs along the optimal trajectory of a solved co-design case: slot forces, named outputs, index integrand.

A case's slot force is ``F_s = u`` (active), ``−c ∘ (R ξ)`` (semi-active linear damper with coefficient
``c``), ``−F_MR(ξ, y, z, u)`` (MR damper) or absent (the passive car, whose dampers sit in the model); every
named output ``C ξ + D F_s + F w + F_d w'`` and the index integrand ``rᵀ W(t) r`` (``W(t)`` with the warmup
windows of :meth:`~railmodels.codesign.cases.StudyConfig.row_windows`) follow from it; the rows ``r`` of the index are those of :func:`~railmodels.analysis.indices.index_system`, on
the augmented state (vehicle, then the comfort index's filter states) that the case was solved with.
"""
from __future__ import annotations

import numpy as np

import dtqp

from ..analysis.indices import IndexSystem, index_system
from .cases import CaseResult, PlantProblem, StudyConfig
from .mr import mr_slot_forces


def case_device(case: CaseResult) -> str:
    """What the slots of a case hold: ``active``, ``damper``, ``mr`` (simultaneous cases record it) or ``passive``
    (a QP case without controls)."""
    if "device" in case.extra:
        return case.extra["device"]
    return "passive" if case.solution is not None and case.solution.U.shape[1] == 0 else "active"


def slot_forces(lq: PlantProblem, device: str, sol: dtqp.Solution) -> np.ndarray:
    """Forces of the four slots along a solution: u (active), −c ∘ (R ξ) (damper), −F_MR (mr), none (passive,
    whose slot dampers are part of the model)."""
    if device == "damper":
        return -sol.U * (sol.X[:, :lq.model.n_states] @ lq.model.damper_velocity_map().T)
    if device == "mr":
        return mr_slot_forces(lq.model, sol.X)
    return sol.U


def slot_element_forces(cfg: StudyConfig, name: str, case: CaseResult) -> np.ndarray:
    """Forces (nt, 4) [N] of the slot elements themselves (spring and damper, ``force:<slot>``) along a case."""
    slots = PlantProblem(cfg, "active", list(case.plant)).model.control_names
    outputs = case_outputs(cfg, name, case, [f"force:{s}" for s in slots])
    return np.column_stack([outputs[f"force:{s}"][:, 0] for s in slots])


def case_outputs(cfg: StudyConfig, name: str, case: CaseResult, outputs: list[str]) -> dict[str, np.ndarray]:
    """Named outputs (``acc:y_c``, ``damper:sy_t1_r``, ...) along a case's optimal trajectory."""
    device = case_device(case)
    lq = PlantProblem(cfg, "passive" if device == "passive" else "active", list(case.plant))
    sol = case.solution
    w, wd = lq.model.disturbance(lq.track, sol.t)
    forces = slot_forces(lq, device, sol)
    res = {}
    for out in outputs:
        om = lq.model.output(out, case.plant)
        C, D, F, Fd = (np.atleast_2d(m) for m in (om.C, om.D, om.F, om.F_d))
        u = forces if forces.shape[1] else np.zeros((sol.t.size, D.shape[1]))
        res[out] = sol.X[:, :C.shape[1]] @ C.T + u @ D.T + w @ F.T + wd @ Fd.T  # MR: damper states follow ξ
    return res


def index_rows(cfg: StudyConfig, name: str, case: CaseResult) -> tuple[IndexSystem, np.ndarray]:
    """The index system of a case at its plant and the rows ``r = C ξ_a + D F_s + F w + F_d w'`` (nt, n_y) of its
    objective along the case's trajectory (``J = ∫ rᵀ W(t) r dt``)."""
    device = case_device(case)
    lq = PlantProblem(cfg, "passive" if device == "passive" else "active", list(case.plant))
    sol = case.solution
    system = index_system(lq.model, cfg.index_name, case.plant)
    w, wd = lq.model.disturbance(lq.track, sol.t)
    forces = slot_forces(lq, device, sol)
    data = system.data
    u = forces if forces.shape[1] else np.zeros((sol.t.size, data.D.shape[1]))
    r = sol.X[:, :system.n_states] @ data.C.T + u @ data.D.T + w @ data.F.T + wd @ data.F_d.T
    return system, r


def case_integrand(cfg: StudyConfig, name: str, case: CaseResult) -> np.ndarray:
    """The performance-index integrand ``rᵀ W(t) r`` along a case's trajectory (thesis Fig. 4.11)."""
    system, r = index_rows(cfg, name, case)
    rw = r * cfg.row_windows(case.solution.t, system)
    return np.einsum("ni,ij,nj->n", rw, system.data.W, r)
