r"""Quadratures of the Lagrange terms (registry).

A quadrature gives weights at the mesh nodes and, optionally, at interval midpoints (where the state is the
defect method's midpoint state — the cubic Hermite interpolant — and the control is the midpoint control,
or the mean of the neighbouring node controls for methods without one):

* ``CEF`` composite (left) Euler:  ``∫ L ≈ Σ h_k L_k``                                  (order 1)
* ``CTR`` composite trapezoid:     ``∫ L ≈ Σ h_k (L_k + L_{k+1}) / 2``                  (order 2)
* ``CQHS`` composite Simpson with Hermite–Simpson midpoints: ``Σ h_k (L_k + 4 L_m + L_{k+1}) / 6``  (order 4)
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .errors import UnknownNameError


class Quadrature:
    """Base of the quadrature registry entries."""

    name: str = ""
    aliases: tuple[str, ...] = ()
    order: int = 0

    def weights(self, t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
        """Node weights ``(n_points,)`` and midpoint weights ``(n_points - 1,)`` (``None`` if unused)."""
        raise NotImplementedError


class CompositeEuler(Quadrature):
    name, aliases, order = "composite-euler", ("CEF",), 1

    def weights(self, t):
        w = np.zeros(t.size)
        w[:-1] = np.diff(t)
        return w, None


class CompositeTrapezoid(Quadrature):
    name, aliases, order = "composite-trapezoid", ("CTR",), 2

    def weights(self, t):
        h = np.diff(t)
        w = np.zeros(t.size)
        w[:-1] += h / 2
        w[1:] += h / 2
        return w, None


class CompositeHermiteSimpson(Quadrature):
    name, aliases, order = "composite-hermite-simpson", ("CQHS", "simpson"), 4

    def weights(self, t):
        h = np.diff(t)
        w = np.zeros(t.size)
        w[:-1] += h / 6
        w[1:] += h / 6
        return w, 4 * h / 6


_QUADRATURES: dict[str, Quadrature] = {}
_ALIASES: dict[str, str] = {}


def register_quadrature(quad: Quadrature) -> None:
    _QUADRATURES[quad.name] = quad
    for alias in (quad.name, *quad.aliases):
        _ALIASES[alias.lower()] = quad.name


for _q in (CompositeEuler(), CompositeTrapezoid(), CompositeHermiteSimpson()):
    register_quadrature(_q)

#: The quadrature DTQP pairs with each defect method when none is given.
DEFAULT_PAIRING = {"forward-euler": "composite-euler", "trapezoidal": "composite-trapezoid",
                   "hermite-simpson": "composite-hermite-simpson", "rk4": "composite-hermite-simpson",
                   "zero-order-hold": "composite-euler"}


def quadrature(name: str | Quadrature) -> Quadrature:
    """Look up a quadrature by name or alias (case-insensitive)."""
    if isinstance(name, Quadrature):
        return name
    key = _ALIASES.get(str(name).lower())
    if key is None:
        names = ", ".join(f"{q.name} ({'/'.join(q.aliases)})" for q in _QUADRATURES.values())
        raise UnknownNameError(f"quadrature must be one of: {names}; got {name!r}")
    return _QUADRATURES[key]
