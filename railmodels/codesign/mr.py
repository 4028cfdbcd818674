r"""Simultaneous co-design with MR dampers in the controllable slots (S3, G3, P3 of thesis chapter 4).

Each of the four slots holds a Spencer (1997) modified Bouc–Wen damper (:mod:`railmodels.devices.mr_damper`)
commanded by a voltage ``v_j(t) ∈ [0, V_max]``. The NLP state appends the damper states to the vehicle
state ``ξ = [q; q']``::

    x = [ξ; y_1..y_4; z_1..z_4; u_1..u_4]      (n_x + 12 states; u_j the filtered voltage [V])
    controls: the command voltages v_1..v_4 [V];   parameters: the plant p = θ / θ_ref

Piston motion of damper ``j``: ``x_j = P_j ξ`` (relative displacement across the slot, positive when the
slot extends, :meth:`~railmodels.vehicle.model.LateralModel.damper_displacement_map`) and ``x_j' = R_j ξ``
(:meth:`~railmodels.vehicle.model.LateralModel.damper_velocity_map`). Spencer's force ``F_j = c_1 y_j' + k_1 x_j``
resists the extension (``F ≈ c x'`` at large velocity), so the force the slot pushes the bodies apart with
is ``F_s,j = −F_j`` — the sign of a passive damper ``u = −c (R ξ)`` of :mod:`railmodels.vehicle.model`::

    ξ'   = A(p) ξ + B F_s + d(t),          F_s = −(c_1(u) y' + k_1 P ξ)
    y_j' = (α(u) z + c_0(u) x' + k_0 (x − y)) / (c_0(u) + c_1(u))
    z_j' = −γ |x' − y'| z |z| − β (x' − y') z² + A (x' − y')                     (n = 2)
    u_j' = −η (u − v)

The accumulator preload ``−k_1 x_0`` of Spencer's model is a constant force: it is carried by the static
equilibrium about which the vehicle model is linearized and is left out (``x0 = 0``).

The performance index (4.2a, 4.1a or the comfort index) takes ``F_s`` as its slot-force term: with ``r = C_y(p) ξ
+ D F_s + e(t)`` the integrand is ``rᵀ W r`` exactly as in the active case, where ``F_s`` is the control (with the
warmup's row windows, :class:`~railmodels.codesign.simultaneous.SimultaneousProblem`). With the comfort index ``ξ``
holds the ``W_d`` filter states after the vehicle's, so ``x = [ξ; ξ_f; y; z; u]``; the damper maps ``P, R`` are
zero on the filter states.

Damper and voltage range: the rail-sized damper :func:`~railmodels.devices.mr_damper.rail_damper` (the Spencer set
×10, forces of ±15 kN at 2.5 Hz / 15 mm, the range of the car's 54.8 kN s/m passive lateral damper at
0.1–0.3 m/s) and ``V_max = params.v_max = 2.25 V``, the largest voltage of Spencer's identification: the
coefficients ``α(u), c_0(u), c_1(u)`` are fitted as linear in ``u`` on ``[0, 2.25] V`` only (the fluid
saturates magnetically above it), so a larger ``V_max`` would extrapolate the model.

Smoothing: ``|·|`` is replaced by ``sqrt(r² + ε²)`` with ``ε = 1e-5`` (m/s for ``|x' − y'|``, m for ``|z|``),
the same for the NLP and for the forward simulation that checks it. The smoothed ``z'`` differs from the
exact one by at most ``γ ε z² + γ |r| |z| ε + β |r| ε²`` (:func:`smoothing_error_bound`); with the yield
level ``z ≤ z_sat = sqrt(A / (β + γ)) = 6.4 mm`` and ``|r| ≤ 0.1 m/s`` that is ``≤ 0.025 m/s`` against the
``A |r|`` scale of ``z'`` (30 m/s at 0.1 m/s), i.e. below 1e-3 relative.

Derivatives: the Jacobian of ``f`` is analytic (:func:`~railmodels.devices.mr_damper.bouc_wen_jacobian` for the
damper rows, :func:`~railmodels.devices.mr_damper.mr_force_gradient` for the force in the vehicle rows, ``∂A/∂p ξ``
for the plant); the integrand gradient follows by the chain rule through ``F_s``. The class reuses the
vehicle part (``A(p)``, ``C_y(p)``, ``d``, ``e``, scaling of ``p``) of
:class:`~railmodels.codesign.simultaneous.SimultaneousProblem`.

Initial guess (better than an S5 trajectory with simulated damper states): the TR recursion of the coupled
vehicle + damper system itself, solved step by step by Newton's method on the NLP mesh, at the constant voltage
among ``{0, V_max/4, V_max/2, V_max}`` with the lowest index: the best "passive-on" MR design. It satisfies every
defect. From rest it is feasible; for the periodic steady state (the last of ``SETTLE_HORIZONS + 1`` horizons
from rest) ``x(0) = x(T)`` holds only as far as the transient has decayed, and the slowest modes of a stiff plant
leave a gap the optimizer closes.

Forward check (:meth:`MRProblem.forward_check`): the vehicle + damper ODE driven by the optimal voltage
interpolated linearly between the nodes (the control the TR defects imply), integrated by scipy Radau with
this Jacobian at ``rtol = 1e-10``, compared with the NLP states, forces and index.

Accuracy: TR on the study mesh (``h = 1e-2 s``) does not resolve the Bouc–Wen yield transitions (rates of
order 1e3/s, ``h λ ≈ 10``), so the NLP optimum and the forward simulation of its voltage differ there; the
difference falls at second order under mesh refinement (``tests/railmodels/test_mr_codesign.py``); ``run_mr(..., check=True)``
reports it with the result.
"""
from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp, trapezoid

