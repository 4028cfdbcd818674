r"""Direct sparse KKT solve for equality-constrained QPs.

For ``min ½ zᵀHz + fᵀz  s.t.  A z = b`` (no inequality rows, no finite bounds) the optimum solves

.. math::

    K \begin{bmatrix} z \\ y \end{bmatrix} = \begin{bmatrix} -f \\ b \end{bmatrix},\qquad
    K = \begin{bmatrix} H & A^\top \\ A & 0 \end{bmatrix},

with ``y`` already in the :mod:`dtqp.qp` convention (``H z + f + Aᵀ y = 0``). The factorised matrix is the
quasi-definite regularisation ``K_δ = K + diag(δ I, -δ I)`` with ``δ = delta·max(1, max|K|)``
(``delta = 1e-10`` by default), which any symmetric ordering factors as ``L D Lᵀ`` without pivoting
(Vanderbei 1995). Iterative refinement on the *unregularised* ``K`` (``x ← x + K_δ⁻¹ (rhs - K x)``) runs
until the residual stops improving by at least a factor 2 (at most ``max_refine`` steps, default 20).

Backends: qdldl when installed (``pip install dtqp-railmodels[solvers]``), else ``scipy.sparse.linalg.splu``.
With qdldl the symbolic factorisation is cached on the instance and reused (``Solver.update``) when the
next QP has the same sparsity pattern; ``factorizations`` and ``reuses`` count what happened. qdldl's
``D`` also gives the inertia: anything other than ``n`` positive and ``m`` negative pivots means ``H`` is
not positive definite on the null space of ``A`` (or that near-zero pivots of a semidefinite ``H`` lost
their sign). Unless ``native["method"]`` is given, a failed or wrong-inertia LDL is retried with pivoting
LU (SuperLU), recorded in ``info["fallback_from"]``; :func:`dtqp.solve` checks convexity before any
backend runs, but a caller using this backend directly on a non-convex QP should pin
``method="qdldl"`` (then a wrong inertia is a ``NUMERICAL_ERROR`` status naming the inertia).

Unless ``native["method"]`` is given, an LDLᵀ solve whose refinement stalls above ``tol`` (no pivoting: an
ill-conditioned ``K`` in physical units loses accuracy) is also repeated with pivoting LU, and the smaller
residual is kept.

Status: ``OPTIMAL`` when the refined relative residual is ``≤ tol``; ``OPTIMAL_INACCURATE`` when it is
``≤ √tol``. Otherwise a status needs evidence: ``INFEASIBLE`` when the equality residual ``w = A z − b`` is a
Farkas certificate (``‖Aᵀ w‖∞ ≤ √tol · max|A| · ‖w‖∞``: the regularized solve approaches the least-squares
``A z ≈ b``, whose residual is orthogonal to the columns of ``A``, so ``bᵀ w ≈ −‖w‖² ≠ 0`` shows ``A z = b``
inconsistent); ``UNBOUNDED`` when ``d = z / ‖z‖∞`` is a descent direction of zero curvature in the null space
(``‖H d‖∞ ≤ √tol · max|H|``, ``‖A d‖∞ ≤ √tol · max|A|``, ``fᵀ d < 0``: the regularized solve grows ``z``
along it like ``1/δ``); ``NUMERICAL_ERROR`` for a failed factorisation and for a residual that stalls without
either certificate. Native options: ``delta``, ``max_refine``, ``method`` (``"qdldl"`` or ``"splu"``).
"""
from __future__ import annotations

import importlib.util
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from ..errors import NonConvexError, ValidationError
from ..qp import QPData
from ._convert import same_pattern
from .base import Backend, BackendResult, SolverOptions, Status, WarmStart


@dataclass(frozen=True)
class _Settings:
    """The native options with their defaults: relative regularization, refinement steps, factorization."""

    delta: float
    max_refine: int
    method: str
    #: ``True`` when the caller named the method (then no LU retry)
    pinned: bool


