"""An indexed binary min-heap in compiled kernels: the open set of the voxel searches.

The heap is three arrays the caller owns: ``keys`` and ``nodes`` hold its
entries in heap order, and ``where[node]`` is the slot of ``node`` (−1 once it
has left), so a search can lower the key of a node already in the heap
(decrease-key) and every node is in it at most once. :mod:`rfvol.search` (A*)
and :mod:`rfvol.bottleneck` (the widest path) call these from their own kernels;
``sift_up``, ``sift_down`` and ``pop`` are inlined into them.

numba's disk cache keys a compiled kernel by its own file only: after an edit
here, clear the cached kernels of the modules that call these (``__pycache__``,
or ``NUMBA_CACHE_DIR``), which would otherwise keep the old heap inlined.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["grown", "pop", "sift_down", "sift_up"]


@numba.njit(cache=True, nogil=True, inline="always")
def sift_up(keys, nodes, where, i, key, node):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Move ``(key, node)`` up from heap slot ``i`` of an indexed binary min-heap (``where[node]`` its slot)."""
    while i > 0:
        parent = (i - 1) >> 1
        if keys[parent] <= key:
            break
        keys[i] = keys[parent]
        nodes[i] = nodes[parent]
        where[nodes[i]] = i
        i = parent
    keys[i] = key
    nodes[i] = node
    where[node] = i


@numba.njit(cache=True, nogil=True, inline="always")
def sift_down(keys, nodes, where, size, key, node):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Place ``(key, node)`` at the root of an indexed heap of ``size`` entries and sift it down."""
    i = 0
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and keys[child + 1] < keys[child]:
            child += 1
        if keys[child] >= key:
            break
        keys[i] = keys[child]
        nodes[i] = nodes[child]
        where[nodes[i]] = i
        i = child
    keys[i] = key
    nodes[i] = node
    where[node] = i


@numba.njit(cache=True, nogil=True, inline="always")
def pop(keys, nodes, where, size):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Remove the root of the indexed heap; returns (its node, the new size)."""
    u = nodes[0]
    where[u] = -1
    size -= 1
    if size > 0:
        sift_down(keys, nodes, where, size, keys[size], nodes[size])
    return u, size


@numba.njit(cache=True, nogil=True)
def grown(keys, nodes, size):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Copies of the heap's arrays of twice the length, holding its first ``size`` entries.

    The kernels call it only when a voxel's neighbours might not fit, never inside an
    offer: a compiled function that returns arrays pays their reference counting on
    every call, and an offer that did took more than half of the search's time.
    """
    grown_keys = np.empty(2 * len(keys), dtype=keys.dtype)
    grown_nodes = np.empty(2 * len(keys), dtype=nodes.dtype)
    grown_keys[:size] = keys[:size]
    grown_nodes[:size] = nodes[:size]
    return grown_keys, grown_nodes
