r"""Simultaneous co-design NLPs of the rail studies (S1 simultaneous, S2 linear semi-active dampers).

The plant ``θ`` (e.g. ``k_sx, k_sy, k_sz``) becomes the static parameter vector of one NLP over states,
controls and plant, scaled as ``p = θ / θ_ref``. Every stiffness and damping coefficient enters ``K`` and ``C``
linearly, so the state matrix and the acceleration outputs are affine in ``p``:

.. math::  A(p) = A_0 + \sum_i p_i θ_{ref,i} \frac{∂A}{∂θ_i},\qquad C_y(p) = C_0 + \sum_i p_i θ_{ref,i}
    \frac{∂C_y}{∂θ_i}

(exact; the derivatives come from the model). With ``r = C_y(p) ξ + D_y F_s + e(t)`` the integrand is
``rᵀ W(t) r`` (index 4.2a/4.1a or the comfort index; ``W(t) = W`` without a warmup, else the row windows of
:meth:`~railmodels.codesign.cases.StudyConfig.row_windows`), where the slot force is

* **active (S1, P1, G1)**: ``F_s = u`` (the control), ``ξ' = A(p) ξ + B u + d(t)``;
* **semi-active linear damper (S2, P2, G2)**: ``F_s = −c ∘ (R ξ)`` with damping coefficients ``c(t) ∈
  [c_min, c_max]`` as the controls and ``R`` the relative velocity across each slot, so
  ``ξ' = A(p) ξ − B (c ∘ R ξ) + d(t)`` — bilinear in ``(c, ξ)`` and in ``(p, ξ)``.

For the comfort index ``ξ`` is the vehicle state with the ``W_d`` filter states appended and ``A, C_y, B,
D_y, d, e`` are the augmented ones of :func:`~railmodels.analysis.indices.index_system`: the filter rows
``B_f C_s(p)`` of ``A`` are affine in ``p`` too, and ``∂A/∂θ, ∂C_y/∂θ`` include them, so the NLP is the LQ
problem's with the plant free, exactly.

Analytic Jacobians of ``f`` and gradients of the integrand are given to :func:`dtqp.nlp.solve_nlp`. Cases
start from the reference plant with the trajectories of the corresponding QP case as initial guess (S4 for
the active NLP, S5 — the passive car, i.e. ``c = c_ref`` — for the damper NLP).
"""
from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.integrate import trapezoid

import dtqp
from dtqp.nlp import NLProblem, detect_sparsity, progress_printer, solve_nlp

from ..analysis.indices import index_system, index_system_derivatives
from ..errors import RailModelsError
from .bounds import stroke_constraints
from .cases import CaseResult, PlantProblem, StudyConfig

#: Semi-active damping coefficient range [N s/m] (0 … 10× the composite car's lateral secondary damper).
DAMPER_RANGE = (0.0, 5.5e5)
#: trust-constr's first barrier parameter and barrier tolerance for these cases' starts (see SimultaneousProblem.solve)
START_BARRIER = 1e-8
#: IPOPT options of the simultaneous NLPs on a periodic configuration: MUMPS with the approximate minimum degree
#: ordering. The periodic boundary rows close the chain of stages into a ring, on which MUMPS' automatic choice of
#: ordering factors the indefinite KKT systems of the damper case more slowly.
PERIODIC_IPOPT_OPTIONS = {"mumps_pivot_order": 0}


def ipopt_options(cfg: StudyConfig) -> dict[str, Any]:
    """IPOPT options of the simultaneous NLPs of ``cfg`` (:data:`PERIODIC_IPOPT_OPTIONS` for ``initial="periodic"``,
    else IPOPT's defaults)."""
    return dict(PERIODIC_IPOPT_OPTIONS) if cfg.initial == "periodic" else {}


def start_objective_scale(J0: float) -> float:
    """trust-constr's objective factor ``σ = 1 / J0`` for the index ``J0`` at the start: its ``gtol`` is
    absolute, so the objective it sees is ``1`` there (``σ = 1`` where ``J0`` is not a positive finite number)."""
    return 1.0 / J0 if np.isfinite(J0) and J0 > 0 else 1.0


