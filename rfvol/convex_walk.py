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

In a block (:func:`rfvol.lattice.block_distance`), each voxel tries the face and
the vertex the voxel before it ended on; where the plane does not prove it, the faces at the vertex its climb ended on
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

from rfvol.triangle_tree import closest_offset

__all__ = ["ConvexWalk", "climb", "convex_walk", "fan_distance", "plane_distance"]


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
        """The arrays in the order the walk's kernels take them (:mod:`rfvol.lattice`, over blocks and over points)."""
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
    by_vertex = np.argsort(at, kind="stable")  # the corners, grouped by vertex
    fan = by_vertex // 3  # each corner's face
    fan_start = np.searchsorted(at[by_vertex], np.arange(len(verts) + 1)).astype(np.int64)
    return ConvexWalk(
        verts,
        ring_start,
        np.ascontiguousarray(pairs[:, 1]),
        np.ascontiguousarray(leaf[:, 0]),
        fan_start,
        np.ascontiguousarray(fan, dtype=np.int64),
    )


@numba.njit(cache=True, nogil=True, inline="always")
def climb(vertices, ring_start, ring, w, ux, uy, uz):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """From vertex ``w``, over the mesh's edges to a vertex farthest along ``u``, and how far along it is.

    On a convex polytope a vertex no neighbour of which is farther along ``u`` is a
    farthest one (a linear function's local top over its vertices is the top).
    """
    best = vertices[w, 0] * ux + vertices[w, 1] * uy + vertices[w, 2] * uz
    climbing = True
    while climbing:
        climbing = False
        for n in range(ring_start[w], ring_start[w + 1]):
            x = ring[n]
            along = vertices[x, 0] * ux + vertices[x, 1] * uy + vertices[x, 2] * uz
            if along > best:
                w, best, climbing = x, along, True
    return w, best


@numba.njit(cache=True, nogil=True, inline="always")
def plane_distance(px, py, pz, tri, face, vertices, ring_start, ring, top, slack):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The point's distance to ``face`` where the plane proves it the least (else -1), and the vertex the climb from ``top`` ended on.

    ``tri`` is the triangle tree's (``face`` in its leaf order); the rest as :class:`ConvexWalk` has them.
    """
    ux, uy, uz = closest_offset(px, py, pz, tri, face)
    length = math.sqrt(ux * ux + uy * uy + uz * uz)
    if length <= slack:
        return -1.0, top  # on the surface: no plane
    level = (px - ux) * ux + (py - uy) * uy + (pz - uz) * uz  # the nearest point's, along u
    w, best = climb(vertices, ring_start, ring, top, ux, uy, uz)
    if best - level <= slack * length:
        return length, w
    return -1.0, w


@numba.njit(cache=True, nogil=True, inline="always")
def fan_distance(px, py, pz, tri, w, skip, vertices, ring_start, ring, fan_start, fan, slack):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The first of the faces at vertex ``w`` (but ``skip``) whose plane proves the point's distance, tried in fan order.

    Each climb starts at ``w``. Returns (the distance or -1, that face or -1, the vertex its climb ended on or ``w``).
    """
    for n in range(fan_start[w], fan_start[w + 1]):
        if fan[n] != skip:
            length, top = plane_distance(px, py, pz, tri, fan[n], vertices, ring_start, ring, w, slack)
            if length >= 0.0:
                return length, fan[n], top
    return -1.0, -1, w