import dtqp
from dtqp.nlp import NLProblem, progress_printer, solve_nlp

from ..errors import RailModelsError
from ..devices.mr_damper import (
    MRDamperParameters,
    bouc_wen_jacobian,
    mr_force_gradient,
    rail_damper,
    rhs_and_force,
)
from ..vehicle.model import LateralModel
from .cases import CaseResult, StudyConfig
from .simultaneous import SimultaneousProblem, default_nlp_method, start_objective_scale, with_sparsity

__all__ = [
    "EPS",
    "IPOPT_OPTIONS",
    "MRProblem",
    "RETRY_IPOPT_OPTIONS",
    "mr_slot_forces",
    "run_mr",
    "smoothing_error_bound",
]

#: Smoothing of ``|·|`` in the Bouc–Wen equation (m/s for the relative velocity, m for z).
EPS = 1e-5
#: Constant voltages (fractions of V_max) tried for the feasible initial guess.
GUESS_FRACTIONS = (0.0, 0.25, 0.5, 1.0)
#: horizons simulated before the one taken as the start of a periodic steady state
SETTLE_HORIZONS = 8
N_DAMPERS = 4
#: IPOPT options of the MR NLP. Its start satisfies the defects and is a good design: a small first barrier
#: parameter keeps IPOPT near it (and trust-constr, which :meth:`MRProblem.solve` starts with the same one).
IPOPT_OPTIONS = {"mu_init": 1e-3}
#: IPOPT options added to :data:`IPOPT_OPTIONS` for the second attempt of a study's MR start whose first attempt
#: did not end optimal (:func:`~railmodels.codesign.studies.plant_study`): the adaptive barrier update instead of
#: the monotone one, after whose early drop of the barrier parameter IPOPT can take hundreds of short steps
RETRY_IPOPT_OPTIONS = {"mu_strategy": "adaptive"}


def smoothing_error_bound(params: MRDamperParameters, eps: float, r_max: float, z_max: float | None = None) -> float:
    """Bound [m/s] on ``|z'_ε − z'|`` for ``|x' − y'| ≤ r_max`` and ``|z| ≤ z_max`` (default the yield level
    ``sqrt(A/(β+γ))``), for ``n = 2``: ``γ |z| (|r|_ε |z|_ε − |r| |z|) + β |r| ε² ≤ γ z ε (z + ε) + γ r z ε
    + β r ε²`` (each smoothed ``|a|_ε`` exceeds ``|a|`` by at most ``ε``)."""
    if params.n != 2:
        raise RailModelsError(f"params.n must be 2 for this bound; got {params.n}")
    z = np.sqrt(params.A / (params.beta + params.gamma)) if z_max is None else z_max
    return float(params.gamma * z * eps * (z + eps) + params.gamma * r_max * z * eps + params.beta * r_max * eps ** 2)


