r"""Structural sparsity of the stage derivatives of an NLP model, and what it implies for the transcription.

A model ``f(t, x, u, p)`` whose Jacobian ``∂f/∂(x, u, p)`` has structural zeros (a vehicle's state matrix couples
each body to few others) gives a defect Jacobian with the same zeros in every block, and a Lagrangian Hessian
with the zeros of ``∇²f_a`` and ``∇²L``. :class:`StageSparsity` states them once, over one stage; the
transcription then stores only the structural nonzeros. Both optimizers gain: fewer values to evaluate and
pass per iteration, and less fill in the factorization of the KKT system.

Boolean algebra of the chain rule (``⊙`` the boolean matrix product, ``I`` the identity pattern):

* TR defect blocks ``∂ζ/∂x_k = −I − h/2 f_x``: ``I ∨ J_x``; ``∂ζ/∂u_k``: ``J_u``; ``∂ζ/∂p``: ``J_p``;
* HS, through ``x_m = (x_k + x_{k+1})/2 + h/8 (F_k − F_{k+1})``: ``∂ζ/∂x_k``: ``I ∨ J_x ∨ J_x ⊙ (I ∨ J_x)``,
  ``∂ζ/∂u_k``: ``J_u ∨ J_x ⊙ J_u``, ``∂ζ/∂u_m``: ``J_u``, ``∂ζ/∂p``: ``J_p ∨ J_x ⊙ J_p``;
* an interval Hessian block ``J_mᵀ ∇²_m J_m`` has the pattern ``J_mᵀ ⊙ H ⊙ J_m``.

:func:`detect_sparsity` finds the pattern numerically: the union of the nonzeros of ``jac`` (and ``hess``,
``L_hess``) at a few random stages. For derivative entries that are real-analytic functions of
``(t, x, u, p)`` — polynomials, rational functions, ``exp``, smoothed absolute values — an entry that vanishes
at a random point vanishes identically with probability one. Piecewise definitions (``max``, ``abs``, ``sign``,
tables) break that premise: declare their pattern by hand. Either way, :meth:`NLPTranscription.check_callables`
verifies at the initial guess that the model has no nonzeros outside the declared pattern.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ValidationError


@dataclass(frozen=True)
class StageSparsity:
    """Structural nonzeros of the stage derivatives of ``f`` and ``L``: entries outside are zero for every
    ``(t, x, u, p)``.

    Parameters
    ----------
    jacobian : ``(n_states, m)`` booleans, ``m = n_states + n_controls + n_params``: the pattern of
        ``∂f/∂(x, u, p)`` (columns in the order ``x, u, p``).
    hessian : ``(m, m)`` booleans or ``None`` (dense): the union of the patterns of ``∇²f_a`` (every ``a``) and of
        ``∇²L`` over ``(x, u, p)``; made symmetric (``H ∨ Hᵀ``).
    """

    jacobian: NDArray[np.bool_]
    hessian: NDArray[np.bool_] | None = None

    def __init__(self, jacobian: ArrayLike, hessian: ArrayLike | None = None) -> None:
        J = np.asarray(jacobian)
        if J.ndim != 2 or J.dtype.kind not in "bui":
            raise ValidationError(f"StageSparsity jacobian must be a 2-D boolean array (n_states, n_states + "
                                  f"n_controls + n_params); got dtype {J.dtype}, shape {J.shape}")
        object.__setattr__(self, "jacobian", J.astype(bool))
        if hessian is not None:
            H = np.asarray(hessian)
            m = J.shape[1]
            if H.shape != (m, m) or H.dtype.kind not in "bui":
                raise ValidationError(f"StageSparsity hessian must be a boolean array of shape (m, m) = ({m}, {m}) "
                                      f"(m = columns of jacobian); got dtype {H.dtype}, shape {H.shape}")
            H = H.astype(bool)
            hessian = H | H.T
        object.__setattr__(self, "hessian", hessian)

    def check(self, n_states: int, n_controls: int, n_params: int) -> None:
        """Raise a ValidationError unless the shapes fit a problem of these dimensions."""
        m = n_states + n_controls + n_params
        if self.jacobian.shape != (n_states, m):
            raise ValidationError(f"sparsity.jacobian must have shape (n_states, n_states + n_controls + n_params) "
                                  f"= ({n_states}, {m}); got {self.jacobian.shape}")

    def hessian_or_dense(self) -> NDArray[np.bool_]:
        m = self.jacobian.shape[1]
        return np.ones((m, m), dtype=bool) if self.hessian is None else self.hessian


def bool_product(a: NDArray, b: NDArray) -> NDArray[np.bool_]:
    """The boolean matrix product ``a ⊙ b`` (``(a b)_{ij} = ∨_k a_ik ∧ b_kj``)."""
    return (a.astype(np.int64) @ b.astype(np.int64)) > 0


def defect_masks(jacobian: NDArray[np.bool_], n_states: int, n_controls: int, hermite_simpson: bool
                 ) -> dict[str, NDArray[np.bool_]]:
    """Pattern of every interval block of the defect Jacobian (keys ``xk, xk1, uk, uk1, um, p``)."""
    nx, nu = n_states, n_controls
    Jx, Ju, Jp = jacobian[:, :nx], jacobian[:, nx:nx + nu], jacobian[:, nx + nu:]
    x_block = np.eye(nx, dtype=bool) | Jx
    if not hermite_simpson:
        return {"xk": x_block, "xk1": x_block, "uk": Ju, "uk1": Ju, "p": Jp}
    x_block = x_block | bool_product(Jx, x_block)
    u_block = Ju | bool_product(Jx, Ju)
    return {"xk": x_block, "xk1": x_block, "uk": u_block, "uk1": u_block, "um": Ju,
            "p": Jp | bool_product(Jx, Jp)}


def detect_sparsity(problem: Any, samples: int = 3, rng: int | np.random.Generator | None = 0,
                    scale: ArrayLike | None = None) -> StageSparsity:
    """The union of the nonzeros of ``problem.jac`` (and of ``hess`` and ``L_hess`` when given) at ``samples``
    random stages (see the module docstring for when that is the structural pattern).

    Parameters
    ----------
    problem : an :class:`~dtqp.nlp.problem.NLProblem` with ``jac``.
    samples : random stages, drawn at once (one vectorized call per callable).
    rng : seed or generator of the random stages.
    scale : ``(n_states + n_controls + n_params,)`` typical magnitude of ``x, u, p`` (default 1): the stages are
        ``scale · N(0, 1)``, the times uniform on ``[t0, tf]``.

    Returns
    -------
    StageSparsity
        ``hessian`` is ``None`` (dense) when the model gives no ``hess``.
    """
    if problem.jac is None:
        raise ValidationError("detect_sparsity needs problem.jac (the analytic Jacobian); got jac=None")
    if not isinstance(samples, (int, np.integer)) or samples < 1:
        raise ValidationError(f"samples must be a positive integer; got {samples!r}")
    nx, nu, n_p = problem.n_states, problem.n_controls, problem.n_params
    m = nx + nu + n_p
    s = np.ones(m) if scale is None else np.broadcast_to(np.asarray(scale, dtype=float), (m,))
    gen = np.random.default_rng(rng)
    t = gen.uniform(problem.t0, problem.tf, samples)
    Z = gen.standard_normal((samples, m)) * s
    X, U, P = Z[:, :nx], Z[:, nx:nx + nu], Z[0, nx + nu:]
    fx, fu, fp = problem.jac(t, X, U, P)
    blocks = [np.asarray(v, dtype=float).reshape(samples, nx, -1) for v in (fx, fu, fp) if v is not None]
    J = np.any(np.concatenate(blocks, axis=2) != 0, axis=0)
    if J.shape != (nx, m):
        raise ValidationError(f"jac must return blocks of shapes (n, n_states, n_states / n_controls / n_params); "
                              f"got a combined {J.shape[0]} x {J.shape[1]} stage Jacobian, expected ({nx}, {m})")
    if problem.hess is None or (problem.L is not None and problem.L_hess is None):
        return StageSparsity(J)
    lam = gen.standard_normal((samples, nx))
    H = np.any(stage_blocks(problem.hess(t, X, U, P, lam), problem) != 0, axis=0)
    if problem.L is not None:
        H |= np.any(stage_blocks(problem.L_hess(t, X, U, P), problem) != 0, axis=0)
    return StageSparsity(J, H)


#: Names of the six stage Hessian blocks a model's ``hess`` / ``L_hess`` returns, with their row/column variables.
STAGE_BLOCKS = (("xx", "x", "x"), ("xu", "x", "u"), ("uu", "u", "u"), ("xp", "x", "p"), ("up", "u", "p"),
                ("pp", "p", "p"))


def stage_blocks(blocks: Any, prob: Any) -> NDArray:
    """The full symmetric ``(n, m, m)`` stage Hessian from ``(Hxx, Hxu, Huu, Hxp, Hup, Hpp)`` of a problem with
    ``n_states, n_controls, n_params``."""
    size = {"x": prob.n_states, "u": prob.n_controls, "p": prob.n_params}
    offset = {"x": 0, "u": size["x"], "p": size["x"] + size["u"]}
    n = np.shape(blocks[0])[0]
    m = sum(size.values())
    out = np.zeros((n, m, m))
    for (name, r, c), B in zip(STAGE_BLOCKS, blocks):
        if B is None or size[r] == 0 or size[c] == 0:
            continue
        B = np.asarray(B, dtype=float)
        rs, cs = slice(offset[r], offset[r] + size[r]), slice(offset[c], offset[c] + size[c])
        out[:, rs, cs] += B
        if r != c:
            out[:, cs, rs] += np.swapaxes(B, 1, 2)
    return out
