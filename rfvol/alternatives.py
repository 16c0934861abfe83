"""Alternatives (paper §2.6): routes round the obstacles in distinct homotopy classes, on a roadmap that keeps loops.

The roadmap here is the ball's region thinned to a curve skeleton that keeps its
components and loops (:func:`rfvol.topology.curve_skeleton`, lowest clearance first,
so the curves run where the clearance is widest), with the two ends of the query kept.
Its voxels, joined as 26-neighbours, make a graph; the voxels of three or more
neighbours bunch at junctions (two or three voxels that all touch), and each bunch
becomes one junction, which removes the little triangles of the voxel graph. The
chains between junctions and ends are the branches: each with its length, its least
clearance and the obstacles whose weighted distances tie along it, the pair it runs
between (§2.5; 'bounds' is the domain's boundary).

The reduction aims at a graph with the free space's independent loops and no more
(:attr:`BranchGraph.loops` against :func:`rfvol.topology.betti`). Where it gets there
(three pillars, the demo, OMPL.app's scenes at 64 voxels), two routes that differ as
simple paths of it go round some obstacle differently; where a bounding cycle of the voxel
graph survives (Home and bugtrap at 128 voxels: docs/benchmarks.md), two routes may share a
class, and the planner drops the paths it can tell share one. The k shortest simple
routes (Yen's algorithm, :func:`networkx.shortest_simple_paths`) are the candidates; the
planner plans each inside a corridor round its route.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import islice

import networkx as nx
import numpy as np
from numpy.typing import NDArray

from rfvol.graph import OFFSETS
from rfvol.grid import Grid
from rfvol.results import PlanResult
from rfvol.roadmap import Roadmap
from rfvol.topology import betti

__all__ = ["SHORT_CYCLE", "Alternative", "Branch", "BranchGraph", "branch_graph"]

SHORT_CYCLE = 8
"""The longest cycle of the voxel graph (edges) a junction may swallow to match the skeleton's loops."""


@dataclass(frozen=True, eq=False)
class Branch:
    """A chain of skeleton voxels between two junctions or ends.

    Attributes
    ----------
    voxels : (m, 3) intp ndarray
        From one end to the other.
    length : float
    clearance : float
        The least exact clearance of its voxels.
    between : tuple of 2 str
        The two obstacles (or 'bounds') nearest by weighted distance on most of its voxels: what it runs between.
    """

    voxels: NDArray[np.intp]
    length: float
    clearance: float
    between: tuple[str, str]


