r"""The exact sparse Hessian of the NLP Lagrangian, on a fixed pattern, with values updated per call.

For multipliers ``ν`` of the defects and an objective factor ``σ`` the Lagrangian of the transcription is
``σ (½ zᵀ H z + gᵀ z + Σ_s q_s(z)) + νᵀ ζ(z)``. Its second-order part is a sum of **stage terms** — the
Hessians of ``λᵀ f(t, x, u, p)`` and ``w L(t, x, u, p)`` at one node or midpoint — so the Hessian is assembled
from per-stage blocks over ``(x, u, p)`` (``m = n_x + n_u + n_p``; only the entries of the problem's
:class:`~dtqp.nlp.structure.StageSparsity` when it has one), vectorized over the mesh:

* **TR**: ``ζ_k = x_{k+1} − x_k − h_k/2 (F_k + F_{k+1})`` gives node weights
  ``λ_i = −(h_{i−1} ν_{i−1} + h_i ν_i)/2``; the node samples ``w_i L_i`` add ``σ w_i ∇²L_i``. Node blocks only.
* **HS** (and midpoint samples of ``CQHS``): the midpoint state ``x_m = (x_k + x_{k+1})/2 + h/8 (F_k − F_{k+1})``
  enters ``f`` (weight ``λ_m = −4h/6 ν_k``) and the midpoint integrand ``ℓ = L + Σ ℓᵀMr`` (weight ``σ w_m``).
  With ``J_m = ∂(x_m, u_m, p)/∂(x_k, x_{k+1}, u_k, u_{k+1}, u_{m,k}, p)`` the midpoint stage contributes the dense
  interval block ``J_mᵀ ∇²_m J_m``, and, because ``x_m`` is itself nonlinear in ``z``,
  ``Σ_j G_j ∇² x_{m,j}`` with ``G = ∂(midpoint terms)/∂x_m``; ``∇² x_m = h/8 (∇²F_k − ∇²F_{k+1})`` folds into
  the node weights ``λ_k += h/8 G``, ``λ_{k+1} −= h/8 G``. The node weights of HS are
  ``−(h_{i−1} ν_{i−1} + h_i ν_i)/6`` plus those folds.

The stage blocks come from the model (:attr:`NLProblem.hess`, :attr:`NLProblem.L_hess`) or, when it gives none,
from the complex step of its analytic first derivatives (:meth:`NLPTranscription.stage_hessian`). The pattern
(constant ``H``, node blocks, interval blocks) is built once; a call sums the block values into it with one
``bincount`` over a precomputed index.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from .structure import bool_product, defect_masks


def _selection(mask: NDArray[np.bool_]) -> tuple[bool, NDArray, NDArray]:
    """``(dense, rows, cols)`` of the entries of a block pattern (row-major)."""
    ii, jj = np.nonzero(mask)
    return bool(np.all(mask)), ii, jj


def _entries(blocks: NDArray, selection: tuple[bool, NDArray, NDArray]) -> NDArray:
    """The selected entries of every block of ``blocks (n, a, b)``, block-major."""
    dense, ii, jj = selection
    return blocks.ravel() if dense else blocks[:, ii, jj].ravel()


class LagrangianHessian:
    """Fixed-pattern assembly of ``σ ∇²φ(z) + Σ_r ν_r ∇²ζ_r(z)`` for an :class:`NLPTranscription`.

    Attributes
    ----------
    rows, cols : the pattern (full, symmetric, row-major sorted), ``(nnz,)`` each.
    lower : mask of the pattern's lower triangle (``rows ≥ cols``).
    """

    def __init__(self, tr: Any) -> None:
        # tr: the NLPTranscription that owns this Hessian (not imported: dtqp.nlp.transcription imports this module)
        self.tr = tr
        prob, lay = tr.problem, tr.layout
        nt, ns = tr.t.size, tr.t.size - 1
        self.m = prob.n_states + prob.n_controls + prob.n_params
        self.node_index = np.concatenate([lay.x, lay.u, np.broadcast_to(lay.p, (nt, lay.p.size))], axis=1)
        self.midpoints = tr.hs or tr.mid_samples
        keys = ("xk", "xk1", "uk", "uk1", "um", "p") if tr.hs else ("xk", "xk1", "uk", "uk1", "p")
        self.interval_index = np.concatenate([tr.interval_index[k] for k in keys], axis=1) if self.midpoints \
            else np.zeros((ns, 0), dtype=np.intp)
        H = sp.coo_matrix(tr.H)
        self._H_data = H.data
        nidx, iidx = self.node_index, self.interval_index
        node_mask = np.ones((self.m, self.m), dtype=bool) if tr.sparsity is None else tr.sparsity.hessian_or_dense()
        self._node_select = _selection(node_mask)
        self._interval_select = _selection(self._interval_mask(node_mask)) if self.midpoints \
            else _selection(np.ones((0, 0), dtype=bool))
        (ni, nj), (ii, ij) = self._node_select[1:], self._interval_select[1:]
        rows = np.concatenate([H.row, nidx[:, ni].ravel(), iidx[:, ii].ravel()])
        cols = np.concatenate([H.col, nidx[:, nj].ravel(), iidx[:, ij].ravel()])
        n = tr.n
        keys_all = rows.astype(np.int64) * n + cols
        unique, self._inverse = np.unique(keys_all, return_inverse=True)
        self.rows, self.cols = (unique // n).astype(np.intp), (unique % n).astype(np.intp)
        self.nnz = unique.size
        self.lower = self.rows >= self.cols
        # every entry takes the value summed at its lower-triangle mirror: exactly symmetric
        self._mirror = np.searchsorted(unique, np.maximum(self.rows, self.cols).astype(np.int64) * n
                                       + np.minimum(self.rows, self.cols))
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(self.rows, minlength=n))])
        self.shape = (n, n)

    def pattern(self) -> sp.csr_matrix:
        """The structural pattern (unit values)."""
        return self.matrix(np.ones(self.nnz))

    def matrix(self, values: NDArray) -> sp.csr_matrix:
        """The CSR matrix with ``values`` on the pattern."""
        return sp.csr_matrix((values, self.cols, self.indptr), shape=self.shape)

    def values(self, z: NDArray, sigma: float, nu: NDArray | None) -> NDArray:
        """Values of ``σ ∇²φ(z) + Σ_r ν_r ∇²ζ_r(z)`` on the pattern (``nu=None``: the objective part only)."""
        tr = self.tr
        prob = tr.problem
        nx = prob.n_states
        nt, ns = tr.t.size, tr.t.size - 1
        has_nu = nu is not None and np.any(nu)
        has_obj = sigma != 0.0 and tr.has_samples
        c = tr._stage_derivatives(z) if self.midpoints and (has_nu or has_obj) else tr._stage(z)
        lam = np.zeros((nt, nx))
        V = np.asarray(nu, dtype=float).reshape(ns, nx) if has_nu else None
        lam_used = V is not None
        h = tr.h[:, None]
        if V is not None:
            share = (h / 6 if tr.hs else h / 2) * V
            lam[:-1] -= share
            lam[1:] -= share
        w_node = sigma * tr.w_nodes if has_obj and tr.node_samples else None
        nw = self.interval_index.shape[1]
        interval = np.zeros((ns, nw, nw))
        if self.midpoints and ((tr.hs and V is not None) or (has_obj and tr.mid_samples)):
            lam_m = -(4 / 6) * h * V if tr.hs and V is not None else None
            w_mid = sigma * tr.w_mid if has_obj and tr.mid_samples else None
            G = np.zeros((ns, nx))
            if lam_m is not None:
                G += np.matmul(lam_m[:, None, :], c["fxm"])[:, 0, :]
            if w_mid is not None:
                G += w_mid[:, None] * tr._mid_integrand(c, True)[1]["x"]
            lam[:-1] += h / 8 * G
            lam[1:] -= h / 8 * G
            lam_used = True
            Hm = tr.stage_hessian(tr.tm, c["Xm"], c["Ue"], c["P"], lam_m,
                                  w_mid if prob.L is not None else None)
            if w_mid is not None:
                Hm = Hm + w_mid[:, None, None] * self._lq_midpoint_hessian()
            Jm = self._midpoint_map(c["dXm"])
            interval = np.matmul(np.swapaxes(Jm, 1, 2), np.matmul(Hm, Jm))
        node = tr.stage_hessian(tr.t, c["X"], c["U"], c["P"], lam if lam_used else None, w_node) \
            if lam_used or w_node is not None else np.zeros((nt, self.m, self.m))
        data = np.concatenate([sigma * self._H_data, _entries(node, self._node_select),
                               _entries(interval, self._interval_select)])
        return np.bincount(self._inverse, data, self.nnz)[self._mirror]

    def _interval_mask(self, stage_mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """Pattern ``J_mᵀ ⊙ H_m ⊙ J_m`` of the interval blocks, ``H_m`` the stage pattern with the LQ midpoint
        terms (:mod:`dtqp.nlp.structure`); ``J_m``'s pattern is :meth:`_midpoint_map` of the patterns of
        ``∂x_m`` (those of the TR defect blocks: ``I ∨ J_x``, ``J_u``, ``J_p``)."""
        tr = self.tr
        if tr.sparsity is None:
            return np.ones((self.interval_index.shape[1],) * 2, dtype=bool)
        prob = tr.problem
        dX = defect_masks(tr.sparsity.jacobian, prob.n_states, prob.n_controls, hermite_simpson=False)
        Jm = self._midpoint_map({k: v[None].astype(float) for k, v in dX.items()})[0] != 0
        Hm = stage_mask | np.any(self._lq_midpoint_hessian() != 0, axis=0)
        return bool_product(bool_product(Jm.T, Hm), Jm)

    def _midpoint_map(self, dX: dict[str, NDArray]) -> NDArray:
        """``J_m (ns, m, nw)``: ``∂(x_m, u_e, p)`` with respect to the interval variables, from the blocks
        ``dX (ns, n_x, ·)`` of ``∂x_m`` (``ns`` their leading size: the intervals, or 1 for a pattern)."""
        tr = self.tr
        prob = tr.problem
        nx, nu, n_p = prob.n_states, prob.n_controls, prob.n_params
        ns = dX["xk"].shape[0]
        x_row = [dX["xk"], dX["xk1"], dX["uk"], dX["uk1"]] + ([np.zeros((ns, nx, nu))] if tr.hs else []) + [dX["p"]]
        eye_u, zu = np.broadcast_to(np.eye(nu), (ns, nu, nu)), np.zeros((ns, nu, nu))
        zx = np.zeros((ns, nu, nx))
        u_row = [zx, zx, zu, zu, eye_u] if tr.hs else [zx, zx, 0.5 * eye_u, 0.5 * eye_u]
        u_row = u_row + [np.zeros((ns, nu, n_p))]
        p_row = [np.zeros((ns, n_p, nx))] * 2 + [np.zeros((ns, n_p, nu))] * (3 if tr.hs else 2) \
            + [np.broadcast_to(np.eye(n_p), (ns, n_p, n_p))]
        return np.concatenate([np.concatenate(x_row, axis=2), np.concatenate(u_row, axis=2),
                               np.concatenate(p_row, axis=2)], axis=1)

    def _lq_midpoint_hessian(self) -> NDArray:
        """``∇²`` of the LQ Lagrange terms ``Σ ℓᵀ M r`` over ``(x, u, p)`` at the midpoints ``(ns, m, m)``."""
        if not hasattr(self, "_lq_mid"):
            tr = self.tr
            prob = tr.problem
            nx, nu = prob.n_states, prob.n_controls
            offset = {"x": 0, "u": nx, "p": nx + nu}
            out = np.zeros((tr.t.size - 1, self.m, self.m))
            for term, M in tr._mid_weights:
                if "1" in (term.left, term.right):
                    continue
                a, b = offset[term.left], offset[term.right]
                na, nb = M.shape[1], M.shape[2]
                out[:, a:a + na, b:b + nb] += M
                out[:, b:b + nb, a:a + na] += np.swapaxes(M, 1, 2)
            self._lq_mid = out
        return self._lq_mid
