r"""Variable, row and objective scaling of a QP (applied between transcription and the backend).

The backend solves, for diagonal ``D`` (variables), ``E`` (constraint rows) and a scalar ``σ`` (objective),

.. math::  z = D \tilde z + s,\quad \min \sigma(\tfrac12 \tilde z^\top D H D \tilde z + (D(Hs + f))^\top \tilde z)
    \;\text{s.t.}\; E_{eq} A_{eq} D \tilde z = E_{eq}(b_{eq} - A_{eq}s),\; \dots

and multipliers map back as ``y = E ỹ / σ``, ``μ = μ̃ / (σ D)``. ``D`` is the user's scale (per variable
block, e.g. ``x=[1e-3, 1e-2]`` m) times an automatic Ruiz equilibration of the KKT matrix
``[H Aᵀ; A 0]``, rounded to powers of two so that scaling adds no rounding error. Problems in physical units
(stiffnesses of 1e8 N/m, displacements of 1e-6 m) then reach the same relative accuracy as unit-scaled ones.

The scaled QP is a :class:`ScaledQPData`: the scaled matrices plus the QP they were scaled from
(``unscaled``) and the :class:`ScaledQP` that maps points between the two (``scaling``). A backend that
eliminates exactly, and so needs no equilibration (``riccati``), may work on the unscaled data and return its
point in the scaled coordinates with :meth:`ScaledQP.scale_solution`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from .errors import ValidationError
from .kernels import csc_maxima, csc_scaled
from .layout import Layout
from .qp import QPData


@dataclass(frozen=True)
class Scaling:
    """Scaling options.

    Parameters
    ----------
    auto : equilibrate the KKT matrix automatically (on by default).
    iterations : Ruiz iterations of the automatic equilibration.
    u, x, p : typical magnitudes of each component of the controls, states and parameters (scalars or
        vectors of length ``n_controls`` / ``n_states`` / ``n_params``); the variable is divided by them.
    u_shift, x_shift, p_shift : values subtracted before scaling (e.g. a nominal operating point).
    """

    auto: bool = True
    iterations: int = 10
    u: Any = None
    x: Any = None
    p: Any = None
    u_shift: Any = None
    x_shift: Any = None
    p_shift: Any = None

    def variable_scale(self, layout: Layout) -> tuple[NDArray, NDArray]:
        """User scale and shift for every entry of ``z``."""
        scale, shift = np.ones(layout.n), np.zeros(layout.n)
        blocks = {"u": [layout.u, layout.um], "x": [layout.x], "p": [layout.p[None, :]]}
        for var, index_list in blocks.items():
            n_comp = index_list[0].shape[-1]
            for target, value, positive in ((scale, getattr(self, var), True),
                                            (shift, getattr(self, f"{var}_shift"), False)):
                if value is None:
                    continue
                if index_list[0].size == 0:
                    raise ValidationError(f"scaling.{var}{'' if positive else '_shift'} needs {var} variables to "
                                          f"scale; got a problem without them (or a multiphase problem whose "
                                          f"phases differ in the dimension of {var})")
                vec = np.broadcast_to(np.asarray(value, dtype=float).reshape(-1), (n_comp,)) \
                    if np.size(value) in (1, n_comp) else None
                if vec is None:
                    raise ValidationError(f"scaling.{var}{'' if positive else '_shift'} must be a scalar or have "
                                          f"{n_comp} entries; got {np.size(value)}")
                if positive and not np.all((vec > 0) & np.isfinite(vec)):
                    raise ValidationError(f"scaling.{var} must be positive and finite; got {vec}")
                for index in index_list:
                    target[index] = vec
        return scale, shift


@dataclass
class ScaledQPData(QPData):
    """The QP data of a :class:`ScaledQP` (see the module docstring).

    Attributes
    ----------
    unscaled : the QP these data were scaled from.
    scaling : the scaling that maps ``unscaled`` to these data.
    """

    unscaled: QPData | None = field(default=None, repr=False, compare=False)
    scaling: ScaledQP | None = field(default=None, repr=False, compare=False)


@dataclass
class ScaledQP:
    """A scaled QP and the factors that map its solution back."""

    qp: ScaledQPData
    d: NDArray
    shift: NDArray
    e_eq: NDArray
    e_ineq: NDArray
    sigma: float
    #: per matrix (``"H"``, ``"Aeq"``, ``"Aineq"``): its pattern and the factor of every stored entry, so that
    #: re-applying these factors to a QP of the same pattern is one product of the values
    entry_scales: dict[str, tuple[NDArray, NDArray, NDArray]] = field(default_factory=dict, repr=False)

    def unscale(self, z: NDArray, y_eq: NDArray | None, y_ineq: NDArray | None, mu: NDArray | None
                ) -> tuple[NDArray, NDArray | None, NDArray | None, NDArray | None]:
        x = self.d * z + self.shift
        y = None if y_eq is None else self.e_eq * y_eq / self.sigma
        lam = None if y_ineq is None else self.e_ineq * y_ineq / self.sigma
        m = None if mu is None else mu / (self.sigma * self.d)
        return x, y, lam, m

    def scale_point(self, z: NDArray) -> NDArray:
        return (z - self.shift) / self.d

    def scale_solution(self, z: NDArray, y_eq: NDArray, y_ineq: NDArray, mu: NDArray
                       ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """The inverse of :meth:`unscale`: a point and multipliers of the original QP in scaled form."""
        return (self.scale_point(z), y_eq * self.sigma / self.e_eq, y_ineq * self.sigma / self.e_ineq,
                mu * self.sigma * self.d)


def _pow2(v: NDArray) -> NDArray:
    return np.exp2(np.round(np.log2(v)))


def _inv_sqrt(v: NDArray) -> NDArray:
    """``1/sqrt(v)`` where ``v > 0``, 1 elsewhere (empty rows and columns are left alone)."""
    return np.where(v > 0, 1.0 / np.sqrt(np.where(v > 0, v, 1.0)), 1.0)


class _Entries:
    """A CSC matrix's magnitudes, so that diagonal scaling and the per-column / per-row maxima of Ruiz are plain
    passes over the stored entries (:mod:`dtqp.kernels`).

    A diagonal factor comes out of a maximum exactly: ``max_i fl(x_i c) = fl(c max_i x_i)`` because rounding is
    monotone, so a column maximum of ``|diag(r) M diag(c)|`` only gathers ``r``. Out of a row maximum the row
    factor comes exactly when it is a power of two (Ruiz's row factors are), so a row maximum only repeats
    ``c`` along the columns.
    """

    def __init__(self, M: sp.csc_matrix) -> None:
        self.M = M
        self._abs: NDArray | None = None

    @property
    def abs(self) -> NDArray:
        if self._abs is None:
            self._abs = np.abs(self.M.data)
        return self._abs

    def maxima(self, r: NDArray, c: NDArray, rows: bool = True) -> tuple[NDArray, NDArray | None]:
        """Per-column and (with ``rows``) per-row maxima of ``|diag(r) M diag(c)|`` (``r`` powers of two)."""
        M = self.M
        return csc_maxima(self.abs, M.indices, M.indptr, M.shape[0], r, c, rows)

    def col_max(self, r: NDArray, c: NDArray) -> NDArray:
        """Per-column max of ``|diag(r) M diag(c)|``."""
        return self.maxima(r, c, rows=False)[0]

    def apply(self, r: NDArray, c: NDArray, factor: float = 1.0,
              cached: tuple[NDArray, NDArray, NDArray] | None = None
              ) -> tuple[sp.csc_matrix, tuple[NDArray, NDArray, NDArray]]:
        """``factor · diag(r) M diag(c)`` with the same sparsity pattern (so backends can reuse it), and
        ``(indptr, indices, entry factors)``; ``cached`` such a triple of the same factors, used when its
        pattern is this matrix's."""
        M = self.M
        if cached is not None and _same(cached[0], M.indptr) and _same(cached[1], M.indices):
            scale = cached[2]
            values = M.data * scale
        else:
            values, scale = csc_scaled(M.data, M.indices, M.indptr, r * factor, c)
        scaled = sp.csc_matrix((values, M.indices, M.indptr), shape=M.shape)
        return scaled, (M.indptr, M.indices, scale)


def _same(a: NDArray, b: NDArray) -> bool:
    return a is b or np.array_equal(a, b)


def scale_qp(qp: QPData, scale: NDArray, shift: NDArray, auto: bool = True, iterations: int = 10,
             reuse: ScaledQP | None = None) -> ScaledQP:
    """Apply user scale/shift and (optionally) Ruiz equilibration to a QP.

    Ruiz stops early once every factor rounds to 1 (typically after 3–6 iterations). ``reuse`` applies the factors
    of an earlier scaling of a QP of the same shapes instead (any diagonal scaling is exact; a co-design loop
    re-solving one transcription saves the equilibration — ``dtqp.solve`` falls back to a fresh one when a
    solve with reused factors does not certify).
    """
    H, Aeq, Ain = (_Entries(sp.csc_matrix(M)) for M in (qp.H, qp.Aeq, qp.Aineq))
    gradient = qp.H @ shift + qp.f
    if reuse is not None:
        return _apply(qp, gradient, H, Aeq, Ain, reuse.d, shift, reuse.e_eq, reuse.e_ineq, reuse.sigma, reuse)
    d = scale.copy()
    e_eq, e_in = np.ones(qp.Aeq.shape[0]), np.ones(qp.Aineq.shape[0])
    h_col = None  # column maxima of |D H D| at the current d (Ruiz's last iteration, if it converged)
    if auto:
        for _ in range(iterations):
            # bounds are scaled with their variable (lb / d), so they do not enter the column norms
            h_col = H.col_max(d, d)
            (a_col, a_row), (i_col, i_row) = Aeq.maxima(e_eq, d), Ain.maxima(e_in, d)
            col = np.maximum(h_col, np.maximum(a_col, i_col))
            factors = [_pow2(_inv_sqrt(v)) for v in (col, a_row, i_row)]
            if all(np.all(f == 1.0) for f in factors):
                break
            d, e_eq, e_in = d * factors[0], e_eq * factors[1], e_in * factors[2]
            h_col = None
    sigma = 1.0
    if auto:
        fs = d * gradient
        if h_col is None:
            h_col = H.col_max(d, d)
        typical = max(float(np.mean(h_col)) if H.abs.size else 0.0, float(np.max(np.abs(fs), initial=0)))
        sigma = float(_pow2(np.clip(1.0 / typical, 1e-6, 1e6))) if typical > 0 else 1.0
    return _apply(qp, gradient, H, Aeq, Ain, d, shift, e_eq, e_in, sigma)


def _apply(qp: QPData, gradient: NDArray, H: _Entries, Aeq: _Entries, Ain: _Entries, d: NDArray, shift: NDArray,
           e_eq: NDArray, e_in: NDArray, sigma: float, reuse: ScaledQP | None = None) -> ScaledQP:
    """The scaled QP for the factors ``d, e_eq, e_in, sigma`` (``gradient = H s + f`` at the shift ``s``;
    ``reuse``: the scaling these factors come from, whose entry factors serve matrices of its patterns)."""
    shifted = bool(np.any(shift))
    fs = d * gradient
    c0 = qp.c0 + float(qp.f @ shift + 0.5 * shift @ (qp.H @ shift)) if shifted else qp.c0
    cached = {} if reuse is None else reuse.entry_scales
    matrices, scales = {}, {}
    for name, entries, r, c, factor in (("H", H, d, d, sigma), ("Aeq", Aeq, e_eq, d, 1.0), ("Aineq", Ain, e_in, d, 1.0)):
        matrices[name], scales[name] = entries.apply(r, c, factor, cached.get(name))
    data = ScaledQPData(
        H=matrices["H"], f=sigma * fs, c0=sigma * c0,
        Aeq=matrices["Aeq"], beq=e_eq * (qp.beq - qp.Aeq @ shift if shifted else qp.beq),
        Aineq=matrices["Aineq"], bineq=e_in * (qp.bineq - qp.Aineq @ shift if shifted else qp.bineq),
        lb=(qp.lb - shift) / d, ub=(qp.ub - shift) / d,
        eq_groups=qp.eq_groups, ineq_groups=qp.ineq_groups, infeasible=qp.infeasible, structure=qp.structure,
        unscaled=qp)
    scaled = ScaledQP(data, d, shift, e_eq, e_in, sigma, scales)
    data.scaling = scaled
    return scaled
