"""Registries by name: how predictors, allocators, planners and methods plug in.

Each stage protocol keeps one :class:`Registry` beside it
(:data:`crsaet.prediction.base.PREDICTORS`, :data:`crsaet.allocation.base.ALLOCATORS`,
:data:`crsaet.planning.base.PLANNERS`, :data:`crsaet.sim.methods.METHODS`). The built-in
implementations register themselves when their package is imported; a third-party package
adds its own through a Python entry point of the registry's group (``crsaet.predictors``,
``crsaet.allocators``, ``crsaet.planners``, ``crsaet.methods``): the entry point's name is
the registered name and its object the factory. Entry points are loaded on the first
lookup, once.

Example:
    >>> reg: Registry[int] = Registry("crsaet.examples", "example")
    >>> @reg.register("three")
    ... def _three() -> int:
    ...     return 3
    >>> reg.get("three")(), reg.names()
    (3, ['three'])
    >>> reg.get("four")
    Traceback (most recent call last):
    ...
    crsaet.errors.MethodError: unknown example 'four'; registered: three
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import metadata
from typing import Generic, TypeVar, overload

from crsaet.errors import MethodError

T = TypeVar("T")


class Registry(Generic[T]):
    """Named entries of one kind, extendable through the entry-point group ``group``.

    Args:
        group: the entry-point group third-party packages register under.
        what: what an entry is, for messages ("planner").
    """

    def __init__(self, group: str, what: str) -> None:
        self.group = group
        self.what = what
        self._entries: dict[str, T] = {}
        self._origin: dict[str, str] = {}
        self._loaded = False

    @overload
    def register(self, name: str) -> Callable[[T], T]: ...
    @overload
    def register(self, name: str, entry: T, *, origin: str = ...) -> T: ...

    def register(
        self, name: str, entry: T | None = None, *, origin: str = "crsaet"
    ) -> T | Callable[[T], T]:
        """Register ``entry`` under ``name``; without ``entry``, a decorator that does.

        Raises:
            MethodError: ``name`` is taken (names are never silently replaced).
        """
        if entry is None:

            def decorate(obj: T) -> T:
                self._add(name, obj, origin)
                return obj

            return decorate
        self._add(name, entry, origin)
        return entry

    def _add(self, name: str, entry: T, origin: str) -> None:
        if name in self._entries:
            raise MethodError(
                f"{self.what} {name!r} is registered twice "
                f"(by {self._origin[name]} and by {origin})"
            )
        self._entries[name] = entry
        self._origin[name] = origin

    def unregister(self, name: str) -> None:
        """Remove ``name`` (for tests and interactive sessions)."""
        self._entries.pop(name, None)
        self._origin.pop(name, None)

    def _load_entry_points(self) -> None:
        if self._loaded:
            return
        self._loaded = True
        for ep in metadata.entry_points(group=self.group):
            if ep.name in self._entries:
                continue  # already registered (a re-import, or by its package itself)
            try:
                obj = ep.load()
            except Exception as exc:
                raise MethodError(
                    f"cannot load {self.what} {ep.name!r} from entry point {ep.value!r} "
                    f"(group {self.group}): {type(exc).__name__}: {exc}"
                ) from exc
            dist = ep.dist.name if ep.dist is not None else ep.value
            self._add(ep.name, obj, dist)

    def get(self, name: str) -> T:
        """The entry registered as ``name``.

        Raises:
            MethodError: nothing is registered under ``name``.
        """
        self._load_entry_points()
        try:
            return self._entries[name]
        except KeyError:
            raise MethodError(
                f"unknown {self.what} {name!r}; registered: {', '.join(self._entries)}"
            ) from None

    def __contains__(self, name: object) -> bool:
        self._load_entry_points()
        return name in self._entries

    def names(self) -> list[str]:
        """Registered names, built-ins first, in registration order."""
        self._load_entry_points()
        return list(self._entries)

    def origin(self, name: str) -> str:
        """Who registered ``name``: ``crsaet`` or the distribution of its entry point."""
        self._load_entry_points()
        return self._origin[name]
