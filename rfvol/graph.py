"""The 26-connected voxel graph, Dijkstra, and bottleneck (widest-path) clearance.

The graph is built straight into CSR from the stencil (a nodes × 26
neighbour table, masked row by row: no COO, no sort; DESIGN §2). Edge
``(u, v)`` costs ``|x_u − x_v| · (c_u + c_v) / 2`` for per-voxel cost
factors ``c`` (1 in the medial zone, a penalty outside, times a clearance term).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage, sparse
from scipy.sparse import csgraph

__all__ = ["OFFSETS", "VoxelGraph", "build_voxel_graph", "bottleneck_clearance", "same_component"]

OFFSETS = np.array([o for o in itertools.product((-1, 0, 1), repeat=3) if o != (0, 0, 0)], dtype=np.intp)
"""(26, 3) neighbour offsets in voxels."""

_STRUCTURE_26 = np.ones((3, 3, 3), dtype=bool)


@dataclass(frozen=True, eq=False)
class VoxelGraph:
    """Voxel graph of a region.

    Attributes
    ----------
    matrix : (n, n) scipy.sparse.csr_array
        Edge costs between region voxels.
    node_of : grid-shaped int64 ndarray
        Node id of each voxel, −1 outside the region.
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
        a predecessor of −9999 means the target was not reached (DESIGN §6.8).
        """
        if source == target:
            return np.array([source], dtype=np.int64)
        dist, pred = csgraph.dijkstra(
            self.matrix, directed=True, indices=source, return_predecessors=True
        )
        if not np.isfinite(dist[target]):
            return None
        nodes = [target]
        while nodes[-1] != source:
            previous = int(pred[nodes[-1]])
            if previous < 0:
                return None
            nodes.append(previous)
        return np.array(nodes[::-1], dtype=np.int64)


def build_voxel_graph(
    region: NDArray[np.bool_],
    cost: NDArray[np.floating],
    *,
    pitch: float,
    extra_costs: Sequence[NDArray[np.floating]] = (),
) -> tuple[VoxelGraph, list[NDArray[np.float64]]]:
    """26-connected graph of the ``region`` voxels with per-voxel cost factors.

    Parameters
    ----------
    region : (nx, ny, nz) bool ndarray
        Voxels the search may use.
    cost : (nx, ny, nz) float ndarray
        Cost factor per voxel (> 0 inside the region).
    pitch : float
        Voxel edge length.
    extra_costs : sequence of (nx, ny, nz) float ndarray
        Further per-voxel factors priced on the same edges (one neighbour pass for all).

    Returns
    -------
    graph : VoxelGraph
        Edge costs from ``cost``.
    extra : list of (e,) float64 ndarray
        For each of ``extra_costs``, the CSR data of the same edges priced with it.
    """
    shape = region.shape
    node_of = np.full(shape, -1, dtype=np.int64)
    ijk = np.argwhere(region)
    n = len(ijk)
    node_of[tuple(ijk.T)] = np.arange(n)
    # Strategy: pad the node-id grid with −1 so every shifted read stays inside,
    # and address it flat: the neighbour of a voxel in direction k is at its flat
    # index plus a constant stride offset. For each of the 26 offsets, the node id
    # read there is the neighbour in that direction (−1: none). Masking the n × 26
    # table in C order keeps each node's neighbours together: already CSR.
    padded = np.pad(node_of.astype(np.int32), 1, constant_values=-1)  # int32: CSR's own index type
    strides = np.array([padded.shape[1] * padded.shape[2], padded.shape[2], 1], dtype=np.int64)
    flat = (ijk + 1) @ strides
    flat_ids = padded.ravel()
    factors = [c[tuple(ijk.T)].astype(np.float64) for c in (cost, *extra_costs)]
    # one contiguous row per direction while reading, then node-major (C order) for CSR
    by_direction = np.empty((26, n), dtype=np.int32)
    for k, delta in enumerate(OFFSETS @ strides):
        np.take(flat_ids, flat + delta, out=by_direction[k])
    neighbours = np.ascontiguousarray(by_direction.T)
    valid = neighbours >= 0
    indices = neighbours[valid]
    counts = valid.sum(axis=1)
    del neighbours
    lengths = pitch * np.linalg.norm(OFFSETS, axis=1)
    data = []
    for factor in factors:
        weights = np.empty((26, n), dtype=np.float64)
        for k in range(26):
            # cost of an edge: its length times the mean of its two voxels' factors
            np.take(factor, np.maximum(by_direction[k], 0), out=weights[k])
            weights[k] += factor
            weights[k] *= 0.5 * lengths[k]
        data.append(np.ascontiguousarray(weights.T)[valid])
        del weights
    del by_direction
    indptr = np.concatenate([[0], np.cumsum(counts)])
    matrix = sparse.csr_array((data[0], indices, indptr), shape=(n, n))
    return VoxelGraph(matrix=matrix, node_of=node_of, ijk=ijk), data[1:]


def same_component(region: NDArray[np.bool_], a: tuple[int, int, int], b: tuple[int, int, int]) -> bool:
    """Whether voxels ``a`` and ``b`` are 26-connected within ``region``."""
    if not (region[a] and region[b]):
        return False
    labels, _ = ndimage.label(region, structure=_STRUCTURE_26)
    return bool(labels[a] == labels[b])


def bottleneck_clearance(
    clearance: NDArray[np.floating],
    region: NDArray[np.bool_],
    a: tuple[int, int, int],
    b: tuple[int, int, int],
    *,
    pitch: float,
    max_voxels: int = 300_000,
) -> float:
    """Estimate the widest clearance a path from ``a`` to ``b`` can keep (its bottleneck).

    The largest ``t`` such that ``a`` and ``b`` are connected in
    ``region & (clearance ≥ t)``, found by bisection over ``t`` with connected-
    component labelling. To keep it cheap the clearance is first min-pooled by
    an integer factor so at most ``max_voxels`` remain: the result is then a
    lower bound, good to about one pooled voxel (``factor · pitch``), which is
    what a cost scale needs.

    Returns
    -------
    float
        The bottleneck clearance; 0 when the ends are not connected at all.
    """
    factor = 1
    while region.size / factor**3 > max_voxels:
        factor += 1
    values = np.where(region, clearance, -np.inf).astype(np.float32)
    if factor > 1:
        pad = [(0, (-s) % factor) for s in values.shape]
        values = np.pad(values, pad, constant_values=-np.inf)
        shape = [s // factor for s in values.shape]
        values = values.reshape(shape[0], factor, shape[1], factor, shape[2], factor).min(axis=(1, 3, 5))
        # a pooled voxel containing an end keeps the end's own clearance
    a_c = tuple(int(v) // factor for v in a)
    b_c = tuple(int(v) // factor for v in b)
    top = float(min(clearance[a], clearance[b]))
    values[a_c] = max(values[a_c], top)
    values[b_c] = max(values[b_c], top)

    def connected(t: float) -> bool:
        return same_component(values >= t, a_c, b_c)  # type: ignore[arg-type]

    if not connected(float(np.min(np.where(np.isfinite(values), values, np.inf)))):
        return 0.0
    low, high = 0.0, top
    if connected(high):
        return high
    step = max(pitch * factor / 4, 1e-12)
    while high - low > step:
        mid = 0.5 * (low + high)
        if connected(mid):
            low = mid
        else:
            high = mid
    return low
