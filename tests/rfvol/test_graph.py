"""The CSR voxel graph against a brute-force edge list; Dijkstra against networkx."""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
import pytest

from rfvol.graph import build_voxel_graph


def _brute_edges(
    region: np.ndarray, cost: np.ndarray, pitch: float
) -> dict[tuple[tuple[int, ...], tuple[int, ...]], float]:
    voxels = [tuple(int(c) for c in v) for v in np.argwhere(region)]
    inside = set(voxels)
    edges: dict[tuple[tuple[int, ...], tuple[int, ...]], float] = {}
    for u in voxels:
        for d in itertools.product((-1, 0, 1), repeat=3):
            v = (u[0] + d[0], u[1] + d[1], u[2] + d[2])
            if d != (0, 0, 0) and v in inside:
                edges[(u, v)] = float(np.linalg.norm(d)) * pitch * 0.5 * (cost[u] + cost[v])
    return edges


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_graph_is_the_brute_force_edge_list(seed: int) -> None:
    rng = np.random.default_rng(seed)
    region = rng.random((5, 6, 4)) < 0.6
    cost = rng.uniform(1, 3, size=region.shape)
    other = rng.uniform(0.5, 2, size=region.shape)
    graph, (extra,) = build_voxel_graph(region, cost, pitch=0.5, extra_costs=[other])
    coo = graph.matrix.tocoo()
    finite = np.isfinite(coo.data)  # blocked slots cost inf
    found = {
        (tuple(graph.ijk[i]), tuple(graph.ijk[j])): w
        for i, j, w in zip(coo.row[finite], coo.col[finite], coo.data[finite], strict=True)
    }
    expected = _brute_edges(region, cost, 0.5)
    assert found.keys() == expected.keys()
    assert all(found[e] == pytest.approx(expected[e], rel=1e-12) for e in expected)
    # the extra data prices the same edges, in the same order
    alone, _ = build_voxel_graph(region, other, pitch=0.5)
    assert np.array_equal(alone.matrix.indices, graph.matrix.indices) and np.array_equal(alone.matrix.data, extra)
    # every voxel is a node (its flat index) with 26 slots; node_of marks the region
    assert graph.matrix.shape == (region.size, region.size) and np.array_equal(
        np.diff(graph.matrix.indptr), np.full(region.size, 26)
    )
    assert np.array_equal(graph.node_of[region], np.flatnonzero(region)) and (graph.node_of[~region] == -1).all()
    assert np.array_equal(graph.ijk[graph.node_of[region]], np.argwhere(region))


def test_shortest_path_matches_networkx() -> None:
    rng = np.random.default_rng(5)
    region = rng.random((6, 6, 5)) < 0.7
    cost = rng.uniform(1, 4, size=region.shape)
    graph, _ = build_voxel_graph(region, cost, pitch=1.0)
    reference = nx.DiGraph()
    coo = graph.matrix.tocoo()
    finite = np.isfinite(coo.data)
    reference.add_weighted_edges_from(
        zip(coo.row[finite].tolist(), coo.col[finite].tolist(), coo.data[finite].tolist(), strict=True)
    )
    source = int(np.flatnonzero(region)[0])
    lengths = nx.single_source_dijkstra_path_length(reference, source)
    for target in np.flatnonzero(region)[1::7].tolist():
        nodes = graph.shortest_path(source, target)
        if target not in lengths:
            assert nodes is None
            continue
        assert nodes is not None and nodes[0] == source and nodes[-1] == target
        total = sum(graph.matrix[int(a), int(b)] for a, b in itertools.pairwise(nodes))
        assert total == pytest.approx(lengths[target], rel=1e-12)
