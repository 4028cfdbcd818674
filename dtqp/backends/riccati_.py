r"""Structure-exploiting LQ backend: a backward Riccati / forward substitution sweep over the mesh stages.

For a single-phase one-step transcription (EF, TR, HS, RK4, ZO defects; any quadrature) the equality-
constrained QP is solved by exact elimination stage by stage, in ``O(N (n_s + n_v)^3)`` time and ``O(N)``
memory, without forming the KKT matrix.

**Stage data.** :class:`~dtqp.stages.StageMap` reads the dense stage blocks off the transcribed QP itself
(``H, f, A_eq, b_eq`` and the layout in ``qp.structure``), so the sweep solves exactly the QP that is
certified. The scatter map is computed once per sparsity pattern and cached on the backend instance (a
co-design loop that updates values reuses it). The stage data are the *unscaled* ones
(``qp.structure.source``): elimination does not need equilibration; the result is returned in the
coordinates of the (scaled) QP the backend was given, so :func:`dtqp.solve` unscales and certifies it
exactly as for every other backend.

**Coupled controls, midpoint controls.** TR, HS and RK4 defects involve ``u_{k+1}`` (and HS/RK4 the midpoint
controls ``um_k``), and midpoint quadratures couple ``x_k, u_k, x_{k+1}, u_{k+1}, um_k``. The stage state is
therefore augmented with the node control and the input is what interval ``k`` adds:

.. math::  s̃_k = (x_k, u_k, p, 1, ν),\qquad v_k = (u_{k+1}, um_k),\qquad w_k = [s̃_k; v_k].

Defect ``k``, ``E1_k x_{k+1} + Ew_k w_k = 0``, gives ``x_{k+1} = X_k w_k`` with ``X_k = -E1_k^{-1} Ew_k``
(``E1 = I + O(h)``; ``I`` exactly for EF, ZO and RK4), and ``u_{k+1}`` is a component of ``v_k``; the
constants ``p, 1, ν`` are carried unchanged. So ``s̃_{k+1} = F_k w_k``. The cost of interval ``k`` is
``½ w_kᵀ L_k w_k`` with ``L_k`` the node block plus the midpoint couplings, ``L_k += C_k X_k + (C_k X_k)ᵀ``
for the Hessian entries ``C_k`` between ``w_k`` and ``x_{k+1}`` (node ``k + 1``'s own block stays with
stage ``k + 1``).

**Parameters, linear terms, boundary rows.** ``p`` and the constant 1 (which carries ``f`` and ``b_eq``) are
constant augmented states. Boundary equality rows (fixed ``x0``/``xf``/``u0``/``uf``/``p``, linear boundary
constraints ``C_0 σ + C_N s_N = e`` with ``σ = (x_0, u_0, p)``) are dualized: the multipliers ``ν`` of the rows
that touch the final node are constant augmented states too, their final-node part ``νᵀ C_N s_N`` sits in
the terminal block ``L_N`` (the backward sweep with terminal constraints of Bryson & Ho, *Applied Optimal
Control*, ch. 5). Rows on ``σ`` only need no sweep.

**Backward sweep** (``P_N = L_N``), for ``k = N-1, …, 0``:

.. math::  M = L_k + F_kᵀ P_{k+1} F_k,\quad R̂ = M_{vv} = U^\top U\ (\text{Cholesky}),\quad
           G_k = R̂^{-1} M_{vs},\quad P_k = M_{ss} - M_{sv} G_k,

``v_k = -G_k s̃_k``. A failed Cholesky (the cost is not strictly convex in the inputs given the state) is
reported and the QP goes to the fallback. **Stage 0**: ``½ s̃_0ᵀ P_0 s̃_0 + ν_tᵀ(C_{0t} σ - e_t)`` with the
rows on ``σ``: one small symmetric saddle system in ``(σ, ν_t, ν_i)``. **Forward**: ``s̃_{k+1} = F_k [s̃_k;
-G_k s̃_k]``.

**Multipliers** (the :mod:`dtqp.qp` convention, so co-design gradients work unchanged): the boundary-row
multipliers are ``ν``; the defect multipliers ``y_k`` (costates) follow from stationarity in the states,
``E1_{j-1}ᵀ y_{j-1} = -(g_{x_j} + Ew_{j,x}ᵀ y_j)``, ``g = H z + f``, for ``j = N, …, 1`` (with the final
boundary rows at ``j = N``), run as ``ȳ_j = X_{j,x}ᵀ ȳ_{j+1} - g_{x_j}`` for ``ȳ_j = E1_{j-1}ᵀ y_{j-1}`` and
one solve with each distinct ``E1`` at the end (an equidistant mesh has a handful: ``E1`` is inverted once per
distinct block, found by a fingerprint of its bits).

Variables that appear nowhere in the QP (``u_N`` under left-Euler quadrature) get the cost ``½ z_i²``, which
changes nothing else and picks ``z_i = 0``, as the regularized KKT solve does. The sweep runs with
single-threaded BLAS (``threadpoolctl``, when installed): its products are ~40x40.

Measured (``benchmarks/bench_riccati.py``, 34 states, 4 inputs, TR): a warm solve takes ~55 µs per stage on
this 2-core machine, 7-12x faster than the ``kkt`` backend and the bare sparse LDLᵀ of the same KKT matrix and
40-80x faster than cvxpy + Clarabel, with time and memory linear in ``N``; the first solve on a pattern also
builds the stage map (~2.5x a warm solve).

**Inequalities.** Bounds and inequality rows are first ignored. If the equality-constrained optimum satisfies
them (relative violation ``≤ tol`` on the QP given), it is optimal with zero inequality multipliers and is
returned. If it violates bounds (and there are no inequality rows), the bound-constrained QP is solved by
the primal–dual interior point method of :mod:`dtqp.backends.ipm` (Mehrotra predictor–corrector), started
from that optimum, whose Newton systems ``(H + Σ) Δz + A_eqᵀ Δy = −g, A_eq Δz = −r_p`` are this sweep on the
stage data with the diagonal ``Σ`` added (:meth:`~dtqp.stages.StageMap.extract` with ``diagonal``) — the
HPIPM approach, two sweeps per iteration, run on the equilibrated QP the backend is given. Measured on the
17-DOF rail S4 QP with actuator force bounds of 20 and 200 N (TR, T = 1 s; the unconstrained optimum violates
10-36 of them): 0.09-0.13 s at nt = 101
and 0.27-0.30 s at nt = 301 end to end, against 0.36-1.3 s and 2.6-11 s for Clarabel, which stops at
``AlmostSolved`` with equality residuals of 1e-7 (objective 5e-6 below the feasible optimum at nt = 301, where
the interior point method agrees with PIQP to 1e-11). Otherwise — inequality rows, an interior point method
that does not converge, and QPs the sweep cannot take (no ``qp.structure``, path equality constraints,
Hessian couplings across intervals such as a Mayer term ``x0ᵀ M xf``, an LP) — the QP is solved by a generic
backend (:func:`generic_backend`: ``linprog`` for linear programs, ``kkt`` without inequalities, else
Clarabel). The result's message names the reason and both times; ``info["riccati"]`` holds the
measurements (``info["riccati"]["ipm"]`` the interior point iterations, residuals and time).

Native options: ``fallback`` (a backend name, or ``None`` to raise :class:`~dtqp.errors.ValidationError`
instead of falling back), ``check`` (``True``: measure the KKT residual of the sweep on the unscaled QP
for the status; ``False`` trusts the factorization), ``ipm`` (``False``: no interior point method, active
bounds go to the fallback). The interior point method stops after ``min(options.max_iter, IPM_MAX_ITER)``
iterations.
"""
from __future__ import annotations

