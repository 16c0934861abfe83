"""The 26-connected voxel graph as a matrix, Dijkstra, and connected components of a region.

:func:`build_voxel_graph` writes the graph the planner searches into a fixed CSR
layout of the grid: every voxel is a node with 26 slots, priced by box slicing
(no COO, no sort, no gathers; docs/design.md §2). Edge ``(u, v)`` costs
``|x_u − x_v| · (c_u + c_v) / 2`` for per-voxel cost factors ``c`` (1 in the
medial zone, a penalty outside, times a clearance term), and ``inf`` where
either end is outside the region. The planner itself searches the same graph
without storing it (:mod:`rfvol.search`); this matrix and scipy's Dijkstra are
the slow reference that the compiled search is tested against.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage, sparse
from scipy.sparse import csgraph

__all__ = ["OFFSETS", "VoxelGraph", "build_voxel_graph", "same_component"]

OFFSETS = np.array([o for o in itertools.product((-1, 0, 1), repeat=3) if o != (0, 0, 0)], dtype=np.intp)
"""(26, 3) neighbour offsets in voxels."""

_STRUCTURE_26 = np.ones((3, 3, 3), dtype=bool)


@dataclass(frozen=True, eq=False)
class VoxelGraph:
    """Voxel graph of a region: one node per voxel of the grid (its flat index).

    Attributes
    ----------
    matrix : (n, n) scipy.sparse.csr_array
        26 slots per node, in :data:`OFFSETS` order; a slot that leaves the grid
        or touches a voxel outside the region costs ``inf``.
    node_of : grid-shaped int64 ndarray
        Node id of each region voxel, −1 outside the region.
    ijk : (n, 3) intp ndarray
        Voxel index of each node.
    """

    matrix: sparse.csr_array
    node_of: NDArray[np.int64]
    ijk: NDArray[np.intp]

    @property
    def size(self) -> int:
        """Number of nodes."""
        return len(self.ijk)

    def shortest_path(self, source: int, target: int) -> NDArray[np.int64] | None:
        """Node ids from ``source`` to ``target`` on a least-cost path, or None.

        Dijkstra from ``source`` (scipy, Fibonacci heap) over the whole graph;
        a predecessor of −9999 means the target was not reached (docs/design.md §6.8).
        """
        if source == target:
            return np.array([source], dtype=np.int64)
        dist, pred = csgraph.dijkstra(self.matrix, directed=True, indices=source, return_predecessors=True)
        if not np.isfinite(dist[target]):
            return None
        nodes = [target]
        while nodes[-1] != source:
            previous = int(pred[nodes[-1]])
            if previous < 0:
                return None
            nodes.append(previous)
        return np.array(nodes[::-1], dtype=np.int64)


def _slot_boxes(shape: tuple[int, ...], offset: NDArray[np.intp]) -> tuple[tuple[slice, ...], tuple[slice, ...]]:
    """Index boxes of the voxels whose neighbour at ``offset`` is inside the grid, and of those neighbours."""
    here = tuple(slice(max(0, -int(o)), n - max(0, int(o))) for o, n in zip(offset, shape, strict=True))
    there = tuple(slice(s.start + int(o), s.stop + int(o)) for s, o in zip(here, offset, strict=True))
    return here, there


def _node_of(region: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Node id (the flat index) of each region voxel, −1 outside the region."""
    return np.where(region, np.arange(region.size, dtype=np.int64).reshape(region.shape), -1)


def _slots(shape: tuple[int, ...]) -> NDArray[np.int32]:
    """(size · 26,) neighbour voxel of each slot, C order (a slot off the grid points back to its voxel)."""
    # Strategy: one layer per direction, each the grid of flat ids shifted by that
    # offset (box slicing, no gathers), then one transpose to node-major CSR order.
    flat = np.arange(int(np.prod(shape)), dtype=np.int32).reshape(shape)
    layers = np.empty((26, *shape), dtype=np.int32)
    for k, offset in enumerate(OFFSETS):
        here, there = _slot_boxes(shape, offset)
        layer = layers[k]
        layer[...] = flat
        layer[here] = flat[there]
    return np.ascontiguousarray(np.moveaxis(layers, 0, -1)).reshape(-1)


