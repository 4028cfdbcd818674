"""Time meshes (registry).

A mesh maps ``(t0, tf, n_points)`` to an increasing vector of node times including both ends.
``"ED"`` (alias ``"equidistant"``) is uniform; ``"USER"`` takes the user's points. Further meshes (e.g.
Legendre–Gauss–Lobatto) register themselves with :func:`register_mesh`.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import UnknownNameError, ValidationError

MeshFunction = Callable[[float, float, int], NDArray[np.float64]]
_MESHES: dict[str, MeshFunction] = {}
_ALIASES: dict[str, str] = {}


def register_mesh(name: str, func: MeshFunction, aliases: tuple[str, ...] = ()) -> None:
    """Register a mesh under ``name`` (lower-case, hyphenated) and its aliases."""
    _MESHES[name] = func
    for alias in (name, *aliases):
        _ALIASES[alias.lower()] = name


def mesh_names() -> list[str]:
    return sorted(_MESHES) + ["user"]


def equidistant(t0: float, tf: float, n_points: int) -> NDArray[np.float64]:
    return np.linspace(t0, tf, n_points)


register_mesh("equidistant", equidistant, ("ED",))


def make_mesh(mesh: str | ArrayLike, t0: float, tf: float, n_points: int | None) -> NDArray[np.float64]:
    """Node times for a mesh name or user points.

    Parameters
    ----------
    mesh : a registered name (``"ED"``), or an array of user points (must start at ``t0``, end at ``tf``
        and increase strictly).
    n_points : number of nodes for named meshes (ignored, and may be ``None``, for user points).
    """
    if isinstance(mesh, str):
        key = _ALIASES.get(mesh.lower())
        if key is None:
            raise UnknownNameError(f"mesh must be one of {mesh_names()} or an array of points; got {mesh!r}")
        if n_points is None or int(n_points) != n_points or n_points < 2:
            raise ValidationError(f"nt must be an integer of at least 2; got {n_points!r}")
        return _MESHES[key](t0, tf, int(n_points))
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
