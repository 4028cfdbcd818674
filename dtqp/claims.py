r"""Checks of a backend's claim that a convex QP is infeasible or unbounded, by linear programs (HiGHS).

A backend that reports ``infeasible`` or ``unbounded`` gives no point to certify, so :func:`dtqp.solve` checks
the claim itself on the equilibrated QP ``min ½zᵀHz + fᵀz  s.t.  A_eq z = b_eq, A_in z ≤ b_in, lb ≤ z ≤ ub``:

* **infeasible**: the phase-1 LP ``min 0`` over the constraints. HiGHS finding a point whose primal residual
  (:func:`~dtqp.residuals.kkt_residuals`, relative to ``1 + max|b|``) is within ten times the feasibility
  tolerance refutes the claim; HiGHS proving the LP infeasible confirms it.
* **unbounded** (``H ⪰ 0``): the objective has no minimum on a nonempty feasible set iff there is a recession
  direction ``d`` of zero curvature with descent — ``H d = 0``, ``A_eq d = 0``, ``A_in d ≤ 0``, ``d_i ≥ 0`` where
  ``ub_i`` is finite, ``d_i ≤ 0`` where ``lb_i`` is finite, and ``fᵀ d < 0``. The LP ``min fᵀd`` over those
  directions with ``|d| ≤ 1`` has a negative optimum iff such a ``d`` exists; with a zero optimum the claim is
  refuted unless the phase-1 LP shows the set empty (then the QP is infeasible, not unbounded).

The verdict is ``True`` (confirmed), ``False`` (refuted) or ``None`` (HiGHS did not decide), with a sentence.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.optimize import OptimizeResult, linprog

from .qp import QPData
from .residuals import kkt_residuals

#: Feasibility tolerance of the checks on the equilibrated QP (HiGHS's primal feasibility tolerance).
FEASIBILITY_TOL = 1e-7
#: HiGHS settings of both LPs: its interior point method, presolve off, with crossover to a vertex.
HIGHS = {"method": "highs-ipm", "options": {"primal_feasibility_tolerance": FEASIBILITY_TOL, "presolve": False}}


def check_infeasible(qp: QPData) -> tuple[bool | None, str]:
    """Whether the constraints of ``qp`` are infeasible (see the module docstring), and why."""
    res = _phase_one(qp)
    if res.status == 2:
        return True, "HiGHS proves the constraints infeasible (phase-1 LP)"
    if res.status == 0:
        m_eq, m_in = qp.Aeq.shape[0], qp.Aineq.shape[0]
        violation = kkt_residuals(qp, res.x, np.zeros(m_eq), np.zeros(m_in), np.zeros(qp.n))[0]
        if violation <= 10 * FEASIBILITY_TOL:
            return False, (f"HiGHS found a point satisfying every constraint (relative violation {violation:.1e} on "
                           f"the equilibrated QP)")
    return None, f"the phase-1 LP did not decide ({res.message})"


def check_unbounded(qp: QPData, psd: bool) -> tuple[bool | None, str]:
    """Whether ``qp`` is unbounded below (see the module docstring), and why; ``psd``: ``H ⪰ 0`` on the whole
    space (the test needs it: with ``H`` convex only on the null space of ``A_eq`` a direction of zero curvature
    need not have ``H d = 0``)."""
    if not psd:
        return None, "not checked: H is positive semidefinite only on the feasible subspace"
    n = qp.n
    rows_eq = sp.vstack([qp.Aeq, qp.H], format="csr")
    lo = np.where(np.isfinite(qp.lb), 0.0, -1.0)
    hi = np.where(np.isfinite(qp.ub), 0.0, 1.0)
    res = linprog(np.asarray(qp.f, dtype=float), A_ub=qp.Aineq if qp.Aineq.shape[0] else None,
                  b_ub=np.zeros(qp.Aineq.shape[0]) if qp.Aineq.shape[0] else None, A_eq=rows_eq,
                  b_eq=np.zeros(rows_eq.shape[0]), bounds=np.column_stack([lo, hi]), **HIGHS)
    if res.status != 0:
        return None, f"the recession-direction LP did not decide ({res.message})"
    descent = float(res.fun)
    scale = max(1.0, float(np.max(np.abs(qp.f), initial=0.0)))
    if descent < -np.sqrt(FEASIBILITY_TOL) * scale:
        infeasible, why = check_infeasible(qp)
        if infeasible is True:
            return False, f"the constraints are infeasible: {why}"
        return True, f"a recession direction of zero curvature with f'd = {descent:.2e} < 0 (HiGHS, n = {n})"
    return False, (f"no recession direction of zero curvature descends (HiGHS: min f'd = {descent:.1e} over |d| "
                   f"<= 1): the objective is bounded below on the feasible set")


def _phase_one(qp: QPData) -> OptimizeResult:
    """HiGHS on ``min 0`` over the constraints of ``qp``."""
    m_eq, m_in = qp.Aeq.shape[0], qp.Aineq.shape[0]
    return linprog(np.zeros(qp.n), A_ub=qp.Aineq if m_in else None, b_ub=qp.bineq if m_in else None,
                   A_eq=qp.Aeq if m_eq else None, b_eq=qp.beq if m_eq else None,
                   bounds=np.column_stack([qp.lb, qp.ub]), **HIGHS)

