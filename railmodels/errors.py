"""Exceptions raised by :mod:`railmodels`.

Every error the package raises on bad input is a :class:`RailModelsError`, which subclasses
:class:`ValueError`, so ``except ValueError`` keeps working for callers that do not know the package.
Messages read "``<argument>`` must <expectation>; got <received>".
"""

from __future__ import annotations

__all__ = ["RailModelsError", "UnknownNameError"]


class RailModelsError(ValueError):
    """Base class of every input error raised by :mod:`railmodels`."""


class UnknownNameError(RailModelsError, LookupError):
    """A name (DOF, output, plant variable, spectrum, subcommand option) is not known."""
