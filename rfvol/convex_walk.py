"""Exact distances to a convex obstacle from outside, each proved by a plane instead of searched for.

A voxel far from a fine convex mesh (a sphere of 1,280 faces across a room) has
hundreds of faces at nearly its distance, and the triangle tree
(:mod:`rfvol.triangle_tree`) opens many of them to prove which is nearest: about
2 µs a voxel. For a convex body ``P`` the proof is one plane. Let ``q`` be the
nearest point to ``p`` on some face ``t`` and ``u = p − q``. If no vertex ``w``
of ``P`` lies in front of the plane through ``q`` normal to ``u`` —
``(w − q)·u ≤ 0`` — then ``P`` lies behind it, so nothing of ``P`` is nearer to
``p`` than ``|u|``, and ``p`` is outside: ``|u|`` is the distance to the surface.
The vertex farthest along ``u`` is found by climbing the mesh's edges from the
last one found, since a linear function's local maximum over a convex
polytope's vertices is its maximum (each step goes to a neighbour farther along
``u``; the triangulated surface holds every edge of the polytope).

In a block, each voxel tries the face and the vertex the voxel before it ended
on; where the plane does not prove it, the faces at the vertex its climb ended on
(where the nearest point has moved to), and where none does (the voxel is inside
``P``, or its nearest face is farther off) the tree answers, from the same face. The first voxel of a block
always asks the tree, so a voxel's value depends on its block and the mesh
alone, never on the other blocks asked with it. A proved value is the computed
distance to a face that holds the nearest point, within ``slack`` of the least
over every face (the plane is accepted ``slack`` in front, the rounding of the
products).

Only for meshes that :attr:`rfvol.distance.MeshDistance.convex` accepts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rfvol.triangle_tree import DEPTH, closest_offset, nearest, triangle_tree

__all__ = ["ConvexWalk", "compile_kernels", "convex_blocks", "convex_walk"]


@dataclass(frozen=True)
class ConvexWalk:
    """The vertices and edges a convex mesh's planes are checked against.

    Attributes
    ----------
    vertices : (v, 3) float64 ndarray
        In the mesh's frame.
    ring_start, ring : (v + 1,) and (e,) int64 ndarray
        Vertex ``w``'s neighbours along the surface's edges: ``ring[ring_start[w] : ring_start[w + 1]]``.
    corner : (f,) int64 ndarray
        A vertex of each of the triangle tree's faces (in its leaf order), where a climb starts.
    fan_start, fan : (v + 1,) and (3f,) int64 ndarray
        The tree's faces (leaf order) at vertex ``w``: ``fan[fan_start[w] : fan_start[w + 1]]``.
    """

    vertices: NDArray[np.float64]
    ring_start: NDArray[np.int64]
    ring: NDArray[np.int64]
    corner: NDArray[np.int64]
    fan_start: NDArray[np.int64]
    fan: NDArray[np.int64]

    def arrays(
        self,
    ) -> tuple[
        NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64],
        NDArray[np.int64],
    ]:  # fmt: skip
        """The arrays in the order :func:`convex_blocks` takes them."""
        return (self.vertices, self.ring_start, self.ring, self.corner, self.fan_start, self.fan)


def convex_walk(vertices: ArrayLike, faces: ArrayLike, order: ArrayLike) -> ConvexWalk:
    """The walk over a convex mesh's ``vertices`` (v, 3) and ``faces`` (f, 3), for a tree whose leaf order is ``order`` (f,).

    Returns
    -------
    ConvexWalk
    """
    verts = np.ascontiguousarray(vertices, dtype=np.float64)
    tris = np.asarray(faces, dtype=np.int64)
    # Strategy: every face gives its three edges both ways; the distinct (from, to) pairs,
    # sorted by their first vertex, are the rings in CSR form.
    pairs = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    pairs = np.unique(np.concatenate([pairs, pairs[:, ::-1]]), axis=0)
    ring_start = np.searchsorted(pairs[:, 0], np.arange(len(verts) + 1)).astype(np.int64)
    leaf = tris[np.asarray(order, dtype=np.int64)]  # the faces in the tree's order
    at = leaf.reshape(-1)
    fan = np.argsort(at, kind="stable") // 3  # each corner's face, grouped by vertex
    fan_start = np.searchsorted(at[np.argsort(at, kind="stable")], np.arange(len(verts) + 1)).astype(np.int64)
    return ConvexWalk(
        verts,
        ring_start,
        np.ascontiguousarray(pairs[:, 1]),
        np.ascontiguousarray(leaf[:, 0]),
        fan_start,
        np.ascontiguousarray(fan, dtype=np.int64),
    )


@numba.njit(cache=True, nogil=True, inline="always")
def _proved(px, py, pz, tri, face, vertices, ring_start, ring, top, slack):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The point's distance to ``face`` where the plane proves it the least (else -1), and the vertex the climb from ``top`` ended on."""
    ux, uy, uz = closest_offset(px, py, pz, tri, face)
    length = math.sqrt(ux * ux + uy * uy + uz * uz)
    if length <= slack:
        return -1.0, top  # on the surface: no plane
    level = (px - ux) * ux + (py - uy) * uy + (pz - uz) * uz  # the nearest point's, along u
    w = top
    best = vertices[w, 0] * ux + vertices[w, 1] * uy + vertices[w, 2] * uz
    climbing = True
    while climbing:
        climbing = False
        for n in range(ring_start[w], ring_start[w + 1]):
            x = ring[n]
            reach = vertices[x, 0] * ux + vertices[x, 1] * uy + vertices[x, 2] * uz
            if reach > best:
                w, best, climbing = x, reach, True
    if best - level <= slack * length:
        return length, w
    return -1.0, w


