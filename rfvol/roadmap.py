"""The roadmap (paper §2.3): the α = 1 skeleton segmented into branches.

In 3-D the α = 1 skeleton (the thin medial zone) is made of sheets, not
curves, so it is first reduced to a tree of curves that keeps, between any two
of its voxels, the widest route (the maximum-clearance spanning forest of the
26-connected skeleton voxels: a widest path between two vertices always runs
along a maximum spanning tree). Short spurs are pruned: a leaf branch shorter
than twice the clearance where it leaves the tree (or two voxels) is noise of the
voxelisation, the classic medial-axis pruning rule. On the pruned curves:

* voxels of degree ≠ 2 become nodes — junctions (degree ≥ 3) or end points;
* each chain of degree-2 voxels between two nodes becomes an edge with its
  ``length``, its minimum ``clearance`` and the ``obstacles`` whose functions
  meet there (those among the two nearest, by weighted distance, on at least
  half of the branch's voxels; 'bounds' stands for the domain boundary).

Being a forest, it holds one route per pair of places. :meth:`rfvol.planner.Planner.roadmap`
uses its end points only: it keeps them in a curve skeleton of the free space that has the
free space's loops (:mod:`rfvol.alternatives`), so a way round either side of an obstacle is
two branches of the graph it returns.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import networkx as nx
import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.sparse import csgraph

from rfvol.graph import OFFSETS
from rfvol.grid import Grid

__all__ = ["Roadmap", "build_roadmap"]

_SPUR = 2.0
"""A leaf branch shorter than this many times the clearance where it joins is pruned."""


@dataclass(frozen=True, eq=False)
class Roadmap:
    """Skeleton graph of a scene.

    Attributes
    ----------
    graph : networkx.Graph
        Nodes carry ``position`` ([x, y, z]), ``kind`` ('junction' or 'end')
        and ``clearance``; edges carry ``length``, ``clearance`` (minimum along
        the branch), ``voxels`` and ``obstacles`` (sorted ids).
    """

    graph: nx.Graph

    def to_node_link(self) -> dict[str, Any]:
        """Node-link JSON (``nodes`` and ``links``), as ``networkx.node_link_data``."""
        return nx.node_link_data(self.graph, edges="links")


def _widest_forest(ijk: NDArray[np.intp], clearance: NDArray[np.float64], pitch: float) -> nx.Graph:
    """Maximum-clearance spanning forest of the 26-connected voxels ``ijk`` (n, 3)."""
    n = len(ijk)
    lo = ijk.min(axis=0)
    shape = ijk.max(axis=0) - lo + 3
    node_of = np.full(shape, -1, dtype=np.int64)
    node_of[tuple((ijk - lo + 1).T)] = np.arange(n)
    # Strategy: for each of the 13 "forward" offsets, pair every voxel with its
    # neighbour there (each undirected edge once). An edge is as wide as its
    # narrower end; the spanning tree minimises (top − width) plus a tiny share
    # of the length, so ties go to the shorter edge and no weight is zero
    # (scipy drops zero-weight edges).
    rows, cols, costs = [], [], []
    top = float(clearance.max()) + pitch
    for offset in OFFSETS[13:]:
        other = node_of[tuple((ijk - lo + 1 + offset).T)]
        ok = other >= 0
        a, b = np.flatnonzero(ok), other[ok]
        width = np.minimum(clearance[a], clearance[b])
        rows.append(a)
        cols.append(b)
        costs.append(top - width + 1e-3 * pitch * np.linalg.norm(offset))
    matrix = sparse.coo_array(
        (np.concatenate(costs), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsr()
    tree = csgraph.minimum_spanning_tree(matrix).tocoo()
    forest = nx.Graph()
    forest.add_nodes_from(range(n))
    forest.add_edges_from(zip(tree.row.tolist(), tree.col.tolist(), strict=True))
    return forest


def _prune(forest: nx.Graph, centres: NDArray[np.float64], clearance: NDArray[np.float64], pitch: float) -> None:
    """Remove leaf branches shorter than the clearance where they join (in place)."""
    changed = True
    while changed:
        changed = False
        for leaf in [v for v in forest.nodes if forest.degree(v) == 1]:
            if leaf not in forest or forest.degree(leaf) != 1:
                continue
            chain, length, here = [leaf], 0.0, leaf
            previous = None
            while True:
                step = [v for v in forest.neighbors(here) if v != previous]
                if len(step) != 1:
                    break
                nxt = step[0]
                length += float(np.linalg.norm(centres[nxt] - centres[here]))
                previous, here = here, nxt
                if forest.degree(here) != 2:
                    break
                chain.append(here)
            if forest.degree(here) >= 3 and length < max(2 * pitch, _SPUR * float(clearance[here])):
                forest.remove_nodes_from(chain)
                changed = True
    forest.remove_nodes_from([v for v in list(forest.nodes) if forest.degree(v) == 0])


def build_roadmap(
    skeleton: NDArray[np.bool_],
    *,
    grid: Grid,
    weighted_at: Callable[[NDArray[np.intp]], NDArray[np.floating]],
    labels: Sequence[str],
    clearance: NDArray[np.floating],
) -> Roadmap:
    """Segment a skeleton mask into a graph of branches.

    Parameters
    ----------
    skeleton : grid-shaped bool ndarray
        The α = 1 medial zone (free voxels only).
    grid : Grid
    weighted_at : callable
        ``weighted_at(ijk)`` for voxel indices (n, 3): the (k, n) ``λ_i d_i`` of the
        boundary and each obstacle there (the boundary, then the obstacles by id).
    labels : sequence of str
        A name for each of the k rows ('bounds', then obstacle ids).
    clearance : grid-shaped float array
        Exact clearance.

    Returns
    -------
    Roadmap
    """
    ijk = np.argwhere(skeleton)
    roadmap = nx.Graph()
    if len(ijk) == 0:
        return Roadmap(graph=roadmap)
    centres = grid.centres(ijk)
    clear_at = np.asarray(clearance, dtype=np.float64)[tuple(ijk.T)]
    forest = _widest_forest(ijk, clear_at, grid.pitch)
    _prune(forest, centres, clear_at, grid.pitch)
    stack = np.asarray(weighted_at(ijk), dtype=np.float64)
    nearest_two = np.argsort(stack, axis=0)[: min(2, len(labels))].T

    def add_node(v: int) -> None:
        if v not in roadmap:
            roadmap.add_node(
                int(v),
                position=centres[v].tolist(),
                kind="end" if forest.degree(v) == 1 else "junction",
                clearance=float(clear_at[v]),
            )

    nodes = [v for v in forest.nodes if forest.degree(v) != 2]
    seen: set[tuple[int, int]] = set()
    for start in nodes:
        add_node(start)
        for first in forest.neighbors(start):
            if (start, first) in seen:
                continue
            chain = [start, first]
            while forest.degree(chain[-1]) == 2:
                chain.append(next(v for v in forest.neighbors(chain[-1]) if v != chain[-2]))
            seen.add((chain[-1], chain[-2]))
            end = chain[-1]
            add_node(end)
            members = np.array(chain)
            counts = np.bincount(nearest_two[members].ravel(), minlength=len(labels))
            roadmap.add_edge(
                int(start),
                int(end),
                length=float(np.linalg.norm(np.diff(centres[members], axis=0), axis=1).sum()),
                clearance=float(clear_at[members].min()),
                voxels=len(chain),
                obstacles=sorted(labels[int(k)] for k in np.flatnonzero(counts >= 0.5 * len(chain))),
            )
    return Roadmap(graph=roadmap)
