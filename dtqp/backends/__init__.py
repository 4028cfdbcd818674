"""QP solver backends and their registry.

One module per backend, each named with a trailing underscore so it never shadows the solver's own package
(``clarabel_``, ``piqp_``, ``osqp_``, ``kkt_``, ``linprog_``, ``riccati_``, ``cvxpy_``, ``qpsolvers_``). Every backend subclasses
:class:`~dtqp.backends.base.Backend` and registers itself with :func:`register_backend`.

Names are case-insensitive. :func:`get_backend` returns a *new* backend instance; backends that reuse
structure between solves (``osqp``, ``kkt``) keep their cache on the instance, so hold on to it across a
co-design loop::

    backend = get_backend("osqp")
    for qp in qps:                     # same sparsity pattern, new values
        result = backend.solve(qp, SolverOptions())

Only the solver packages are imported lazily (inside ``solve``); importing this package is cheap.
"""
from __future__ import annotations

from ..errors import SolverNotInstalledError, UnknownNameError
from .base import Backend, BackendError, BackendResult, SolverOptions, Status, WarmStart

__all__ = [
    "Backend",
    "BackendError",
    "BackendResult",
    "SolverOptions",
    "Status",
    "WarmStart",
    "available_backends",
    "backend_names",
    "get_backend",
    "install_hint",
    "register_backend",
]

_REGISTRY: dict[str, type[Backend]] = {}


def register_backend(cls: type[Backend]) -> type[Backend]:
    """Register a backend class under ``cls.name`` (lower-cased); usable as a class decorator.

    Parameters
    ----------
    cls : a :class:`Backend` subclass with a non-empty ``name``.

    Returns
    -------
    The class itself, unchanged.
    """
    if not (isinstance(cls, type) and issubclass(cls, Backend)):
        raise TypeError(f"cls must be a subclass of dtqp.backends.Backend; got {cls!r}")
    key = cls.name.lower()
    if not key:
        raise ValueError(f"cls.name must be a non-empty string; got {cls.name!r} on {cls.__name__}")
    existing = _REGISTRY.get(key)
    if existing is not None and existing is not cls:
        raise ValueError(f"backend name {key!r} must be unique; already registered by {existing.__name__}")
    _REGISTRY[key] = cls
    return cls


def backend_names() -> list[str]:
    """Names of all registered backends (installed or not), sorted."""
    return sorted(_REGISTRY)


def available_backends() -> list[str]:
    """Names of the registered backends whose solver package is installed, sorted."""
    return [name for name in backend_names() if _REGISTRY[name].available()]


def install_hint(cls: type[Backend]) -> str:
    """The pip command that installs the package behind ``cls``."""
    if cls.extra:
        return f"pip install dtqp-railmodels[{cls.extra}]"
    return f"pip install {getattr(cls, 'pip_package', '') or cls.package}"


def get_backend(name: str | Backend) -> Backend:
    """A new instance of the backend registered as ``name`` (case-insensitive).

    Parameters
    ----------
    name : a registered backend name (see :func:`backend_names`), or a :class:`Backend` instance, which is
        returned unchanged (so callers can pass a backend that keeps its structure cache).

    Raises
    ------
    UnknownNameError
        ``name`` is not registered; the message lists the registered and the installed backends.
    SolverNotInstalledError
        ``name`` is registered but its package is missing; the message names the package and the pip extra.
    """
    if isinstance(name, Backend):
        return name
    if not isinstance(name, str):
        raise UnknownNameError(f"backend must be a backend name (str) or a Backend instance; got {name!r}")
    cls = _REGISTRY.get(name.strip().lower())
    if cls is None:
        extras = sorted({f"{n} ({install_hint(c)})" for n, c in _REGISTRY.items() if not c.available()})
        missing = f"; not installed: {', '.join(extras)}" if extras else ""
        raise UnknownNameError(
            f"backend must be one of the registered names {backend_names()}; got {name!r}. "
            f"Installed: {available_backends()}{missing}"
        )
    if not cls.available():
        package = getattr(cls, "pip_package", "") or cls.package
        raise SolverNotInstalledError(
            f"backend {cls.name!r} must have its package {package!r} installed; it is not. "
            f"Install it with `{install_hint(cls)}`, or use one of the installed backends {available_backends()}"
        )
    return cls()


# Registration happens on import of each backend module (solver packages are imported lazily inside solve).
from . import clarabel_, cvxpy_, kkt_, linprog_, osqp_, piqp_, qpsolvers_, riccati_  # noqa: E402,F401
