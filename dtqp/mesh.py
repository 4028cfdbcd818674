"""Time meshes (registry).

A mesh maps ``(t0, tf, n_points)`` to an increasing vector of node times including both ends.
``"ED"`` (alias ``"equidistant"``) is uniform; ``"USER"`` takes the user's points. Further meshes register
themselves with :func:`register_mesh`. On ``τ ∈ [-1, 1]`` with ``t = t0 + (tf - t0)(τ + 1)/2`` and
``N = n_points - 1``:

* ``"LGL"`` Legendre–Gauss–Lobatto: ``τ = ±1`` and the roots of ``P_N'``, by Newton's method on the
  three-term Legendre recurrence from the Chebyshev–Gauss–Lobatto points (the update
  ``τ ← τ - (τ P_N - P_{N-1}) / ((N + 1) P_N)``, quadratically convergent, ``O(N)`` memory, no tables);
  the nodes are symmetrized after the iteration;
* ``"CGL"`` Chebyshev–Gauss–Lobatto: ``τ_j = -cos(π j / N)``, evaluated as ``sin(π (2j - N) / (2N))``,
  which is exactly antisymmetric and accurate near ``τ = ±1``;
* ``"LGL-MI"`` composite LGL: equal intervals of :data:`MI_POINTS` LGL nodes each, neighbours sharing their
  end node (``nt = 1 + 4 · intervals``); :func:`multi_interval_lgl` builds one on any breakpoints (for mesh
  refinement), and :func:`lgl_interval_points` recognizes one.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ValidationError
from .registry import Registry

MeshFunction = Callable[[float, float, int], NDArray[np.float64]]
_MESHES: Registry[MeshFunction] = Registry("mesh")


def register_mesh(name: str, func: MeshFunction, aliases: tuple[str, ...] = ()) -> None:
    """Register a mesh under ``name`` (lower-case, hyphenated) and its aliases."""
    _MESHES.register(name, func, aliases)


def mesh_names() -> list[str]:
    return _MESHES.names() + ["user"]


def equidistant(t0: float, tf: float, n_points: int) -> NDArray[np.float64]:
    return np.linspace(t0, tf, n_points)


register_mesh("equidistant", equidistant, ("ED",))


def _legendre_pair(tau: NDArray[np.float64], N: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``P_N(τ)`` and ``P_{N-1}(τ)`` by the three-term recurrence (``N ≥ 1``)."""
    p_prev, p = np.ones_like(tau), tau.copy()
    for k in range(2, N + 1):
        p_prev, p = p, ((2 * k - 1) * tau * p - (k - 1) * p_prev) / k
    return p, p_prev


def lgl_nodes(n_points: int) -> NDArray[np.float64]:
    """Legendre–Gauss–Lobatto nodes on ``[-1, 1]``, increasing (see the module docstring)."""
    N = n_points - 1
    if N == 1:
        return np.array([-1.0, 1.0])
    tau = cgl_nodes(n_points)
    for _ in range(100):
        p, p_prev = _legendre_pair(tau, N)
        step = (tau * p - p_prev) / ((N + 1) * p)
        tau = tau - step
        if np.max(np.abs(step)) <= 4 * np.finfo(float).eps:
            break
    tau = 0.5 * (tau - tau[::-1])
    tau[0], tau[-1] = -1.0, 1.0
    return tau


def lgl_weights(n_points: int) -> NDArray[np.float64]:
    """Gauss–Lobatto quadrature weights ``2 / (N (N + 1) P_N(τ_j)²)`` at the LGL nodes on ``[-1, 1]``."""
    N = n_points - 1
    p, _ = _legendre_pair(lgl_nodes(n_points), N)
    return 2.0 / (N * (N + 1) * p ** 2)


def cgl_nodes(n_points: int) -> NDArray[np.float64]:
    """Chebyshev–Gauss–Lobatto nodes on ``[-1, 1]``, increasing (see the module docstring)."""
    N = n_points - 1
    return np.sin(np.pi * (2 * np.arange(n_points) - N) / (2 * N))


def _on_horizon(nodes: Callable[[int], NDArray[np.float64]]) -> MeshFunction:
    def mesh(t0: float, tf: float, n_points: int) -> NDArray[np.float64]:
        t = t0 + (tf - t0) * 0.5 * (nodes(n_points) + 1.0)
        t[0], t[-1] = t0, tf
        return t
    mesh.__doc__ = f"{nodes.__doc__.split(' on ')[0]} mapped to ``[t0, tf]``."
    return mesh


register_mesh("legendre-gauss-lobatto", _on_horizon(lgl_nodes), ("LGL",))
register_mesh("chebyshev-gauss-lobatto", _on_horizon(cgl_nodes), ("CGL",))

#: LGL points per interval of the ``"LGL-MI"`` mesh (degree-4 polynomials)
MI_POINTS = 5


def multi_interval_lgl(breaks: ArrayLike, points: int = MI_POINTS) -> NDArray[np.float64]:
    """Composite LGL nodes: ``points`` LGL nodes on each interval between increasing ``breaks`` (shared ends)."""
    breaks = np.asarray(breaks, dtype=float)
    tau = lgl_nodes(points)
    inner = breaks[:-1, None] + np.diff(breaks)[:, None] * 0.5 * (tau[None, :-1] + 1.0)
    return np.concatenate([inner.ravel(), breaks[-1:]])


