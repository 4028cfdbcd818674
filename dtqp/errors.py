"""Exception hierarchy of :mod:`dtqp`.

Every error raised for bad input subclasses both :class:`DTQPError` and the matching builtin, so callers can
catch either. Messages read "``<argument>`` must <expectation>; got <received>".
"""
from __future__ import annotations


class DTQPError(Exception):
    """Base class of every exception raised by dtqp."""


class ValidationError(DTQPError, ValueError):
    """An argument has the wrong shape, value or type."""


class UnknownNameError(DTQPError, LookupError):
    """A method, mesh, quadrature or solver name is not registered."""


class SolverNotInstalledError(DTQPError, ImportError):
    """The package behind a registered solver backend is not installed."""


class NonConvexError(DTQPError, ValueError):
    """The transcribed Hessian is not positive semidefinite on the feasible subspace."""


class ExpressionError(DTQPError, ValueError):
    """A time-expression string uses names or syntax outside the safe whitelist."""