class MRProblem(SimultaneousProblem):
    """The simultaneous NLP with MR dampers in the four slots (states ``[ξ; y; z; u]``, controls ``v``).

    Parameters
    ----------
    cfg : study configuration (model, mesh, horizon, speed, track).
    plant : plant variable names held in ``p``.
    theta_ref : reference plant values (the start and the scale of ``p``) [N/m].
    bounds : ``(lo, hi)`` of the plant variables [N/m] (scalars or one per variable); default the study's plant box
        (:meth:`StudyConfig.plant_box`, so ``cfg.bounds = "physical"`` bounds the MR case too).
    params : damper parameters (default :func:`~railmodels.devices.mr_damper.rail_damper`); the preload ``x0`` is
        set to 0 (see the module docstring).
    eps : smoothing of ``|·|`` (> 0 for the NLP).
    v_max : largest command voltage [V] (default ``params.v_max``).
    """

    def __init__(self, cfg: StudyConfig, plant: Sequence[str], theta_ref: Sequence[float],
                 bounds: tuple[Any, Any] | None = None, params: MRDamperParameters | None = None,
                 eps: float = EPS, v_max: float | None = None) -> None:
        super().__init__(cfg, plant, theta_ref, cfg.plant_box(plant) if bounds is None else bounds, "active")
        self.device = "mr"
        base = params or rail_damper()
        self.params = dataclasses.replace(base, x0=0.0)
        self.v_max = float(base.v_max if v_max is None else v_max)
        if not (np.isfinite(eps) and eps > 0):
            raise RailModelsError(f"eps must be a positive smoothing width; got {eps!r}")
        if not (np.isfinite(self.v_max) and self.v_max > 0):
            raise RailModelsError(f"v_max must be a positive voltage [V]; got {v_max!r}")
        self.eps = float(eps)
        self.nx = self.B.shape[0]                           # vehicle states and the index's filter states, if any
        Pm = self.lq.model.damper_displacement_map()
        self.Pm = np.hstack([Pm, np.zeros((Pm.shape[0], self.nx - Pm.shape[1]))])
        if self.B.shape[1] != N_DAMPERS:
            raise RailModelsError(f"the model must have {N_DAMPERS} slots; got {self.B.shape[1]}")
        self.n_states = self.nx + 3 * N_DAMPERS
        # constant blocks of the Jacobian (damper j's component c = y, z, u sits at nx + 4 c + j)
        m = N_DAMPERS
        self._BB, self._BBB = np.tile(self.B, 2), np.tile(self.B, 3)
        self._PR, self._PPP, self._RRR = np.vstack([self.Pm, self.R]), np.tile(self.Pm, (3, 1)), np.tile(self.R, (3, 1))
        c, a, j = np.meshgrid(np.arange(3), np.arange(3), np.arange(m), indexing="ij")
        self._rows_s, self._cols_s = (self.nx + c * m + j).ravel(), (self.nx + a * m + j).ravel()

    # -- state layout ------------------------------------------------------------------------------
    def split(self, X: NDArray) -> tuple[NDArray, NDArray]:
        """``(ξ (n, n_x), s (3, n, 4))`` with ``s = [y, z, u]`` per damper."""
        nx = self.nx
        return X[:, :nx], X[:, nx:].reshape(X.shape[0], 3, N_DAMPERS).transpose(1, 0, 2)

    def _damper(self, X, U):
        """``(ξ, s', F)``: the vehicle states, the damper states' rates and the damper forces along ``X``."""
        xi, s = self.split(X)
        ds, F = rhs_and_force(s, xi @ self.Pm.T, xi @ self.R.T, U, self.params, self.eps)
        return xi, ds, F

    def _damper_jacobians(self, X, U):
        """``(ξ, J_s, J_in, ∂F/∂s, ∂F/∂[x, x'])`` along ``X`` (:func:`bouc_wen_jacobian`,
        :func:`mr_force_gradient`)."""
        xi, s = self.split(X)
        xs, xd = xi @ self.Pm.T, xi @ self.R.T
        J_s, J_in = bouc_wen_jacobian(s, xs, xd, U, self.params, self.eps)
        dF_ds, dF_din = mr_force_gradient(s, xs, xd, self.params)
        return xi, J_s, J_in, dF_ds, dF_din

    def slot_forces(self, X: NDArray) -> NDArray:
        """Forces ``F_s = −F`` (n, 4) [N] the slots push the bodies apart with, along states ``X``."""
        return mr_slot_forces(self.lq.model, X, self.params, self.eps)

    # -- NLP functions -----------------------------------------------------------------------------
    def _rhs(self, X, U, P, d):
        xi, ds, F = self._damper(X, U)
        dxi = xi @ self._A(P).T - F @ self.B.T + d
        return np.concatenate([dxi, ds.transpose(1, 0, 2).reshape(X.shape[0], -1)], axis=1)

    def f(self, t, X, U, P):
        return self._rhs(X, U, P, self._track_terms(t)[0])

    def jac(self, t, X, U, P):
        n, nx, N, m = X.shape[0], self.nx, self.n_states, N_DAMPERS
        xi, J_s, J_in, dF_ds, dF_din = self._damper_jacobians(X, U)
        fx = np.zeros((n, N, N))
        # vehicle rows: A(p) ξ − B F(P ξ, R ξ, s)
        dF_dxi = self._BB[None] * dF_din.transpose(1, 0, 2).reshape(n, 1, 2 * m)   # B diag(∂F/∂[x, x'])
        fx[:, :nx, :nx] = self._A(P)[None] - dF_dxi @ self._PR
        fx[:, :nx, nx:] = -self._BBB[None] * dF_ds.transpose(1, 0, 2).reshape(n, 1, 3 * m)
        # damper rows: ∂s'/∂ξ = J_in[:, x] P + J_in[:, x'] R, and the 3×3 blocks of each damper
        fx[:, nx:, :nx] = (J_in[:, 0].transpose(1, 0, 2).reshape(n, 3 * m, 1) * self._PPP[None]
                           + J_in[:, 1].transpose(1, 0, 2).reshape(n, 3 * m, 1) * self._RRR[None])
        fx[:, self._rows_s, self._cols_s] = J_s.transpose(2, 0, 1, 3).reshape(n, 9 * m)
        fu = np.zeros((n, N, m))
        j = np.arange(m)
        fu[:, nx + 2 * m + j, j] = J_in[2, 2]
        fp = np.zeros((n, N, len(self.plant)))
        fp[:, :nx, :] = np.einsum("pij,nj->nip", self.dA, xi)
        return fx, fu, fp

    def _damper_hessian(self, X: NDArray, U: NDArray, wy: NDArray, wz: NDArray, wF: NDArray) -> NDArray:
        """``∇²_x Σ_j (wy_j y'_j + wz_j z'_j + wF_j F_j)`` over the NLP state ``(n, N, N)`` (weights ``(n, 4)``).

        Each damper depends on its local variables ``w = (y, z, u, x = P ξ, x' = R ξ)`` only (``v`` enters
        ``u'`` linearly), so the local ``5 × 5`` Hessians are central differences of the analytic local
        Jacobians (:func:`bouc_wen_jacobian`, :func:`mr_force_gradient`) along each local variable, with steps
        far below the smoothing width ``eps`` that sets the curvature of ``|·|_ε``, then mapped by
        ``∂w/∂x``. (Those device functions work in real arithmetic, so the complex step is not available.)"""
        nx, N, m = self.nx, self.n_states, N_DAMPERS
        xi, s = self.split(X)
        base = [s[0], s[1], s[2], xi @ self.Pm.T, xi @ self.R.T]
        steps = (1e-3 * self.eps, 1e-3 * self.eps, 1e-6 * self.v_max, 1e-3 * self.eps, 1e-3 * self.eps)

        def weighted_gradient(w):
            J_s, J_in = bouc_wen_jacobian(np.array(w[:3]), w[3], w[4], U, self.params, self.eps)
            dF_ds, dF_din = mr_force_gradient(np.array(w[:3]), w[3], w[4], self.params)
            rows = [np.concatenate([J_s[r], J_in[r, :2]]) for r in (0, 1)]
            dF = np.concatenate([dF_ds, dF_din])
            return wy * rows[0] + wz * rows[1] + wF * dF                      # (5, n, 4)

        cols = []
        for k, h in enumerate(steps):
            plus, minus = list(base), list(base)
            plus[k], minus[k] = base[k] + h, base[k] - h
            cols.append((weighted_gradient(plus) - weighted_gradient(minus)) / (2 * h))
        local = np.stack(cols, axis=1)                                       # (5, 5, n, 4)
        local = 0.5 * (local + np.swapaxes(local, 0, 1))
        # ∂w/∂x (5, N) per damper: y, z, u pick their states, x and x' the rows of P and R
        T = np.zeros((m, 5, N))
        j = np.arange(m)
        for c in range(3):
            T[j, c, nx + c * m + j] = 1.0
        T[:, 3, :nx], T[:, 4, :nx] = self.Pm, self.R
        out = np.zeros((X.shape[0], N, N))
        for jj in range(m):  # Σ_j T_jᵀ H_j T_j, one damper at a time (batched over the stages)
            out += np.matmul(T[jj].T[None], np.matmul(np.moveaxis(local[:, :, :, jj], 2, 0), T[jj][None]))
        return out

    def hess(self, t, X, U, P, lam):
        """Blocks of ``∇² Σ_a λ_a f_a``: the damper terms (vehicle rows ``−(λ_ξᵀ B) F``, damper rows
        ``λ_y y' + λ_z z'``; :meth:`_damper_hessian`) and ``∂²/∂ξ∂p_i = ∂A/∂p_i``."""
        n, nx, N, m, n_p = X.shape[0], self.nx, self.n_states, N_DAMPERS, len(self.plant)
        Hxx = self._damper_hessian(X, U, lam[:, nx:nx + m], lam[:, nx + m:nx + 2 * m], -(lam[:, :nx] @ self.B))
        Hxp = np.zeros((n, N, n_p))
        Hxp[:, :nx] = np.einsum("na,iaj->nji", lam[:, :nx], self.dA)
        return (Hxx, np.zeros((n, N, m)), np.zeros((n, m, m)), Hxp, np.zeros((n, m, n_p)), np.zeros((n, n_p, n_p)))

    def _L_hess(self, t, X, U, P, W):
        """Blocks of ``∇² rᵀ W r = 2 J_rᵀ W J_r + 2 Σ_y (W r)_y ∇² r_y`` with ``r = C(p) ξ − D F + e``."""
        n, nx, N, m, n_p = X.shape[0], self.nx, self.n_states, N_DAMPERS, len(self.plant)
        xi, _, r = self._residual(t, X, P)
        _, s = self.split(X)
        dF_ds, dF_din = mr_force_gradient(s, xi @ self.Pm.T, xi @ self.R.T, self.params)
        g = 2 * r @ W
        Jx = np.empty((n, r.shape[1], N))
        Jx[:, :, :nx] = (self._C(P)[None] - np.matmul(self.D[None] * dF_din[0][:, None, :], self.Pm[None])
                         - np.matmul(self.D[None] * dF_din[1][:, None, :], self.R[None]))
        for c in range(3):
            Jx[:, :, nx + c * m:nx + (c + 1) * m] = -self.D[None] * dF_ds[c][:, None, :]
        J = np.concatenate([Jx, np.einsum("iyj,nj->nyi", self.dC, xi)], axis=2)
        M = 2 * np.matmul(np.swapaxes(J, 1, 2), np.matmul(W, J))
        Hxx = M[:, :N, :N] + self._damper_hessian(X, U, np.zeros((n, m)), np.zeros((n, m)), -(g @ self.D))
        Hxp = M[:, :N, N:].copy()
        Hxp[:, :nx] += np.einsum("ny,iyj->nji", g, self.dC)
        return (Hxx, np.zeros((n, N, m)), np.zeros((n, m, m)), Hxp, np.zeros((n, m, n_p)), M[:, N:, N:])

    def _residual(self, t, X, P):
        xi, Fs = X[:, :self.nx], self.slot_forces(X)
        return xi, Fs, xi @ self._C(P).T + Fs @ self.D.T + self._e(t)

    def _L(self, t, X, U, P, W):
        r = self._residual(t, X, P)[2]
        return np.einsum("ni,ij,nj->n", r, W, r)

    def _L_grad(self, t, X, U, P, W):
        xi, _, r = self._residual(t, X, P)
        _, s = self.split(X)
        dF_ds, dF_din = mr_force_gradient(s, xi @ self.Pm.T, xi @ self.R.T, self.params)
        g = 2 * r @ W
        gF = g @ self.D                                      # dL/dF_s; F_s = −F
        Lxi = g @ self._C(P) - (gF * dF_din[0]) @ self.Pm - (gF * dF_din[1]) @ self.R
        Ls = [-gF * dF_ds[c] for c in range(3)]
        Lp = np.einsum("ni,pij,nj->np", g, self.dC, xi)
        return np.concatenate([Lxi, *Ls], axis=1), np.zeros((X.shape[0], N_DAMPERS)), Lp

    def problem(self) -> NLProblem:
        N, m = self.n_states, N_DAMPERS
        bounds, equality = self.cfg.boundary_conditions(N)
        bounds += [("p", self.p_bounds[0], self.p_bounds[1]), ("u", [0.0] * m, [self.v_max] * m)]
        return with_sparsity(NLProblem(0.0, self.cfg.horizon, self.f, N, m, len(self.plant), jac=self.jac,
                                       L=self.L, L_grad=self.L_grad, hess=self.hess, L_hess=self.L_hess,
                                       bounds=bounds, equality=equality, inequality=self.stroke_rows(N),
                                       name=f"{self.cfg.model}-mr-simultaneous"),
                             self._structural_L_hess)

    # -- simulation ----------------------------------------------------------------------------------
    def mesh(self, nt: int | None = None) -> NDArray:
        return np.linspace(0.0, self.cfg.horizon, nt or self.cfg.nt)

    def tr_simulate(self, t: NDArray, V: NDArray, P: NDArray | None = None, tol: float = 1e-12,
                    max_newton: int = 50) -> NDArray:
        """The TR recursion ``x_{k+1} = x_k + h/2 (f_k + f_{k+1})`` from rest for node voltages ``V (nt, 4)``:
        the feasible point of the NLP defects for these controls (Newton per step)."""
        P = np.ones(len(self.plant)) if P is None else np.asarray(P, dtype=float)
        d = self._track_terms(t)[0]
        X = np.zeros((t.size, self.n_states))
        fk = self._rhs(X[:1], V[:1], P, d[:1])[0]
        for k in range(t.size - 1):
            X[k + 1], fk = self._tr_step(X[k], fk, t[k + 1] - t[k], t[k + 1:k + 2], V[k + 1:k + 2], P,
                                         d[k + 1:k + 2], tol, max_newton)
        return X

    def _tr_step(self, x0, f0, h, t1, v1, P, d1, tol, max_newton):
        """``(x, f(x))`` for ``G(x) = x − x0 − h/2 (f0 + f(x)) = 0``: Newton with backtracking on ``|G|`` (plain
        Newton can cycle across the kinks that the small ``eps`` leaves in ``z'``)."""
        base = x0 + h / 2 * f0
        eye = np.eye(self.n_states)

        def residual(x):
            f = self._rhs(x[None], v1, P, d1)[0]
            return x - base - h / 2 * f, f

        x = x0 + h * f0
        G, f = residual(x)
        for _ in range(max_newton):
            dx = np.linalg.solve(eye - h / 2 * self.jac(t1, x[None], v1, P)[0][0], G)
            step, g0 = 1.0, np.linalg.norm(G)
            while True:
                x_new = x - step * dx
                G_new, f_new = residual(x_new)
                if np.linalg.norm(G_new) <= (1 - 1e-4 * step) * g0 or step < 1e-6:
                    break
                step /= 2
            x, G, f = x_new, G_new, f_new
            if np.all(np.abs(step * dx) <= tol * (1.0 + np.abs(x))):
                return x, f
        raise RailModelsError(f"the TR step at t={t1[0]:.4g} s must converge in {max_newton} Newton iterations; "
                              f"it did not (refine the mesh)")

    def index(self, t: NDArray, X: NDArray, P: NDArray | None = None) -> float:
        """The composite-trapezoid index ``∫ rᵀ W r`` over the nodes ``t``."""
        P = np.ones(len(self.plant)) if P is None else np.asarray(P, dtype=float)
        return float(trapezoid(self.L(t, X, None, P), t))

    def simulate(self, t_nodes: NDArray, V: NDArray, P: NDArray, t_eval: NDArray, rtol: float = 1e-10,
                 eps: float | None = None):
        """Radau integration of the vehicle + damper ODE from rest for the voltage linear between the nodes.

        ``eps`` (default the NLP's) smooths ``|·|``; ``eps = 0`` integrates the exact Spencer model.
        Returns the scipy result (``.y`` of shape (n_states, t_eval.size))."""
        case = self if eps is None or eps == self.eps else self.with_eps(eps)
        return case._radau(t_nodes, V, P, t_eval, rtol)

    def _radau(self, t_nodes, V, P, t_eval, rtol):
        P = np.asarray(P, dtype=float)

        def volts(tt):
            return np.array([np.interp(tt, t_nodes, V[:, j]) for j in range(N_DAMPERS)])[None]

        def d(tt):
            return self._disturbance(np.array([tt]))[:, :, 0]      # the vehicle's and the filters' rows

        def rhs(tt, x):
            return self._rhs(x[None], volts(tt), P, d(tt))[0]

        def jac(tt, x):
            return self.jac(np.array([tt]), x[None], volts(tt), P)[0][0]

        scale = np.concatenate([np.full(self.nx, 1e-3), np.full(2 * N_DAMPERS, 1e-3), np.full(N_DAMPERS, 1.0)])
        sol = solve_ivp(rhs, (t_nodes[0], t_nodes[-1]), np.zeros(self.n_states), method="Radau", jac=jac,
                        t_eval=t_eval, rtol=rtol, atol=rtol * scale, first_step=1e-6)
        if not sol.success:
            raise RailModelsError(f"the forward simulation must succeed; got {sol.message!r}")
        return sol

    def forward_check(self, sol: dtqp.Solution, rtol: float = 1e-10, refine: int = 20,
                      eps: float | None = None) -> dict[str, float]:
        """Compare an NLP solution with the Radau simulation of its voltage (linear between nodes).

        Returns relative errors (max-norm over the nodes, divided by the max of the simulated quantity) of
        the vehicle states, the slot forces, the Bouc–Wen ``z``, and of the index, the simulated index taken
        by the trapezoid rule on a ``refine``× finer grid (the NLP's own quadrature error is included)."""
        t = sol.t
        fine = np.linspace(t[0], t[-1], refine * (t.size - 1) + 1)
        case = self if eps is None or eps == self.eps else self.with_eps(eps)
        res = case._radau(t, sol.U, sol.P, fine, rtol)
        Xf = res.y.T
        Xn = Xf[::refine]
        xi_n, s_n = self.split(sol.X)
        xi_s, s_s = self.split(Xn)
        Fn, Fs = self.slot_forces(sol.X), case.slot_forces(Xn)
        J_sim = float(trapezoid(case.L(fine, Xf, None, sol.P), fine))

        def rel(a, b):
            return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))

        return {"states": rel(xi_n, xi_s), "forces": rel(Fn, Fs), "z": rel(s_n[1], s_s[1]),
                "index": abs(float(sol.objective) - J_sim) / J_sim, "index_nlp": float(sol.objective),
                "index_sim": J_sim, "nt": int(t.size), "h": float(t[1] - t[0])}

    def with_eps(self, eps: float) -> MRProblem:
        """The same case with another smoothing width (``eps = 0``: the exact model, simulation only)."""
        other = object.__new__(MRProblem)
        other.__dict__.update(self.__dict__)
        other.eps = float(eps)
        other._cache = {}
        return other

    # -- solve ------------------------------------------------------------------------------------------
    def initial_guess(self, t: NDArray | None = None) -> tuple[NDArray, NDArray, NDArray, float]:
        """``(X, V, P, v)``: the TR trajectory at the best constant voltage ``v`` of ``GUESS_FRACTIONS × V_max`` on
        the reference plant — from rest (a feasible point), or for a periodic steady state the last horizon of
        a run from rest over ``SETTLE_HORIZONS + 1`` horizons (periodic as far as the transient has decayed)."""
        t = self.mesh() if t is None else t
        settle = SETTLE_HORIZONS if self.cfg.initial == "periodic" else 0
        h = t[1] - t[0]
        t_run = np.concatenate([t[0] + h * np.arange(settle * (t.size - 1)), t + settle * (t[-1] - t[0])])
        best = None
        for frac in GUESS_FRACTIONS:
            V = np.full((t.size, N_DAMPERS), frac * self.v_max)
            X = self.tr_simulate(t_run, np.full((t_run.size, N_DAMPERS), frac * self.v_max))[-t.size:]
            J = self.index(t, X)
            if best is None or J < best[0]:
                best = (J, X, V, frac * self.v_max)
        _, X, V, v = best
        return X, V, np.ones(len(self.plant)), v

    def solve(self, guess: tuple[NDArray, NDArray, NDArray] | dtqp.Solution | None = None, verbose: int = 0,
              max_iter: int = 500, method: str | None = None, tol: float = 1e-8, progress: Any = None,
              ipopt_options: dict[str, Any] | None = None, time_limit: float | None = None) -> dtqp.Solution:
        """Solve the MR NLP from ``guess`` (default :meth:`initial_guess`, which starts at the reference plant);
        IPOPT and trust-constr both start with the barrier parameter ``IPOPT_OPTIONS["mu_init"]``.
        ``ipopt_options``: IPOPT options on top of :data:`IPOPT_OPTIONS` (e.g. :data:`RETRY_IPOPT_OPTIONS`; with
        ``method="ipopt"`` only). ``time_limit``: wall-clock limit [s] of the solve (status ``time_limit`` when
        reached)."""
        method = method or self.cfg.nlp_solver or default_nlp_method()
        if ipopt_options and method != "ipopt":
            raise RailModelsError(f"ipopt_options apply to method='ipopt' only; got method={method!r} with "
                                  f"ipopt_options={ipopt_options!r}")
        if guess is None:
            X, V, P, _ = self.initial_guess()
            guess = (X, V, P)
        X0 = guess.X if isinstance(guess, dtqp.Solution) else guess[0]
        x_scale = np.maximum(np.max(np.abs(X0), axis=0), 1e-6)
        x_scale[self.nx + 2 * N_DAMPERS:] = self.v_max
        scaling = dtqp.Scaling(x=x_scale, u=np.full(N_DAMPERS, self.v_max), p=1.0)
        mu0 = IPOPT_OPTIONS["mu_init"]
        native = {**IPOPT_OPTIONS, **(ipopt_options or {})} if method == "ipopt" else {
            "initial_barrier_parameter": mu0, "initial_barrier_tolerance": mu0}
        sigma = 1.0
        if method == "trust-constr":
            P0 = guess.P if isinstance(guess, dtqp.Solution) else guess[2]
            sigma = start_objective_scale(self.index(self.mesh(X0.shape[0]), X0, P0))
        return solve_nlp(self.problem(), nt=self.cfg.nt, defects="TR", quadrature="CTR", initial_guess=guess,
                         scaling=scaling, method=method, objective_scale=sigma,
                         options={"max_iter": max_iter, "tol": tol, "native": native, "time_limit": time_limit},
                         verbose=verbose, progress=progress)