import contextlib
import time
from dataclasses import replace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from scipy.linalg.lapack import dpotrf, dpotrs

from ..errors import ValidationError
from ..qp import QPData
from ..stages import StageData, StageMap, UnsupportedStructure
from . import get_backend, register_backend
from ._common import options_or_default
from .base import Backend, BackendResult, SolverOptions, Status, WarmStart
from .ipm import interior_point

_NATIVE = {"fallback", "check", "ipm"}
#: iteration limit of the interior point method (Mehrotra: typically 10-30)
IPM_MAX_ITER = 100
_DEFAULT = object()


class _SweepFailed(ArithmeticError):
    """The sweep could not eliminate a stage (not strictly convex in the inputs, singular defect block)."""


@register_backend
class RiccatiBackend(Backend):
    """Backward Riccati / forward substitution over stages (see the module docstring)."""

    name: ClassVar[str] = "riccati"
    package: ClassVar[str] = "scipy"
    extra: ClassVar[str] = ""
    supports_inequalities: ClassVar[bool] = True  # checked, else a stated fallback
    supports_warm_start: ClassVar[bool] = False

    def __init__(self) -> None:
        self._map: StageMap | None = None
        self._fallbacks: dict[str, Backend] = {}
        self.pattern_builds = 0
        self.reuses = 0

    def solve(self, qp: QPData, options: SolverOptions | None = None,
              warm_start: WarmStart | None = None) -> BackendResult:
        """Solve ``qp`` by the stage sweep, or by the stated fallback (``warm_start`` goes to the fallback)."""
        options = options_or_default(options)
        unknown = sorted(set(options.native) - _NATIVE)
        if unknown:
            raise ValidationError(f"options.native must hold riccati settings only {sorted(_NATIVE)}; got unknown "
                                  f"{unknown}")
        fallback = options.native.get("fallback", _DEFAULT)
        if fallback is not _DEFAULT and fallback is not None and str(fallback).lower() == self.name:
            raise ValidationError("options.native['fallback'] must name another backend; got 'riccati'")
        start = time.perf_counter()
        info: dict[str, Any] = {}
        try:
            z, y_eq, rel = self._sweep(qp, bool(options.native.get("check", True)), info)
        except UnsupportedStructure as exc:
            return self._fall_back(qp, options, warm_start, fallback, f"riccati cannot take this QP: {exc}",
                                   start, info)
        except _SweepFailed as exc:
            return self._fall_back(qp, options, warm_start, fallback, f"riccati sweep failed: {exc}", start, info)
        tol = float(options.tol)
        if rel > np.sqrt(tol):
            return self._fall_back(qp, options, warm_start, fallback,
                                   f"riccati residual {rel:.1e} exceeds sqrt(tol)", start, info)
        # the point in the coordinates of the QP we were given (scaled by dtqp.solve)
        y_in, mu = np.zeros(qp.Aineq.shape[0]), np.zeros(qp.n)
        scaling = qp.structure.scaling if qp.structure is not None else None
        if scaling is not None:
            z, y_eq, y_in, mu = scaling.scale_solution(z, y_eq, y_in, mu)
        violation = _inequality_violation(qp, z)
        info["inequality_violation"] = violation
        if violation > tol:
            n_viol = int(np.sum(qp.Aineq @ z - qp.bineq > tol) + np.sum(qp.lb - z > tol) + np.sum(z - qp.ub > tol))
            reason = (f"the equality-constrained optimum violates {n_viol} inequalities/bounds (relative violation "
                      f"{violation:.1e} > tol {tol:.0e})")
            if options.native.get("ipm", True) and not qp.Aineq.shape[0]:
                result = self._interior_point(qp, z, y_eq, options, info, start, reason)
                if result is not None:
                    return result
                reason += f"; {info['ipm']['message']}"
            return self._fall_back(qp, options, warm_start, fallback, reason, start, info)
        elapsed = time.perf_counter() - start
        status = Status.OPTIMAL if rel <= tol else Status.OPTIMAL_INACCURATE
        extra = "" if not qp.has_inequalities else "; inequalities inactive (checked)"
        msg = f"riccati: {info['dims']}, relative residual {rel:.1e}{extra}"
        return BackendResult(status, z, y_eq, y_in, mu, iterations=1, solve_time=elapsed, message=msg,
                             info={"riccati": info})

    # -- the sweep -------------------------------------------------------------------------------------
    def _stage_map(self, qp: QPData, source: QPData) -> StageMap:
        if self._map is not None and self._map.layout is qp.structure.layout and self._map.matches(source):
            self.reuses += 1
        else:
            self._map = StageMap(qp.structure, source)
            self.pattern_builds += 1
        return self._map

    def _sweep(self, qp: QPData, check: bool, info: dict[str, Any]) -> tuple[NDArray, NDArray, float]:
        if qp.structure is None:
            raise UnsupportedStructure("qp.structure is None (the QP was not built by dtqp.Transcription)")
        source = qp.structure.source or qp
        if np.iscomplexobj(source.H.data) or np.iscomplexobj(source.f):
            raise UnsupportedStructure("the QP has complex data")
        with _single_thread_blas():
            t0 = time.perf_counter()
            smap = self._stage_map(qp, source)
            data = smap.extract(source)
            t1 = time.perf_counter()
            z, y_eq, rel = riccati_sweep(data, smap, source, check)
            t2 = time.perf_counter()
        d = data.dims
        info.update(extract=t1 - t0, sweep=t2 - t1, reused=self.reuses > 0,
                    dims=f"{d.N} stages, state {d.ns} (x {d.nx}, u {d.nu}, p {d.n_p}, 1, nu {d.mt}), "
                         f"input {d.nv}", relative_residual=rel)
        return z, y_eq, rel

    # -- bounds: interior point with Riccati Newton steps ------------------------------------------------
    def _interior_point(self, qp: QPData, z: NDArray, y_eq: NDArray, options: SolverOptions, info: dict[str, Any],
                        start: float, reason: str) -> BackendResult | None:
        """Solve the bound-constrained ``qp`` by :func:`~dtqp.backends.ipm.interior_point` from the equality
        optimum ``(z, y_eq)``, every Newton system ``(H + Σ, g, -r_p)`` by the stage sweep on ``qp`` itself (the
        equilibrated QP has the pattern of the unscaled one, so the stage map is the same). ``None`` (with
        ``info["ipm"]["message"]``) when it does not converge."""
        t0 = time.perf_counter()
        smap = self._stage_map(qp, qp)

        def newton(sigma: NDArray, g: NDArray, r_p: NDArray) -> tuple[NDArray, NDArray]:
            step = replace(qp, f=g, beq=-r_p)
            dz, dy, _ = riccati_sweep(smap.extract(step, diagonal=sigma), smap, step, check=False, diagonal=sigma)
            return dz, dy

        with _single_thread_blas():
            try:
                res = interior_point(qp, newton, z, y_eq, tol=float(options.tol),
                                     max_iter=min(int(options.max_iter), IPM_MAX_ITER))
            except (_SweepFailed, UnsupportedStructure) as exc:
                info["ipm"] = {"message": f"an interior point Newton step failed: {exc}"}
                return None
        info["ipm"] = {"iterations": res.iterations, "residuals": res.residuals, "time": time.perf_counter() - t0,
                       "message": res.message}
        if not res.converged:
            return None
        primal, dual, gap = res.residuals
        msg = (f"riccati: {info['dims']}; {reason}: solved by the interior point method with Riccati Newton steps "
               f"in {res.iterations} iterations ({2 * res.iterations} sweeps, {info['ipm']['time'] * 1e3:.1f} ms; "
               f"residuals primal {primal:.1e}, dual {dual:.1e}, gap {gap:.1e})")
        return BackendResult(Status.OPTIMAL, res.z, res.y, np.zeros(0), res.mu, iterations=res.iterations,
                             solve_time=time.perf_counter() - start, message=msg, info={"riccati": info})

    # -- fallback --------------------------------------------------------------------------------------
    def _fall_back(self, qp: QPData, options: SolverOptions, warm_start: WarmStart | None, fallback: Any,
                   reason: str, start: float, info: dict[str, Any]) -> BackendResult:
        if fallback is None:
            raise ValidationError(f"qp must suit the riccati sweep when options.native['fallback'] is None; {reason}")
        name = generic_backend(qp) if fallback is _DEFAULT else str(fallback).lower()
        backend = self._fallbacks.get(name) or self._fallbacks.setdefault(name, get_backend(name))
        attempt = time.perf_counter() - start
        opts = SolverOptions(options.tol, options.max_iter, options.time_limit, options.verbose, {})
        result = backend.solve(qp, opts, warm_start)
        info.update(reason=reason, attempt=attempt, fallback=name, fallback_time=result.solve_time)
        result.message = (f"{reason}; solved by {name} instead (riccati attempt {attempt * 1e3:.1f} ms, {name} "
                          f"{result.solve_time * 1e3:.1f} ms)" + (f"; {result.message}" if result.message else ""))
        result.info = {"riccati": info, "fallback": name, "native": result.info}
        result.solve_time = time.perf_counter() - start
        return result