@dataclass(frozen=True, eq=False)
class BranchGraph:
    """The skeleton's branches as a graph: junctions and ends, and two nodes in series per branch between them.

    A branch ``k`` is the nodes ``("branch", k, 0)`` and ``("branch", k, 1)``, so two
    branches between the same junctions stay two routes and a branch from a junction
    back to itself stays a loop.

    Attributes
    ----------
    graph : networkx.Graph
        Edges carry ``weight``: a third of their branch's length.
    branches : list of Branch
    loops : int
        Independent loops of the branch graph (edges − nodes + components).
    node_of : dict of int to (str, int)
        The graph node of each skeleton voxel that is a junction or an end (flat index).
    grid, clearance, weighted_at, labels
        What :func:`branch_graph` was given: the roadmap's positions and labels come from them.
    """

    graph: nx.Graph
    branches: list[Branch]
    loops: int
    node_of: dict[int, tuple[str, int]]
    grid: Grid
    clearance: NDArray[np.floating]
    weighted_at: Callable[[NDArray[np.intp]], NDArray[np.floating]]
    labels: Sequence[str]

    def roadmap(self) -> Roadmap:
        """The branches as the paper's graph (Fig. 6): junctions and ends for nodes, branches for edges, loops kept.

        A node's id is the flat index of its voxel (a junction's: its voxel of widest
        clearance); junctions carry ``obstacles``, those whose weighted distances are
        within a voxel of the least there (§2.5: where three or more meet, a junction
        of three sheets). Edges are as :class:`~rfvol.roadmap.Roadmap` says, in a
        multigraph: two branches may join the same two junctions.
        """
        grid, labels = self.grid, self.labels
        values = np.asarray(self.clearance, dtype=np.float64)
        members: dict[tuple[str, int], list[int]] = {}
        for flat, node in self.node_of.items():
            members.setdefault(node, []).append(flat)
        ids: dict[tuple[str, int], int] = {}
        graph = nx.MultiGraph()
        for node, flats in members.items():
            ijk = np.stack(np.unravel_index(np.array(flats), values.shape), axis=1)
            best = int(np.argmax(values[tuple(ijk.T)]))
            ids[node] = int(flats[best])
            weighted = np.asarray(self.weighted_at(ijk[best : best + 1]), dtype=np.float64)[:, 0]
            meet = np.flatnonzero(weighted <= weighted.min() + grid.pitch)
            graph.add_node(
                ids[node],
                position=grid.centres(ijk[best : best + 1])[0].tolist(),
                clearance=float(values[tuple(ijk[best])]),
                obstacles=sorted(labels[int(k)] for k in meet),
            )
        for branch in self.branches:
            tips = (branch.voxels[0], branch.voxels[-1])
            ends = [self.node_of[int(np.ravel_multi_index(tuple(v), values.shape))] for v in tips]
            # from the junctions' own voxels: the branch leaves a junction from any voxel of it
            reach = sum(
                float(np.linalg.norm(grid.centres(tip[None])[0] - np.asarray(graph.nodes[ids[end]]["position"])))
                for tip, end in zip(tips, ends, strict=True)
            )
            graph.add_edge(
                ids[ends[0]],
                ids[ends[1]],
                length=branch.length + reach,
                clearance=branch.clearance,
                voxels=len(branch.voxels),
                obstacles=sorted(set(branch.between)),
            )
        for node in graph.nodes:
            graph.nodes[node]["kind"] = "end" if graph.degree(node) == 1 else "junction"
        return Roadmap(graph=graph)

    def voxels(self, route: Sequence[int]) -> NDArray[np.intp]:
        """(m, 3) the voxels of the branches ``route``."""
        if not route:
            return np.empty((0, 3), dtype=np.intp)
        return np.concatenate([self.branches[k].voxels for k in route])

    def passes(self, route: Sequence[int]) -> tuple[tuple[str, str], ...]:
        """The pairs the branches of ``route`` run between, consecutive repeats merged."""
        pairs = [self.branches[k].between for k in route]
        return tuple(p for k, p in enumerate(pairs) if k == 0 or p != pairs[k - 1])

    def off_loops(self) -> set[int]:
        """The branches on no cycle of the graph (its bridges): adding them to a route closes no loop."""
        return {int(u[1]) for u, v in nx.bridges(self.graph) if u[0] == "branch" and v[0] == "branch" and u[1] == v[1]}

    def routes(self, source: int, target: int, count: int) -> list[list[int]]:
        """Up to ``count`` shortest simple routes from skeleton voxel ``source`` to ``target`` (flat), each as its branches' indices."""
        a, b = self.node_of.get(source), self.node_of.get(target)
        if a is None or b is None or not nx.has_path(self.graph, a, b):
            return []
        if a == b:
            return [[]]
        found = []
        for path in islice(nx.shortest_simple_paths(self.graph, a, b, weight="weight"), count):
            taken = [int(node[1]) for node in path if node[0] == "branch"]
            found.append([k for n, k in enumerate(taken) if n == 0 or k != taken[n - 1]])
        return found