@numba.njit(cache=True, nogil=True)
def convex_blocks(  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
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
    """Unsigned distance of every voxel of the blocks ``part`` into ``out``, proved by a plane where it can be.

    As :func:`rfvol.lattice._tree_blocks` (the same arguments, then the walk's
    arrays). Each voxel tries the face the voxel before it ended on, then the faces
    at the vertex its climb ended on (where the nearest point has moved to);
    ``proved[0]`` counts the voxels a plane answered.
    """
    stack, gap = np.empty(DEPTH, dtype=np.int64), np.empty(DEPTH)
    opened = np.zeros(1, dtype=np.int64)
    side = 4
    for q in part:
        face = -1
        top = -1
        for v in range(side * side * side):
            i = side * blocks[q, 0] + v // (side * side)
            j = side * blocks[q, 1] + (v // side) % side
            k = side * blocks[q, 2] + v % side
            px = o[0] + i * e[0, 0] + j * e[1, 0] + k * e[2, 0]
            py = o[1] + i * e[0, 1] + j * e[1, 1] + k * e[2, 1]
            pz = o[2] + i * e[0, 2] + j * e[1, 2] + k * e[2, 2]
            if face >= 0:
                length, top = _proved(px, py, pz, tri, face, vertices, ring_start, ring, top, slack)
                n = fan_start[top]
                while length < 0.0 and n < fan_start[top + 1]:
                    if fan[n] != face:
                        length, w = _proved(px, py, pz, tri, fan[n], vertices, ring_start, ring, top, slack)
                        if length >= 0.0:
                            face, top = fan[n], w
                    n += 1
                if length >= 0.0:
                    out[q, v] = length
                    proved[0] += 1
                    continue
            out[q, v], face = nearest(
                px, py, pz, tri, centre, radius, low, high, child, first, count, face, slack, stack, gap, opened
            )
            if top < 0:
                top = corner[face]


def compile_kernels() -> float:
    """Compile (or load from numba's cache) the walk on one block of a tetrahedron."""
    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    tree = triangle_tree(vertices[faces])
    walk = convex_walk(vertices, faces, tree.order)
    out = np.empty((1, 64))
    proved = np.zeros(1, dtype=np.int64)
    blocks = np.zeros((1, 3), dtype=np.int64)
    part = np.zeros(1, dtype=np.int64)
    convex_blocks(np.full(3, 2.0), 0.1 * np.eye(3), blocks, *tree.arrays(), *walk.arrays(), part, 1e-9, out, proved)
    return float(out[0, 0])
