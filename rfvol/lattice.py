"""Exact distances from many grid points to one mesh, with the triangles culled per block of points.

A distance field over a grid asks one mesh for the distance at millions of
points. Most of them are far from the surface, where a BVH query is slowest
(docs/design.md §2), and neighbouring points share their few nearest triangles. Here
the points are grouped into blocks (``4 × 4 × 4`` voxels) and the blocks into
parents (``4 × 4 × 4`` blocks), and every point is answered exactly:

* one query of the mesh at each block's centre ``c`` gives ``d_c``; every point
  ``p`` of the block lies within ``ρ`` of ``c``, so ``d(p) ≤ |d_c| + ρ``;
* a triangle ``t`` can be nearest to ``p`` only if
  ``dist(c, t) ≤ dist(p, t) + ρ ≤ |d_c| + 2ρ`` — the block's *reach*; the
  parent collects once the triangles within its children's reaches (the
  triangle inequality again), and each block keeps those within its own;
* each point takes the minimum over its block's candidates, visited in
  increasing ``dist(c, t)`` and stopped once ``dist(c, t) − |p − c|`` (a lower
  bound of every later candidate) exceeds the best so far.

The candidates hold every triangle within ``d(p)`` (plus a margin) of ``p``, so
the value is the minimum over *all* triangles of the same point–triangle
distance, whatever the grouping: a voxel gets the same float64 value from a
full build (:func:`lattice_distance`) and from a partial re-query
(:func:`grouped_distance`).

A block whose candidates are too many at nearly one distance (a fine mesh seen
from near its medial axis) is answered by the mesh's own query instead, which is
faster there, and whose value (open3d's, float32) is then the one exception to
the rule above; :class:`rfvol.field.SceneFields` turns the culling off for an
obstacle whose first slab is mostly such blocks. The sign of a watertight mesh
is its centre's where the surface stays farther than ``ρ`` from ``c`` (no
surface separates the block from its centre), and the mesh's own signed query
elsewhere.

The tests hold both to the per-face numpy reference of :mod:`rfvol.distance`.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np
from numpy.typing import NDArray

from rfvol.distance import MeshDistance
from rfvol.errors import InvalidParameterError

__all__ = [
    "BLOCK",
    "CROWDED_BLOCK",
    "CROWDED_PARENT",
    "GROUP",
    "compile_kernel",
    "grouped_distance",
    "lattice_distance",
]

BLOCK = 4
"""Voxels along each side of a block."""
GROUP = 4
"""Blocks along each side of a parent, whose candidate triangles are collected once for its blocks."""
CROWDED_PARENT = 4096
"""A parent with more candidate triangles than this leaves its points to the mesh's own query."""
CROWDED_BLOCK = 48
"""So does a block whose points need more distance evaluations than this, on average."""
_THREADS = 2
_MARGIN = 1e-5
"""Margin on every reach, as a share of the scale (the centres' query is open3d's, in float32)."""