def run_mr(name: str, cfg: StudyConfig, plant: Sequence[str], theta_ref: Sequence[float], verbose: int = 0,
           check: bool = False, guess: tuple[NDArray, NDArray] | None = None, **options: Any) -> CaseResult:
    """Build and solve one MR case from the reference plant; a :class:`~railmodels.codesign.cases.CaseResult` with
    ``extra`` holding the device ``"mr"``, ``v_max``, ``eps``, the constant voltage of the initial guess (``None``
    for a given ``guess``) and its index, and (``check=True``) the forward-simulation errors of
    :meth:`MRProblem.forward_check`. ``guess``: states and voltages ``(X, V)`` to start from at ``theta_ref``
    instead of :meth:`MRProblem.initial_guess`."""
    start = time.perf_counter()
    case = MRProblem(cfg, plant, theta_ref)
    if guess is None:
        X, V, P, v0 = case.initial_guess()
    else:
        (X, V), P, v0 = guess, np.ones(len(case.plant)), None
    J0 = case.index(case.mesh(), X)
    if verbose >= 1 and "progress" not in options:
        options["progress"] = progress_printer(f"{name} ({cfg.nlp_solver or default_nlp_method()})")
    sol = case.solve((X, V, P), verbose=verbose, **options)
    elapsed = time.perf_counter() - start
    ok = sol.P.size and np.all(np.isfinite(sol.P))
    theta = sol.P * case.theta_ref if ok else case.theta_ref * np.nan
    extra: dict[str, Any] = {"device": "mr", "v_max": case.v_max, "eps": case.eps, "guess_voltage": v0,
                             "guess_objective": J0, "nlp_message": sol.message,
                             "kkt_primal": sol.certificate.primal_residual if sol.certificate else None,
                             "iterations": sol.iterations, "solver": sol.backend}
    if check and sol.status.is_optimal:
        extra["forward_check"] = case.forward_check(sol)
    return CaseResult(name, float(sol.objective), dict(zip(case.plant, map(float, theta))), sol.status.value,
                      elapsed, None, sol, extra)


def mr_slot_forces(model: LateralModel, X: NDArray, params: MRDamperParameters | None = None,
                   eps: float = EPS) -> NDArray:
    """Slot forces ``F_s = −F`` (nt, 4) [N] along MR states ``X = [ξ; y; z; u]`` or, with the comfort index,
    ``[ξ; ξ_f; y; z; u]`` (for the Fig. 4.10 damper forces); ``params`` default
    :func:`~railmodels.devices.mr_damper.rail_damper`, the damper of :class:`MRProblem`."""
    params = dataclasses.replace(params or rail_damper(), x0=0.0)
    nx, m = model.n_states, 3 * N_DAMPERS
    xi, s = X[:, :nx], X[:, X.shape[1] - m:].reshape(X.shape[0], 3, N_DAMPERS).transpose(1, 0, 2)
    return -rhs_and_force(s, xi @ model.damper_displacement_map().T, xi @ model.damper_velocity_map().T, s[2],
                          params, eps)[1]
