"""A bounding-box tree over a mesh's triangles, and the exact nearest-triangle distance through it.

A voxel far from a fine mesh (a small sphere across a room) has hundreds of
triangles at nearly its distance; culling them per block of voxels leaves each
voxel to test them all (docs/design.md §1.12). The tree answers one point at a
time instead: the triangles sit in leaves of at most :data:`LEAF` under nested
axis-aligned boxes, a box farther than the best distance so far is skipped whole,
and the nearer child is visited first. Started from the triangle nearest the
previous voxel, the best is tight at once and few boxes are opened; inside a leaf, a
triangle whose bounding sphere is farther than the best is not measured.

The answer is the minimum of the computed distances over every triangle that is
not skipped, and a triangle is skipped only when its box (or sphere) is farther than the best
by more than ``slack`` (the rounding of either); so every skipped triangle's
computed distance exceeds the answer, the answer is the minimum over *all*
triangles, and it does not depend on where the search started or which points
were asked with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rfvol.errors import InvalidParameterError

__all__ = [
    "DEPTH",
    "LEAF",
    "TriangleTree",
    "behind_every_face",
    "closest_offset",
    "compile_kernels",
    "nearest",
    "squared_distance",
    "triangle_tree",
]

LEAF = 4
"""Triangles in a leaf, at most."""
DEPTH = 128
"""Entries of a query's stack. Median splits make the tree at most ``log2(f) + 1`` deep, and each
level pops one node and pushes at most two, so the stack never holds more than 65 for any ``f``."""


@dataclass(frozen=True)
class TriangleTree:
    """Nested boxes over a mesh's triangles (node 0 is the root).

    Attributes
    ----------
    triangles : (f, 3, 3) float64 ndarray
        The corners of every face, in leaf order.
    centre, radius : (f, 3) and (f,) float64 ndarray
        Each face's bounding sphere: its centroid and its farthest corner's distance.
    low, high : (m, 3) float64 ndarray
        Each node's box: the corners of its triangles' corners.
    child : (m, 2) int64 ndarray
        A node's two children, ``-1`` for a leaf.
    first, count : (m,) int64 ndarray
        A leaf's triangles: ``triangles[first : first + count]``.
    order : (f,) int64 ndarray
        Each triangle's index among the ``triangles`` the tree was built from.
    """

    triangles: NDArray[np.float64]
    centre: NDArray[np.float64]
    radius: NDArray[np.float64]
    low: NDArray[np.float64]
    high: NDArray[np.float64]
    child: NDArray[np.int64]
    first: NDArray[np.int64]
    count: NDArray[np.int64]
    order: NDArray[np.int64]

    def arrays(
        self,
    ) -> tuple[
        NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
        NDArray[np.int64], NDArray[np.int64], NDArray[np.int64],
    ]:  # fmt: skip
        """The tree's arrays in the order :func:`nearest` takes them after the point."""
        return (self.triangles, self.centre, self.radius, self.low, self.high, self.child, self.first, self.count)


def triangle_tree(triangles: ArrayLike) -> TriangleTree:
    """The tree of ``triangles`` (f, 3, 3), split at the median centroid along each node's longest side.

    Returns
    -------
    TriangleTree
    """
    tri = np.ascontiguousarray(triangles, dtype=np.float64)
    if tri.ndim != 3 or tri.shape[1:] != (3, 3) or len(tri) == 0:
        raise InvalidParameterError(
            f"triangles must be (f, 3, 3) with f >= 1, got {tri.shape}", parameter="triangles", value=tri.shape
        )
    order, low, high, child, first, count, nodes = _build(tri, LEAF)
    ranked = np.ascontiguousarray(tri[order])
    centre = ranked.mean(axis=1)
    # a hair over the farthest corner, so that rounding cannot put a corner outside
    radius = np.linalg.norm(ranked - centre[:, None, :], axis=2).max(axis=1) * (1 + 1e-12)
    return TriangleTree(
        ranked, centre, radius, low[:nodes], high[:nodes], child[:nodes], first[:nodes], count[:nodes], order
    )


@numba.njit(cache=True, nogil=True)
def _build(tri, leaf):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Leaf order of the triangles and the nodes, built breadth-first from an explicit queue."""
    f = len(tri)
    centroid = np.empty((f, 3))
    for t in range(f):
        for a in range(3):
            centroid[t, a] = (tri[t, 0, a] + tri[t, 1, a] + tri[t, 2, a]) / 3.0
    order = np.arange(f)
    cap = 2 * f + 1
    low = np.empty((cap, 3))
    high = np.empty((cap, 3))
    child = np.full((cap, 2), -1, dtype=np.int64)
    first = np.zeros(cap, dtype=np.int64)
    count = np.zeros(cap, dtype=np.int64)
    first[0], count[0] = 0, f
    nodes = 1
    n = 0
    while n < nodes:
        s, c = first[n], count[n]
        for a in range(3):
            low[n, a] = np.inf
            high[n, a] = -np.inf
        for q in range(s, s + c):
            for corner in range(3):
                for a in range(3):
                    v = tri[order[q], corner, a]
                    low[n, a] = min(low[n, a], v)
                    high[n, a] = max(high[n, a], v)
        if c > leaf:
            # split at the median centroid along the centroids' longest side
            lo = np.full(3, np.inf)
            hi = np.full(3, -np.inf)
            for q in range(s, s + c):
                for a in range(3):
                    lo[a] = min(lo[a], centroid[order[q], a])
                    hi[a] = max(hi[a], centroid[order[q], a])
            axis = int(np.argmax(hi - lo))
            keys = np.empty(c)
            for q in range(c):
                keys[q] = centroid[order[s + q], axis]
            ranked = order[s : s + c][np.argsort(keys, kind="mergesort")]
            order[s : s + c] = ranked
            half = c // 2
            child[n, 0], child[n, 1] = nodes, nodes + 1
            first[nodes], count[nodes] = s, half
            first[nodes + 1], count[nodes + 1] = s + half, c - half
            nodes += 2
        n += 1
    return order, low, high, child, first, count, nodes


@numba.njit(cache=True, nogil=True, inline="always")
def squared_distance(px, py, pz, tri, t):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Squared distance from a point to triangle ``t`` (Ericson, Real-Time Collision Detection §5.1.5)."""
    dx, dy, dz = closest_offset(px, py, pz, tri, t)
    return dx * dx + dy * dy + dz * dz