def lattice_distance(
    mesh: MeshDistance, points: NDArray[np.float64], *, counts: dict[str, int] | None = None
) -> NDArray[np.float64]:
    """Exact distance from each point of a lattice to ``mesh``, negative inside a watertight mesh.

    Parameters
    ----------
    mesh : MeshDistance
    points : (nx, ny, nz, 3) float64 ndarray
        The points in the mesh's frame, ordered as a grid: the blocks are
        ``BLOCK``-sided runs of the array's indices.
    counts : dict, optional
        Receives ``'points'`` and ``'crowded'``: how many points there were and how
        many the mesh's own query answered (see :func:`grouped_distance`).

    Returns
    -------
    (nx, ny, nz) float64 ndarray
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 4 or pts.shape[-1] != 3:
        raise InvalidParameterError(
            f"points must have shape (nx, ny, nz, 3), got {pts.shape}", parameter="points", value=pts.shape
        )
    shape = pts.shape[:3]
    ijk = np.indices(shape).reshape(3, -1).T
    return grouped_distance(mesh, pts.reshape(-1, 3), ijk, counts=counts).reshape(shape)


def grouped_distance(
    mesh: MeshDistance, points: NDArray[np.float64], cells: NDArray[np.integer], *, counts: dict[str, int] | None = None
) -> NDArray[np.float64]:
    """Exact distance from points to ``mesh``, the points grouped into blocks by their integer cells.

    Parameters
    ----------
    mesh : MeshDistance
    points : (n, 3) float64 ndarray
        Query points in the mesh's frame.
    cells : (n, 3) int ndarray
        Each point's voxel index (or any integer lattice coordinates): points in
        the same ``BLOCK``-sided cube of cells share a block. Near cells should
        be near points (the speed depends on it; the values do not).
    counts : dict, optional
        Receives ``'points'`` and ``'crowded'``: the points of blocks that needed more
        than ``CROWDED_BLOCK`` evaluations a point (or of parents with more than
        ``CROWDED_PARENT`` candidates), which the mesh's own query answered (a fine
        mesh seen from near its medial axis); their values are open3d's, in float32,
        and depend on the grouping.

    Returns
    -------
    (n,) float64 ndarray
        Negative inside a watertight mesh.
    """
    pts = np.ascontiguousarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InvalidParameterError(
            f"points must have shape (n, 3), got {pts.shape}", parameter="points", value=pts.shape
        )
    if not np.isfinite(pts).all():
        raise InvalidParameterError("points must be finite", parameter="points", value=None)
    cell = np.asarray(cells)
    if cell.shape != pts.shape or not np.issubdtype(cell.dtype, np.integer):
        raise InvalidParameterError(
            f"cells must be (n, 3) integers beside the points, got {cell.shape} {cell.dtype}",
            parameter="cells",
            value=cell.shape,
        )
    if len(pts) == 0:
        if counts is not None:
            counts.setdefault("points", 0)
            counts.setdefault("crowded", 0)
        return np.zeros(0)
    # Strategy: number the blocks (cells // BLOCK) and parents (blocks // GROUP)
    # densely, sort the points by block, and describe blocks and parents as
    # runs of that order (offsets), so the kernel walks contiguous ranges.
    block_cell = cell.astype(np.int64) // BLOCK
    block_keys, block_of = np.unique(_flat_keys(block_cell), return_inverse=True)
    block_of = block_of.ravel()
    order = np.argsort(block_of, kind="stable")
    block_start = np.searchsorted(block_of[order], np.arange(len(block_keys) + 1))
    first_cell = block_cell[order[block_start[:-1]]]  # one cell of each block, in block order
    parent_keys, parent_of = np.unique(_flat_keys(first_cell // GROUP), return_inverse=True)
    parent_of = parent_of.ravel()
    block_order = np.argsort(parent_of, kind="stable")
    parent_start = np.searchsorted(parent_of[block_order], np.arange(len(parent_keys) + 1))
    sorted_pts = pts[order]
    centres = np.add.reduceat(sorted_pts, block_start[:-1], axis=0) / np.diff(block_start)[:, None]
    offsets = np.linalg.norm(sorted_pts - np.repeat(centres, np.diff(block_start), axis=0), axis=1)
    radii = np.maximum.reduceat(offsets, block_start[:-1])
    centre_distance = mesh.distance(centres)
    triangles = mesh.triangles
    scale = float(np.abs(triangles - mesh.centre).max() + np.abs(pts - mesh.centre).max())
    margin = _MARGIN * scale
    reach = np.abs(centre_distance) + 2.0 * radii + margin
    tri_centres = triangles.mean(axis=1)
    tri_radii = np.linalg.norm(triangles - tri_centres[:, None, :], axis=2).max(axis=1)
    unsigned = np.full(len(pts), np.nan)
    slack = 1e-9 * scale  # a candidate is skipped only when it cannot win even by rounding

    def run(part: NDArray[np.int64]) -> None:
        _nearest(
            sorted_pts,
            block_start,
            centres,
            reach,
            parent_start,
            block_order,
            triangles,
            tri_centres,
            tri_radii,
            part,
            slack,
            CROWDED_PARENT,
            CROWDED_BLOCK,
            unsigned,
        )

    parts = [p for p in np.array_split(np.arange(len(parent_keys), dtype=np.int64), _THREADS) if len(p)]
    with ThreadPoolExecutor(len(parts)) as pool:
        list(pool.map(run, parts))
    values = np.empty(len(pts))
    values[order] = unsigned
    crowded = np.isnan(values)  # the crowded blocks (and any the margin could not cover)
    if crowded.any():
        values[crowded] = np.abs(mesh.distance(pts[crowded]))
    if counts is not None:
        counts["points"] = counts.get("points", 0) + len(pts)
        counts["crowded"] = counts.get("crowded", 0) + int(crowded.sum())
    if mesh.watertight:
        # a block the surface cannot reach has its centre's side; near blocks ask the mesh point by point
        side = np.repeat(np.where(centre_distance < 0, -1.0, 1.0), np.diff(block_start))
        near = np.repeat(np.abs(centre_distance) <= radii + margin, np.diff(block_start))
        if near.any():
            side[near] = np.where(mesh.distance(sorted_pts[near]) < 0, -1.0, 1.0)
        values[order] *= side
    return values


def _flat_keys(cells: NDArray[np.int64]) -> NDArray[np.int64]:
    """One integer per (n, 3) row, equal for equal rows (C order over the rows' bounding box)."""
    low = cells.min(axis=0)
    span = cells.max(axis=0) - low + 1
    shifted = cells - low
    return (shifted[:, 0] * span[1] + shifted[:, 1]) * span[2] + shifted[:, 2]


@numba.njit(cache=True, nogil=True, inline="always")
def _squared_distance(px, py, pz, tri, t):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Squared distance from a point to triangle ``t`` (Ericson, Real-Time Collision Detection §5.1.5)."""
    ax, ay, az = tri[t, 0, 0], tri[t, 0, 1], tri[t, 0, 2]
    abx, aby, abz = tri[t, 1, 0] - ax, tri[t, 1, 1] - ay, tri[t, 1, 2] - az
    acx, acy, acz = tri[t, 2, 0] - ax, tri[t, 2, 1] - ay, tri[t, 2, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return apx * apx + apy * apy + apz * apz  # vertex a
    bpx, bpy, bpz = px - tri[t, 1, 0], py - tri[t, 1, 1], pz - tri[t, 1, 2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bpx * bpx + bpy * bpy + bpz * bpz  # vertex b
    vc = d1 * d4 - d3 * d2
    s = 0.0
    u = 0.0
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        s = d1 / (d1 - d3)  # edge ab
    else:
        cpx, cpy, cpz = px - tri[t, 2, 0], py - tri[t, 2, 1], pz - tri[t, 2, 2]
        d5 = abx * cpx + aby * cpy + abz * cpz
        d6 = acx * cpx + acy * cpy + acz * cpz
        if d6 >= 0.0 and d5 <= d6:
            return cpx * cpx + cpy * cpy + cpz * cpz  # vertex c
        vb = d5 * d2 - d1 * d6
        if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
            u = d2 / (d2 - d6)  # edge ac
        else:
            va = d3 * d6 - d5 * d4
            if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
                w = (d4 - d3) / ((d4 - d3) + (d5 - d6))  # edge bc: b + w (c − b)
                s = 1.0 - w
                u = w
            else:
                inverse = 1.0 / (va + vb + vc)  # the face
                s = vb * inverse
                u = vc * inverse
    dx = apx - s * abx - u * acx
    dy = apy - s * aby - u * acy
    dz = apz - s * abz - u * acz
    return dx * dx + dy * dy + dz * dz


@numba.njit(cache=True, nogil=True)
def _nearest(  # type: ignore[no-untyped-def]  # pragma: no cover - compiled  # noqa: C901 - a compiled loop is kept flat on purpose
    pts,
    block_start,
    centres,
    reach,
    parent_start,
    block_order,
    tri,
    tri_centres,
    tri_radii,
    part,
    slack,
    crowded_parent,
    crowded_block,
    out,
):
    """Unsigned distance of every point (sorted by block) of the parents in ``part`` into ``out``.

    A parent's candidates are the triangles within ``max(reach_q + |C − c_q|)``
    of its centre ``C`` (they hold every child's); each block keeps those
    within its own reach of its centre. A block left with none, or crowded,
    stays NaN for the mesh's own query.
    """
    superset = np.empty(len(tri), dtype=np.int64)
    kept = np.empty(len(tri), dtype=np.int64)
    near = np.empty(len(tri))
    for n in range(len(part)):
        first, last = parent_start[part[n]], parent_start[part[n] + 1]
        cx, cy, cz = 0.0, 0.0, 0.0
        for e in range(first, last):
            q = block_order[e]
            cx += centres[q, 0]
            cy += centres[q, 1]
            cz += centres[q, 2]
        cx, cy, cz = cx / (last - first), cy / (last - first), cz / (last - first)
        radius = 0.0
        for e in range(first, last):
            q = block_order[e]
            offset = math.sqrt((centres[q, 0] - cx) ** 2 + (centres[q, 1] - cy) ** 2 + (centres[q, 2] - cz) ** 2)
            radius = max(radius, reach[q] + offset)
        m = 0
        for t in range(len(tri)):
            spread = math.sqrt(
                (tri_centres[t, 0] - cx) ** 2 + (tri_centres[t, 1] - cy) ** 2 + (tri_centres[t, 2] - cz) ** 2
            )
            if spread - tri_radii[t] <= radius and math.sqrt(_squared_distance(cx, cy, cz, tri, t)) <= radius:
                superset[m] = t
                m += 1
        if m > crowded_parent:
            continue  # crowded (a fine mesh seen from near its medial axis): the mesh's own query is faster
        for e in range(first, last):
            q = block_order[e]
            bx, by, bz = centres[q, 0], centres[q, 1], centres[q, 2]
            k = 0
            for s in range(m):
                t = superset[s]
                d = math.sqrt(_squared_distance(bx, by, bz, tri, t))
                if d <= reach[q]:
                    kept[k] = t
                    near[k] = d
                    k += 1
            if k == 0:
                continue
            ranked = np.argsort(near[:k])
            budget = crowded_block * (block_start[q + 1] - block_start[q])
            for i in range(block_start[q], block_start[q + 1]):
                px, py, pz = pts[i, 0], pts[i, 1], pts[i, 2]
                r = math.sqrt((px - bx) ** 2 + (py - by) ** 2 + (pz - bz) ** 2)
                best = np.inf
                for s in range(k):
                    if near[ranked[s]] - r > best + slack:
                        break  # every later candidate is farther from p than the best, even by rounding
                    d = math.sqrt(_squared_distance(px, py, pz, tri, kept[ranked[s]]))
                    budget -= 1
                    if d < best:
                        best = d
                out[i] = best
                if budget < 0:  # crowded: candidates at nearly one distance (near a medial point of a fine mesh)
                    for j in range(block_start[q], block_start[q + 1]):
                        out[j] = np.nan
                    break


def compile_kernel() -> NDArray[np.float64]:
    """Compile (or load from numba's cache) the kernel on a tiny lattice."""
    mesh = MeshDistance(
        np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), np.array([[0, 1, 2]]), watertight=False, backend="reference"
    )
    axis = np.linspace(3.0, 4.0, 4)
    return lattice_distance(mesh, np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1))