class KKTBackend(Backend):
    """Direct ``LDLᵀ`` (qdldl) or ``LU`` (splu) solve of the KKT system (see the module docstring); a direct
    method: no warm start, no time limit."""

    name: ClassVar[str] = "kkt"
    package: ClassVar[str] = "scipy"
    supports_inequalities: ClassVar[bool] = False
    supports_time_limit: ClassVar[bool] = False
    native_options: ClassVar[frozenset[str]] = frozenset({"delta", "max_refine", "method"})

    def __init__(self) -> None:
        self._pattern: sp.csc_matrix | None = None
        self._solver: Any = None
        self._reused = False
        self.factorizations = 0
        self.reuses = 0

    @staticmethod
    def qdldl_available() -> bool:
        return importlib.util.find_spec("qdldl") is not None

    def _solve(self, package: ModuleType, qp: QPData, options: SolverOptions,
               warm_start: WarmStart | None) -> BackendResult:
        """Solve the equality-constrained ``qp``: assemble ``K``, factor ``K_δ``, refine on ``K``, classify."""
        settings = self._settings(options)
        n, m = qp.n, qp.Aeq.shape[0]
        K = sp.bmat([[qp.H, qp.Aeq.T], [qp.Aeq, None]], format="csc")
        rhs = np.concatenate([-qp.f, qp.beq]).astype(float)
        delta = settings.delta * (max(1.0, float(np.abs(K.data).max())) if K.nnz else 1.0)
        K_reg = (K + sp.diags(np.concatenate([np.full(n, delta), np.full(m, -delta)]))).tocsc()

        start = time.perf_counter()
        tol = float(options.tol)
        solve_reg, method, failures = self._factor_with_retry(K_reg, n, m, settings)
        if solve_reg is None:
            return BackendResult(
                status=Status.NUMERICAL_ERROR, z=None, solve_time=time.perf_counter() - start,
                message=f"kkt: factorisation of the {n + m}x{n + m} KKT matrix failed: {'; '.join(failures)}",
                info={"method": method},
            )
        x, r, norms, steps = _refine(K, rhs, solve_reg, settings.max_refine)
        rel_stat, rel_eq = _relative_residuals(qp, x, r)
        reused = self._reused
        if max(rel_stat, rel_eq) > tol and method == "qdldl" and not settings.pinned:
            failures.append(f"qdldl: relative residual {max(rel_stat, rel_eq):.2e} after {steps} refinement steps")
            self._pattern = self._solver = None
            lu = self._factor(K_reg, n, m, "splu")
            x_lu, r_lu, norms_lu, steps_lu = _refine(K, rhs, lu, settings.max_refine)
            stat_lu, eq_lu = _relative_residuals(qp, x_lu, r_lu)
            if max(stat_lu, eq_lu) < max(rel_stat, rel_eq):
                x, r, norms, steps, rel_stat, rel_eq, method = x_lu, r_lu, norms_lu, steps_lu, stat_lu, eq_lu, "splu"
        elapsed = time.perf_counter() - start

        rel = max(rel_stat, rel_eq)
        status, evidence = _status(qp, x, r, rel_stat, rel_eq, tol)
        info = {"method": method, "fallback_from": failures, "residuals": norms, "relative_residual": rel,
                "delta": delta, "reused": reused}
        result = BackendResult(
            status=status, z=None, iterations=steps, solve_time=elapsed,
            message=f"kkt ({method}): relative residual {rel:.2e} after {steps} refinement steps"
                    + (f"; {evidence}" if evidence else ""), info=info,
        )
        if status.is_optimal:
            result.z, result.y_eq = x[:n].copy(), x[n:].copy()
            result.y_ineq, result.mu = np.zeros(0), np.zeros(n)
        return result

    def _settings(self, options: SolverOptions) -> _Settings:
        native = options.native
        method = native.get("method", "qdldl" if self.qdldl_available() else "splu")
        if method not in ("qdldl", "splu"):
            raise ValidationError(f"options.native['method'] must be 'qdldl' or 'splu'; got {method!r}")
        return _Settings(float(native.get("delta", 1e-10)), int(native.get("max_refine", 20)), method,
                         "method" in native)

    def _factor_with_retry(self, K_reg: sp.csc_matrix, n: int, m: int, settings: _Settings
                           ) -> tuple[Callable[[NDArray], NDArray] | None, str, list[str]]:
        """Factor ``K_reg`` with the chosen method and, unless it was pinned, retry a failed or wrong-inertia
        LDLᵀ with pivoting LU. Returns the solve callable (``None`` if every attempt failed), the method that
        succeeded (or was tried last) and the failures."""
        method = settings.method
        methods = [method] if settings.pinned or method == "splu" else [method, "splu"]
        failures: list[str] = []
        for attempt in methods:
            try:
                return self._factor(K_reg, n, m, attempt), attempt, failures
            except (NonConvexError, ValueError, RuntimeError, ArithmeticError) as exc:
                # dtqp.solve checks convexity before any backend runs; a failed quasi-definite LDL (a Hessian
                # that is only semidefinite gives near-zero pivots) or a wrong inertia is a numerical failure:
                # retry with pivoting LU (SuperLU), which has no quasi-definiteness requirement
                self._pattern = self._solver = None
                failures.append(f"{attempt}: {exc}")
        return None, method, failures

    def _factor(self, K_reg: sp.csc_matrix, n: int, m: int, method: str) -> Callable[[NDArray], NDArray]:
        """Factor ``K_reg`` (reusing the cached symbolic factorisation when possible); returns a solve callable."""
        self._reused = False
        if method == "splu":
            self._pattern = self._solver = None
            lu = spla.splu(K_reg, permc_spec="COLAMD")
            self.factorizations += 1
            return lu.solve

        import qdldl

        K_up = sp.csc_matrix(sp.triu(K_reg, format="csc"))
        K_up.sort_indices()
        if self._solver is not None and self._pattern is not None and same_pattern(self._pattern, K_up):
            self._solver.update(K_up, upper=True)
            self.reuses += 1
            self._reused = True
        else:
            self._solver = qdldl.Solver(K_up, upper=True)
            self._pattern = K_up
            self.factorizations += 1
        _, D, _ = self._solver.factors()
        n_pos, n_neg = int(np.sum(D > 0)), int(np.sum(D < 0))
        if n_pos != n or n_neg != m:
            raise NonConvexError(
                f"H must be positive definite on the null space of Aeq for the kkt backend; the KKT matrix has "
                f"inertia ({n_pos}, {n_neg}) instead of ({n}, {m}). Check that H is positive semidefinite"
            )
        solver = self._solver
        return lambda b: np.asarray(solver.solve(np.ascontiguousarray(b)), dtype=float)