_CONTROLLER: list = []


def _single_thread_blas() -> contextlib.AbstractContextManager:
    """Limit BLAS to one thread during the sweep: its products are ~40x40, where threads only add overhead.
    Uses ``threadpoolctl`` when installed, else does nothing (``OPENBLAS_NUM_THREADS=1`` has the same effect)."""
    if not _CONTROLLER:
        try:
            from threadpoolctl import ThreadpoolController
            _CONTROLLER.append(ThreadpoolController())
        except ImportError:
            _CONTROLLER.append(None)
    controller = _CONTROLLER[0]
    return contextlib.nullcontext() if controller is None else controller.limit(limits=1, user_api="blas")


def generic_backend(qp: QPData) -> str:
    """The generic backend for a QP: ``linprog`` (HiGHS) for a linear program, ``kkt`` without inequalities,
    else Clarabel.

    Not Clarabel for linear programs: on the degenerate LP bryson-ho-116 with PS-MI it failed or returned
    certified points 2e-5 below the optimum (:mod:`dtqp.backends.linprog_`). Not PIQP, although it was 1.5x
    faster than Clarabel on the bounded 34-state benchmark: on the bounded 17-DOF rail QPs (nt 41-301, force
    bounds 5-20 N) it reported "primal infeasible" for 5 of 6 (``u = 0`` is feasible; iterative refinement did
    not help) and ran 126 s to its iteration limit on another (nt 101, 200 N), where Clarabel certified every
    one.
    """
    if not (qp.H.nnz and np.any(qp.H.data)):
        return "linprog"
    return "kkt" if not qp.has_inequalities else "clarabel"


