"""Least-cost paths on the implicit 26-connected voxel graph: A* in a compiled kernel.

The graph is never stored. Its nodes are the voxels of ``region``; the edge
between 26-neighbours ``u`` and ``v`` costs ``|x_u − x_v| · (c_u + c_v) / 2``
for a per-voxel cost factor ``c`` — the same edges :func:`rfvol.graph.build_voxel_graph`
writes into CSR, which stays as the slow reference. Reading ``c`` and ``region``
straight from the grid means a new version of the scene or new query settings
change two arrays, not a graph of 26 slots per voxel (DESIGN §2: the CSR graph
took ~1.8 s and ~1 GB at 2M voxels).

The search is A* (Hart, Nilsson & Raphael 1968) with the heuristic
``h(v) = c_min · L(v, target)``, where ``c_min`` is a lower bound of ``c``
over the region and ``L`` the length of the shortest 26-connected step path
between the two voxels with no obstacle (``√3·lo + √2·(mid − lo) + (hi − mid)``
of the sorted index offsets, times the pitch; up to 8% above the straight
distance). Every edge costs at least ``c_min`` times its length and ``L`` obeys
the triangle inequality over single steps, so ``h`` is consistent, A* never
reopens a node and returns a least-cost path (equal in cost to Dijkstra's). It
stops when the target leaves the queue, so it explores only the nodes cheaper
than the answer instead of the whole grid.

The kernel is compiled with numba (``nogil``, so planner threads run in
parallel; cached on disk after the first compilation). Its per-voxel arrays
are kept between searches (:class:`_Workspace`), so a search costs the voxels
it reaches, not the grid: allocating and clearing them anew took ~16 ms at 2M
voxels.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import numba
import numpy as np
from numpy.typing import NDArray

from rfvol.errors import InvalidParameterError

_SQRT2 = math.sqrt(2.0)
_SQRT3 = math.sqrt(3.0)

__all__ = ["SearchResult", "least_cost_path", "widest_path_value", "BottleneckTree", "bottleneck_tree", "compile_kernels"]


@dataclass(frozen=True, eq=False)
class SearchResult:
    """A least-cost path between two voxels.

    Attributes
    ----------
    ijk : (m, 3) intp ndarray
        Voxel indices from source to target.
    cost : float
        Sum of the edge costs along ``ijk``.
    expanded : int
        Nodes the search settled (a measure of its work).
    """

    ijk: NDArray[np.intp]
    cost: float
    expanded: int


@numba.njit(cache=True, nogil=True, inline="always")
def _sift_up(keys, nodes, where, i, key, node):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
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
def _sift_down(keys, nodes, where, size, key, node):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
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
def _pop(keys, nodes, where, size):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Remove the root of the indexed heap; returns (its node, the new size)."""
    u = nodes[0]
    where[u] = -1
    size -= 1
    if size > 0:
        _sift_down(keys, nodes, where, size, keys[size], nodes[size])
    return u, size


@numba.njit(cache=True, nogil=True)
def _offsets(ny, nz, pitch):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The 26 neighbour offsets in the order of :data:`rfvol.graph.OFFSETS`: (di, dj, dk, flat step, half length)."""
    di = np.empty(26, dtype=np.int64)
    dj = np.empty(26, dtype=np.int64)
    dk = np.empty(26, dtype=np.int64)
    half = np.empty(26, dtype=np.float64)
    m = 0
    for a in range(-1, 2):
        for b in range(-1, 2):
            for c in range(-1, 2):
                if a == 0 and b == 0 and c == 0:
                    continue
                di[m], dj[m], dk[m] = a, b, c
                half[m] = 0.5 * (pitch * np.sqrt(a * a + b * b + c * c))
                m += 1
    return di, dj, dk, di * (ny * nz) + dj * nz + dk, half


@numba.njit(cache=True, nogil=True)
def _grown(keys, nodes, size):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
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


@numba.njit(cache=True, nogil=True, inline="always")
def _lattice_length(a, b, c):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Length, in pitches, of the shortest 26-connected step path over the offset ``(a, b, c) ≥ 0``.

    With the offsets sorted ``hi ≥ mid ≥ lo``: ``lo`` diagonal steps of √3, ``mid − lo`` of √2 and
    ``hi − mid`` straight ones. It is the graph's own metric without obstacles, so no longer than
    any path, and a triangle inequality over single steps (what makes the heuristic consistent).
    """
    hi = max(a, b, c)
    lo = min(a, b, c)
    mid = a + b + c - hi - lo
    return _SQRT3 * lo + _SQRT2 * (mid - lo) + (hi - mid)


