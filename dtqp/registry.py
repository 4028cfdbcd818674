"""Name registries of the method plug-ins (defect methods, quadratures, meshes).

Names are lower-case and hyphenated (``"hermite-simpson"``); DTQP's abbreviations (``"HS"``) are aliases;
look-ups are case-insensitive and an unknown name raises :class:`~dtqp.errors.UnknownNameError` listing every
registered name with its aliases.
"""
from __future__ import annotations

from typing import Generic, TypeVar

from .errors import UnknownNameError

T = TypeVar("T")


class Registry(Generic[T]):
    """Objects registered under a name and aliases.

    Parameters
    ----------
    argument : the argument name used in error messages (``"defects"``, ``"quadrature"``, ``"mesh"``).
    """

    def __init__(self, argument: str) -> None:
        self.argument = argument
        self._items: dict[str, T] = {}
        self._aliases: dict[str, tuple[str, ...]] = {}
        self._keys: dict[str, str] = {}

    def register(self, name: str, item: T, aliases: tuple[str, ...] = ()) -> None:
        self._items[name] = item
        self._aliases[name] = tuple(aliases)
        for alias in (name, *aliases):
            self._keys[alias.lower()] = name

    def key(self, name: str, hint: str = "") -> str:
        """The registered name of ``name`` or one of its aliases."""
        key = self._keys.get(str(name).lower())
        if key is None:
            listing = ", ".join(f"{n} ({'/'.join(a)})" if a else n for n, a in self._aliases.items())
            raise UnknownNameError(f"{self.argument} must be one of: {listing}{hint}; got {name!r}")
        return key

    def get(self, name: str) -> T:
        return self._items[self.key(name)]

    def names(self) -> list[str]:
        return sorted(self._items)
