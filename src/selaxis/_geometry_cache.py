"""A cache for tables that depend on an element's geometry only (not on its stiffnesses).

``functools.lru_cache`` keys a table by the whole element, so every element that differs only in
stiffness builds the table again: a calibration fit, which solves a trial element per evaluation
of its residuals, rebuilt the contact check's body tables, the slabs and the tendons' span
constants about 60 times per fit (a third of its time). :func:`geometry_cache` keys them by
:attr:`selaxis.geometry.Element.geometry_key` instead: equal geometry, one table, built from the
first element that asked for it.
"""

from __future__ import annotations

import functools
import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any, TypeVar

_F = TypeVar("_F", bound=Callable[..., Any])

#: The ``cache_clear`` of every geometry cache (:func:`clear_all`).
_CLEARS: list[Callable[[], None]] = []


def clear_all() -> None:
    """Empty every geometry cache (a benchmark's cold start)."""
    for clear in _CLEARS:
        clear()


def geometry_cache(maxsize: int) -> Callable[[_F], _F]:
    """Decorator: ``fn(element, *args)`` cached by ``(element.geometry_key, args)``, the
    ``maxsize`` most recently used kept (``cache_clear()`` empties it, as lru_cache's). Only for
    tables that do not depend on the stiffnesses, their stds or the names (tested per table)."""

    def decorate(fn: _F) -> _F:
        cache: OrderedDict[tuple[Any, ...], Any] = OrderedDict()
        lock = threading.Lock()  # (the table itself is built outside it; two threads may both)

        @functools.wraps(fn)
        def cached(element: Any, *args: Any) -> Any:
            key = (element.geometry_key, args)
            with lock:
                if key in cache:
                    cache.move_to_end(key)
                    return cache[key]
            value = fn(element, *args)
            with lock:
                cache[key] = value
                while len(cache) > maxsize:
                    cache.popitem(last=False)
            return value

        cached.cache_clear = cache.clear  # type: ignore[attr-defined]
        _CLEARS.append(cache.clear)
        return cached  # type: ignore[return-value]

    return decorate
