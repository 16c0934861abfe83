"""Exact distances from the voxels of whole blocks to one mesh, with the triangles culled per block.

A distance field asks one mesh for the distance at many voxels. Most of them are
far from the surface, where a BVH query is slowest (docs/design.md §2), and
neighbouring voxels share their few nearest triangles. Here the voxels come in
*blocks* of ``4 × 4 × 4`` and the blocks in *parents* of ``4 × 4 × 4`` blocks, all
fixed by the grid (block ``b`` holds voxels ``4b … 4b + 3`` along each axis), and
every voxel is answered exactly:

* one query of the mesh's triangle tree at each block's centre ``c`` gives ``d_c``; every voxel
  ``p`` of the block lies within ``ρ = 1.5·√3·h`` of ``c``, so ``d(p) ≤ |d_c| + ρ``;
* a triangle ``t`` can be nearest to ``p`` only if ``dist(c, t) ≤ |d_c| + 2ρ`` —
  the block's *reach*; a parent collects once the triangles within
  ``|d_C| + 12·√3·h + 2ρ`` of its own centre ``C`` (a superset of every child's
  reach, by the triangle inequality), and each block keeps those within its reach;
* each voxel takes the minimum over its block's candidates, visited in increasing
  ``dist(c, t)``, skipping a candidate whose bounding sphere is farther than the best
  so far and stopping once ``dist(c, t) − |p − c|`` (a bound of every later one)
  is.

Every quantity above is fixed by the grid, the voxel's block and the mesh, never by
which other blocks are asked at the same time: a voxel gets the same value
whether its block is computed in a full build or alone in a later update.

A block whose candidates are too many at nearly one distance (a fine mesh seen
from far away, or from near its medial axis) is answered voxel by voxel through the
mesh's triangle tree instead (:mod:`rfvol.triangle_tree`): the minimum over every
triangle again, so the same value. For a convex mesh a plane proves most of those
voxels' values first (:mod:`rfvol.convex_walk`): the distance to a face that holds
the nearest point. The sign of a watertight mesh is the block
centre's where the surface stays farther than ``ρ`` from it, and in the blocks it
may cross, the centre's again at each voxel whose surface-free ball (of its
unsigned distance) overlaps the centre's, unless the centre is within the margin
of the surface; the mesh's own signed query answers the other voxels.

The tests hold both to the per-face numpy reference of :mod:`rfvol.distance`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rfvol.convex_walk import climb, convex_walk, fan_distance, plane_distance
from rfvol.distance import MeshDistance
from rfvol.errors import InvalidParameterError
from rfvol.grid import check_points
from rfvol.triangle_tree import DEPTH, nearest, squared_distance

__all__ = [
    "BLOCK",
    "CROWDED_BLOCK",
    "CROWDED_PARENT",
    "GROUP",
    "THREADS",
    "block_distance",
    "compile_kernel",
    "lattice_distance",
    "on_threads",
    "thread_ranges",
    "tree_distance",
]

BLOCK = 4
"""Voxels along each side of a block."""
GROUP = 4
"""Blocks along each side of a parent, whose candidate triangles are collected once for its blocks."""
CROWDED_PARENT = 4096
"""A parent with more candidate triangles than this leaves its blocks to the triangle tree."""
CROWDED_CANDIDATES = 64
"""So does a block with more candidate triangles than this."""
CROWDED_BLOCK = 48
"""So does a block whose voxels need more distance evaluations than this, on average."""
THREADS = 2
"""Threads of the kernels by default (the machines this runs on have two cores)."""
_MARGIN = 1e-5
"""Margin on every reach and on the test of a block the surface may cross, as a share of the scale."""
_SQRT3 = math.sqrt(3.0)
_POINTS_A_THREAD = 512
"""Fewer points than this a thread are queried on one (a few hundred microseconds of queries: about a pool's cost)."""
_Part = TypeVar("_Part")


def block_distance(
    mesh: MeshDistance,
    origin: ArrayLike,
    steps: ArrayLike,
    blocks: ArrayLike,
    *,
    scale: float,
    counts: dict[str, int] | None = None,
    threads: int = THREADS,
) -> NDArray[np.float64]:
    """Exact distance from every voxel of the given blocks to ``mesh``, negative inside a watertight mesh.

    Parameters
    ----------
    mesh : MeshDistance
    origin : (3,) array_like
        Voxel ``(0, 0, 0)`` in the mesh's frame.
    steps : (3, 3) array_like
        Row ``a``: one voxel along grid axis ``a``, in the mesh's frame (the
        rows are orthogonal and of one length, the pitch ``h``).
    blocks : (n, 3) array_like of int
        Block indices: block ``b`` holds the voxels ``BLOCK·b + (0 … BLOCK − 1)``.
    scale : float
        The length the margins are relative to (the grid's, so that a voxel's
        value does not depend on the other blocks asked with it).
    counts : dict, optional
        Receives ``'points'`` and ``'crowded'`` (voxels the triangle tree answered).
    threads : int
        Threads of the compiled kernels (the values do not depend on it).

    Returns
    -------
    (n, BLOCK, BLOCK, BLOCK) float64 ndarray
    """
    o = np.asarray(origin, dtype=np.float64).reshape(3)
    e = np.asarray(steps, dtype=np.float64).reshape(3, 3)
    ids = np.asarray(blocks)
    if ids.ndim != 2 or ids.shape[1] != 3 or not np.issubdtype(ids.dtype, np.integer):
        raise InvalidParameterError(
            f"blocks must be (n, 3) integers, got {ids.shape} {ids.dtype}", parameter="blocks", value=ids.shape
        )
    if not (np.isfinite(o).all() and np.isfinite(e).all() and math.isfinite(scale)):
        raise InvalidParameterError("origin, steps and scale must be finite", parameter="points", value=None)
    out = np.empty((len(ids), BLOCK, BLOCK, BLOCK))
    if len(ids) == 0:
        if counts is not None:
            counts.setdefault("points", 0)
            counts.setdefault("crowded", 0)
        return out
    pitch = float(np.linalg.norm(e[0]))
    ids = ids.astype(np.int64)
    # Strategy: sort the blocks by parent (ids // GROUP) so that each parent is a
    # contiguous run; the block and parent centres are fixed by their indices
    # (never by which blocks are asked), so are the reaches and the candidates.
    parents, parent_of = _parents(ids)
    order = np.argsort(parent_of, kind="stable")
    parent_start = np.searchsorted(parent_of[order], np.arange(len(parents) + 1))
    sorted_ids = ids[order]
    centres = o + (BLOCK * sorted_ids + (BLOCK - 1) / 2) @ e
    parent_centres = o + (BLOCK * GROUP * parents + (BLOCK * GROUP - 1) / 2) @ e
    rho = (BLOCK - 1) / 2 * _SQRT3 * pitch
    spread = (GROUP - 1) / 2 * BLOCK * _SQRT3 * pitch  # from a parent's centre to its farthest child's
    slack = 1e-9 * scale  # a candidate is skipped only when it cannot win even by rounding
    centre_distance = tree_distance(mesh, centres, signed=mesh.watertight, threads=threads)
    parent_distance = tree_distance(mesh, parent_centres, threads=threads)
    margin = _MARGIN * scale
    reach = np.abs(centre_distance) + 2.0 * rho + margin
    parent_reach = parent_distance + 2.0 * spread + 2.0 * rho + 2.0 * margin
    triangles = mesh.triangles
    tri_centres = triangles.mean(axis=1)
    tri_radii = np.linalg.norm(triangles - tri_centres[:, None, :], axis=2).max(axis=1)
    unsigned = np.full((len(ids), BLOCK**3), np.nan)

    def run(part: NDArray[np.int64]) -> None:
        _nearest(
            o,
            e,
            sorted_ids,
            centres,
            reach,
            parent_start,
            parent_centres,
            parent_reach,
            triangles,
            tri_centres,
            tri_radii,
            part,
            slack,
            CROWDED_PARENT,
            CROWDED_CANDIDATES,
            CROWDED_BLOCK,
            unsigned,
        )

    on_threads(run, [p for p in np.array_split(np.arange(len(parents), dtype=np.int64), max(1, threads)) if len(p)])
    offsets = np.indices((BLOCK,) * 3).reshape(3, -1).T
    crowded = np.isnan(unsigned)
    rows = np.flatnonzero(crowded.any(axis=1))  # a crowded block is NaN at every voxel
    proved = np.zeros(max(1, threads), dtype=np.int64)  # a counter a thread
    if len(rows):
        arrays, walk = mesh.tree.arrays(), mesh.walk
        parts = [p for p in np.array_split(rows, max(1, threads)) if len(p)]

        def fill(n: int) -> None:
            if walk is None:
                _tree_blocks(o, e, sorted_ids, *arrays, parts[n], slack, unsigned)
            else:  # a convex mesh: most voxels are proved by a plane (rfvol.convex_walk)
                _convex_blocks(o, e, sorted_ids, *arrays, *walk.arrays(), parts[n], slack, unsigned, proved[n:])

        on_threads(fill, range(len(parts)))
    if counts is not None:
        counts["points"] = counts.get("points", 0) + unsigned.size
        counts["crowded"] = counts.get("crowded", 0) + int(crowded.sum())
        if mesh.walk is not None:
            counts["proved"] = counts.get("proved", 0) + int(proved.sum())
    if mesh.watertight:
        # a block the surface cannot reach has its centre's side; near blocks ask the mesh at the voxels
        # the centre's side cannot be carried to
        side = np.where(centre_distance < 0, -1.0, 1.0)[:, None].repeat(BLOCK**3, axis=1)
        near = np.flatnonzero(np.abs(centre_distance) <= rho + margin)
        if len(near):
            points = o + (BLOCK * sorted_ids[near][:, None, :] + offsets[None]) @ e
            asked = ~_joined(points, centres[near], centre_distance[near], unsigned[near], slack, margin)
            near_side = side[near]
            near_side[asked] = np.where(mesh.distance(points[asked]) < 0, -1.0, 1.0)
            side[near] = near_side
        unsigned *= side
    out[order] = unsigned.reshape(len(ids), BLOCK, BLOCK, BLOCK)
    return out


def _parents(ids: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The distinct parents of the blocks ``ids`` (n, 3), in C order, and each block's row among them.

    ``np.unique(ids // GROUP, axis=0, return_inverse=True)``, through one int64 key a
    parent (its flat index in the box from the least to the greatest), which sorts as
    the rows do; a unique over rows sorts a structured view, several times slower.
    Where that box has too many cells for an int64 key (never on a grid the planner
    accepts), the unique over rows.

    Returns
    -------
    parents : (m, 3) int64 ndarray
    parent_of : (n,) int64 ndarray
        Each block's row in ``parents``.
    """
    rows = ids // GROUP
    low = rows.min(axis=0)
    span = tuple(int(n) for n in rows.max(axis=0) - low + 1)
    if math.prod(span) >= 2**62:
        parents, parent_of = np.unique(rows, axis=0, return_inverse=True)
        return parents, parent_of.ravel()
    keys = np.ravel_multi_index(tuple((rows - low).T), span)
    _, first, parent_of = np.unique(keys, return_index=True, return_inverse=True)
    return rows[first], parent_of.ravel()


def _joined(
    points: NDArray[np.float64],
    centres: NDArray[np.float64],
    centre_distance: NDArray[np.float64],
    unsigned: NDArray[np.float64],
    slack: float,
    trust: float,
) -> NDArray[np.bool_]:
    """Whether each voxel is on its block centre's side of a watertight surface, known without asking the mesh.

    A voxel ``p`` at unsigned distance ``u`` and its block's centre ``c`` at ``d_c``
    each have an open ball that the surface does not meet (radii ``u`` and ``|d_c|``);
    where the balls overlap, ``|p − c| < u + |d_c|``, their union is a connected set
    off the surface, so ``p`` is on ``c``'s side. The overlap must exceed ``slack``
    (the values' rounding), and a centre within ``trust`` of the surface lends no side
    (the signed query's own rounding there).

    Parameters
    ----------
    points : (k, BLOCK³, 3) float64 ndarray
        The voxels of ``k`` blocks, in the mesh's frame.
    centres : (k, 3) float64 ndarray
    centre_distance : (k,) float64 ndarray
        The centres' signed distances.
    unsigned : (k, BLOCK³) float64 ndarray
        The voxels' unsigned distances.
    slack : float
        The least overlap that counts (``1e-9`` of the block query's ``scale``, far
        above the float64 rounding of the distances).
    trust : float
        The least ``|d_c|`` whose side is lent (the query's margin, ``1e-5`` of its
        ``scale``, which covers the reach of the mesh's recentred frame: the float32
        signed query's rounding is about ``1e-7`` of it).

    Returns
    -------
    (k, BLOCK³) bool ndarray
    """
    apart = np.sqrt(((points - centres[:, None, :]) ** 2).sum(axis=2))
    reach = np.abs(centre_distance)
    return (apart + slack < unsigned + reach[:, None]) & (reach > trust)[:, None]


def thread_ranges(n: int, threads: int = THREADS, *, least: int = 1) -> list[NDArray[np.int64]]:
    """``0 … n − 1`` cut into at most ``threads`` runs of consecutive indices, one a thread: each ``[start, stop]`` (int64).

    No run is shorter than ``least`` unless there is only one: fewer indices than
    that a thread are not worth starting one (:func:`on_threads`).
    """
    count = max(1, min(threads, n // max(1, least)))
    return [
        np.array([part[0], part[-1] + 1], dtype=np.int64) for part in np.array_split(np.arange(n), count) if len(part)
    ]


def on_threads(run: Callable[[_Part], object], parts: Sequence[_Part]) -> None:
    """``run(part)`` for each of ``parts``, each on a thread of its own; a single part runs on this thread.

    A pool costs about a quarter of a millisecond to start and join, more than
    the few points or blocks a single part often is (a move asks many obstacles
    for a handful of centres each). An exception in any part is raised here.
    """
    if len(parts) <= 1:
        for part in parts:
            run(part)
        return
    with ThreadPoolExecutor(len(parts)) as pool:
        list(pool.map(run, parts))


def tree_distance(
    mesh: MeshDistance, points: ArrayLike, *, signed: bool = False, threads: int = THREADS
) -> NDArray[np.float64]:
    """Exact distance from ``points`` (n, 3), in the mesh's frame, to ``mesh``, through its triangle tree.

    Each point's search starts from the face nearest the point before it, so points
    in the order of their blocks are answered fastest; a convex mesh's points are
    first tried by a plane (:func:`_convex_points`). With ``signed``, negative
    inside a watertight mesh: the side is the mesh's own signed query's, asked only at
    the points within its vertices' box (the inside of a closed surface lies in its
    hull) that no plane showed outside. The values do not depend on ``threads``, nor
    on the other points asked.

    Returns
    -------
    (n,) float64 ndarray
    """
    pts = np.ascontiguousarray(check_points(points), dtype=np.float64)
    out = np.empty(len(pts))
    if not len(pts):
        return out
    arrays = mesh.tree.arrays()
    reach = float(np.abs(mesh.vertices).max())
    # skip a face only when it cannot win even by rounding (the value does not depend on it)
    slack = 1e-9 * (float(np.abs(pts).max()) + reach)

    walk = mesh.walk
    proved = np.zeros(len(pts), dtype=np.bool_)  # outside, shown by a plane (a convex mesh's points only)
    lowest, highest = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    middle = 0.5 * (lowest + highest)

    def run(r: NDArray[np.int64]) -> None:
        part = slice(r[0], r[1])
        if walk is None:
            _tree_points(pts[part], *arrays, slack, out[part])
        else:
            _convex_points(pts[part], *arrays, *walk.arrays(), middle, reach, slack, out[part], proved[part])

    on_threads(run, thread_ranges(len(pts), threads, least=_POINTS_A_THREAD))
    if signed and mesh.watertight:
        boxed = np.flatnonzero(((pts >= lowest) & (pts <= highest)).all(axis=1) & ~proved)
        if len(boxed):
            out[boxed[mesh.distance(pts[boxed]) < 0]] *= -1.0
    return out


def lattice_distance(
    mesh: MeshDistance,
    origin: ArrayLike,
    steps: ArrayLike,
    shape: tuple[int, int, int],
    *,
    scale: float,
    counts: dict[str, int] | None = None,
) -> NDArray[np.float64]:
    """:func:`block_distance` over a whole lattice of ``shape`` voxels (the blocks covering it, cropped).

    Returns
    -------
    shape float64 ndarray
    """
    nb = [max(1, -(-n // BLOCK)) for n in shape]
    blocks = np.indices(nb).reshape(3, -1).T
    values = block_distance(mesh, origin, steps, blocks, scale=scale, counts=counts)
    full = values.reshape(*nb, BLOCK, BLOCK, BLOCK).transpose(0, 3, 1, 4, 2, 5).reshape(*(BLOCK * n for n in nb))
    if counts is not None:  # only the voxels of the lattice count
        counts["points"] -= values.size - int(np.prod(shape))
    return np.ascontiguousarray(full[: shape[0], : shape[1], : shape[2]])


@numba.njit(cache=True, nogil=True, inline="always")
def _voxel_point(o, e, blocks, q, v):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The point of voxel ``v`` (C order, 0 … BLOCK³ − 1) of block ``blocks[q]``, in the mesh's frame."""
    side = BLOCK
    i = side * blocks[q, 0] + v // (side * side)
    j = side * blocks[q, 1] + (v // side) % side
    w = side * blocks[q, 2] + v % side
    return (
        o[0] + i * e[0, 0] + j * e[1, 0] + w * e[2, 0],
        o[1] + i * e[0, 1] + j * e[1, 1] + w * e[2, 1],
        o[2] + i * e[0, 2] + j * e[1, 2] + w * e[2, 2],
    )


@numba.njit(cache=True, nogil=True)
def _nearest(  # type: ignore[no-untyped-def]  # pragma: no cover - compiled  # noqa: C901 - a compiled loop is kept flat on purpose
    o,
    e,
    blocks,
    centres,
    reach,
    parent_start,
    parent_centres,
    parent_reach,
    tri,
    tri_centres,
    tri_radii,
    part,
    slack,
    crowded_parent,
    crowded_candidates,
    crowded_block,
    out,
):
    """Unsigned distance of every voxel of the blocks (sorted by parent) of the parents in ``part`` into ``out``.

    A parent's candidates are the triangles within ``parent_reach`` of its centre
    (they hold every child's); each block keeps those within its own reach of its
    centre. A crowded block stays NaN for the triangle tree.
    """
    superset = np.empty(len(tri), dtype=np.int64)
    kept = np.empty(len(tri), dtype=np.int64)
    near = np.empty(len(tri))
    side = 4
    for n in range(len(part)):
        first, last = parent_start[part[n]], parent_start[part[n] + 1]
        cx, cy, cz = parent_centres[part[n], 0], parent_centres[part[n], 1], parent_centres[part[n], 2]
        radius = parent_reach[part[n]]
        m = 0
        for t in range(len(tri)):
            spread = math.sqrt(
                (tri_centres[t, 0] - cx) ** 2 + (tri_centres[t, 1] - cy) ** 2 + (tri_centres[t, 2] - cz) ** 2
            )
            if spread - tri_radii[t] <= radius and math.sqrt(squared_distance(cx, cy, cz, tri, t)) <= radius:
                superset[m] = t
                m += 1
                if m > crowded_parent:
                    break  # crowded already: the rest cannot make it less so
        if m > crowded_parent:
            continue  # crowded (a fine mesh seen from far, or from near its medial axis): the tree is faster
        for q in range(first, last):
            bx, by, bz = centres[q, 0], centres[q, 1], centres[q, 2]
            k = 0
            for s in range(m):
                t = superset[s]
                d = math.sqrt(squared_distance(bx, by, bz, tri, t))
                if d <= reach[q]:
                    kept[k] = t
                    near[k] = d
                    k += 1
                    if k > crowded_candidates:
                        break  # crowded already: the rest cannot make it less so
            if k == 0:
                continue
            if k > crowded_candidates:  # crowded: the tree will open fewer of them per voxel
                for u in range(side * side * side):
                    out[q, u] = np.nan
                continue
            ranked = np.argsort(near[:k])
            budget = crowded_block * side * side * side
            for v in range(side * side * side):
                px, py, pz = _voxel_point(o, e, blocks, q, v)
                r = math.sqrt((px - bx) ** 2 + (py - by) ** 2 + (pz - bz) ** 2)
                best = np.inf
                for s in range(k):
                    if near[ranked[s]] - r > best + slack:
                        break  # every later candidate is farther from p than the best, even by rounding
                    t = kept[ranked[s]]
                    ball = math.sqrt(
                        (px - tri_centres[t, 0]) ** 2 + (py - tri_centres[t, 1]) ** 2 + (pz - tri_centres[t, 2]) ** 2
                    )
                    if ball - tri_radii[t] > best + slack:
                        continue  # its bounding sphere is farther than the best
                    d = math.sqrt(squared_distance(px, py, pz, tri, t))
                    budget -= 1
                    if d < best:
                        best = d
                out[q, v] = best
                if budget < 0:  # crowded: candidates at nearly one distance (near a medial point of a fine mesh)
                    for u in range(side * side * side):
                        out[q, u] = np.nan
                    break


@numba.njit(cache=True, nogil=True)
def _tree_blocks(o, e, blocks, tri, centre, radius, low, high, child, first, count, part, slack, out):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Unsigned distance of every voxel of the blocks ``part`` into ``out``, each through the triangle tree.

    Each voxel's search starts from the triangle nearest the voxel before it
    (which changes how fast it ends, never its answer).
    """
    stack, gap = np.empty(DEPTH, dtype=np.int64), np.empty(DEPTH)
    opened = np.zeros(1, dtype=np.int64)
    side = BLOCK
    start = -1
    for q in part:
        for v in range(side * side * side):
            px, py, pz = _voxel_point(o, e, blocks, q, v)
            out[q, v], start = nearest(
                px, py, pz, tri, centre, radius, low, high, child, first, count, start, slack, stack, gap, opened
            )


@numba.njit(cache=True, nogil=True)
def _convex_blocks(  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    o,
    e,
    blocks,
    tri,
    centre,
    radius,
    low,
    high,
    child,
    first,
    count,
    vertices,
    ring_start,
    ring,
    corner,
    fan_start,
    fan,
    part,
    slack,
    out,
    proved,
):
    """As :func:`_tree_blocks` for a convex mesh (then its walk's arrays), each voxel proved by a plane where it can be.

    Each voxel tries the face the voxel before it ended on, then the faces at the
    vertex its climb ended on (where the nearest point has moved to), then the tree
    (:mod:`rfvol.convex_walk`); each block starts afresh, so its values are its own.
    ``proved[0]`` counts the voxels a plane answered.
    """
    stack, gap = np.empty(DEPTH, dtype=np.int64), np.empty(DEPTH)
    opened = np.zeros(1, dtype=np.int64)
    side = BLOCK
    for q in part:
        face = -1
        top = -1
        for v in range(side * side * side):
            px, py, pz = _voxel_point(o, e, blocks, q, v)
            if face >= 0:
                length, top = plane_distance(px, py, pz, tri, face, vertices, ring_start, ring, top, slack)
                if length < 0.0:
                    length, other, w = fan_distance(
                        px, py, pz, tri, top, face, vertices, ring_start, ring, fan_start, fan, slack
                    )
                    if length >= 0.0:
                        face, top = other, w
                if length >= 0.0:
                    out[q, v] = length
                    proved[0] += 1
                    continue
            out[q, v], face = nearest(
                px, py, pz, tri, centre, radius, low, high, child, first, count, face, slack, stack, gap, opened
            )
            if top < 0:
                top = corner[face]


@numba.njit(cache=True, nogil=True)
def _tree_points(points, tri, centre, radius, low, high, child, first, count, slack, out):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The nearest face's distance at each point into ``out``, each search from the face nearest the point before."""
    stack, gap = np.empty(DEPTH, dtype=np.int64), np.empty(DEPTH)
    opened = np.zeros(1, dtype=np.int64)
    start = -1
    for n in range(len(points)):
        out[n], start = nearest(
            points[n, 0], points[n, 1], points[n, 2], tri, centre, radius, low, high, child, first, count, start, slack,
            stack, gap, opened,
        )  # fmt: skip


@numba.njit(cache=True, nogil=True)
def _convex_points(  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    points, tri, centre, radius, low, high, child, first, count, vertices, ring_start, ring, corner, fan_start, fan,
    middle, reach, slack, out, proved,
):  # fmt: skip
    """As :func:`_tree_points` for a convex mesh (then its walk's arrays), each point proved by a plane where it can be.

    A point's start is its own: the vertex farthest from ``middle`` (a point inside the
    mesh's box) along the point's direction from it, climbed to from vertex 0 (a
    linear function's top over a convex polytope's vertices, whatever the start but for
    ties, which the fixed start settles); the faces at that vertex are tried in turn, as
    :func:`_convex_blocks` tries them, then the tree. A plane's tolerance is the point's
    own, ``1e-9`` of its largest coordinate plus ``reach`` (the vertices' largest), as
    ``slack`` is of the batch's for the tree, which it only prunes. So a point's value
    depends on the point and the mesh alone, not on the points asked with it.
    ``proved[n]`` marks the points a plane answered: they lie outside the mesh.
    """
    stack, gap = np.empty(DEPTH, dtype=np.int64), np.empty(DEPTH)
    opened = np.zeros(1, dtype=np.int64)
    start = -1
    for n in range(len(points)):
        px, py, pz = points[n, 0], points[n, 1], points[n, 2]
        w, _ = climb(vertices, ring_start, ring, 0, px - middle[0], py - middle[1], pz - middle[2])
        own = 1e-9 * (max(abs(px), abs(py), abs(pz)) + reach)
        length, _, _ = fan_distance(px, py, pz, tri, w, -1, vertices, ring_start, ring, fan_start, fan, own)
        proved[n] = length >= 0.0
        if proved[n]:
            out[n] = length
            continue
        out[n], start = nearest(
            px, py, pz, tri, centre, radius, low, high, child, first, count, start, slack, stack, gap, opened
        )


def compile_kernel() -> NDArray[np.float64]:
    """Compile (or load from numba's cache) the kernels: on a tiny lattice near a stack of triangles that crowds it, and the walk on a tetrahedron's block."""
    count = CROWDED_CANDIDATES + 1
    corners = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    vertices = (corners[None] + 1e-3 * np.arange(count)[:, None, None] * np.array([0, 0, 1.0])).reshape(-1, 3)
    mesh = MeshDistance(vertices, np.arange(3 * count).reshape(-1, 3), watertight=False, backend="reference")
    values = lattice_distance(mesh, np.full(3, 3.0), np.eye(3) / 3, (4, 4, 4), scale=5.0)
    # a tetrahedron crowds no block, so its walk is run on one block directly
    tetrahedron = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    tree = MeshDistance(tetrahedron, faces, watertight=True, backend="reference").tree
    walk = convex_walk(tetrahedron, faces, tree.order)
    out, proved = np.empty((1, BLOCK**3)), np.zeros(1, dtype=np.int64)
    one = np.zeros(1, dtype=np.int64)
    _convex_blocks(
        np.full(3, 2.0), 0.1 * np.eye(3), np.zeros((1, 3), dtype=np.int64), *tree.arrays(), *walk.arrays(), one,
        1e-9, out, proved,
    )  # fmt: skip
    points = np.array([[2.0, 2.0, 2.0], [0.1, 0.1, 0.1]])
    proved_points = np.zeros(2, dtype=np.bool_)
    _convex_points(points, *tree.arrays(), *walk.arrays(), np.full(3, 0.5), 1.0, 1e-9, np.empty(2), proved_points)
    return values