def branch_graph(
    skeleton: NDArray[np.bool_],
    *,
    grid: Grid,
    clearance: NDArray[np.floating],
    weighted_at: Callable[[NDArray[np.intp]], NDArray[np.floating]],
    labels: Sequence[str],
    sites: Sequence[int] = (),
) -> BranchGraph:
    """The branches of a curve skeleton (see the module's note).

    Parameters
    ----------
    skeleton : (nx, ny, nz) bool ndarray
        A curve skeleton (:func:`rfvol.topology.curve_skeleton`).
    grid : Grid
    clearance : (nx, ny, nz) float ndarray
        Exact clearance.
    weighted_at : callable
        ``weighted_at(ijk)``: the (k, n) ``λ_i d_i`` of the boundary and each obstacle at voxels (n, 3).
    labels : sequence of str
        A name for each of the k rows.
    sites : sequence of int
        Flat indices of skeleton voxels that must be nodes (the ends of a query), even midway along a branch.
    """
    ijk = np.argwhere(skeleton)
    graph = nx.Graph()
    branches: list[Branch] = []
    if len(ijk) == 0:
        return BranchGraph(graph, branches, 0, {}, grid, clearance, weighted_at, labels)
    flat = np.asarray(np.ravel_multi_index(tuple(ijk.T), skeleton.shape), dtype=np.intp)
    voxels = _voxel_graph(ijk, skeleton.shape)
    bunch = _bunches(voxels, betti(skeleton)[1], ijk, skeleton)
    row_of = {int(f): n for n, f in enumerate(flat.tolist())}
    for site in sites:
        n = row_of.get(int(site))
        if n is not None and n not in bunch:
            bunch[n] = ("end", n)
    nearest_two = np.argsort(np.asarray(weighted_at(ijk), dtype=np.float64), axis=0)[:2].T
    values = np.asarray(clearance, dtype=np.float64)[tuple(ijk.T)]
    centres = grid.centres(ijk)

    def add_branch(chain: list[int]) -> None:
        members = np.array(chain)
        counts = np.bincount(nearest_two[members].ravel(), minlength=len(labels))
        pair = [labels[int(i)] for i in np.argsort(counts, kind="stable")[::-1][:2]]
        length = float(np.linalg.norm(np.diff(centres[members], axis=0), axis=1).sum())
        k = len(branches)
        branches.append(Branch(ijk[members], length, float(values[members].min()), (min(pair), max(pair))))
        # two nodes in series, so a branch from a junction back to itself is a loop of the graph too
        first, second = ("branch", k, 0), ("branch", k, 1)
        graph.add_edge(bunch[chain[0]], first, weight=length / 3 + 1e-9)
        graph.add_edge(first, second, weight=length / 3 + 1e-9)
        graph.add_edge(second, bunch[chain[-1]], weight=length / 3 + 1e-9)

    for chain in _chains(voxels, bunch):
        add_branch(chain)
    graph.add_nodes_from(bunch.values())
    loops = _cycle_rank(graph)
    node_of = {int(flat[n]): node for n, node in bunch.items()}
    return BranchGraph(graph, branches, loops, node_of, grid, clearance, weighted_at, labels)


def _cycle_rank(graph: nx.Graph) -> int:
    """The graph's independent cycles: edges − nodes + components."""
    return int(graph.number_of_edges() - graph.number_of_nodes() + nx.number_connected_components(graph))


def _voxel_graph(ijk: NDArray[np.intp], shape: tuple[int, ...]) -> nx.Graph:
    """The 26-neighbour graph of the voxels ``ijk`` (n, 3), nodes numbered as the rows, without the long sides of its triangles.

    Three voxels that touch pairwise hold no hole between them (their closed cubes meet),
    so an edge with a common neighbour nearer to both its ends than they are to each
    other is dropped: the triangle's cycle goes, the voxels stay joined.
    """
    voxels = nx.Graph()
    voxels.add_nodes_from(range(len(ijk)))
    index = np.full(shape, -1, dtype=np.int64)
    index[tuple(ijk.T)] = np.arange(len(ijk))
    for offset in OFFSETS[13:]:  # each pair of 26-neighbours once
        there = ijk + offset
        inside = np.flatnonzero(np.all((there >= 0) & (there < np.array(shape)), axis=1))
        other = index[tuple(there[inside].T)]
        voxels.add_edges_from(zip(inside[other >= 0].tolist(), other[other >= 0].tolist(), strict=True))

    def far(a: int, b: int) -> int:
        return int(((ijk[a] - ijk[b]) ** 2).sum())

    long_sides = [
        (u, v)
        for u, v in voxels.edges()
        if any(far(u, w) < far(u, v) and far(w, v) < far(u, v) for w in set(voxels[u]) & set(voxels[v]))
    ]
    voxels.remove_edges_from(long_sides)
    return voxels


def _short_cycles(voxels: nx.Graph, limit: int, ijk: NDArray[np.intp], skeleton: NDArray[np.bool_]) -> set[int]:
    """The voxels on cycles of at most ``limit`` edges that bound: the skeleton round them, one voxel wider, has no loop.

    A cycle round a hole of the skeleton (an obstacle one voxel thin, say) keeps its
    voxels apart: it is one of the skeleton's loops.
    """
    found: set[int] = set()
    for u, v in list(voxels.edges()):
        voxels.remove_edge(u, v)
        try:
            if v not in nx.single_source_shortest_path_length(voxels, u, cutoff=limit - 1):
                continue
            cycle = nx.shortest_path(voxels, u, v)
        finally:
            voxels.add_edge(u, v)
        corners = ijk[cycle]
        lo = np.maximum(corners.min(axis=0) - 1, 0)
        hi = corners.max(axis=0) + 2
        if betti(skeleton[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]])[1] == 0:
            found.update(cycle)
    return found