def _multi_interval_mesh(t0: float, tf: float, n_points: int) -> NDArray[np.float64]:
    if (n_points - 1) % (MI_POINTS - 1):
        raise ValidationError(f"nt must be 1 + {MI_POINTS - 1}·(number of intervals) for the LGL-MI mesh "
                              f"({MI_POINTS} LGL points per interval); got {n_points} (e.g. "
                              f"{1 + (MI_POINTS - 1) * max(1, round((n_points - 1) / (MI_POINTS - 1)))})")
    return multi_interval_lgl(np.linspace(t0, tf, (n_points - 1) // (MI_POINTS - 1) + 1))


register_mesh("multi-interval-lgl", _multi_interval_mesh, ("LGL-MI",))


def lgl_interval_points(t: NDArray[np.float64]) -> int:
    """Points per interval of a composite LGL mesh (:func:`multi_interval_lgl`, any interval lengths): the
    largest ``m ≥ 3`` whose intervals all hold the ``m`` LGL nodes; 0 if there is none."""
    n = t.size
    for m in range(n, 2, -1):
        if (n - 1) % (m - 1):
            continue
        seg = t[:-1].reshape(-1, m - 1)
        ends = np.r_[seg[1:, 0], t[-1]]
        tau = 2.0 * (seg - seg[:, :1]) / (ends - seg[:, 0])[:, None] - 1.0
        if np.max(np.abs(tau - lgl_nodes(m)[None, :-1])) <= 1e-10:
            return m
    return 0


def lgl_intervals(t: NDArray[np.float64], user: str) -> NDArray[np.intp]:
    """Node indices ``(n_intervals, m)`` of the intervals of a composite LGL mesh (``user``: the caller)."""
    m = lgl_interval_points(t)
    if m == 0:
        raise ValidationError(f"{user} needs a composite LGL mesh with at least 3 points per interval (mesh='LGL-MI' "
                              "or dtqp.mesh.multi_interval_lgl(breaks, points)); got other points")
    return np.arange((t.size - 1) // (m - 1))[:, None] * (m - 1) + np.arange(m)


def barycentric_weights(tau: NDArray[np.float64]) -> NDArray[np.float64]:
    """Barycentric weights ``w_j ∝ 1 / Π_{k≠j} (τ_j - τ_k)`` of distinct nodes, normalized to ``max |w| = 1``.

    Computed from sums of logarithms (no overflow or underflow of the products for thousands of nodes).
    """
    diff = tau[:, None] - tau[None, :]
    np.fill_diagonal(diff, 1.0)
    log_w = -np.sum(np.log(np.abs(diff)), axis=1)
    sign = np.where(np.sum(diff < 0, axis=1) % 2 == 0, 1.0, -1.0)
    return sign * np.exp(log_w - np.max(log_w))


def barycentric_interpolate(nodes: NDArray[np.float64], values: NDArray, x: NDArray[np.float64]) -> NDArray:
    """The interpolating polynomial of ``(nodes, values)`` (``values`` ``(n, k)``) at ``x``, in the second
    barycentric form (exact at the nodes)."""
    w = barycentric_weights(nodes)
    diff = x[:, None] - nodes[None, :]
    hit = diff == 0
    diff[hit] = 1.0
    c = w[None, :] / diff
    out = (c @ values) / np.sum(c, axis=1)[:, None]
    rows, cols = np.nonzero(hit)
    out[rows] = values[cols]
    return out


def differentiation_matrix(tau: NDArray[np.float64]) -> NDArray[np.float64]:
    """The Lagrange-interpolation differentiation matrix of distinct nodes: ``(D v)_i = p'(τ_i)`` for the
    polynomial ``p`` of degree ``n - 1`` through ``(τ_j, v_j)``.

    Barycentric form (Berrut & Trefethen, *SIAM Rev.* 46, 2004): ``D_ij = (w_j / w_i) / (τ_i - τ_j)`` for
    ``i ≠ j`` and ``D_ii = -Σ_{j≠i} D_ij`` (exact on constants, which damps rounding errors).
    """
    w = barycentric_weights(tau)
    diff = tau[:, None] - tau[None, :]
    np.fill_diagonal(diff, 1.0)
    D = (w[None, :] / w[:, None]) / diff
    np.fill_diagonal(D, 0.0)
    np.fill_diagonal(D, -np.sum(D, axis=1))
    return D


def mesh_key(mesh: str | ArrayLike) -> str:
    """The registered name of a mesh name or alias, ``"user"`` for user points (unknown names raise)."""
    if not isinstance(mesh, str):
        return "user"
    return _MESHES.key(mesh, hint=", or an array of points")


def make_mesh(mesh: str | ArrayLike, t0: float, tf: float, n_points: int | None) -> NDArray[np.float64]:
    """Node times for a mesh name or user points.

    Parameters
    ----------
    mesh : a registered name (``"ED"``), or an array of user points (must start at ``t0``, end at ``tf``
        and increase strictly).
    n_points : number of nodes for named meshes (ignored, and may be ``None``, for user points).
    """
    if isinstance(mesh, str):
        key = mesh_key(mesh)
        if n_points is None or int(n_points) != n_points or n_points < 2:
            raise ValidationError(f"nt must be an integer of at least 2; got {n_points!r}")
        return _MESHES.get(key)(t0, tf, int(n_points))
    t = np.asarray(mesh, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValidationError(f"mesh points must be a 1-D array of at least 2 times; got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ValidationError("mesh points must be finite; got a NaN or Inf")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise ValidationError(f"mesh points must increase strictly; got t[{k}]={t[k]:g} >= t[{k + 1}]={t[k + 1]:g}")
    scale = max(abs(t0), abs(tf), 1.0)
    if abs(t[0] - t0) > 1e-12 * scale or abs(t[-1] - tf) > 1e-12 * scale:
        raise ValidationError(f"mesh points must start at t0={t0:g} and end at tf={tf:g}; got [{t[0]:g}, {t[-1]:g}]")
    if n_points is not None and n_points != t.size:
        raise ValidationError(f"nt must equal the number of mesh points ({t.size}) or be None; got {n_points}")
    return t
