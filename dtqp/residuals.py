r"""Residuals of a point of a QP (:class:`~dtqp.qp.QPData`), which the certificate, the backends and the NLP path
share; functions of the QP and the point alone.

* :func:`kkt_residuals` — relative primal residual ``max(|A_eq z − b_eq|, (A_in z − b_in)⁺, (lb − z)⁺,
  (z − ub)⁺) / (1 + max|b|)``; dual residual ``|H z + f + A_eqᵀ y + A_inᵀ λ + μ|`` plus the sign violations of
  ``λ, μ⁺, μ⁻``, relative to ``1 +`` the largest term; complementarity gap ``Σ|λ_i s_i| + Σ|μ⁺(ub − z)| +
  Σ|μ⁻(z − lb)|`` relative to ``1 + |objective|`` (multipliers in the :mod:`dtqp.qp` convention);
* :func:`user_residual` — the largest constraint-by-constraint relative violation in the user's units: row
  ``i`` relative to ``Σ_j |a_ij| s_j + |b_i|``, a bound relative to ``max(|bound|, s_j)``, with ``s_j``
  (:func:`component_scale`) the magnitude of the variable's component over the mesh (the largest ``|z|`` and
  finite ``|lb|, |ub|`` of, e.g., state 1 at every node; components from :func:`component_ids`).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .qp import QPData


def component_ids(layout: object, n: int) -> NDArray[np.intp]:
    """For every entry of ``z``, the index of its variable component (control ``k`` at every node and midpoint,
    state ``k`` at every node, each parameter; phases of a multiphase layout separately); ``-1`` elsewhere."""
    ids = np.full(n, -1, dtype=np.intp)
    phases = getattr(layout, "phases", None)
    offsets = getattr(layout, "offsets", None)
    parts = list(zip(phases, offsets)) if phases is not None else [(layout, 0)]
    next_id = 0
    for lay, off in parts:
        blocks = [(lay.u, lay.um), (lay.x,)]
        for group in blocks:
            for k in range(group[0].shape[1]):
                for index in group:
                    if index.size:
                        ids[index[:, k] + off] = next_id
                next_id += 1
        for j in np.asarray(lay.p).ravel():
            ids[j + off] = next_id
            next_id += 1
    return ids


def component_scale(qp: QPData, z: NDArray, components: NDArray | None, bounds: bool = True) -> NDArray:
    """``s_j``: the largest ``|z|`` and (``bounds``) finite ``|lb|`` and ``|ub|`` over the component of entry
    ``j``."""
    with np.errstate(invalid="ignore"):
        entry = np.abs(z) if not bounds else np.max(np.abs(np.vstack([
            z, np.where(np.isfinite(qp.lb), qp.lb, 0.0), np.where(np.isfinite(qp.ub), qp.ub, 0.0)])), axis=0)
    if components is None or components.size != entry.size:
        return entry
    scale = entry.copy()
    grouped = components >= 0
    if np.any(grouped):
        top = np.zeros(int(components.max()) + 1)
        np.maximum.at(top, components[grouped], entry[grouped])
        scale[grouped] = top[components[grouped]]
    return scale


def _ratio(violation: NDArray, magnitude: NDArray) -> float:
    """``max(violation / magnitude)`` with ``0 / 0 = 0`` (a violation of a zero-magnitude constraint is ``inf``)."""
    if violation.size == 0:
        return 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(violation > 0, violation / magnitude, 0.0)
    r = np.where(np.isnan(r), np.inf, r)
    return float(np.max(r, initial=0.0))


def user_residual(qp: QPData, z: NDArray, components: NDArray | None = None) -> float:
    """The largest relative constraint violation of ``z`` in the user's units (see the module docstring):
    rows relative to ``Σ_j |a_ij| s_j + |b_i|``, bounds relative to ``max(|bound|, s_j)``; ``inf`` for a
    non-finite point."""
    if not np.all(np.isfinite(z)):
        return float("inf")
    s = component_scale(qp, z, components)
    parts = [0.0]
    for A, b, equality in ((qp.Aeq, qp.beq, True), (qp.Aineq, qp.bineq, False)):
        if A.shape[0] == 0:
            continue
        r = A @ z - b
        violation = np.abs(r) if equality else np.maximum(r, 0.0)
        magnitude = abs(A) @ s + np.abs(b)
        parts.append(_ratio(violation, magnitude))
    with np.errstate(invalid="ignore"):
        lo = np.where(np.isfinite(qp.lb), qp.lb - z, 0.0)
        hi = np.where(np.isfinite(qp.ub), z - qp.ub, 0.0)
    parts.append(_ratio(np.maximum(lo, 0.0), np.maximum(np.abs(np.where(np.isfinite(qp.lb), qp.lb, 0.0)), s)))
    parts.append(_ratio(np.maximum(hi, 0.0), np.maximum(np.abs(np.where(np.isfinite(qp.ub), qp.ub, 0.0)), s)))
    return max(parts)


def kkt_residuals(qp: QPData, z: NDArray, y_eq: NDArray, y_ineq: NDArray, mu: NDArray
                  ) -> tuple[float, float, float]:
    """Relative primal residual, dual residual and complementarity gap (see the module docstring)."""
    b_scale = 1.0 + max(np.max(np.abs(qp.beq), initial=0), np.max(np.abs(qp.bineq), initial=0),
                        np.max(np.abs(np.where(np.isfinite(qp.lb), qp.lb, 0)), initial=0),
                        np.max(np.abs(np.where(np.isfinite(qp.ub), qp.ub, 0)), initial=0))
    slack_in = qp.bineq - qp.Aineq @ z
    primal = max(np.max(np.abs(qp.Aeq @ z - qp.beq), initial=0), np.max(-slack_in, initial=0),
                 np.max(qp.lb - z, initial=0), np.max(z - qp.ub, initial=0)) / b_scale
    Hz = qp.H @ z
    parts = [Hz, qp.f, qp.Aeq.T @ y_eq, qp.Aineq.T @ y_ineq, mu]
    stationarity = np.max(np.abs(sum(parts)), initial=0)
    mu_up, mu_lo = np.maximum(mu, 0), np.maximum(-mu, 0)
    sign = max(np.max(-y_ineq, initial=0), np.max(np.where(np.isfinite(qp.ub), 0, mu_up), initial=0),
               np.max(np.where(np.isfinite(qp.lb), 0, mu_lo), initial=0))
    d_scale = 1.0 + max(np.max(np.abs(p), initial=0) for p in parts)
    dual = (stationarity + sign) / d_scale
    objective = qp.objective(z)
    with np.errstate(invalid="ignore"):
        comp = (np.sum(np.abs(np.maximum(y_ineq, 0) * slack_in))
                + np.sum(np.where(mu_up > 0, np.abs(mu_up * (qp.ub - z)), 0))
                + np.sum(np.where(mu_lo > 0, np.abs(mu_lo * (z - qp.lb)), 0)))
    gap = comp / (1.0 + abs(objective))
    return float(primal), float(dual), float(gap)