@numba.njit(cache=True, nogil=True)
def _astar(cost, region, nx, ny, nz, source, target, pitch, scale, mark, g, where, stamp, keys, nodes):  # type: ignore[no-untyped-def]  # pragma: no cover
    """A* over the implicit graph; returns (flat node path from target back to source, cost, expanded, the heap's arrays).

    The open set is an indexed binary heap with decrease-key (``where[v]``: v's heap
    slot), so every voxel is in it at most once. ``mark``, ``g`` and ``where`` are a
    :class:`_Workspace`'s, left over from earlier searches: a voxel's entries count
    only where ``mark[v]`` is this search's ``stamp`` (reached, in the heap) or
    ``stamp + 1`` (settled), so nothing is cleared between searches. No predecessors
    are stored: the path is traced back from the target through settled neighbours
    whose ``g`` plus the edge gives the voxel's ``g`` exactly (the same float64 sum
    that set it), so it strictly falls to the source.
    """
    di, dj, dk, step, half = _offsets(ny, nz, pitch)
    ti, rest = divmod(target, ny * nz)
    tj, tk = divmod(rest, nz)
    h_scale = scale * pitch
    settled = stamp + 1

    g[source] = 0.0
    mark[source] = stamp
    keys[0] = 0.0
    nodes[0] = source
    where[source] = 0
    size = 1
    expanded = 0
    found = False
    while size > 0:
        u, size = _pop(keys, nodes, where, size)
        mark[u] = settled
        expanded += 1
        if u == target:
            found = True
            break
        ui, rest = divmod(u, ny * nz)
        uj, uk = divmod(rest, nz)
        gu = g[u]
        cu = cost[u]
        inner = 0 < ui < nx - 1 and 0 < uj < ny - 1 and 0 < uk < nz - 1  # all 26 neighbours on the grid
        if size + 26 > len(keys):
            keys, nodes = _grown(keys, nodes, size)
        for e in range(26):
            vi = ui + di[e]
            vj = uj + dj[e]
            vk = uk + dk[e]
            if not inner and (vi < 0 or vi >= nx or vj < 0 or vj >= ny or vk < 0 or vk >= nz):
                continue
            v = u + step[e]
            seen = mark[v] == stamp
            if not (seen or (region[v] and mark[v] != settled)):
                continue
            dist = gu + half[e] * (cu + cost[v])
            if seen:  # in the heap: lower its key
                if dist >= g[v]:
                    continue
                slot = where[v]
            else:
                if not dist < np.inf:
                    continue  # an infinite cost factor: no way through v
                mark[v] = stamp
                slot = size
                size += 1
            g[v] = dist
            key = dist + h_scale * _lattice_length(abs(vi - ti), abs(vj - tj), abs(vk - tk))
            _sift_up(keys, nodes, where, slot, key, v)
    if not found:
        return np.empty(0, dtype=np.int64), np.inf, expanded, keys, nodes
    trace = [target]
    v = target
    while v != source:
        v = _predecessor(cost, nx, ny, nz, v, g, mark, settled, di, dj, dk, step, half)
        if v < 0:  # only where an edge adds nothing to g: a cost factor of 0, or one swamped by rounding
            return np.empty(0, dtype=np.int64), -1.0, expanded, keys, nodes
        trace.append(v)
    return np.array(trace, dtype=np.int64), g[target], expanded, keys, nodes


@numba.njit(cache=True, nogil=True)
def _predecessor(cost, nx, ny, nz, v, g, mark, settled, di, dj, dk, step, half):  # type: ignore[no-untyped-def]  # pragma: no cover
    """A settled neighbour ``u`` of ``v`` with ``g[u] < g[v] == g[u] + edge(u, v)``: the one whose relaxation set ``g[v]``, or one as good; −1 if none."""
    vi, rest = divmod(v, ny * nz)
    vj, vk = divmod(rest, nz)
    for e in range(26):
        ui = vi - di[e]
        uj = vj - dj[e]
        uk = vk - dk[e]
        if ui < 0 or ui >= nx or uj < 0 or uj >= ny or uk < 0 or uk >= nz:
            continue
        u = v - step[e]
        if mark[u] == settled and g[u] < g[v] and g[u] + half[e] * (cost[u] + cost[v]) == g[v]:
            return u
    return -1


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
    di, dj, dk, step, _ = _offsets(ny, nz, 1.0)
    keys = np.empty(1024, dtype=np.float64)
    nodes = np.empty(1024, dtype=np.int32)
    best[source] = values[source]
    keys[0] = -best[source]
    nodes[0] = source
    where[source] = 0
    size = 1
    expanded = 0
    while size > 0:
        u, size = _pop(keys, nodes, where, size)
        state[u] = 2
        expanded += 1
        if u == target:
            break
        ui, rest = divmod(u, ny * nz)
        uj, uk = divmod(rest, nz)
        bu = best[u]
        if size + 26 > len(keys):
            keys, nodes = _grown(keys, nodes, size)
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
                _sift_up(keys, nodes, where, slot, -label, v)
    return best[target], expanded


