"""The plug-in interface every QP backend implements, and the one status vocabulary.

A backend is a class with a ``name``, the ``package`` it needs (and the pip ``extra`` that installs it), a
``supports_inequalities`` flag, and ``solve(qp, options, warm_start) -> BackendResult``. It converts
:class:`~dtqp.qp.QPData` to the native format, calls the solver, maps the native status to :class:`Status`
and returns the multipliers in the convention of :mod:`dtqp.qp`
(``H z + f + A_eqᵀ y + A_inᵀ λ + μ = 0``, ``λ ≥ 0``, ``μ = μ⁺ - μ⁻``). Native exceptions are wrapped
(``raise BackendError(...) from exc``); a solve that does not converge is a status, never an exception.
"""
from __future__ import annotations

import enum
import importlib.util
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from ..errors import DTQPError, ValidationError
from ..qp import QPData


class Status(str, enum.Enum):
    """Outcome of a solve (shared by every backend, the NLP path and the co-design drivers)."""

    OPTIMAL = "optimal"
    OPTIMAL_INACCURATE = "optimal_inaccurate"
    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"
    MAX_ITERATIONS = "max_iterations"
    TIME_LIMIT = "time_limit"
    NUMERICAL_ERROR = "numerical_error"
    SOLVER_ERROR = "solver_error"

    @property
    def is_optimal(self) -> bool:
        return self in (Status.OPTIMAL, Status.OPTIMAL_INACCURATE)


class BackendError(DTQPError, RuntimeError):
    """A solver crashed (as opposed to returning a non-optimal status)."""


@dataclass(frozen=True)
class SolverOptions:
    """Options every backend understands (each maps them to its native names).

    Parameters
    ----------
    tol : target relative tolerance for primal/dual residuals and gap.
    max_iter : iteration limit.
    time_limit : wall-clock limit [s]; ``None`` for none.
    verbose : print the solver's own log.
    native : extra native options passed through unchanged (backend-specific names).
    """

    tol: float = 1e-9
    max_iter: int = 10_000
    time_limit: float | None = None
    verbose: bool = False
    native: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (isinstance(self.tol, (int, float)) and 0 < self.tol < 1):
            raise ValidationError(f"tol must be a number in (0, 1); got {self.tol!r}")
        if not (isinstance(self.max_iter, (int, np.integer)) and self.max_iter > 0):
            raise ValidationError(f"max_iter must be a positive integer; got {self.max_iter!r}")
        if self.time_limit is not None and not (isinstance(self.time_limit, (int, float)) and self.time_limit > 0):
            raise ValidationError(f"time_limit must be a positive number of seconds or None; got {self.time_limit!r}")


@dataclass
class WarmStart:
    """A previous primal/dual point (same QP structure) to start from, where the backend supports it."""

    z: NDArray
    y_eq: NDArray | None = None
    y_ineq: NDArray | None = None
    mu: NDArray | None = None


@dataclass
class BackendResult:
    """What a backend returns: status, primal point and multipliers in the :mod:`dtqp.qp` convention."""

    status: Status
    z: NDArray | None
    y_eq: NDArray | None = None
    y_ineq: NDArray | None = None
    mu: NDArray | None = None
    iterations: int | None = None
    solve_time: float = 0.0
    message: str = ""
    info: Any = None


class Backend:
    """Base class of QP backends (see the module docstring)."""

    name: ClassVar[str] = ""
    package: ClassVar[str] = ""
    extra: ClassVar[str] = ""
    supports_inequalities: ClassVar[bool] = True
    supports_warm_start: ClassVar[bool] = False
    #: ``False`` for backends of linear programs only (``H = 0``)
    supports_quadratic: ClassVar[bool] = True

    @classmethod
    def available(cls) -> bool:
        return importlib.util.find_spec(cls.package) is not None

    def solve(self, qp: QPData, options: SolverOptions, warm_start: WarmStart | None = None) -> BackendResult:
        raise NotImplementedError