def with_sparsity(problem: NLProblem, L_hess: Any = None) -> NLProblem:
    """``problem`` with the structural sparsity of its stage derivatives (:func:`dtqp.nlp.detect_sparsity`: the
    rail models' derivatives are polynomial in ``(ξ, u, p)``, the MR law's smoothed ``|·|`` analytic, so the
    nonzeros at random stages are the structural ones). ``L_hess``: the integrand Hessian to read the pattern
    from when ``problem.L_hess`` is zero on part of the horizon (a warmup window)."""
    probe = problem if L_hess is None else problem.replace(L_hess=L_hess)
    return problem.replace(sparsity=detect_sparsity(probe))


def default_nlp_method() -> str:
    """IPOPT when cyipopt is installed, else scipy trust-constr."""
    import importlib.util
    return "ipopt" if importlib.util.find_spec("cyipopt") is not None else "trust-constr"


class SimultaneousProblem:
    """The simultaneous NLP of one study case.

    Parameters
    ----------
    cfg : study configuration (mesh, horizon, speed, track).
    plant : plant variable names held in ``p``.
    theta_ref : reference plant values (the start, and the scale of ``p``).
    bounds : ``(lo, hi)`` of every plant variable [N/m].
    device : what the four slots hold: ``"active"`` (actuators, ``F_s = u``) or ``"damper"`` (semi-active linear
        dampers, ``F_s = −c ∘ (R ξ)``).
    """

    def __init__(self, cfg: StudyConfig, plant: Sequence[str], theta_ref: Sequence[float],
                 bounds: tuple[float, float], device: str = "active") -> None:
        if device not in ("active", "damper"):
            raise ValueError(f"device must be 'active' or 'damper'; got {device!r}")
        self.cfg, self.device, self.plant = cfg, device, tuple(plant)
        self.lq = PlantProblem(cfg, "active", plant)
        model = self.lq.model
        self.theta_ref = np.asarray(theta_ref, dtype=float)
        th = self.lq.theta_dict(self.theta_ref)
        system = index_system(model, cfg.index_name, th)
        ders = index_system_derivatives(model, cfg.index_name, th)
        data = system.data
        for n in self.plant:
            if any(np.any(a) for a in (ders[n].B, ders[n].E_w, ders[n].E_wd, ders[n].data.D, ders[n].data.F,
                                         ders[n].data.F_d)):
                raise RailModelsError(f"plant variable {n!r} must enter the model through A and the output rows C "
                                      f"only (the NLP takes A(p), C(p) affine in p); got a plant-dependent B, D, "
                                      f"E_w or F")
        self.B, self.D, self.W = system.B, data.D, data.W
        self.F, self.Fd = data.F, data.F_d
        self.dA = np.stack([ders[n].A * s for n, s in zip(self.plant, self.theta_ref)])        # per unit p
        self.dC = np.stack([ders[n].data.C * s for n, s in zip(self.plant, self.theta_ref)])
        self.A0 = system.A - np.tensordot(np.ones(len(self.plant)), self.dA, 1)
        self.C0 = data.C - np.tensordot(np.ones(len(self.plant)), self.dC, 1)
        R = model.damper_velocity_map()                      # the filter states (if any) have no velocity part
        self.R = np.hstack([R, np.zeros((R.shape[0], system.n_filter))])
        self._disturbance = self.lq.disturbance_of(system)
        force = system.force_rows.astype(float)
        self._W_force, self._W_path = self.W * np.outer(force, force), self.W * np.outer(1 - force, 1 - force)
        self._cache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self._A_last: tuple[tuple[str, bytes], np.ndarray] | None = None
        self.p_bounds = (np.full(len(self.plant), bounds[0]) / self.theta_ref,
                         np.full(len(self.plant), bounds[1]) / self.theta_ref)

    # -- model pieces ------------------------------------------------------------------------------
    def _A(self, P):
        """``A(p) = A_0 + Σ_i p_i ∂A/∂p_i`` (read-only), kept for the last ``p``: ``f``, its Jacobian and the TR
        steps of the initial guesses ask for it many times at one ``p``."""
        P = np.asarray(P)
        key = (P.dtype.str, P.tobytes())
        last = self._A_last
        if last is None or last[0] != key:
            A = self.A0 + np.tensordot(P, self.dA, 1)
            A.flags.writeable = False
            last = self._A_last = (key, A)
        return last[1]

    def _C(self, P):
        return self.C0 + np.tensordot(P, self.dC, 1)

    def _track_terms(self, t):
        """``(d(t), e(t))``, cached per time vector: the NLP evaluates f and L many times on the same mesh."""
        key = (t.size, t[0], t[-1], float(np.sum(t)))
        hit = self._cache.get(key)
        if hit is None:
            w, wd = self.lq.model.disturbance(self.lq.track, t)
            hit = self._cache[key] = (self._disturbance(t)[:, :, 0], w @ self.F.T + wd @ self.Fd.T)
            if len(self._cache) > 8:
                self._cache.pop(next(iter(self._cache)))
        return hit

    def _e(self, t):
        return self._track_terms(t)[1]

    def _force(self, X, U):
        """Slot forces ``(n, 4)`` and their derivative with respect to the controls (elementwise)."""
        if self.device == "active":
            return U
        return -U * (X @ self.R.T)

    def f(self, t, X, U, P):
        return X @ self._A(P).T + self._force(X, U) @ self.B.T + self._track_terms(t)[0]

    def jac(self, t, X, U, P):
        n = t.size
        A = self._A(P)
        if self.device == "active":
            fx = np.broadcast_to(A, (n, *A.shape))
            fu = np.broadcast_to(self.B, (n, *self.B.shape))
        else:
            fx = A[None] - np.einsum("ij,nj,jk->nik", self.B, U, self.R)
            fu = -self.B[None] * (X @ self.R.T)[:, None, :]
        fp = np.einsum("pij,nj->nip", self.dA, X)
        return fx, fu, fp

    def hess(self, t, X, U, P, lam):
        """Blocks of ``∇² Σ_a λ_a f_a``: ``∂²/∂ξ∂p_i = ∂A/∂p_i`` and, for dampers, ``∂²/∂ξ_j∂c_k = −(λᵀB)_k R_kj``
        (``f`` is otherwise affine)."""
        n, (nx, nu), n_p = t.size, self.B.shape, len(self.plant)
        Hxu = np.zeros((n, nx, nu))
        if self.device == "damper":
            Hxu = -np.swapaxes((lam @ self.B)[:, :, None] * self.R[None], 1, 2)
        Hxp = np.einsum("na,iaj->nji", lam, self.dA)
        return (np.zeros((n, nx, nx)), Hxu, np.zeros((n, nu, nu)), Hxp, np.zeros((n, nu, n_p)),
                np.zeros((n, n_p, n_p)))

    # -- integrand rᵀ W(t) r: _L, _L_grad, _L_hess for a constant weight W; with a warmup, the window w(t) times
    # their value for the index rows plus their value for the slot-force rows (L is linear in W) -----------
    def _windowed(self, part, t, X, U, P):
        if not self.cfg.warmup:
            return part(t, X, U, P, self.W)
        w = self.cfg.objective_window(t)
        path, force = part(t, X, U, P, self._W_path), part(t, X, U, P, self._W_force)
        if isinstance(path, np.ndarray):
            return w * path + force
        return tuple(w.reshape(-1, *(1,) * (a.ndim - 1)) * a + b for a, b in zip(path, force))

    def L(self, t, X, U, P):
        return self._windowed(self._L, t, X, U, P)

    def L_grad(self, t, X, U, P):
        return self._windowed(self._L_grad, t, X, U, P)

    def L_hess(self, t, X, U, P):
        return self._windowed(self._L_hess, t, X, U, P)

    def _structural_L_hess(self, t, X, U, P):
        """The Hessian blocks without the window (the pattern :func:`with_sparsity` reads)."""
        return self._L_hess(t, X, U, P, self.W)

    def _L_hess(self, t, X, U, P, W):
        """Blocks of ``∇² rᵀ W r = 2 J_rᵀ W J_r + 2 Σ_y (W r)_y ∇² r_y`` over ``(ξ, u, p)``: ``J_r = [C(p) + D ∂F_s/∂ξ,
        D ∂F_s/∂u, ∂C/∂p ξ]``, and ``r`` is bilinear in ``(ξ, p)`` and, for dampers, in ``(ξ, c)``."""
        n, (nx, nu), n_p = t.size, self.B.shape, len(self.plant)
        C = self._C(P)
        r = X @ C.T + self._force(X, U) @ self.D.T + self._e(t)
        g = 2 * r @ W
        Jp = np.einsum("iyj,nj->nyi", self.dC, X)
        if self.device == "active":
            Jx = np.broadcast_to(C, (n, *C.shape))
            Ju = np.broadcast_to(self.D, (n, *self.D.shape))
        else:
            Jx = C[None] - np.matmul(self.D[None] * U[:, None, :], self.R[None])
            Ju = -self.D[None] * (X @ self.R.T)[:, None, :]
        J = np.concatenate([Jx, Ju, Jp], axis=2)
        M = 2 * np.matmul(np.swapaxes(J, 1, 2), np.matmul(W, J))
        x, u = slice(0, nx), slice(nx, nx + nu)
        pp = slice(nx + nu, nx + nu + n_p)
        Hxp = M[:, x, pp] + np.einsum("ny,iyj->nji", g, self.dC)
        Hxu = M[:, x, u]
        if self.device == "damper":
            Hxu = Hxu - np.swapaxes((g @ self.D)[:, :, None] * self.R[None], 1, 2)
        return M[:, x, x], Hxu, M[:, u, u], Hxp, M[:, u, pp], M[:, pp, pp]

    def _L(self, t, X, U, P, W):
        r = X @ self._C(P).T + self._force(X, U) @ self.D.T + self._e(t)
        return np.einsum("ni,ij,nj->n", r, W, r)

    def _L_grad(self, t, X, U, P, W):
        r = X @ self._C(P).T + self._force(X, U) @ self.D.T + self._e(t)
        g = 2 * r @ W                                        # dL/dr (n, ny)
        gF = g @ self.D                                      # dL/dF_s (n, 4)
        Lx = g @ self._C(P)
        if self.device == "active":
            Lu = gF
        else:
            Lx = Lx - (gF * U) @ self.R
            Lu = -gF * (X @ self.R.T)
        Lp = np.einsum("ni,pij,nj->np", g, self.dC, X)
        return Lx, Lu, Lp

    def problem(self) -> NLProblem:
        nx, nu = self.B.shape
        bounds, equality = self.cfg.boundary_conditions(nx)
        bounds.append(("p", self.p_bounds[0], self.p_bounds[1]))
        if self.device == "damper":
            bounds.append(("u", [DAMPER_RANGE[0]] * nu, [DAMPER_RANGE[1]] * nu))
        elif self.cfg.force_bound is not None:
            bounds.append(("u", [-self.cfg.force_bound] * nu, [self.cfg.force_bound] * nu))
        return with_sparsity(NLProblem(0.0, self.cfg.horizon, self.f, nx, nu, len(self.plant), jac=self.jac,
                                       L=self.L, L_grad=self.L_grad, hess=self.hess, L_hess=self.L_hess,
                                       bounds=bounds, equality=equality, inequality=self.stroke_rows(nx),
                                       name=f"{self.cfg.model}-{self.device}-simultaneous"), self._structural_L_hess)

    def stroke_rows(self, n_states: int) -> list[dict]:
        """The slot-stroke inequalities of ``cfg.stroke_bound`` for a problem with ``n_states`` states, the vehicle's
        first (none without a stroke bound)."""
        if self.cfg.stroke_bound is None:
            return []
        return stroke_constraints(self.lq.model.damper_displacement_map(), n_states, self.cfg.stroke_bound)

    def solve(self, guess: dtqp.Solution, c_ref: float | None = None, verbose: int = 0,
              max_iter: int = 500, method: str | None = None, progress: Any = None,
              tol: float | None = None, time_limit: float | None = None) -> dtqp.Solution:
        """Solve from the reference plant; ``guess`` gives the state (and, for ``active`` or without ``c_ref``,
        control) start; ``tol`` the optimizer's tolerance (default dtqp.nlp's); ``time_limit`` a wall-clock limit
        [s] of the solve (status ``time_limit`` when reached).

        With trust-constr the first barrier parameter and barrier tolerance are :data:`START_BARRIER` (scipy's
        default 0.1): the study's starts — the certified QP optimum at the start plant for the active case, the
        damping coefficients projected from it and their TR states for the damper case — satisfy every defect
        and are near a local optimum, which a large barrier parameter would first leave for the centre of the
        bounds (plant and damper coefficients) and then walk back to; and, as its ``gtol`` is absolute, the objective
        is scaled by the reciprocal of the index at the start (trapezoid rule on the start's mesh). With IPOPT the
        options are :func:`ipopt_options`."""
        nu = self.B.shape[1]
        U0 = guess.U if self.device == "active" or c_ref is None else np.full((guess.t.size, nu), c_ref)
        x_scale = np.maximum(np.max(np.abs(guess.X), axis=0), 1e-6)
        u_scale = np.maximum(np.max(np.abs(U0), axis=0), 1.0)
        scaling = dtqp.Scaling(x=x_scale, u=u_scale, p=1.0)
        method = method or self.cfg.nlp_solver or default_nlp_method()
        native = ({"initial_barrier_parameter": START_BARRIER, "initial_barrier_tolerance": START_BARRIER}
                  if method == "trust-constr" else ipopt_options(self.cfg))
        sigma = 1.0
        if method == "trust-constr":
            sigma = start_objective_scale(float(trapezoid(self.L(guess.t, guess.X, U0, np.ones(len(self.plant))),
                                                          guess.t)))
        return solve_nlp(self.problem(), nt=self.cfg.nt, defects="TR", quadrature="CTR",
                         initial_guess=(guess.X, U0, np.ones(len(self.plant))), scaling=scaling, method=method,
                         objective_scale=sigma,
                         options={"max_iter": max_iter, "native": native, "time_limit": time_limit,
                                  **({} if tol is None else {"tol": tol})},
                         verbose=verbose, progress=progress)


