"""One bounded, thread-safe cache for the objects coretray builds once and reuses.

casadi functions, integrators and compiled libraries are expensive to build and
cheap to call, so they are kept for the life of the process, keyed by what
they depend on. :class:`BoundedCache` holds at most ``maxsize`` of them and
evicts the least recently used one beyond that, so a long session (a fit, a
sweep over tray designs, a test run) never grows without bound.

Keys that contain ``id(obj)`` are only unique while ``obj`` lives: pass it as
``owner`` and the cache keeps a reference to it, and rebuilds an entry whose
owner is no longer the same object (an id reused after garbage collection).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any, Callable, Hashable, TypeVar

T = TypeVar("T")

#: One lock for every cache: a value built under one cache may fill another (an
#: integrator compiles a library), and a single lock cannot be taken in two orders.
_LOCK = threading.RLock()
_MISSING = object()


class BoundedCache:
    """Up to ``maxsize`` values by key, least recently used evicted first.

    Parameters
    ----------
    maxsize : most entries kept (1).
    """

    def __init__(self, maxsize: int):
        if maxsize < 1:
            raise ValueError("maxsize must be >= 1")
        self.maxsize = int(maxsize)
        self._items: OrderedDict[Hashable, tuple[Any, Any]] = OrderedDict()

    def get(self, key: Hashable, owner: Any = None, default: Any = None) -> Any:
        """The value cached for ``key`` (built for this ``owner``), else ``default``."""
        with _LOCK:
            hit = self._items.get(key, _MISSING)
            if hit is _MISSING or hit[0] is not owner:
                return default
            self._items.move_to_end(key)
            return hit[1]

    def put(self, key: Hashable, value: T, owner: Any = None) -> T:
        """Store ``value`` for ``key`` (kept with ``owner``) and return it."""
        with _LOCK:
            self._items[key] = (owner, value)
            self._items.move_to_end(key)
            while len(self._items) > self.maxsize:
                self._items.popitem(last=False)
        return value

    def get_or_make(self, key: Hashable, make: Callable[[], T], owner: Any = None) -> T:
        """The value for ``key`` (built for ``owner``), built by ``make()`` (under the lock)
        on a miss."""
        with _LOCK:
            hit = self._items.get(key, _MISSING)
            if hit is not _MISSING and hit[0] is owner:
                self._items.move_to_end(key)
                return hit[1]
            return self.put(key, make(), owner)

    def clear(self) -> None:
        """Forget every entry."""
        with _LOCK:
            self._items.clear()

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._items

    def keys(self) -> list:
        """The keys, least recently used first."""
        with _LOCK:
            return list(self._items)


__all__ = ["BoundedCache"]
