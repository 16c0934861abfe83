"""Whether two voxels are joined through the voxels that keep a level: a best-first search from both ends.

:func:`rfvol.bottleneck.joined_above` asks it once per new leg of a plan. A labelling of
every such voxel (:func:`rfvol.graph.same_component`) costs the same wherever the ends
are: 0.03 s at 2.4M voxels, 0.25 s at 16.8M. Here each end instead searches towards the
other, nearest voxel first (squared distance to the other end), the two taking turns, and
they stop where one reaches a voxel the other has seen: across an open room that is a few
hundred voxels. Where one end's search runs out of voxels, its component holds the
other's no voxel, and the two are apart. A search that sees more voxels than its limit
gives up, and the labelling answers, so no answer costs much more than the labelling.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from rfvol.errors import InvalidParameterError
from rfvol.graph import same_component
from rfvol.implicit_graph import neighbour_steps

__all__ = ["compile_kernels", "joined", "seen_limit"]

_APART, _JOINED, _GAVE_UP = 0, 1, -1


def seen_limit(size: int) -> int:
    """The voxels the two searches may see together before the labelling answers instead: an eighth of the grid, at least 4,096."""
    return max(4096, size // 8)


def joined(
    mask: NDArray[np.bool_],
    values: NDArray[np.floating],
    level: float,
    source: tuple[int, int, int],
    target: tuple[int, int, int],
    *,
    limit: int | None = None,
) -> bool:
    """Whether ``source`` and ``target`` are 26-connected through voxels of ``mask`` whose ``values ≥ level``.

    The answer of :func:`rfvol.graph.same_component` on ``mask & (values ≥ level)``
    (tested), without making that mask.

    Parameters
    ----------
    mask : (nx, ny, nz) bool ndarray, C-contiguous
    values : (nx, ny, nz) float32 or float64 ndarray, C-contiguous
    level : float
        Compared in ``values``' dtype.
    source, target : tuple of 3 int
        Voxels of the grid.
    limit : int, optional
        Voxels the searches may see before the labelling answers (default :func:`seen_limit`), at least 0.

    Returns
    -------
    bool

    Raises
    ------
    InvalidParameterError
        If ``limit`` is negative.
    """
    if limit is not None and limit < 0:
        raise InvalidParameterError(f"limit must be >= 0, got {limit!r}", parameter="limit", value=limit)
    # the heaps hold at most the voxels seen: never more than the grid's
    limit = min(seen_limit(mask.size) if limit is None else limit, mask.size)
    _, ny, nz = mask.shape
    threshold = values.dtype.type(level)
    ends = np.array([np.ravel_multi_index(source, mask.shape), np.ravel_multi_index(target, mask.shape)])
    seen = np.zeros(mask.size, dtype=np.uint8)
    cells, heights = mask.reshape(-1).view(), values.reshape(-1).view()
    cells.flags.writeable = heights.flags.writeable = False  # one compiled variant, read-only or not
    answer = _meet(cells, heights, threshold, ends, ny, nz, limit, seen)
    if answer == _GAVE_UP:
        return same_component(mask & (values >= threshold), source, target)
    return bool(answer == _JOINED)


@numba.njit(cache=True, nogil=True, inline="always")
def _push(keys, nodes, size, key, node):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Add ``(key, node)`` to the binary min-heap of ``size`` entries; returns the new size."""
    i = size
    while i > 0:
        parent = (i - 1) >> 1
        if keys[parent] <= key:
            break
        keys[i] = keys[parent]
        nodes[i] = nodes[parent]
        i = parent
    keys[i] = key
    nodes[i] = node
    return size + 1


@numba.njit(cache=True, nogil=True, inline="always")
def _pop(keys, nodes, size):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Remove the heap's least entry; returns (its node, the new size)."""
    top = nodes[0]
    size -= 1
    key, node = keys[size], nodes[size]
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
        i = child
    if size > 0:
        keys[i] = key
        nodes[i] = node
    return top, size


@numba.njit(cache=True, nogil=True)
def _meet(mask, values, threshold, ends, ny, nz, limit, seen):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``_JOINED``, ``_APART`` or ``_GAVE_UP`` for the flat voxels ``ends`` over the flat ``mask`` and ``values``.

    ``seen`` (zeros, one per voxel) marks 1 what the source's search has seen and 2 the target's.
    """
    source, target = ends[0], ends[1]
    if not (mask[source] and values[source] >= threshold and mask[target] and values[target] >= threshold):
        return _APART
    if source == target:
        return _JOINED
    plane = ny * nz
    di, dj, dk, step, _ = neighbour_steps(ny, nz, 1.0)
    nx = len(mask) // plane
    keys = np.empty((2, limit + 2), dtype=np.int64)
    nodes = np.empty((2, limit + 2), dtype=np.int64)
    sizes = np.zeros(2, dtype=np.int64)
    goal = np.empty((2, 3), dtype=np.int64)
    for side in range(2):
        v = ends[side]
        other = ends[1 - side]
        goal[side, 0], goal[side, 1], goal[side, 2] = other // plane, (other // nz) % ny, other % nz
        seen[v] = side + 1
        sizes[side] = _push(keys[side], nodes[side], 0, 0, v)
    count = 2
    while True:
        for side in range(2):
            if sizes[side] == 0:
                return _APART  # this end's component is all seen, and the other end's search never met it
            u, sizes[side] = _pop(keys[side], nodes[side], sizes[side])
            i, j, k = u // plane, (u // nz) % ny, u % nz
            for e in range(26):
                a, b, c = i + di[e], j + dj[e], k + dk[e]
                if a < 0 or a >= nx or b < 0 or b >= ny or c < 0 or c >= nz:
                    continue
                w = u + step[e]
                if seen[w] == side + 1 or not mask[w] or not values[w] >= threshold:
                    continue
                if seen[w] != 0:
                    return _JOINED  # the other end's search saw it
                seen[w] = side + 1
                count += 1
                if count > limit:
                    return _GAVE_UP
                key = (a - goal[side, 0]) ** 2 + (b - goal[side, 1]) ** 2 + (c - goal[side, 2]) ** 2
                sizes[side] = _push(keys[side], nodes[side], sizes[side], key, w)


def compile_kernels() -> None:
    """Compile (or load from numba's cache) the search for the float32 and float64 values the planner and tests give."""
    mask = np.ones((2, 2, 2), dtype=np.bool_)
    for dtype in (np.float32, np.float64):
        joined(mask, np.ones((2, 2, 2), dtype=dtype), 0.5, (0, 0, 0), (1, 1, 1))