def widest_path_value(
    values: NDArray[np.floating],
    region: NDArray[np.bool_],
    source: tuple[int, int, int],
    target: tuple[int, int, int],
) -> float:
    """The bottleneck of the widest path: the largest ``t`` such that ``source`` and ``target``
    are 26-connected through region voxels with ``values ≥ t`` (exact on the grid).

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
    region, values = _checked(region, values, source, target)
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
    di, dj, dk, step, _ = _offsets(ny, nz, 1.0)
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
                raise InvalidParameterError(f"{name} {tuple(voxel)} is not a voxel of the region", parameter=name, value=tuple(voxel))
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
    region = np.ascontiguousarray(region, dtype=np.bool_)
    checked = _float_array(values)
    if region.ndim != 3 or checked.shape != region.shape:
        raise InvalidParameterError(
            f"region and values must be 3-D arrays of one shape, got {region.shape} and {checked.shape}", parameter="values", value=checked.shape
        )
    _check_size(region)
    flat = checked.reshape(-1)
    inside = np.flatnonzero(region.reshape(-1)).astype(np.int32)
    order = inside[np.argsort(-flat[inside])]  # ties in any order: the maximin values do not depend on it
    leaf, up, level = _merge_tree(order, flat, *region.shape)
    return BottleneckTree(values=checked, leaf=leaf.reshape(region.shape), up=up, level=level)


@dataclass(eq=False)
class _Workspace:
    """A search's per-voxel arrays, kept for the next search on a grid of the same size.

    Allocating and clearing them cost ~16 ms per search at 2M voxels, more than
    many searches' own work; reused, a search touches only the voxels it reaches
    (:func:`_astar` tells its own entries apart by ``mark``).

    Attributes
    ----------
    mark : (n,) uint16 ndarray
        ``stamp`` or ``stamp + 1`` where the current search has reached or settled a voxel.
    g : (n,) float64 ndarray
    where : (n,) int32 ndarray
    keys, nodes : (k,) float64 and int32 ndarray
        The open set's heap (grown by the searches).
    stamp : int
        The last search's stamp (even; 0 before the first).
    """

    mark: NDArray[np.uint16]
    g: NDArray[np.float64]
    where: NDArray[np.int32]
    keys: NDArray[np.float64] = field(default_factory=lambda: np.empty(1024))
    nodes: NDArray[np.int32] = field(default_factory=lambda: np.empty(1024, np.int32))
    stamp: int = 0


_KEPT_WORKSPACES = 2
"""Workspaces kept between searches (each 14 bytes per voxel, committed only where searches reach)."""

_idle: list[_Workspace] = []
_idle_lock = threading.Lock()


@contextmanager
def _workspace(n: int) -> Iterator[tuple[_Workspace, int]]:
    """Lend a workspace for ``n`` voxels and the stamp of the search that uses it; concurrent searches get their own."""
    with _idle_lock:
        found = next((k for k, space in enumerate(_idle) if len(space.mark) == n), None)
        space = _idle.pop(found) if found is not None else None
    if space is None:
        # np.zeros and np.empty only reserve: pages are committed as a search first touches them
        space = _Workspace(np.zeros(n, np.uint16), np.empty(n), np.empty(n, np.int32))
    if space.stamp >= np.iinfo(np.uint16).max - 3:  # the stamps wrapped (every 32k searches): forget every mark
        space.mark[:] = 0
        space.stamp = 0
    space.stamp += 2
    try:
        yield space, space.stamp
    finally:
        with _idle_lock:
            _idle.insert(0, space)
            del _idle[_KEPT_WORKSPACES:]


_MAX_NODES = 2**31 - 1
"""The kernels index voxels with int32."""


def _check_size(region: NDArray[np.bool_]) -> None:
    if region.size > _MAX_NODES:
        raise InvalidParameterError(
            f"the search handles grids of at most {_MAX_NODES} voxels, got {region.size}", parameter="region", value=region.shape
        )


def _float_array(values: NDArray[np.floating]) -> NDArray[np.floating]:
    """``values`` as a contiguous float32 or float64 array (no copy when it is one already)."""
    array = np.ascontiguousarray(values)
    return array if array.dtype in (np.float32, np.float64) else array.astype(np.float64)


def _checked(
    region: NDArray[np.bool_], values: NDArray[np.floating], source: tuple[int, int, int], target: tuple[int, int, int]
) -> tuple[NDArray[np.bool_], NDArray[np.floating]]:
    """Contiguous region and float values, after checking shapes and that the ends are region voxels."""
    region = np.ascontiguousarray(region, dtype=np.bool_)
    checked = _float_array(values)
    if region.ndim != 3 or checked.shape != region.shape:
        raise InvalidParameterError(
            f"region and cost must be 3-D arrays of one shape, got {region.shape} and {checked.shape}",
            parameter="cost",
            value=checked.shape,
        )
    _check_size(region)
    for name, voxel in (("source", source), ("target", target)):
        inside = len(voxel) == 3 and all(0 <= int(v) < n for v, n in zip(voxel, region.shape, strict=True))
        if not inside or not region[tuple(voxel)]:
            raise InvalidParameterError(f"{name} {tuple(voxel)} is not a voxel of the region", parameter=name, value=tuple(voxel))
    return region, checked


def least_cost_path(
    region: NDArray[np.bool_],
    cost: NDArray[np.floating],
    source: tuple[int, int, int],
    target: tuple[int, int, int],
    *,
    pitch: float,
    cost_floor: float | None = None,
    suboptimality: float = 0.0,
) -> SearchResult | None:
    """A least-cost path from voxel ``source`` to voxel ``target`` through ``region``.

    Parameters
    ----------
    region : (nx, ny, nz) bool ndarray
        Voxels the path may use.
    cost : (nx, ny, nz) float ndarray
        Cost factor per voxel (finite and > 0 inside the region).
    source, target : tuple of 3 int
        Region voxels.
    pitch : float, keyword-only
        Voxel edge length.
    cost_floor : float, optional
        A lower bound of ``cost`` over the region (default: its minimum there).
        A larger value than the true minimum breaks optimality.
    suboptimality : float, keyword-only
        ``ε − 1 >= 0`` for weighted A*: the heuristic is inflated by ``ε``, so the
        path costs at most ``ε`` times the least cost (nodes are never reopened,
        which keeps that bound for a consistent heuristic; Likhachev, Gordon &
        Thrun 2003) and far fewer nodes are searched. 0: a least-cost path.

    Returns
    -------
    SearchResult or None
        None when ``target`` cannot be reached.

    Raises
    ------
    InvalidParameterError
        On shapes that differ, or ends outside the region.
    """
    region, cost = _checked(region, cost, source, target)
    if not (math.isfinite(suboptimality) and suboptimality >= 0):
        raise InvalidParameterError(
            f"suboptimality must be a finite number >= 0, got {suboptimality!r}", parameter="suboptimality", value=suboptimality
        )
    floor = float(cost[region].min()) if cost_floor is None else float(cost_floor)
    floor *= 1.0 + suboptimality
    nx, ny, nz = region.shape
    flat_source = int(np.ravel_multi_index(source, region.shape))
    flat_target = int(np.ravel_multi_index(target, region.shape))
    with _workspace(region.size) as (space, stamp):
        path, total, expanded, space.keys, space.nodes = _astar(
            cost.reshape(-1),
            region.reshape(-1),
            nx,
            ny,
            nz,
            flat_source,
            flat_target,
            float(pitch),
            floor,
            space.mark,
            space.g,
            space.where,
            stamp,
            space.keys,
            space.nodes,
        )
    if total < 0:
        raise InvalidParameterError(
            "cost must be finite and > 0 inside the region: a path could not be traced back through edges that add nothing to its cost",
            parameter="cost",
            value=floor,
        )
    if len(path) == 0:
        return None
    ijk = np.stack(np.unravel_index(path[::-1], region.shape), axis=1).astype(np.intp)
    return SearchResult(ijk=ijk, cost=float(total), expanded=int(expanded))


def compile_kernels() -> None:
    """Compile (or load from numba's disk cache) the kernels a plan uses, now rather than on the first plan.

    :func:`widest_path_value` is left out: the planner answers bottlenecks from the
    :class:`BottleneckTree`, and the search is its reference.
    """
    region = np.ones((2, 1, 1), dtype=np.bool_)
    for dtype in (np.float32, np.float64):  # the planner's costs and clearances are float32; callers may pass float64
        least_cost_path(region, np.ones((2, 1, 1), dtype=dtype), (0, 0, 0), (1, 0, 0), pitch=1.0)
        bottleneck_tree(np.ones((2, 1, 1), dtype=dtype), region)