@numba.njit(cache=True, nogil=True, inline="always")
def closest_offset(px, py, pz, tri, t):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The point less its nearest point on triangle ``t``: (dx, dy, dz), whose squared length is :func:`squared_distance`."""
    ax, ay, az = tri[t, 0, 0], tri[t, 0, 1], tri[t, 0, 2]
    abx, aby, abz = tri[t, 1, 0] - ax, tri[t, 1, 1] - ay, tri[t, 1, 2] - az
    acx, acy, acz = tri[t, 2, 0] - ax, tri[t, 2, 1] - ay, tri[t, 2, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return apx, apy, apz  # vertex a
    bpx, bpy, bpz = px - tri[t, 1, 0], py - tri[t, 1, 1], pz - tri[t, 1, 2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bpx, bpy, bpz  # vertex b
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
            return cpx, cpy, cpz  # vertex c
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
    return apx - s * abx - u * acx, apy - s * aby - u * acy, apz - s * abz - u * acz


@numba.njit(cache=True, nogil=True, inline="always")
def _box_squared(px, py, pz, low, high, n):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Squared distance from a point to node ``n``'s box (0 inside)."""
    dx = max(low[n, 0] - px, 0.0, px - high[n, 0])
    dy = max(low[n, 1] - py, 0.0, py - high[n, 1])
    dz = max(low[n, 2] - pz, 0.0, pz - high[n, 2])
    return dx * dx + dy * dy + dz * dz


@numba.njit(cache=True, nogil=True)
def nearest(px, py, pz, tri, centre, radius, low, high, child, first, count, start, slack, stack, gap, opened):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Exact distance from a point to the nearest triangle, and that triangle (an index into ``tri``).

    ``start`` (a triangle, or −1) seeds the best; ``stack`` (int64) and ``gap``
    (float64, each node's squared box distance) are scratch of :data:`DEPTH`
    entries; ``opened[0]`` counts the triangles measured.
    """
    best_t = start
    best_sq = np.inf
    if start >= 0:
        best_sq = squared_distance(px, py, pz, tri, start)
        opened[0] += 1
    bound = math.sqrt(best_sq) + slack
    top = 0
    stack[0] = 0
    gap[0] = 0.0
    while top >= 0:
        n = stack[top]
        g = gap[top]
        top -= 1
        if g > bound * bound:
            continue  # its box is farther than the best: none of its triangles can win
        left = child[n, 0]
        if left < 0:
            for t in range(first[n], first[n] + count[n]):
                if t == start:
                    continue
                cx, cy, cz = px - centre[t, 0], py - centre[t, 1], pz - centre[t, 2]
                reach = bound + radius[t]
                if cx * cx + cy * cy + cz * cz > reach * reach:
                    continue  # its bounding sphere is farther than the best
                sq = squared_distance(px, py, pz, tri, t)
                opened[0] += 1
                if sq < best_sq:
                    best_sq, best_t = sq, t
                    bound = math.sqrt(best_sq) + slack
            continue
        right = child[n, 1]
        g_left = _box_squared(px, py, pz, low, high, left)
        g_right = _box_squared(px, py, pz, low, high, right)
        limit = bound * bound
        # the nearer child is popped first; a child already too far is not pushed
        if g_left <= g_right:
            if g_right <= limit:
                top += 1
                stack[top], gap[top] = right, g_right
            if g_left <= limit:
                top += 1
                stack[top], gap[top] = left, g_left
        else:
            if g_left <= limit:
                top += 1
                stack[top], gap[top] = left, g_left
            if g_right <= limit:
                top += 1
                stack[top], gap[top] = right, g_right
    return math.sqrt(best_sq), best_t


@numba.njit(cache=True, nogil=True)
def behind_every_face(vertices, normal, offset, tolerance):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Whether every vertex lies on or behind every face's plane: ``normal[f] · v − offset[f] ≤ tolerance`` for all.

    ``vertices`` (v, 3), ``normal`` (f, 3) and ``offset`` (f,) float64; it stops at the first vertex in front.
    """
    for f in range(len(normal)):
        nx, ny, nz, level = normal[f, 0], normal[f, 1], normal[f, 2], offset[f] + tolerance
        for v in range(len(vertices)):
            if nx * vertices[v, 0] + ny * vertices[v, 1] + nz * vertices[v, 2] > level:
                return False
    return True


def compile_kernels() -> float:
    """Compile (or load from numba's cache) the build and the query on one triangle."""
    tree = triangle_tree(np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]]))
    stack, gap = np.empty(DEPTH, dtype=np.int64), np.empty(DEPTH)
    opened = np.zeros(1, dtype=np.int64)
    value, _ = nearest(1.0, 1.0, 1.0, *tree.arrays(), -1, 0.0, stack, gap, opened)
    behind_every_face(tree.triangles[0], np.array([[0.0, 0.0, 1.0]]), np.zeros(1), 0.0)
    return float(value)
