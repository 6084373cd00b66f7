"""A cache for tables that depend on an element's geometry only (not on its stiffnesses).

``functools.lru_cache`` keys a table by the whole element, so every element that differs only in
stiffness builds the table again: a calibration fit, which solves a trial element per evaluation
of its residuals, rebuilt the contact check's body tables, the slabs and the tendons' span
constants about 60 times per fit (a third of its time). :func:`geometry_cache` keys them by
:attr:`selaxis.geometry.Element.geometry_key` instead: equal geometry, one table, built from the
first element that asked for it.

:func:`kept` is the other kind of cache the library keeps: a value of one element (its packed
table, its flat reference, its segment vectors), kept in the element's own ``__dict__`` as its
cached properties are, a dictionary look-up per call.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

_F = TypeVar("_F", bound=Callable[..., Any])
_T = TypeVar("_T")

#: The ``cache_clear`` of every geometry cache (:func:`clear_all`).
_CLEARS: list[Callable[[], None]] = []


def clear_all() -> None:
    """Empty every geometry cache (a benchmark's cold start)."""
    for clear in _CLEARS:
        clear()


class _Geometry:
    """An element seen through its geometry: hashed and compared by ``geometry_key`` alone, so
    that ``functools.lru_cache`` finds the table of an equal geometry, whatever the stiffnesses."""

    __slots__ = ("element", "key")

    def __init__(self, element: Any) -> None:
        self.element = element
        self.key = element.geometry_key

    def __hash__(self) -> int:
        return hash(self.key)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Geometry) and self.key == other.key


def geometry_cache(maxsize: int) -> Callable[[_F], _F]:
    """Decorator: ``fn(element, *args)`` cached by ``(element.geometry_key, args)`` in a
    ``functools.lru_cache`` of ``maxsize`` entries (``cache_clear()`` empties it). Only for
    tables that do not depend on the stiffnesses, their stds or the names (tested per table)."""

    def decorate(fn: _F) -> _F:
        @functools.lru_cache(maxsize=maxsize)
        def by_geometry(geometry: _Geometry, *args: Any) -> Any:
            return fn(geometry.element, *args)

        @functools.wraps(fn)
        def cached(element: Any, *args: Any) -> Any:
            return by_geometry(_Geometry(element), *args)

        cached.cache_clear = by_geometry.cache_clear  # type: ignore[attr-defined]
        _CLEARS.append(by_geometry.cache_clear)
        return cached  # type: ignore[return-value]

    return decorate


def kept(element: Any, name: str, key: Hashable, make: Callable[[], _T], limit: int | None = None) -> _T:
    """``make()``, made once per element and ``key`` and kept with the element: in its
    ``__dict__`` under ``name``, a dictionary by key (``key`` None where there is one value).
    Only for values nobody writes (every caller's arrays are read-only). ``limit``: at most that
    many keys, the dictionary emptied when a new one would pass it."""
    table: dict[Hashable, _T] | None = element.__dict__.get(name)
    if table is None:
        table = element.__dict__[name] = {}
    try:
        return table[key]
    except KeyError:
        if limit is not None and len(table) >= limit:
            table.clear()
        value = table[key] = make()
        return value