def _bunches(
    voxels: nx.Graph, loops: int, ijk: NDArray[np.intp], skeleton: NDArray[np.bool_]
) -> dict[int, tuple[str, int]]:
    """The junction or end each voxel that is one belongs to.

    Touching voxels of three or more neighbours make one junction. Where the graph
    still has more independent cycles than the skeleton has ``loops`` (a 2 × 2 square
    of voxels, say: its cubes enclose nothing), the voxels of its shortest cycles that
    bound join the junctions too, the shortest first (up to :data:`SHORT_CYCLE` edges).
    """
    crowded = {n for n in voxels if voxels.degree(n) >= 3}
    cycles = _cycle_rank(voxels)
    for limit in range(3, SHORT_CYCLE + 1):
        if cycles <= loops:
            break
        crowded |= _short_cycles(voxels, limit, ijk, skeleton)
        merged = nx.quotient_graph(voxels, _groups(voxels, crowded), create_using=nx.Graph)
        cycles = _cycle_rank(merged)
    bunch: dict[int, tuple[str, int]] = {}
    for k, members in enumerate(nx.connected_components(voxels.subgraph(crowded))):
        if _encloses_a_hole(members, ijk, skeleton):  # joined, they would swallow one of the skeleton's loops
            for n in members:
                bunch[n] = ("junction", len(voxels) + n)
            continue
        for n in members:
            bunch[n] = ("junction", k)
    for n in voxels:
        if n not in bunch and voxels.degree(n) != 2:
            bunch[n] = ("end", n)
    for component in nx.connected_components(voxels):  # a ring with no junction on it: one voxel stands for one
        if not any(n in bunch for n in component):
            first = min(component)
            bunch[first] = ("end", first)
    return bunch


def _encloses_a_hole(members: set[int], ijk: NDArray[np.intp], skeleton: NDArray[np.bool_]) -> bool:
    """Whether the skeleton round the voxels ``members``, one voxel wider, has a loop."""
    corners = ijk[sorted(members)]
    lo = np.maximum(corners.min(axis=0) - 1, 0)
    hi = corners.max(axis=0) + 2
    return betti(skeleton[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]])[1] > 0


def _groups(voxels: nx.Graph, crowded: set[int]) -> list[set[int]]:
    """The voxels grouped as a junction joins them: each touching group of ``crowded`` voxels, and every other voxel alone."""
    groups = [set(c) for c in nx.connected_components(voxels.subgraph(crowded))]
    return groups + [{n} for n in voxels if n not in crowded]


def _chains(voxels: nx.Graph, bunch: dict[int, tuple[str, int]]) -> list[list[int]]:
    """Each chain of voxels from a junction or end to the next (through voxels of two neighbours), once."""
    chains = []
    walked: set[tuple[int, int]] = set()
    for start in bunch:
        for first in voxels.neighbors(start):
            if bunch.get(first) == bunch[start] or (start, first) in walked:
                continue
            chain = [start, first]
            while chain[-1] not in bunch:
                chain.append(next(v for v in voxels.neighbors(chain[-1]) if v != chain[-2]))
            walked.add((chain[-1], chain[-2]))
            chains.append(chain)
    return chains


@dataclass(frozen=True, eq=False)
class Alternative:
    """One of a plan's alternatives: a certified path in a homotopy class of its own.

    Attributes
    ----------
    result : PlanResult
        The path, planned inside the corridor round its route (length, clearance, legs, …).
    route : tuple of int
        The branches of the roadmap the route takes, in order.
    passes : tuple of (str, str)
        The pairs of obstacles the route runs between, in order along it (consecutive repeats merged).
    """

    result: PlanResult
    route: tuple[int, ...]
    passes: tuple[tuple[str, str], ...]

    def as_dict(self) -> dict[str, object]:
        """JSON-ready: the result's fields, ``route`` and ``passes``."""
        return {**self.result.as_dict(), "route": list(self.route), "passes": [list(p) for p in self.passes]}
