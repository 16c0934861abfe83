"""Least-cost paths on the implicit 26-connected voxel graph: A* in a compiled kernel.

The graph is never stored (:mod:`rfvol.implicit_graph`). Its nodes are the voxels of ``region``; the edge
between 26-neighbours ``u`` and ``v`` costs ``|x_u − x_v| · (c_u + c_v) / 2``
for a per-voxel cost factor ``c`` — the same edges :func:`rfvol.graph.build_voxel_graph`
writes into CSR, which stays as the slow reference. Reading ``c`` and ``region``
straight from the grid means a new version of the scene or new query settings
change two arrays, not a graph of 26 slots per voxel (docs/design.md §2: the CSR graph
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
parallel; cached on disk after the first compilation); its open set is the
indexed heap of :mod:`rfvol.heap`. Its per-voxel arrays can be kept between
searches: a :class:`SearchWorkspaces` pool, created and passed by its owner,
lends a :class:`SearchWorkspace`, so a search costs the voxels it reaches, not
the grid (allocating and clearing them anew took ~16 ms at 2M voxels).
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
from rfvol.heap import grown, pop, sift_up
from rfvol.implicit_graph import BlockedEdges, blocked_bits, check_ends, neighbour_steps

_SQRT2 = math.sqrt(2.0)
_SQRT3 = math.sqrt(3.0)

__all__ = [
    "COARSE_VOXELS",
    "CORRIDOR_WIDTH",
    "CoarseGrid",
    "SearchResult",
    "SearchWorkspace",
    "SearchWorkspaces",
    "compile_kernels",
    "least_cost_path",
]

COARSE_VOXELS = 8_000_000
"""Grids of at least this many voxels are searched coarse to fine by the planner (:class:`CoarseGrid`)."""
CORRIDOR_WIDTH = 2
"""Bricks on each side of the coarse path that the fine search may use."""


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
def _astar(  # type: ignore[no-untyped-def]  # pragma: no cover
    cost, region, nx, ny, nz, source, target, pitch, scale, mark, g, where, stamp, keys, nodes, blocked_nodes, blocked
):
    """A* over the implicit graph; returns (flat node path from target back to source, cost, expanded, the heap's arrays).

    The open set is an indexed binary heap with decrease-key (``where[v]``: v's heap
    slot), so every voxel is in it at most once. ``mark``, ``g`` and ``where`` are a
    :class:`SearchWorkspace`'s, left over from earlier searches: a voxel's entries count
    only where ``mark[v]`` is this search's ``stamp`` (reached, in the heap) or
    ``stamp + 1`` (settled), so nothing is cleared between searches. No predecessors
    are stored: the path is traced back from the target through settled neighbours
    whose ``g`` plus the edge gives the voxel's ``g`` exactly (the same float64 sum
    that set it), so it strictly falls to the source. The edges of ``blocked_nodes`` and
    ``blocked`` (a :class:`~rfvol.implicit_graph.BlockedEdges`) are not taken: each
    voxel's bits are looked up once, when it is expanded.
    """
    di, dj, dk, step, half = neighbour_steps(ny, nz, pitch)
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
        u, size = pop(keys, nodes, where, size)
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
            keys, nodes = grown(keys, nodes, size)
        cut = blocked_bits(blocked_nodes, blocked, u)
        for e in range(26):
            if cut and (cut >> e) & 1:
                continue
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
            sift_up(keys, nodes, where, slot, key, v)
    if not found:
        return np.empty(0, dtype=np.int64), np.inf, expanded, keys, nodes
    trace = [target]
    v = target
    while v != source:
        v = _predecessor(cost, nx, ny, nz, v, g, mark, settled, di, dj, dk, step, half, blocked_nodes, blocked)
        if v < 0:  # only where an edge adds nothing to g: a cost factor of 0, or one swamped by rounding
            return np.empty(0, dtype=np.int64), -1.0, expanded, keys, nodes
        trace.append(v)
    return np.array(trace, dtype=np.int64), g[target], expanded, keys, nodes


@numba.njit(cache=True, nogil=True)
def _predecessor(cost, nx, ny, nz, v, g, mark, settled, di, dj, dk, step, half, blocked_nodes, blocked):  # type: ignore[no-untyped-def]  # pragma: no cover
    """A settled neighbour ``u`` of ``v`` with ``g[u] < g[v] == g[u] + edge(u, v)`` over an edge not blocked: the one whose relaxation set ``g[v]``, or one as good; −1 if none."""
    vi, rest = divmod(v, ny * nz)
    vj, vk = divmod(rest, nz)
    cut = blocked_bits(blocked_nodes, blocked, v)
    for e in range(26):
        if cut and (cut >> (25 - e)) & 1:  # u = v − step[e]: from v, slot 25 − e
            continue
        ui = vi - di[e]
        uj = vj - dj[e]
        uk = vk - dk[e]
        if ui < 0 or ui >= nx or uj < 0 or uj >= ny or uk < 0 or uk >= nz:
            continue
        u = v - step[e]
        if mark[u] == settled and g[u] < g[v] and g[u] + half[e] * (cost[u] + cost[v]) == g[v]:
            return u
    return -1


@dataclass(eq=False)
class SearchWorkspace:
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

    @classmethod
    def for_voxels(cls, n: int) -> SearchWorkspace:
        """A new workspace for grids of ``n`` voxels."""
        # np.zeros and np.empty only reserve: pages are committed as a search first touches them
        return cls(np.zeros(n, np.uint16), np.empty(n), np.empty(n, np.int32))

    def next_stamp(self) -> int:
        """The stamp of the next search, after forgetting every mark when the stamps wrap (every 32k searches)."""
        if self.stamp >= np.iinfo(np.uint16).max - 3:
            self.mark[:] = 0
            self.stamp = 0
        self.stamp += 2
        return self.stamp


class SearchWorkspaces:
    """A pool of :class:`SearchWorkspace` objects that lends one to each search and keeps a few between them.

    Its owner (a planner, say) creates it and passes it to every :func:`least_cost_path`;
    concurrent searches each get their own workspace, and those given back are kept,
    most recently used first, up to ``kept`` of them.

    Parameters
    ----------
    kept : int, keyword-only
        Workspaces kept between searches (each 14 bytes per voxel, committed only where searches reach).
    """

    def __init__(self, *, kept: int = 2) -> None:
        if isinstance(kept, bool) or not isinstance(kept, int) or kept < 0:
            raise InvalidParameterError(f"kept must be an integer >= 0, got {kept!r}", parameter="kept", value=kept)
        self.kept = kept
        self._idle: list[SearchWorkspace] = []
        self._lock = threading.Lock()

    def idle(self) -> tuple[SearchWorkspace, ...]:
        """The workspaces kept now, most recently used first."""
        with self._lock:
            return tuple(self._idle)

    @contextmanager
    def lend(self, n: int) -> Iterator[tuple[SearchWorkspace, int]]:
        """Lend a workspace for ``n`` voxels and the stamp of the search that uses it; concurrent searches get their own."""
        with self._lock:
            found = next((k for k, space in enumerate(self._idle) if len(space.mark) == n), None)
            space = self._idle.pop(found) if found is not None else None
        if space is None:
            space = SearchWorkspace.for_voxels(n)
        stamp = space.next_stamp()
        try:
            yield space, stamp
        finally:
            with self._lock:
                self._idle.insert(0, space)
                del self._idle[self.kept :]


@dataclass(frozen=True, eq=False)
class CoarseGrid:
    """A region and its cost factors pooled over bricks of 2 × 2 × 2 voxels: the guide of a coarse-to-fine search.

    Attributes
    ----------
    region : (mx, my, mz) bool ndarray
        Bricks with at least one voxel of the fine region (``m = ⌈n / 2⌉`` per axis).
    cost : (mx, my, mz) float32 ndarray
        Least cost factor of each brick's region voxels (infinite where it has none).
    shape : tuple of 3 int
        The fine grid's shape.
    """

    region: NDArray[np.bool_]
    cost: NDArray[np.float32]
    shape: tuple[int, int, int]

    @classmethod
    def of(cls, region: NDArray[np.bool_], cost: NDArray[np.floating]) -> CoarseGrid:
        """The bricks of a fine ``region`` (nx, ny, nz) and cost factor (nx, ny, nz)."""
        shape = tuple(int(n) for n in region.shape)
        coarse = tuple((n + 1) // 2 for n in shape)
        pooled_region = np.zeros(coarse, dtype=bool)
        pooled_cost = np.full(coarse, np.inf, dtype=np.float32)
        # Strategy: the eight voxels of every brick are the eight strided views region[a::2, b::2, c::2];
        # each is OR-ed (region) and min-ed (cost, infinite outside the region) into the corner of
        # the brick arrays it covers (a view is one shorter on an odd axis when its offset is 1).
        for a in (0, 1):
            for b in (0, 1):
                for c in (0, 1):
                    inside = region[a::2, b::2, c::2]
                    part = tuple(slice(0, m) for m in inside.shape)
                    pooled_region[part] |= inside
                    values = np.where(inside, cost[a::2, b::2, c::2], np.float32(np.inf)).astype(np.float32)
                    np.minimum(pooled_cost[part], values, out=pooled_cost[part])
        pooled_region.flags.writeable = False  # shared by the plans that reuse them
        pooled_cost.flags.writeable = False
        return cls(pooled_region, pooled_cost, shape)  # type: ignore[arg-type]

    def corridor(self, path: NDArray[np.intp], width: int) -> NDArray[np.intp]:
        """The voxels of every brick within ``width`` bricks (per axis) of the bricks ``path``.

        Parameters
        ----------
        path : (m, 3) intp ndarray
            Brick indices.
        width : int

        Returns
        -------
        (k,) intp ndarray
            Flat indices into the fine grid, each once.
        """
        steps = np.arange(-width, width + 1)
        offsets = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), axis=-1).reshape(-1, 3)
        bricks = (path[:, None, :] + offsets[None, :, :]).reshape(-1, 3)
        bricks = bricks[np.all((bricks >= 0) & (bricks < np.array(self.region.shape)), axis=1)]
        bricks = np.unique(np.ravel_multi_index(tuple(bricks.T), self.region.shape))
        corner = 2 * np.stack(np.unravel_index(bricks, self.region.shape), axis=1)
        octants = np.stack(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij"), axis=-1).reshape(-1, 3)
        voxels = (corner[:, None, :] + octants[None, :, :]).reshape(-1, 3)
        voxels = voxels[np.all(voxels < np.array(self.shape), axis=1)]
        return np.asarray(np.ravel_multi_index(tuple(voxels.T), self.shape), dtype=np.intp)


def least_cost_path(
    region: NDArray[np.bool_],
    cost: NDArray[np.floating],
    source: tuple[int, int, int],
    target: tuple[int, int, int],
    *,
    pitch: float,
    cost_floor: float | None = None,
    suboptimality: float = 0.0,
    workspaces: SearchWorkspaces | None = None,
    coarse: CoarseGrid | None = None,
    blocked: BlockedEdges | None = None,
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
        Thrun 2003) and far fewer nodes are searched. 0: a least-cost path. With
        ``coarse``, both bounds hold within the corridor searched, not the region.
    workspaces : SearchWorkspaces, keyword-only, optional
        The pool that lends the search its per-voxel arrays (see :class:`SearchWorkspaces`);
        None: a workspace of its own, dropped afterwards.
    coarse : CoarseGrid, keyword-only, optional
        ``CoarseGrid.of(region, cost)``: search coarse to fine. A least-cost path over
        the bricks first, then the least-cost path through the voxels of the region
        within :data:`CORRIDOR_WIDTH` bricks of it; the whole region only where that
        corridor does not join the ends. The path is then the least costly in its
        corridor, not always in the region (docs/benchmarks.md measures the difference).
    blocked : BlockedEdges, keyword-only, optional
        Edges between region voxels the path may not take (the bricks ignore them:
        they only guide).

    Returns
    -------
    SearchResult or None
        None when ``target`` cannot be reached.

    Raises
    ------
    InvalidParameterError
        On shapes that differ, or ends outside the region.
    """
    region, cost = check_ends(region, cost, source, target)
    if not (math.isfinite(suboptimality) and suboptimality >= 0):
        raise InvalidParameterError(
            f"suboptimality must be a finite number >= 0, got {suboptimality!r}",
            parameter="suboptimality",
            value=suboptimality,
        )
    # the heuristic's scale: a lower bound of the cost over the region, inflated for weighted A*
    floor = (float(cost[region].min()) if cost_floor is None else float(cost_floor)) * (1.0 + suboptimality)
    spent = 0  # nodes settled by searches whose answer is not the one returned
    if coarse is not None:
        if coarse.shape != region.shape:
            raise InvalidParameterError(
                f"coarse is the brick grid of a {coarse.shape} grid, not of this {region.shape} one",
                parameter="coarse",
                value=coarse.shape,
            )
        ends = [(int(v[0]) // 2, int(v[1]) // 2, int(v[2]) // 2) for v in (source, target)]  # their bricks
        bricks, brick_cost = coarse.region, coarse.cost
        if not (bricks[ends[0]] and bricks[ends[1]]):  # ends added to a region after its bricks were made
            bricks, brick_cost = bricks.copy(), brick_cost.copy()
            for brick, voxel in zip(ends, (source, target), strict=True):
                bricks[brick] = True
                brick_cost[brick] = min(brick_cost[brick], cost[voxel])
        guide, settled = _search(bricks, brick_cost, ends[0], ends[1], 2.0 * pitch, floor, workspaces)
        spent += settled
        if guide is not None:
            inside = coarse.corridor(guide.ijk, CORRIDOR_WIDTH)
            narrow = np.zeros(region.size, dtype=bool)  # only reserved: pages are touched where the corridor is
            narrow[inside] = region.reshape(-1)[inside]
            found, settled = _search(
                narrow.reshape(region.shape), cost, source, target, pitch, floor, workspaces, blocked
            )
            if found is not None:
                return SearchResult(found.ijk, found.cost, found.expanded + spent)
            spent += settled
    found, _ = _search(region, cost, source, target, pitch, floor, workspaces, blocked)
    return found if found is None else SearchResult(found.ijk, found.cost, found.expanded + spent)


def _search(
    region: NDArray[np.bool_],
    cost: NDArray[np.floating],
    source: tuple[int, int, int],
    target: tuple[int, int, int],
    pitch: float,
    floor: float,
    workspaces: SearchWorkspaces | None,
    blocked: BlockedEdges | None = None,
) -> tuple[SearchResult | None, int]:
    """:func:`least_cost_path` on checked arguments, with the heuristic's scale ``floor`` (inflated already).

    Returns the path (None when the target cannot be reached) and the nodes settled.
    """
    nx, ny, nz = region.shape
    cut = BlockedEdges.none() if blocked is None else blocked
    flat_source = int(np.ravel_multi_index(source, region.shape))
    flat_target = int(np.ravel_multi_index(target, region.shape))
    pool = (
        SearchWorkspaces(kept=0) if workspaces is None else workspaces
    )  # kept=0: a workspace of its own, dropped after
    with pool.lend(region.size) as (space, stamp):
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
            cut.nodes,
            cut.bits,
        )
    if total < 0:
        raise InvalidParameterError(
            "cost must be finite and > 0 inside the region: a path could not be traced back through edges that add nothing to its cost",
            parameter="cost",
            value=floor,
        )
    if len(path) == 0:
        return None, int(expanded)
    ijk = np.stack(np.unravel_index(path[::-1], region.shape), axis=1).astype(np.intp)
    return SearchResult(ijk=ijk, cost=float(total), expanded=int(expanded)), int(expanded)


def compile_kernels() -> None:
    """Compile (or load from numba's disk cache) the A* kernel, now rather than on the first plan."""
    region = np.ones((2, 1, 1), dtype=np.bool_)
    for dtype in (np.float32, np.float64):  # the planner's costs are float32; callers may pass float64
        least_cost_path(region, np.ones((2, 1, 1), dtype=dtype), (0, 0, 0), (1, 0, 0), pitch=1.0)
