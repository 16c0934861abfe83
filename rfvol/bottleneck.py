"""Widest (maximin) paths on the implicit 26-connected voxel graph: a reference search and a merge tree.

The bottleneck of a path is the smallest value along it; the widest path between
two voxels is the one whose bottleneck is largest, and that value is the largest
``t`` with the two voxels 26-connected through region voxels with ``values ≥ t``
(the planner asks it of the weighted clearance: how large a ball gets through).

:func:`widest_path_value` answers one pair by a Dijkstra-like search that settles
the widest label first; it is the reference. :class:`BottleneckTree`, built by
:func:`bottleneck_tree` in one pass over the region (a union-find over the voxels
taken largest value first), answers any pair by climbing a merge tree; the two
agree on every pair (tested). Both kernels are compiled with numba (``nogil``,
cached on disk) and share the heap of :mod:`rfvol.heap` and the neighbour steps
of :mod:`rfvol.implicit_graph` with the A* of :mod:`rfvol.search`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from rfvol.errors import InvalidParameterError
from rfvol.heap import grown, pop, sift_up
from rfvol.implicit_graph import check_ends, check_grid, neighbour_steps
from rfvol.joined import joined

__all__ = ["BottleneckTree", "bottleneck_tree", "compile_kernels", "joined_above", "widest_path_value"]


@numba.njit(cache=True, nogil=True)
def _widest(values, region, nx, ny, nz, source, target):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Widest-path (maximin) search: the largest ``t`` with ``source`` and ``target`` joined where ``values ≥ t``.

    A Dijkstra whose label is the smallest value along the best path so far,
    settled largest first (keys are negated labels); stops when the target is settled.
    """
    n = nx * ny * nz
    best = np.full(n, -np.inf)
    where = np.full(n, -1, dtype=np.int32)
    state = region.astype(np.uint8)
    di, dj, dk, step, _ = neighbour_steps(ny, nz, 1.0)
    keys = np.empty(1024, dtype=np.float64)
    nodes = np.empty(1024, dtype=np.int32)
    best[source] = values[source]
    keys[0] = -best[source]
    nodes[0] = source
    where[source] = 0
    size = 1
    expanded = 0
    while size > 0:
        u, size = pop(keys, nodes, where, size)
        state[u] = 2
        expanded += 1
        if u == target:
            break
        ui, rest = divmod(u, ny * nz)
        uj, uk = divmod(rest, nz)
        bu = best[u]
        if size + 26 > len(keys):
            keys, nodes = grown(keys, nodes, size)
        for e in range(26):
            vi = ui + di[e]
            vj = uj + dj[e]
            vk = uk + dk[e]
            if vi < 0 or vi >= nx or vj < 0 or vj >= ny or vk < 0 or vk >= nz:
                continue
            v = u + step[e]
            if state[v] != 1:
                continue
            label = min(bu, values[v])
            if label > best[v]:
                best[v] = label
                slot = where[v]
                if slot < 0:  # not in the heap yet
                    slot = size
                    size += 1
                sift_up(keys, nodes, where, slot, -label, v)
    return best[target], expanded


def widest_path_value(
    values: NDArray[np.floating],
    region: NDArray[np.bool_],
    source: tuple[int, int, int],
    target: tuple[int, int, int],
) -> float:
    """The bottleneck of the widest path from ``source`` to ``target``.

    The largest ``t`` such that ``source`` and ``target`` are 26-connected
    through region voxels with ``values ≥ t`` (exact on the grid).

    Parameters
    ----------
    values : (nx, ny, nz) float ndarray
        A value per voxel (the weighted clearance, say).
    region : (nx, ny, nz) bool ndarray
    source, target : tuple of 3 int
        Region voxels.

    Returns
    -------
    float
        ``-inf`` when the ends are not connected at all.
    """
    region, values = check_ends(region, values, source, target)
    nx, ny, nz = region.shape
    top, _ = _widest(
        values.reshape(-1),
        region.reshape(-1),
        nx,
        ny,
        nz,
        int(np.ravel_multi_index(source, region.shape)),
        int(np.ravel_multi_index(target, region.shape)),
    )
    return float(top)