def riccati_sweep(data: StageData, smap: StageMap, qp: QPData, check: bool = True,
                  diagonal: NDArray | None = None) -> tuple[NDArray, NDArray, float]:
    """Solve the equality-constrained stage QP (see the module docstring).

    ``data`` are the stage blocks of ``qp``, or of ``qp`` with ``H + diag(diagonal)`` when ``diagonal`` is
    given (:meth:`~dtqp.stages.StageMap.extract` with the same ``diagonal``). Returns ``z``, ``y_eq`` of ``qp``
    and, with ``check``, the relative KKT residual (measured stage by stage, as the ``kkt`` backend measures it
    on the sparse QP; ``0.0`` without ``check``).
    """
    d = data.dims
    N, nx, nu, nm, ns, nv, nw = d.N, d.nx, d.nu, d.nm, d.ns, d.nv, d.nw
    # dynamics x_{k+1} = X_k w_k, X_k = -E1_k^{-1} Ew_k (one factorization when all E1_k are equal) --------
    E1 = data.E1
    blocks, group = _distinct_blocks(E1, verify=not check)  # with check, a wrong grouping shows as a residual
    if blocks.shape[0] == 1 and np.array_equal(blocks[0], np.eye(nx)):
        solve_E1 = None  # E1 = I (EF, ZO, RK4)
        X = np.negative(data.Ew, order="C")  # row-major for the sweeps (StageMap stores Ewᵀ)
    elif blocks.shape[0] <= max(1, N // 8):  # few distinct blocks (equidistant mesh): one inverse each
        members = [np.flatnonzero(group == g) for g in range(blocks.shape[0])]
        try:
            inverses = np.linalg.inv(blocks)
        except np.linalg.LinAlgError as exc:
            raise _SweepFailed("a defect block E1 (coefficient of x_{k+1}) is singular") from exc
        # Xᵀ = Ewᵀ (-E1^{-1})ᵀ, as StageMap stores Ewᵀ row-major; X itself row-major for the sweeps
        X = np.empty((N, nx, nw))
        EwT = np.swapaxes(data.Ew, 1, 2)
        for inv, idx in zip(inverses, members):
            X[idx] = np.swapaxes(np.matmul(EwT[idx], -inv.T), 1, 2)

        def solve_E1(b: NDArray) -> NDArray:  # E1_k^{-T} b_k for every k
            out = np.empty_like(b)
            for inv, idx in zip(inverses, members):
                out[idx] = b[idx] @ inv
            return out
    else:
        try:
            X = -np.linalg.solve(E1, data.Ew)
        except np.linalg.LinAlgError as exc:
            raise _SweepFailed("a defect block E1 (coefficient of x_{k+1}) is singular") from exc

        def solve_E1(b: NDArray) -> NDArray:
            return np.linalg.solve(np.swapaxes(E1, 1, 2), b[:, :, None])[:, :, 0]
    if not np.all(np.isfinite(X)):
        raise _SweepFailed("a defect block E1 (coefficient of x_{k+1}) is singular")
    L = data.L
    if data.Cx is not None:  # midpoint couplings with x_{k+1}; data.L itself is left as extracted
        CX = np.matmul(data.Cx, X)
        L = L.copy()
        L[:N] += CX + np.swapaxes(CX, 1, 2)
        del CX
    # backward sweep -------------------------------------------------------------------------------------
    F = np.zeros((ns, nw))
    F[nx:nx + nu, ns:ns + nu] = np.eye(nu)
    c = np.arange(nx + nu, ns)
    F[c, c] = 1.0
    G = np.empty((N, nv, ns))
    P = np.array(L[N, :ns, :ns])
    for k in range(N - 1, -1, -1):
        F[:nx] = X[k]
        M = F.T @ (P @ F)
        M += L[k]
        if nv:
            U, info = dpotrf(M[ns:, ns:])
            if info != 0:
                raise _SweepFailed(f"the cost is not strictly convex in the inputs (u_{{k+1}}, um_k) at stage {k} "
                                   f"(Cholesky pivot {info} of the {nv}x{nv} input Hessian)")
            Gk, _ = dpotrs(U, M[ns:, :ns])
            G[k] = Gk
            P = M[:ns, :ns] - M[:ns, ns:] @ Gk
        else:
            P = M[:ns, :ns]
    # stage 0: σ = (x_0, u_0, p), ν_t, ν_i -----------------------------------------------------------
    n0, one, mt, mi = d.n0, d.one, d.mt, data.C0i.shape[0]
    t = slice(d.nu_start, ns)
    size = n0 + mt + mi
    K0 = np.zeros((size, size))
    K0[:n0, :n0] = P[:n0, :n0]
    K0[:n0, n0:n0 + mt] = P[:n0, t] + data.C0t.T
    K0[n0:n0 + mt, :n0] = P[t, :n0] + data.C0t
    K0[n0:n0 + mt, n0:n0 + mt] = P[t, t]
    K0[:n0, n0 + mt:] = data.C0i.T
    K0[n0 + mt:, :n0] = data.C0i
    rhs = np.concatenate([-P[:n0, one], data.et - P[t, one], data.ei])
    try:
        sol0 = np.linalg.solve(K0, rhs)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise _SweepFailed(f"the first-stage system ({size}x{size}) is singular: the boundary rows are "
                           "inconsistent or redundant, or the cost is not strictly convex in (x0, u0, p)") from exc
    if not np.all(np.isfinite(sol0)):
        raise _SweepFailed("the first-stage system gave a non-finite solution")
    # forward substitution ------------------------------------------------------------------------------
    W = np.empty((N + 1, nw))
    W[:, :n0] = 0.0
    W[0, :n0] = sol0[:n0]
    W[:, one] = 1.0
    W[:, t] = sol0[n0:n0 + mt]
    W[:, nx + nu:n0] = sol0[nx + nu:n0]
    W[N, ns:] = 0.0
    for k in range(N):
        s = W[k, :ns]
        W[k, ns:] = -(G[k] @ s)
        W[k + 1, :nx] = X[k] @ W[k]
        W[k + 1, nx:nx + nu] = W[k, ns:ns + nu]
    lay = smap.layout
    z = np.zeros(qp.n)
    z[lay.x] = W[:, :nx]
    z[lay.u] = W[:, nx:nx + nu]
    if nm:
        z[lay.um] = W[:N, ns + nu:ns + nu + nm]
    z[lay.p] = W[0, nx + nu:n0]
    # multipliers ------------------------------------------------------------------------------------
    y_eq = np.zeros(qp.Aeq.shape[0])
    y_eq[smap.final_rows] = sol0[n0:n0 + mt]
    y_eq[smap.initial_rows] = sol0[n0 + mt:]
    g = qp.H @ z + qp.f
    if diagonal is not None:
        g += diagonal * z
    gx = g[lay.x]  # (N + 1, nx)
    if mt:  # final boundary rows on x_N
        gx[N] += np.asarray(qp.Aeq[smap.final_rows][:, lay.x[N]].T @ y_eq[smap.final_rows]).ravel()
    # with ȳ_j = E1_{j-1}ᵀ y_{j-1}: ȳ_j = -g_{x_j} + X_{j,x}ᵀ ȳ_{j+1}  (X_{j,x} = -E1_j^{-1} Ex_j)
    Xx = X[:, :, :nx]
    ybar = np.empty((N, nx))
    ybar[N - 1] = -gx[N]
    for j in range(N - 1, 0, -1):
        ybar[j - 1] = Xx[j].T @ ybar[j] - gx[j]
    y = ybar if solve_E1 is None else solve_E1(ybar)
    y_eq[smap.defect_rows] = y.ravel()
    rel = _stage_residual(data, smap, qp, W, g, y, sol0) if check else 0.0
    return z, y_eq, rel


def _stage_residual(data: StageData, smap: StageMap, qp: QPData, W: NDArray, g: NDArray, y: NDArray,
                    sol0: NDArray) -> float:
    """``max`` of the relative stationarity ``|Hz + f + A_eqᵀy|`` and equality ``|A_eq z - b_eq|`` residuals,
    with ``A_eq z`` and ``A_eqᵀ y`` evaluated from the stage blocks (no sparse products)."""
    d = data.dims
    N, nx, nu, n0, ns = d.N, d.nx, d.nu, d.n0, d.ns
    t = slice(d.nu_start, ns)
    nut, nui = sol0[n0:n0 + d.mt], sol0[n0 + d.mt:]
    sigma = W[0, :n0]
    LNt = data.L[N, t, :ns]
    # A_eq z - b_eq (b_eq is in the 1 column of Ew; the final rows' x_N, u_N part sits in L[N]'s ν rows)
    e1x = np.matmul(data.E1, W[1:, :nx, None])[:, :, 0]
    ewx = np.matmul(data.Ew, W[:N, :, None])[:, :, 0]
    r_def = e1x + ewx
    r_t = data.C0t @ sigma + LNt @ W[N, :ns] - data.et
    r_i = data.C0i @ sigma - data.ei
    b_scale = max(np.max(np.abs(qp.beq), initial=0), np.max(np.abs(e1x), initial=0))
    r_eq = max(np.max(np.abs(r_def), initial=0), np.max(np.abs(r_t), initial=0), np.max(np.abs(r_i), initial=0))
    # A_eqᵀ y, scattered from the stages
    n = qp.n
    lay = smap.layout
    ATy = np.bincount(smap.wz.ravel(), np.matmul(y[:, None, :], data.Ew).ravel(), n + 1)[:n]
    ATy += np.bincount(lay.x[1:].ravel(), np.matmul(y[:, None, :], data.E1).ravel(), n)
    sig_index = np.concatenate([lay.x[0], lay.u[0], lay.p])
    ATy[sig_index] += data.C0t.T @ nut + data.C0i.T @ nui
    node_N = np.concatenate([lay.x[N], lay.u[N]])
    ATy[node_N] += LNt[:, :nx + nu].T @ nut
    stat = np.max(np.abs(g + ATy), initial=0)
    f_scale = max(np.max(np.abs(qp.f), initial=0), np.max(np.abs(g - qp.f), initial=0), np.max(np.abs(ATy), initial=0))
    return float(max(stat / (1.0 + f_scale), r_eq / (1.0 + b_scale)))


def _distinct_blocks(E: NDArray, verify: bool = True) -> tuple[NDArray, NDArray]:
    """The distinct blocks of ``E`` ``(N, n, n)`` and the group of each (exact equality; an equidistant mesh
    gives a handful, from the rounding of ``h``). A 64-bit fingerprint of the bits groups; with ``verify`` an exact
    comparison confirms (if it does not, every block is its own group)."""
    N = E.shape[0]
    if N == 0:
        return E, np.zeros(0, np.intp)
    in_memory_order = np.swapaxes(E, 1, 2) if E.strides[1] < E.strides[2] else E  # no copy of a transposed stack
    flat = in_memory_order.reshape(N, -1)
    odd = np.random.default_rng(0).integers(1, 2**62, flat.shape[1], dtype=np.uint64) | np.uint64(1)
    keys = (flat.view(np.uint64) * odd).sum(axis=1)  # exact integer fingerprint of the bits (mod 2^64)
    _, first, group = np.unique(keys, return_index=True, return_inverse=True)
    group = group.ravel()
    if verify and first.size < N and not np.array_equal(flat, flat[first][group]):
        return E, np.arange(N)
    return E[first], group


def _inequality_violation(qp: QPData, z: NDArray) -> float:
    """Largest violation of ``A_in z ≤ b_in, lb ≤ z ≤ ub`` relative to ``1 + max|b|`` (as the certificate)."""
    if not qp.has_inequalities:
        return 0.0
    finite = lambda v: np.max(np.abs(np.where(np.isfinite(v), v, 0)), initial=0)  # noqa: E731
    scale = 1.0 + max(np.max(np.abs(qp.bineq), initial=0), finite(qp.lb), finite(qp.ub))
    worst = max(np.max(qp.Aineq @ z - qp.bineq, initial=0), np.max(qp.lb - z, initial=0),
                np.max(z - qp.ub, initial=0))
    return float(worst) / scale
