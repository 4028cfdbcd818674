r"""Nonlinear dynamic optimization problems (the NLP extension of :class:`~dtqp.problem.LQProblem`).

An :class:`NLProblem` states

.. math::

    \min_{u(\cdot), x(\cdot), p}\; \int_{t_0}^{t_f} L(t, x, u, p)\,dt
        + \sum_{\text{lagrange}} \int \ell^\top M r\,dt + \sum_{\text{mayer}} \ell^\top M r
    \quad\text{s.t.}\quad \dot x = f(t, x, u, p),

with the bounds and linear equality / inequality constraints of :class:`~dtqp.problem.LQProblem`, in the
same forms. ``f``, its Jacobian and ``L`` are **vectorized over time**: they receive ``t (n,)``,
``X (n, n_states)``, ``U (n, n_controls)``, ``P (n_params,)`` and return one row per time.

Everything linear-quadratic (LQ Lagrange and Mayer terms, bounds, linear constraints) is held, and
validated, by an internal :class:`~dtqp.problem.LQProblem` with zero dynamics (:attr:`NLProblem.lq`), so the
NLP path transcribes those parts with the LQ machinery and they stay quadratic terms and linear constraints.
For simultaneous co-design the plant variables are the static parameters ``p``.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ValidationError
from ..problem import LQProblem
from .structure import StageSparsity

#: ``f(t, X, U, P) -> (n, n_states)``.
Dynamics = Callable[[NDArray, NDArray, NDArray, NDArray], NDArray]


@dataclass(frozen=True)
class NLProblem:
    """A nonlinear dynamic optimization problem (see the module docstring for the math).

    Parameters
    ----------
    t0, tf : horizon (``tf > t0``).
    f : dynamics ``f(t, X, U, P) -> (n, n_states)``, vectorized over the ``n`` times.
    n_states, n_controls, n_params : dimensions (``n_states ≥ 1``).
    jac : optional analytic Jacobian ``jac(t, X, U, P) -> (fx (n, nx, nx), fu (n, nx, nu), fp (n, nx, np))``;
        without it the defect Jacobian is formed by sparse finite differences with column grouping.
    L : optional nonlinear Lagrange integrand ``L(t, X, U, P) -> (n,)`` (integrated with the transcription's
        quadrature, at the same nodes and midpoints as the LQ terms).
    L_grad : optional gradient of ``L``: ``L_grad(t, X, U, P) -> (Lx (n, nx), Lu (n, nu), Lp (n, np))``.
    hess : optional second derivatives of ``f`` contracted with node weights ``Λ (n, nx)``:
        ``hess(t, X, U, P, Λ) -> (Hxx (n,nx,nx), Hxu (n,nx,nu), Huu (n,nu,nu), Hxp (n,nx,np), Hup (n,nu,np),
        Hpp (n,np,np))``, the blocks of ``∇² Σ_a Λ[:, a] f_a`` at every time. Without it they come from the
        complex step of ``jac`` (which must then accept complex arrays; where it does not — a ``ComplexWarning``
        or a real result — central differences of ``jac`` are used).
    L_hess : optional second derivatives of ``L``: ``L_hess(t, X, U, P) -> (Lxx, Lxu, Luu, Lxp, Lup, Lpp)`` in the
        shapes of ``hess`` (without it: the complex step of ``L_grad``).
    sparsity : optional :class:`~dtqp.nlp.structure.StageSparsity`, the structural nonzeros of ``∂f/∂(x, u, p)``
        and of the stage Hessians (e.g. from :func:`~dtqp.nlp.structure.detect_sparsity`); the transcription
        then stores only those entries. Without it every stage block is dense.
    lagrange, mayer, bounds, equality, inequality : LQ parts, in the forms of
        :class:`~dtqp.problem.LQProblem` (validated by it).
    name, metadata : labels.

    Callables are checked for shape once per solve, on the initial guess (see :func:`dtqp.nlp.solve_nlp`).
    """

    t0: float
    tf: float
    f: Dynamics
    n_states: int
    n_controls: int = 0
    n_params: int = 0
    jac: Callable[..., Any] | None = None
    L: Callable[..., Any] | None = None
    L_grad: Callable[..., Any] | None = None
    hess: Callable[..., Any] | None = None
    L_hess: Callable[..., Any] | None = None
    sparsity: StageSparsity | None = None
    lagrange: Sequence[Any] = ()
    mayer: Sequence[Any] = ()
    bounds: Sequence[Any] = ()
    equality: Sequence[Any] = ()
    inequality: Sequence[Any] = ()
    name: str = ""
    metadata: Mapping[str, Any] = field(default_factory=dict)
    lq: LQProblem = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for arg in ("f", "jac", "L", "L_grad", "hess", "L_hess"):
            value = getattr(self, arg)
            if not (callable(value) or (value is None and arg != "f")):
                expected = "a callable (t, X, U, P) -> array" + ("" if arg == "f" else " or None")
                raise ValidationError(f"{arg} must be {expected}; got {type(value).__name__}")
        if self.L_grad is not None and self.L is None:
            raise ValidationError("L_grad must come with L (the nonlinear integrand); got L_grad without L")
        if self.L_hess is not None and self.L_grad is None:
            raise ValidationError("L_hess must come with L_grad (the integrand's gradient); got L_hess without "
                                  "L_grad")
        if self.hess is not None and self.jac is None:
            raise ValidationError("hess must come with jac (the first derivatives of f); got hess without jac")
        if not isinstance(self.n_states, (int, np.integer)) or self.n_states < 1:
            raise ValidationError(f"n_states must be a positive integer; got {self.n_states!r}")
        if self.sparsity is not None:
            if not isinstance(self.sparsity, StageSparsity):
                raise ValidationError(f"sparsity must be a dtqp.nlp.StageSparsity or None; got "
                                      f"{type(self.sparsity).__name__}")
            self.sparsity.check(int(self.n_states), int(self.n_controls), int(self.n_params))
        lq = LQProblem(t0=self.t0, tf=self.tf, n_states=self.n_states, n_controls=self.n_controls,
                       n_params=self.n_params, lagrange=self.lagrange, mayer=self.mayer, bounds=self.bounds,
                       equality=self.equality, inequality=self.inequality, name=self.name,
                       metadata=self.metadata)
        set_ = object.__setattr__
        for name in ("t0", "tf", "n_states", "n_controls", "n_params", "lagrange", "mayer", "bounds",
                     "equality", "inequality", "metadata"):
            set_(self, name, getattr(lq, name))
        set_(self, "lq", lq)

    @classmethod
    def from_lq(cls, problem: LQProblem, **changes: Any) -> NLProblem:
        """The LQ problem as an NLP: ``f = A x + B u + G p + d`` with its exact Jacobian.

        ``changes`` replace fields of the result (e.g. ``L=...``); useful to check the NLP path against
        :func:`dtqp.solve` and as a starting point for a nonlinear variant.
        """
        if not isinstance(problem, LQProblem):
            raise ValidationError(f"problem must be an LQProblem; got {type(problem).__name__}")
        A, B, G, d = problem.A, problem.B, problem.G, problem.d

        def f(t, X, U, P):
            return (np.einsum("nij,nj->ni", A(t), X) + np.einsum("nij,nj->ni", B(t), U)
                    + np.einsum("nij,j->ni", G(t), P) + d(t)[:, :, 0])

        def jac(t, X, U, P):
            return A(t), B(t), G(t)

        nx, nu, n_p = problem.n_states, problem.n_controls, problem.n_params

        def hess(t, X, U, P, lam):  # f is affine in (x, u, p)
            n = t.size
            return (np.zeros((n, nx, nx)), np.zeros((n, nx, nu)), np.zeros((n, nu, nu)), np.zeros((n, nx, n_p)),
                    np.zeros((n, nu, n_p)), np.zeros((n, n_p, n_p)))

        fields: dict[str, Any] = {
            "t0": problem.t0, "tf": problem.tf, "f": f, "jac": jac, "hess": hess, "n_states": problem.n_states,
            "n_controls": problem.n_controls, "n_params": problem.n_params, "lagrange": problem.lagrange,
            "mayer": problem.mayer, "bounds": problem.bounds, "equality": problem.equality,
            "inequality": problem.inequality, "name": problem.name, "metadata": problem.metadata}
        fields.update(changes)
        return cls(**fields)

    def replace(self, **changes: Any) -> NLProblem:
        """A copy with some fields replaced (validated again)."""
        fields = {name: getattr(self, name) for name in (
            "t0", "tf", "f", "n_states", "n_controls", "n_params", "jac", "L", "L_grad", "hess", "L_hess",
            "sparsity", "lagrange", "mayer",
            "bounds", "equality", "inequality", "name", "metadata")}
        fields.update(changes)
        return NLProblem(**fields)