def joined_above(
    values: NDArray[np.floating],
    region: NDArray[np.bool_],
    source: tuple[int, int, int],
    target: tuple[int, int, int],
    level: float,
) -> bool:
    """Whether two voxels are 26-connected through region voxels of ``values ≥ level``: the widest path keeps ``level``.

    The same answer as ``widest_path_value(...) >= level`` (tested), from a search of
    those voxels from both ends (:func:`rfvol.joined.joined`): where ``level`` is the ends' own
    lower value, the widest path's value is that level exactly when they are joined
    above it, without the merge tree's pass over every voxel in order.

    Parameters
    ----------
    values : (nx, ny, nz) float ndarray
    region : (nx, ny, nz) bool ndarray
    source, target : tuple of 3 int
        Region voxels.
    level : float
        Compared in ``values``' dtype.
    """
    region, checked = check_ends(region, values, source, target)
    return joined(region, checked, level, source, target)


_RADIX_BITS = 11
"""Bits a pass of :func:`_largest_first` sorts by: three passes over a float32's 32."""


@numba.njit(cache=True, nogil=True)
def _largest_first(bits, inside):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The voxels ``inside`` ordered by their float32 values (given as their ``bits``), largest first.

    A least-significant-digit radix sort, stable in each pass, of keys that order
    as the floats do: a positive float's bits with the sign bit set, a negative
    one's inverted; then inverted again for largest first. Three passes over the
    voxels, where numpy's argsort of 2.3M values took 0.17 s.
    """
    n = len(inside)
    keys = np.empty(n, dtype=np.uint32)
    for t in range(n):
        u = bits[inside[t]]
        ascending = ~u if u >> np.uint32(31) else u | np.uint32(0x80000000)
        keys[t] = ~ascending
    order = inside.copy()
    other_keys = np.empty_like(keys)
    other_order = np.empty_like(order)
    buckets = 1 << _RADIX_BITS
    mask = np.uint32(buckets - 1)
    counts = np.empty(buckets + 1, dtype=np.int64)
    for shift in range(0, 32, _RADIX_BITS):
        counts[:] = 0
        for t in range(n):
            counts[((keys[t] >> np.uint32(shift)) & mask) + 1] += 1
        for b in range(buckets):
            counts[b + 1] += counts[b]
        for t in range(n):
            b = (keys[t] >> np.uint32(shift)) & mask
            other_keys[counts[b]] = keys[t]
            other_order[counts[b]] = order[t]
            counts[b] += 1
        keys, other_keys = other_keys, keys
        order, other_order = other_order, order
    return order


@numba.njit(cache=True, nogil=True)
def _find(parent, v):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Union-find root of ``v``, halving the path on the way."""
    while parent[v] != v:
        parent[v] = parent[parent[v]]
        v = parent[v]
    return v


