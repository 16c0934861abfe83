"""Alternatives (paper §2.6, Fig. 6): paths round the obstacles in distinct homotopy classes, on a roadmap that keeps loops.

Three pillars floor to ceiling in a room, h = 0.2, as in ``test_zone_family.py``: the free space
has three independent loops, one round each pillar, so paths between two places differ in class by
how often they wind round each pillar. Every path is certified by the independent checker, and
its class is told apart by its winding numbers round the pillars' axes (projected on the floor),
which no deformation inside the free space can change.
"""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from checker import check_path, world_meshes
from scenes import pillar_windings, pillars_spec, translate

from rfvol.alternatives import branch_graph
from rfvol.errors import InvalidParameterError, NoPathError
from rfvol.planner import MAX_ALTERNATIVES, Planner
from rfvol.scene_file import scene_from_dict
from rfvol.topology import betti, curve_skeleton

START, GOAL = [0.5, 0.5, 1.5], [7.5, 5.5, 1.5]


@pytest.fixture(scope="module")
def pillars() -> Planner:
    ball: dict[str, object] = {
        "id": "ball",
        "primitive": {"type": "sphere", "radius": 0.5},
        "transform": translate(2.0, 4.5, 1.5),
    }
    return Planner(scene_from_dict(pillars_spec(ball)))


def test_the_curve_skeleton_keeps_the_loops_and_drops_the_floating_balls_cavity(pillars: Planner) -> None:
    region = pillars.region(0.1)
    assert betti(region) == (1, 3, 1)  # one loop round each pillar; the ball floats: a cavity
    kept = np.zeros(region.shape, dtype=bool)
    skeleton = curve_skeleton(region, kept, pillars.fields.clearance)
    assert betti(skeleton) == (1, 3, 0) and skeleton.sum() < region.sum() / 50
    graph = branch_graph(
        skeleton,
        grid=pillars.grid,
        clearance=pillars.fields.clearance,
        weighted_at=lambda ijk: np.stack([f.at(ijk) for f in pillars.fields.fields.values()]),
        labels=list(pillars.fields.ids),
    )
    assert graph.loops == 3  # the voxels' little triangles at the junctions are gone
    assert all(branch.clearance >= 0.1 for branch in graph.branches)


def test_alternatives_lie_in_distinct_classes_each_certified_shortest_first(pillars: Planner) -> None:
    for mode in ("zone", "shortest"):
        found = pillars.alternatives(START, GOAL, 5, radius=0.1, mode=mode)
        assert len(found) == 5, mode
        windings = []
        for alternative in found:
            result = alternative.result
            check_path(result.path, world_meshes(pillars), pillars.scene.bounds, 0.1)
            assert np.allclose(result.path[0], START) and np.allclose(result.path[-1], GOAL)
            assert result.min_clearance >= 0.1 and alternative.passes and alternative.route
            windings.append(pillar_windings(result.path))
        assert len(set(windings)) == 5, (mode, windings)  # no two in one class
        lengths = [a.result.length for a in found]
        assert lengths == sorted(lengths)
        single = pillars.plan(START, GOAL, radius=0.1, mode=mode)
        assert lengths[0] <= single.length * 1.05  # the first is about the plan's own


def test_an_alternatives_passes_name_the_obstacles_of_its_branches(pillars: Planner) -> None:
    found = pillars.alternatives(START, GOAL, 3, radius=0.1)
    names = {"a", "b", "c", "ball", "bounds"}
    for alternative in found:
        assert all(len(pair) == 2 and set(pair) <= names for pair in alternative.passes)
        assert all(p != q for p, q in zip(alternative.passes, alternative.passes[1:], strict=False))
    assert len({a.passes for a in found}) == 3


def test_a_scene_without_loops_has_one_alternative() -> None:
    spec = {"bounds": [[0, 0, 0], [4, 3, 2]], "pitch": 0.2, "obstacles": []}
    planner = Planner(scene_from_dict(spec))
    found = planner.alternatives([0.5, 0.5, 1.0], [3.5, 2.5, 1.0], 4, radius=0.1)
    assert len(found) == 1
    check_path(found[0].result.path, world_meshes(planner), planner.scene.bounds, 0.1)


@pytest.mark.parametrize("count", [0, MAX_ALTERNATIVES + 1, 2.5, True, "3"])
def test_a_bad_count_is_named(pillars: Planner, count: object) -> None:
    with pytest.raises(InvalidParameterError, match=rf"alternatives must be an integer from 1 to {MAX_ALTERNATIVES}"):
        pillars.alternatives(START, GOAL, count)  # type: ignore[arg-type]


def test_ends_the_ball_cannot_join_have_no_alternative(pillars: Planner) -> None:
    """A ball of 0.9 does not pass between pillar a and the wall: the roadmap does not join the two sides."""
    start, goal = [1.0, 1.0, 1.5], [3.5, 1.0, 1.5]
    with pytest.raises(NoPathError, match="no path on leg 0"):
        pillars.plan(start, goal, radius=0.9)
    with pytest.raises(
        NoPathError, match=r"no path from start to goal for radius 0\.9: they are not joined in the roadmap"
    ):
        pillars.alternatives(start, goal, 2, radius=0.9)


def test_the_roadmap_keeps_a_loop_round_each_pillar_and_labels_its_junctions(pillars: Planner) -> None:
    """The paper's graph (Fig. 6): a cycle round each pillar, junctions where three or more distances tie."""
    graph = pillars.roadmap().graph
    loops = graph.number_of_edges() - graph.number_of_nodes() + nx.number_connected_components(graph)
    assert loops == betti(pillars.region(0.0))[1] == 3
    junctions = [data for _, data in graph.nodes(data=True) if data["kind"] == "junction"]
    assert junctions and any(len(data["obstacles"]) >= 3 for data in junctions)
    names = {"a", "b", "c", "ball", "bounds"}
    assert all(set(data["obstacles"]) <= names for _, _, data in graph.edges(data=True))


def test_a_ring_gives_two_routes_between_two_of_its_voxels() -> None:
    """Eight voxels round a missing one: one loop, two ways round it between sites midway along it."""
    ring = np.zeros((5, 5, 1), dtype=bool)
    for i, j in [(1, 1), (1, 2), (1, 3), (2, 3), (3, 3), (3, 2), (3, 1), (2, 1)]:
        ring[i, j, 0] = True
    assert betti(ring) == (1, 1, 0)
    spec = {"bounds": [[0, 0, 0], [5, 5, 1]], "pitch": 1.0, "obstacles": []}
    grid = Planner(scene_from_dict(spec)).grid
    flat = [int(np.ravel_multi_index(v, ring.shape)) for v in ((1, 1, 0), (3, 3, 0))]
    graph = branch_graph(
        ring,
        grid=grid,
        clearance=np.ones(ring.shape),
        weighted_at=lambda ijk: np.stack([np.zeros(len(ijk)), np.ones(len(ijk))]),
        labels=["bounds", "pole"],
        sites=flat,
    )
    assert graph.loops == 1 and len(graph.branches) == 2
    routes = graph.routes(flat[0], flat[1], 5)
    assert len(routes) == 2 and {tuple(r) for r in routes} == {(0,), (1,)}
    assert all(branch.length == pytest.approx(4.0) for branch in graph.branches)  # four steps each way
    assert all(branch.between == ("bounds", "pole") for branch in graph.branches)
