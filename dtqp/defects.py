r"""Defect methods (registry): how the dynamics ``x' = A x + B u + G p + d`` become equality constraints.

Every method produces, for each mesh interval ``k`` (``h = t_{k+1} - t_k``), a linear defect
``ζ_k(x_k, x_{k+1}, u_k, u_{k+1}, um_k, p) = 0`` as a :class:`~dtqp.affine.LinearCombination`. With
``f_k = A_k x_k + B_k u_k + G_k p + d_k``:

* ``EF`` forward Euler:      ``ζ = x_{k+1} - x_k - h f_k``                                       (order 1)
* ``TR`` trapezoidal:        ``ζ = x_{k+1} - x_k - h/2 (f_k + f_{k+1})``                          (order 2)
* ``HS`` Hermite–Simpson (compressed): ``x_m = (x_k + x_{k+1})/2 + h/8 (f_k - f_{k+1})``,
  ``f_m = A_m x_m + B_m um_k + G_m p + d_m``, ``ζ = x_{k+1} - x_k - h/6 (f_k + 4 f_m + f_{k+1})``; the
  midpoint controls ``um_k`` are decision variables                                             (order 4)
* ``RK4`` classical Runge–Kutta with stage controls ``u_k, um_k, um_k, u_{k+1}``                (order 4)
* ``ZO`` zero-order hold, exact for ``u, p`` constant on each interval: ``ζ = x_{k+1} - Φ_k x_k - Γ_k u_k
  - Γ^p_k p - c_k`` with ``Φ_k = e^{A h}``, ``Γ_k = ∫_0^h e^{A (h - s)} B(t_k + s) ds`` (likewise ``G, d``).
  Requires a constant ``A``; constant ``B, G, d`` are integrated exactly by one augmented matrix exponential,
  time-varying ones by 16-point Gauss–Legendre quadrature on every interval (error ~ h^32 · B^(32)).

Methods are objects registered by name; new ones (pseudospectral, multi-interval) add entries, not branches.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from .affine import LinearCombination
from .errors import UnknownNameError, ValidationError
from .problem import LQProblem


@dataclass
class Discretization:
    """Problem matrices sampled on the mesh, shared by defect methods and quadratures.

    Node arrays have a leading axis of length ``n_points``; midpoint arrays of length ``n_points - 1``.
    """

    problem: LQProblem
    t: NDArray[np.float64]

    def __post_init__(self) -> None:
        self.h = np.diff(self.t)
        self.tm = 0.5 * (self.t[1:] + self.t[:-1])
        self._cache: dict[tuple[str, str], NDArray] = {}

    def at(self, name: str, where: str = "nodes") -> NDArray:
        """``A, B, G`` or ``d`` at the nodes (``(n_points, ...)``) or midpoints (``(n_points - 1, ...)``)."""
        key = (name, where)
        if key not in self._cache:
            times = self.t if where == "nodes" else self.tm
            self._cache[key] = getattr(self.problem, name)(times)
        return self._cache[key]

    def f_node(self, side: str) -> LinearCombination:
        """``f_k`` (``side="k"``) or ``f_{k+1}`` (``side="k1"``) on every interval."""
        sl = slice(None, -1) if side == "k" else slice(1, None)
        A, B, G, d = (self.at(n)[sl] for n in "ABGd")
        return LinearCombination({f"x{side}": A, f"u{side}": B, "p": G}, d[:, :, 0])

    def identity(self, key: str) -> LinearCombination:
        n = self.problem.n_states
        ns = self.h.size
        return LinearCombination({key: np.broadcast_to(np.eye(n), (ns, n, n))}, np.zeros((ns, n)))

    def f_mid(self, x_mid: LinearCombination) -> LinearCombination:
        """``f_m = A_m x_m + B_m um + G_m p + d_m`` for a midpoint state expression."""
        A, B, G, d = (self.at(n, "mid") for n in "ABGd")
        return x_mid.left_multiply(A) + LinearCombination({"um": B, "p": G}, d[:, :, 0])

    def hermite_midpoint(self) -> LinearCombination:
        """``x_m = (x_k + x_{k+1})/2 + h/8 (f_k - f_{k+1})``, the cubic Hermite midpoint."""
        return ((self.identity("xk") + self.identity("xk1")).scale(0.5)
                + (self.f_node("k") - self.f_node("k1")).scale(self.h / 8))


class DefectMethod:
    """Base of the defect-method registry entries.

    Attributes
    ----------
    name : registry key; ``aliases`` also resolve to it.
    order : formal order of accuracy (reported; convergence tests measure it).
    midpoint_controls : whether the method has controls at interval midpoints as decision variables.
    """

    name: str = ""
    aliases: tuple[str, ...] = ()
    order: int = 0
    midpoint_controls: bool = False

    def check(self, problem: LQProblem) -> None:
        """Raise if the method cannot transcribe the problem."""

    def defects(self, disc: Discretization) -> LinearCombination:
        raise NotImplementedError

    def midpoint_state(self, disc: Discretization) -> LinearCombination:
        """The state at interval midpoints, as used by midpoint quadratures (cubic Hermite by default)."""
        return disc.hermite_midpoint()


class ForwardEuler(DefectMethod):
    name, aliases, order = "forward-euler", ("EF", "euler"), 1

    def defects(self, disc: Discretization) -> LinearCombination:
        return disc.identity("xk1") - disc.identity("xk") - disc.f_node("k").scale(disc.h)


class Trapezoidal(DefectMethod):
    name, aliases, order = "trapezoidal", ("TR", "trapezoid"), 2

    def defects(self, disc: Discretization) -> LinearCombination:
        return (disc.identity("xk1") - disc.identity("xk")
                - (disc.f_node("k") + disc.f_node("k1")).scale(disc.h / 2))


class HermiteSimpson(DefectMethod):
    name, aliases, order, midpoint_controls = "hermite-simpson", ("HS",), 4, True

    def defects(self, disc: Discretization) -> LinearCombination:
        f_m = disc.f_mid(disc.hermite_midpoint())
        return (disc.identity("xk1") - disc.identity("xk")
                - (disc.f_node("k") + f_m.scale(4.0) + disc.f_node("k1")).scale(disc.h / 6))


class RungeKutta4(DefectMethod):
    name, aliases, order, midpoint_controls = "rk4", ("RK4", "runge-kutta-4"), 4, True

    def defects(self, disc: Discretization) -> LinearCombination:
        h = disc.h
        xk = disc.identity("xk")
        k1 = disc.f_node("k")
        k2 = disc.f_mid(xk + k1.scale(h / 2))
        k3 = disc.f_mid(xk + k2.scale(h / 2))
        A, B, G, d = (disc.at(n)[1:] for n in "ABGd")
        k4 = (xk + k3.scale(h)).left_multiply(A) + LinearCombination({"uk1": B, "p": G}, d[:, :, 0])
        return disc.identity("xk1") - xk - (k1 + k2.scale(2.0) + k3.scale(2.0) + k4).scale(h / 6)


class ZeroOrderHold(DefectMethod):
    name, aliases, order = "zero-order-hold", ("ZO", "ZOH"), 0  # exact for piecewise-constant inputs
    n_gauss = 16

    def check(self, problem: LQProblem) -> None:
        if not problem.A.is_constant:
            raise ValidationError("A must be constant for the zero-order-hold (ZO) method; got a time-varying "
                                  "A (use TR, HS or RK4 instead)")

    def defects(self, disc: Discretization) -> LinearCombination:
        prob = disc.problem
        nx, nu, n_p = prob.n_states, prob.n_controls, prob.n_params
        A = prob.A.value
        h = disc.h
        ns = h.size
        # distinct interval lengths (an equidistant mesh has one): matrix exponentials are computed once each
        h_unique, inverse = np.unique(np.round(h, 14), return_inverse=True)
        h_unique = np.array([h[inverse == i][0] for i in range(h_unique.size)])
        inputs = [("uk", prob.B), ("p", prob.G), ("d", prob.d)]
        if all(m.is_constant for _, m in inputs):
            widths = [nu, n_p, 1]
            n_aug = nx + sum(widths)
            M = np.zeros((h_unique.size, n_aug, n_aug), dtype=np.result_type(A, prob.B.value, prob.G.value,
                                                                              prob.d.value))
            M[:, :nx, :nx] = A
            col = nx
            for (_, mat), w in zip(inputs, widths):
                M[:, :nx, col:col + w] = mat.value
                col += w
            E = scipy.linalg.expm(M * h_unique[:, None, None])[inverse]
            Phi = E[:, :nx, :nx]
            gam = {}
            col = nx
            for (key, _), w in zip(inputs, widths):
                gam[key] = E[:, :nx, col:col + w]
                col += w
        else:
            nodes, weights = np.polynomial.legendre.leggauss(self.n_gauss)
            s = 0.5 * (nodes + 1.0)  # on [0, 1]
            Phi = scipy.linalg.expm(A * h_unique[:, None, None])[inverse]
            # e^{A h (1 - s_j)} for every distinct h and node
            Ej = scipy.linalg.expm(A * (h_unique[:, None] * (1.0 - s))[:, :, None, None])[inverse]
            times = (disc.t[:-1, None] + h[:, None] * s).ravel()
            gam = {}
            for key, mat in inputs:
                vals = mat(times).reshape(ns, self.n_gauss, nx, mat.shape[1])
                gam[key] = 0.5 * h[:, None, None] * np.einsum("j,sjab,sjbc->sac", weights, Ej, vals)
        d_term = gam.pop("d")[:, :, 0]
        terms = {"xk1": np.broadcast_to(np.eye(nx), (ns, nx, nx)), "xk": -Phi, "uk": -gam["uk"],
                 "p": -gam["p"]}
        return LinearCombination(terms, -d_term)


_METHODS: dict[str, DefectMethod] = {}
_ALIASES: dict[str, str] = {}


def register_defect_method(method: DefectMethod) -> None:
    """Register a defect method object under its name and aliases."""
    _METHODS[method.name] = method
    for alias in (method.name, *method.aliases):
        _ALIASES[alias.lower()] = method.name


for _m in (ForwardEuler(), Trapezoidal(), HermiteSimpson(), RungeKutta4(), ZeroOrderHold()):
    register_defect_method(_m)


def defect_method(name: str | DefectMethod) -> DefectMethod:
    """Look up a defect method by name or alias (case-insensitive)."""
    if isinstance(name, DefectMethod):
        return name
    key = _ALIASES.get(str(name).lower())
    if key is None:
        names = ", ".join(f"{m.name} ({'/'.join(m.aliases)})" for m in _METHODS.values())
        raise UnknownNameError(f"defects must be one of: {names}; got {name!r}")
    return _METHODS[key]


def defect_names() -> list[str]:
    return sorted(_METHODS)