def _price(
    out: NDArray[np.float64],
    region: NDArray[np.bool_],
    cost: NDArray[np.floating],
    *,
    pitch: float,
    box: tuple[slice, ...],
) -> None:
    """Write the edge costs of the voxels in ``box`` into ``out`` (grid shape × 26): inf where an end is blocked."""
    # Strategy: for each direction, the voxels of the box whose neighbour is on the grid
    # form a sub-box; the neighbours are the same sub-box shifted. Price both ends by
    # slicing into one contiguous layer per direction, then copy the layers into the
    # rows of ``out`` (node-major) in one strided assignment.
    lengths = pitch * np.linalg.norm(OFFSETS, axis=1)
    lo = np.array([b.start for b in box])
    hi = np.array([b.stop for b in box])
    layers = np.full((26, *(hi - lo)), np.inf, dtype=np.float64)
    factor = cost.astype(np.float64, copy=False)
    for k, offset in enumerate(OFFSETS):
        here, _ = _slot_boxes(region.shape, offset)
        # the part of the box whose neighbour in direction k is on the grid
        a = np.maximum(lo, [h.start for h in here])
        b = np.minimum(hi, [h.stop for h in here])
        if np.any(a >= b):
            continue
        u = tuple(slice(int(x), int(y)) for x, y in zip(a, b, strict=True))
        v = tuple(slice(int(x) + int(o), int(y) + int(o)) for x, y, o in zip(a, b, offset, strict=True))
        w = tuple(slice(int(x - l0), int(y - l0)) for x, y, l0 in zip(a, b, lo, strict=True))
        # cost of the edge: its length times the mean of its two voxels' factors
        priced = (0.5 * lengths[k]) * (factor[u] + factor[v])
        layer = layers[k]
        layer[w] = np.where(region[u] & region[v], priced, np.inf)
    out[box] = np.moveaxis(layers, 0, -1)


def build_voxel_graph(
    region: NDArray[np.bool_],
    cost: NDArray[np.floating],
    *,
    pitch: float,
    extra_costs: Sequence[NDArray[np.floating]] = (),
) -> tuple[VoxelGraph, list[NDArray[np.float64]]]:
    """26-connected graph of the ``region`` voxels with per-voxel cost factors.

    Every voxel of the grid is a node (its flat index) with 26 slots, one per
    direction; an edge that leaves the grid or touches a voxel outside ``region``
    costs ``inf`` (Dijkstra never takes it), so the CSR layout depends on the
    grid alone.

    Parameters
    ----------
    region : (nx, ny, nz) bool ndarray
        Voxels the search may use.
    cost : (nx, ny, nz) float ndarray
        Cost factor per voxel (> 0 inside the region).
    pitch : float
        Voxel edge length.
    extra_costs : sequence of (nx, ny, nz) float ndarray
        Further per-voxel factors priced on the same edges.

    Returns
    -------
    graph : VoxelGraph
        Edge costs from ``cost``.
    extra : list of (size · 26,) float64 ndarray
        For each of ``extra_costs``, the CSR data of the same edges priced with it.
    """
    shape = region.shape
    size = int(np.prod(shape))
    everything = tuple(slice(0, n) for n in shape)
    data = []
    for factor in (cost, *extra_costs):
        out = np.empty((*shape, 26), dtype=np.float64)
        _price(out, region, factor, pitch=pitch, box=everything)
        data.append(out.reshape(-1))
    indptr = np.arange(0, 26 * size + 1, 26, dtype=np.int32 if 26 * size < 2**31 else np.int64)
    matrix = sparse.csr_array((data[0], _slots(shape), indptr), shape=(size, size))
    node_of = _node_of(region)
    ijk = np.stack(np.unravel_index(np.arange(size), shape), axis=1).astype(np.intp)
    return VoxelGraph(matrix=matrix, node_of=node_of, ijk=ijk), data[1:]


def same_component(region: NDArray[np.bool_], a: tuple[int, int, int], b: tuple[int, int, int]) -> bool:
    """Whether voxels ``a`` and ``b`` are 26-connected within ``region``."""
    if not (region[a] and region[b]):
        return False
    labels, _ = ndimage.label(region, structure=_STRUCTURE_26)
    return bool(labels[a] == labels[b])