@numba.njit(cache=True, nogil=True)
def _merge_tree(order, values, nx, ny, nz):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The merge tree of the superlevel sets of ``values``, voxels added in ``order`` (largest value first).

    Returns (``leaf`` per voxel: the tree node it joined, −1 outside; ``up`` per tree
    node: its parent, −1 at a root; ``level`` per tree node: the value at which it formed).
    A node forms when a voxel starts a component or joins two or more; a voxel that
    joins one component hangs from that component's node. A parent is always
    created after its children, so it has the larger id.
    """
    n = nx * ny * nz
    parent = np.full(n, -1, dtype=np.int32)  # union-find over the voxels added so far
    node = np.full(n, -1, dtype=np.int32)  # tree node of each union-find root's component
    leaf = np.full(n, -1, dtype=np.int32)
    up = np.full(len(order), -1, dtype=np.int32)
    level = np.empty(len(order), dtype=np.float64)
    nodes = 0
    roots = np.empty(26, dtype=np.int64)
    di, dj, dk, step, _ = neighbour_steps(ny, nz, 1.0)
    for v in order:
        vi, rest = divmod(v, ny * nz)
        vj, vk = divmod(rest, nz)
        inner = 0 < vi < nx - 1 and 0 < vj < ny - 1 and 0 < vk < nz - 1  # all 26 neighbours on the grid
        count = 0
        last = -1  # the root found last: most neighbours hang from it, often straight
        for e in range(26):
            if not inner:
                wi, wj, wk = vi + di[e], vj + dj[e], vk + dk[e]
                if wi < 0 or wi >= nx or wj < 0 or wj >= ny or wk < 0 or wk >= nz:
                    continue
            w = v + step[e]
            above = parent[w]
            if above < 0 or above == last:
                continue
            root = _find(parent, w)
            if root == last:
                continue
            seen = False
            for r in range(count):
                if roots[r] == root:
                    seen = True
                    break
            if not seen:
                roots[count] = root
                count += 1
            last = root
        parent[v] = v
        if count == 1:
            parent[v] = roots[0]
            leaf[v] = node[roots[0]]
            continue
        created = nodes
        nodes += 1
        level[created] = values[v]
        for r in range(count):
            up[node[roots[r]]] = created
            parent[roots[r]] = v
        node[v] = created
        leaf[v] = created
    return leaf, up[:nodes], level[:nodes]


@dataclass(frozen=True, eq=False)
class BottleneckTree:
    """Answers widest-path queries between any two voxels of a region, after one pass over it.

    The merge tree of the superlevel sets ``{values ≥ t}``: two voxels are joined
    through voxels of value ``≥ t`` exactly while ``t`` is at most the level of their
    lowest common tree node (and their own values). Equal to
    :func:`widest_path_value` for every pair (tested).

    Attributes
    ----------
    values : (nx, ny, nz) float ndarray
    leaf : (nx, ny, nz) int32 ndarray
        The tree node each region voxel joined (−1 outside the region).
    up, level : (k,) ndarray
        Parent (−1 at a root) and formation level of each tree node.
    """

    values: NDArray[np.floating]
    leaf: NDArray[np.int32]
    up: NDArray[np.int32]
    level: NDArray[np.float64]

    def __call__(self, source: tuple[int, int, int], target: tuple[int, int, int]) -> float:
        """The widest-path value between two region voxels (``-inf`` when they are not joined)."""
        for name, voxel in (("source", source), ("target", target)):
            inside = len(voxel) == 3 and all(0 <= int(v) < n for v, n in zip(voxel, self.leaf.shape, strict=True))
            if not inside or self.leaf[tuple(voxel)] < 0:
                raise InvalidParameterError(
                    f"{name} {tuple(voxel)} is not a voxel of the region", parameter=name, value=tuple(voxel)
                )
        x, y = int(self.leaf[source]), int(self.leaf[target])
        while x != y:  # the lower id cannot be the ancestor: climb from it
            if x < y:
                x = int(self.up[x])
            else:
                y = int(self.up[y])
            if x < 0 or y < 0:
                return -np.inf
        return float(min(self.level[x], self.values[source], self.values[target]))


def bottleneck_tree(values: NDArray[np.floating], region: NDArray[np.bool_]) -> BottleneckTree:
    """Build the :class:`BottleneckTree` of ``values`` over ``region`` (26-connected).

    Parameters
    ----------
    values : (nx, ny, nz) float ndarray
    region : (nx, ny, nz) bool ndarray
    """
    region, checked = check_grid(region, values, parameter="values")
    flat = checked.reshape(-1)
    inside = np.flatnonzero(region.reshape(-1)).astype(np.int32)
    # ties in any order: the maximin values do not depend on it
    if flat.dtype == np.float32:
        order = _largest_first(flat.view(np.uint32), inside)
    else:
        order = inside[np.argsort(-flat[inside])]
    leaf, up, level = _merge_tree(order, flat, *region.shape)
    return BottleneckTree(values=checked, leaf=leaf.reshape(region.shape), up=up, level=level)


def compile_kernels() -> None:
    """Compile (or load from numba's disk cache) the merge tree's kernel, now rather than on the first plan.

    :func:`widest_path_value` is left out: the planner answers bottlenecks from the
    :class:`BottleneckTree`, and the search is its reference.
    """
    region = np.ones((2, 1, 1), dtype=np.bool_)
    for dtype in (np.float32, np.float64):  # the planner's clearances are float32; callers may pass float64
        for writeable in (True, False):  # a carried field is read-only
            values = np.ones((2, 1, 1), dtype=dtype)
            values.flags.writeable = writeable
            bottleneck_tree(values, region)
