r"""Quadratures of the Lagrange terms (registry).

A quadrature gives weights at the mesh nodes and, optionally, at interval midpoints (where the state is the
defect method's midpoint state — the cubic Hermite interpolant — and the control is the midpoint control,
or the mean of the neighbouring node controls for methods without one):

* ``CEF`` composite (left) Euler:  ``∫ L ≈ Σ h_k L_k``                                  (order 1)
* ``CTR`` composite trapezoid:     ``∫ L ≈ Σ h_k (L_k + L_{k+1}) / 2``                  (order 2)
* ``CQHS`` composite Simpson with Hermite–Simpson midpoints: ``Σ h_k (L_k + 4 L_m + L_{k+1}) / 6``  (order 4)
* ``G`` Gauss–Lobatto on the LGL mesh: ``∫ L ≈ (tf - t0)/2 Σ w_j L_j``, ``w_j = 2 / (N (N + 1) P_N(τ_j)²)``,
  exact for polynomials of degree ``2 n_points - 3``;
* ``CC`` Clenshaw–Curtis on the CGL mesh, weights by Waldvogel's FFT formula (*BIT* 46, 2006), exact for
  polynomials of degree ``n_points - 1`` (and ``n_points`` for odd ``n_points``).

* ``G-MI`` composite Gauss–Lobatto on a composite LGL mesh (``LGL-MI``): Gauss–Lobatto on every interval.

The global quadratures check that the mesh is their node set (``ValidationError`` otherwise) and are the
default pairing of the pseudospectral defects ``PS`` on ``LGL`` and ``CGL`` meshes.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .errors import ValidationError
from .mesh import cgl_nodes, lgl_intervals, lgl_nodes, lgl_weights
from .registry import Registry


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


def clenshaw_curtis_weights(n_points: int) -> NDArray[np.float64]:
    """Clenshaw–Curtis weights at the CGL nodes on ``[-1, 1]`` (Waldvogel's FFT formula, ``O(N log N)``)."""
    n = n_points - 1
    if n == 1:
        return np.array([1.0, 1.0])
    odd = np.arange(1, n, 2)
    l, m = odd.size, n - odd.size
    v0 = np.concatenate([2.0 / odd / (odd - 2), [1.0 / odd[-1]], np.zeros(m)])
    v2 = -v0[:-1] - v0[:0:-1]
    g0 = -np.ones(n)
    g0[l] += n
    g0[m] += n
    g = g0 / (n ** 2 - 1 + n % 2)
    w = np.fft.ifft(v2 + g).real
    return np.concatenate([w, w[:1]])


class _NodeSetQuadrature(Quadrature):
    """A global quadrature defined on one node set of ``[-1, 1]`` (LGL, CGL), mapped to the mesh."""

    mesh_name = ""

    def nodes(self, n_points: int) -> NDArray[np.float64]:
        raise NotImplementedError

    def reference_weights(self, n_points: int) -> NDArray[np.float64]:
        raise NotImplementedError

    def weights(self, t):
        n = t.size
        tau = 2.0 * (t - t[0]) / (t[-1] - t[0]) - 1.0
        dev = np.max(np.abs(tau - self.nodes(n)))
        if dev > 1e-10:
            raise ValidationError(f"quadrature {self.name!r} must be used on the {self.mesh_name} mesh (mesh="
                                  f"{self.mesh_name!r}); got points that differ from its {n} nodes by {dev:.1e} "
                                  "(relative to the horizon)")
        return 0.5 * (t[-1] - t[0]) * self.reference_weights(n), None


class GaussLobatto(_NodeSetQuadrature):
    name, aliases, order, mesh_name = "gauss-lobatto", ("G", "gauss", "LGL"), 0, "LGL"  # spectral
    nodes, reference_weights = staticmethod(lgl_nodes), staticmethod(lgl_weights)


class ClenshawCurtis(_NodeSetQuadrature):
    name, aliases, order, mesh_name = "clenshaw-curtis", ("CC",), 0, "CGL"  # spectral
    nodes, reference_weights = staticmethod(cgl_nodes), staticmethod(clenshaw_curtis_weights)


class CompositeGaussLobatto(Quadrature):
    name, aliases, order = "composite-gauss-lobatto", ("G-MI", "CGLQ"), 0  # 2m - 2 with m points per interval

    def weights(self, t):
        index = lgl_intervals(t, f"quadrature {self.name!r}")
        w = np.zeros(t.size)
        h = t[index[:, -1]] - t[index[:, 0]]
        np.add.at(w, index, 0.5 * h[:, None] * lgl_weights(index.shape[1])[None, :])
        return w, None


_QUADRATURES: Registry[Quadrature] = Registry("quadrature")


def register_quadrature(quad: Quadrature) -> None:
    """Register a quadrature object under its name and aliases."""
    _QUADRATURES.register(quad.name, quad, quad.aliases)


for _q in (CompositeEuler(), CompositeTrapezoid(), CompositeHermiteSimpson(), GaussLobatto(), ClenshawCurtis(),
           CompositeGaussLobatto()):
    register_quadrature(_q)

#: The quadrature DTQP pairs with each defect method when none is given.
DEFAULT_PAIRING = {"forward-euler": "composite-euler", "trapezoidal": "composite-trapezoid",
                   "hermite-simpson": "composite-hermite-simpson", "rk4": "composite-hermite-simpson",
                   "zero-order-hold": "composite-euler"}


def quadrature(name: str | Quadrature) -> Quadrature:
    """Look up a quadrature by name or alias (case-insensitive)."""
    return name if isinstance(name, Quadrature) else _QUADRATURES.get(name)
