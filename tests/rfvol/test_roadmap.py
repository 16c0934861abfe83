"""The roadmap: a graph of skeleton branches with lengths and obstacle labels."""

from __future__ import annotations

import json

import networkx as nx
import numpy as np

from rfvol.planner import Planner
from rfvol.topology import betti


def test_roadmap_branches_and_labels(demo_planner: Planner) -> None:
    roadmap = demo_planner.roadmap()
    graph = roadmap.graph
    assert graph.number_of_edges() > 0
    loops = graph.number_of_edges() - graph.number_of_nodes() + nx.number_connected_components(graph)
    assert loops == betti(demo_planner.region(0.0))[1]  # the free space's loops, each a cycle of the graph
    labels = {"bounds", *demo_planner.fields.ids}
    clearance = demo_planner.fields.clearance
    for u, v, data in graph.edges(data=True):
        chord = np.linalg.norm(np.subtract(graph.nodes[u]["position"], graph.nodes[v]["position"]))
        assert data["length"] >= chord - 1e-9
        assert set(data["obstacles"]) <= labels
        assert 0 < data["clearance"] <= float(clearance.max())
    for node, data in graph.nodes(data=True):
        assert data["kind"] == ("end" if graph.degree(node) == 1 else "junction")
        assert set(data["obstacles"]) <= labels
        ijk = demo_planner.grid.index_of(data["position"])[0]
        assert clearance[tuple(ijk)] > 0, "roadmap nodes lie in free space"


def test_roadmap_node_link_round_trip(demo_planner: Planner) -> None:
    data = demo_planner.roadmap().to_node_link()
    text = json.dumps(data)
    back = nx.node_link_graph(json.loads(text), edges="links")
    assert back.number_of_nodes() == len(data["nodes"])
    assert back.number_of_edges() == len(data["links"])
    assert {"length", "obstacles", "clearance", "voxels"} <= set(data["links"][0])
