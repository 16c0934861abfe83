"""Caches bounded by the bytes they hold, and the measure of those bytes.

A count bounds nothing when one entry is a 1M-triangle mesh and the next a
box: every in-memory cache of the service is a :class:`ByteCache`, which
drops its least recently used entries once their bytes pass its budget and
says in :meth:`ByteCache.stats` what it holds (``/health`` reports it).
"""

from __future__ import annotations

import sys
import threading
import types
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any, Generic, TypeVar

import numpy as np

__all__ = ["ByteCache", "array_bytes"]

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


def array_bytes(value: Any, *, _seen: set[int] | None = None, _depth: int = 0) -> int:
    """The bytes of the numpy arrays reachable from ``value`` (each counted once).

    Walks attributes (``__dict__``, ``__slots__``), mappings, lists, tuples and
    sets up to a depth of 8; a numpy array counts its ``nbytes`` (a view its
    base's), anything else its ``sys.getsizeof``. It is the estimate the caches
    budget with: the arrays of meshes, scenes and planners dominate, the rest is
    counted coarsely.
    """
    seen = set() if _seen is None else _seen
    if id(value) in seen or _depth > 8:
        return 0
    seen.add(id(value))
    if isinstance(value, np.ndarray):
        base = value
        while isinstance(base.base, np.ndarray):
            base = base.base
        if base is not value and id(base) in seen:
            return 0
        seen.add(id(base))
        return int(base.nbytes)
    if value is None or isinstance(value, bool | int | float | str | bytes):
        return sys.getsizeof(value)
    total = sys.getsizeof(value)
    children: Any = ()
    if isinstance(value, dict):
        children = list(value.values())
    elif isinstance(value, list | tuple | set | frozenset):
        children = list(value)
    else:
        state = getattr(value, "__dict__", None)
        if isinstance(state, dict):
            children = list(state.values())
        for name in getattr(type(value), "__slots__", ()):
            if hasattr(value, name):
                children = [*children, getattr(value, name)]
    for child in children:
        if isinstance(child, types.FunctionType | types.MethodType | types.ModuleType | type):
            continue  # code, not data
        total += array_bytes(child, _seen=seen, _depth=_depth + 1)
    return total


class ByteCache(Generic[K, V]):
    """A least-recently-used cache that holds at most ``max_bytes`` (thread-safe).

    Parameters
    ----------
    max_bytes : int
        The budget; an entry larger than it on its own is not kept.
    size : callable
        The bytes of one value (default :func:`array_bytes`).
    """

    def __init__(self, max_bytes: int, size: Callable[[V], int] = array_bytes) -> None:
        self.max_bytes = int(max_bytes)
        self._size = size
        self._lock = threading.Lock()
        self._entries: OrderedDict[K, tuple[V, int]] = OrderedDict()
        self._bytes = 0

    def get(self, key: K) -> V | None:
        """The value under ``key`` (now the most recently used), or None."""
        with self._lock:
            entry = self._entries.get(key)
            if entry is None:
                return None
            self._entries.move_to_end(key)
            return entry[0]

    def put(self, key: K, value: V) -> None:
        """Keep ``value`` under ``key``, dropping the oldest entries beyond the budget."""
        nbytes = int(self._size(value))
        with self._lock:
            old = self._entries.pop(key, None)
            if old is not None:
                self._bytes -= old[1]
            if nbytes > self.max_bytes:
                return
            self._entries[key] = (value, nbytes)
            self._bytes += nbytes
            while self._bytes > self.max_bytes:
                _, (_, dropped) = self._entries.popitem(last=False)
                self._bytes -= dropped

    def stats(self) -> dict[str, int]:
        """``entries``, ``bytes`` and ``max_bytes``."""
        with self._lock:
            return {"entries": len(self._entries), "bytes": self._bytes, "max_bytes": self.max_bytes}