def simultaneous_result(name: str, case: SimultaneousProblem, sol: dtqp.Solution, elapsed: float) -> CaseResult:
    theta = sol.P * case.theta_ref if sol.P.size and np.all(np.isfinite(sol.P)) else case.theta_ref * np.nan
    return CaseResult(name, float(sol.objective), dict(zip(case.plant, map(float, theta))), sol.status.value,
                      elapsed, None, sol, {"device": case.device, "nlp_message": sol.message,
                                           "kkt_primal": sol.certificate.primal_residual if sol.certificate else None,
                                           "iterations": sol.iterations, "solver": sol.backend})


def run_simultaneous(name: str, case: SimultaneousProblem, guess: dtqp.Solution, c_ref: float | None = None,
                     verbose: int = 0, tol: float | None = None) -> CaseResult:
    """Solve one simultaneous case; ``verbose ≥ 1`` also prints the optimizer's progress (iteration, objective,
    constraint violation, elapsed time) to stderr every few seconds."""
    start = time.perf_counter()
    progress = progress_printer(f"{name} ({case.cfg.nlp_solver or default_nlp_method()})") if verbose >= 1 else None
    sol = case.solve(guess, c_ref, verbose=verbose, progress=progress, tol=tol)
    return simultaneous_result(name, case, sol, time.perf_counter() - start)