def _refine(K: sp.csc_matrix, rhs: NDArray, solve_reg: Callable[[NDArray], NDArray], max_refine: int
            ) -> tuple[NDArray, NDArray, list[float], int]:
    """Iterative refinement ``x ← x + K_δ⁻¹ (rhs − K x)`` while the residual falls by at least a factor 2 (at
    most ``max_refine`` steps). Returns ``x``, its residual, the residual norms and the number of steps."""
    x = solve_reg(rhs)
    r = rhs - K @ x
    norms = [np.linalg.norm(r, np.inf)]
    steps = 0
    for steps in range(1, max_refine + 1):
        x_new = x + solve_reg(r)
        r_new = rhs - K @ x_new
        nr = np.linalg.norm(r_new, np.inf)
        if not np.isfinite(nr) or nr >= norms[-1]:
            steps -= 1
            break
        x, r = x_new, r_new
        norms.append(nr)
        if nr > 0.5 * norms[-2] or nr == 0.0:
            break
    return x, r, norms, steps


def _relative_residuals(qp: QPData, x: NDArray, r: NDArray) -> tuple[float, float]:
    """Relative stationarity and equality residuals of ``x = (z, y)`` with KKT residual ``r``."""
    n, m = qp.n, qp.Aeq.shape[0]
    z, y = x[:n], x[n:]
    Hz, ATy, Az = qp.H @ z, qp.Aeq.T @ y, qp.Aeq @ z
    inf = np.inf
    rel_stat = np.linalg.norm(r[:n], inf) / (
        1.0 + max(np.linalg.norm(qp.f, inf), np.linalg.norm(Hz, inf), np.linalg.norm(ATy, inf))
    )
    eq_scale = 1.0 + max(np.linalg.norm(qp.beq, inf), np.linalg.norm(Az, inf)) if m else 1.0
    rel_eq = np.linalg.norm(r[n:], inf) / eq_scale if m else 0.0
    return float(rel_stat), float(rel_eq)


def _status(qp: QPData, x: NDArray, r: NDArray, rel_stat: float, rel_eq: float, tol: float
            ) -> tuple[Status, str]:
    """The status of a refined solve and, when it is not optimal, what shows it (see the module docstring)."""
    rel = max(rel_stat, rel_eq)
    if rel <= tol:
        return Status.OPTIMAL, ""
    if rel <= np.sqrt(tol):
        return Status.OPTIMAL_INACCURATE, ""
    if not np.all(np.isfinite(x)):
        return Status.NUMERICAL_ERROR, "a non-finite solution"
    n, inf, rtol = qp.n, np.inf, np.sqrt(tol)
    z = x[:n]
    a_max = float(np.abs(qp.Aeq.data).max(initial=0.0))
    h_max = float(np.abs(qp.H.data).max(initial=0.0))
    w = -r[n:]  # A z - b
    w_norm = np.linalg.norm(w, inf) if w.size else 0.0
    if rel_eq > 0 and w_norm > 0 and np.linalg.norm(qp.Aeq.T @ w, inf) <= rtol * max(a_max, 1.0) * w_norm:
        return Status.INFEASIBLE, (f"the equality residual w = Aeq z - beq is orthogonal to the columns of Aeq "
                                   f"(beq'w = {float(qp.beq @ w):.2e}): Aeq z = beq is inconsistent")
    z_norm = np.linalg.norm(z, inf)
    if z_norm > 0:
        d = z / z_norm
        Ad = float(np.max(np.abs(qp.Aeq @ d), initial=0.0))
        if (np.linalg.norm(qp.H @ d, inf) <= rtol * max(h_max, 1.0) and Ad <= rtol * max(a_max, 1.0)
                and float(qp.f @ d) < 0):
            return Status.UNBOUNDED, (f"z grows along a direction d of zero curvature with Aeq d = 0 and f'd = "
                                      f"{float(qp.f @ d):.2e} < 0: the objective has no minimum")
    return Status.NUMERICAL_ERROR, ("the refinement stalled with neither a certificate of infeasibility nor one of "
                                    "unboundedness (an ill-conditioned KKT matrix)")
