"""The ball at the geometric limit (paper Fig. 9, 12): gaps pass up to their clearance, through a certified shell.

A wall across x = 5 (0.4 thick, floor to ceiling) leaves a slot 0.8 wide, so a ball of radius up to
0.4 fits, and a wider way round (1.2 wide, against the bounds) 2 longer. h = 0.2. Without the
shell the ball may use only voxels with ``d ≥ r + h·√3/2`` and loses the slot from r = 0.23; with it,
nodes that keep ``d ≥ r + h/8`` in the gaps (the voxel centres, or the points of their voxels the
clearance climbs to) join through edges certified one by one, so the slot passes up to r = 0.37,
within h/8 of its limit, wherever its middle lies among the rows of voxel centres. Every path is
certified by the independent checker.
"""

from __future__ import annotations

import itertools
from functools import partial
from typing import Any

import numpy as np
import pytest
from checker import check_path, world_meshes
from scenes import NARROW_SLOT, box_obstacle, narrow_slot_scene

from rfvol import planner as planner_module
from rfvol.climb import CUBE_SHARE
from rfvol.errors import PointBlockedError
from rfvol.graph import OFFSETS
from rfvol.implicit_graph import BlockedEdges
from rfvol.planner import Planner
from rfvol.scene_file import scene_from_dict
from rfvol.search import least_cost_path
from rfvol.shell import ShellEdges, climb_reach, lazy_least_cost_path, shell_margin


def _slot_planner(middle: float) -> Planner:
    return Planner(narrow_slot_scene(middle))


@pytest.fixture(scope="module")
def slot() -> Planner:
    return _slot_planner(2.5)  # on a row of voxel centres


def _through(planner: Planner, radius: float, middle: float = 2.5, **options: Any) -> bool:
    """Whether the certified plan from one side of the wall to the other takes the slot (length 8) or goes round."""
    result = planner.plan([1, middle, 1], [9, middle, 1], radius=radius, **options)
    check_path(result.path, world_meshes(planner), planner.scene.bounds, radius)
    assert result.min_clearance >= radius
    # without the clearance term a leg's bottleneck is its nodes' least value: read at climbed nodes, not their centres
    assert all(leg.bottleneck >= radius for leg in result.legs)
    return result.length < 8.5


@pytest.mark.parametrize("middle", [2.5, 2.55, 2.6], ids=["on-a-row", "quarter-off", "half-off"])
def test_the_ball_passes_a_slot_up_to_its_geometric_limit_wherever_the_rows_of_centres_lie(middle: float) -> None:
    """Up to r = 0.37 of the limit 0.4 (within h/8) the slot is taken, its middle on a row of centres, h/4 or h/2 off."""
    planner = _slot_planner(middle)
    for radius in (0.1, 0.25, 0.35, 0.37):
        assert _through(planner, radius, middle, mode="shortest"), radius
        assert _through(planner, radius, middle, mode="skeleton", clearance_weight=0.0), radius
    assert not _through(planner, 0.38, middle, mode="shortest")  # d = 0.4 < r + h/8: the shell stops an eighth short


def test_without_the_shell_the_ball_keeps_the_voxel_centres_margin(slot: Planner) -> None:
    assert _through(slot, 0.2, mode="shortest", certified_shell=False)
    assert not _through(slot, 0.25, mode="shortest", certified_shell=False)  # d = 0.4 < r + h·√3/2 = 0.42


def test_the_clearance_term_still_trades_a_narrow_slot_for_a_wide_way_round(slot: Planner) -> None:
    """With the default clearance term the ball takes the slot while its margin there is not too thin."""
    assert _through(slot, 0.25, mode="skeleton")  # was lost without the shell
    assert not _through(slot, 0.35, mode="skeleton")  # margin 0.05 against 0.15 round the wall: the wider way


def test_between_rows_of_centres_the_slots_nodes_climb_to_its_middle() -> None:
    """Half a pitch off, the centres keep 0.3; the nodes of the slot's voxels lie on its middle, in their own voxels."""
    middle, radius = 2.6, 0.35
    planner = _slot_planner(middle)
    edges = planner.shell_edges(radius)
    ijk = np.argwhere(edges.region & ~planner.region(radius))
    points, centres = edges.points(ijk), planner.grid.centres(ijk)
    assert np.all(np.abs(points - centres) < planner.grid.pitch / 2)  # each node in its own voxel
    assert np.array_equal(planner.grid.index_of(points), ijk)
    inside = (np.abs(points[:, 0] - 5.0) < 0.2) & (np.abs(points[:, 1] - middle) < NARROW_SLOT / 2)  # in the slot
    assert inside.sum() >= 2 * 10  # both rows beside the middle, floor to ceiling
    assert np.all(planner.certifier.clearance(centres[inside]) < radius + planner.grid.pitch / 8)  # no centre would do
    h = planner.grid.pitch
    np.testing.assert_allclose(points[inside, 1], middle, atol=h * (0.5 - CUBE_SHARE) + 1e-9)
    node = planner.certifier.clearance(points)
    assert np.all(node >= radius + h / 8)
    # a centre that keeps r + h/4 is its own node; below it, the node climbed above its centre
    centre = planner.fields.clearance[tuple(ijk.T)]
    own = centre >= np.float32(radius + h / 4)
    assert own.any() and (~own).any()
    np.testing.assert_array_equal(points[own], centres[own])
    assert np.all(node[~own] > centre[~own])


def test_a_legs_bottleneck_is_its_nodes_clearance() -> None:
    """Half a pitch off, the slot's centres keep 0.3 and its nodes 0.398: the leg through it reports the nodes'.

    Also with weights: the λ of the bounds changes the weighted values, read at the nodes' points too.
    """
    planner = _slot_planner(2.6)
    for options in ({"mode": "shortest"}, {"mode": "skeleton", "clearance_weight": 0.0}):
        result = planner.plan([3, 2.6, 1], [7, 2.6, 1], radius=0.35, **options)
        assert result.length < 4.1  # through the slot
        assert result.legs[0].bottleneck == pytest.approx(0.4 - (0.5 - CUBE_SHARE) * planner.grid.pitch, abs=1e-3)
    edges = planner.shell_edges(0.35)
    weighted = planner.combined_field(alpha=1.0, weights={"low": 1.5})
    lam = planner.fields.weights_of({"low": 1.5}, planner.scene.boundary_weight)
    lifted = edges.lifted(weighted, lam)
    assert edges.lifted(weighted, lam) is lifted  # kept for those weights
    ijk = np.argwhere(lifted != weighted)
    assert len(ijk) > 0
    exact = planner.fields.exact_weighted_clearance(edges.points(ijk), lam)
    np.testing.assert_array_equal(lifted[tuple(ijk.T)], exact.astype(np.float32))


def test_edges_across_a_thin_plate_between_climbed_nodes_are_certified_when_the_shell_is_made() -> None:
    """In a room two voxels high (0.5 at h = 0.25), the voxels either side of a thin plate climb away from it; the edges between them fail."""
    planner, _ = _plate_scene()
    radius = 0.1  # the centres beside the plate keep 0.115 < r + h/4: they climb
    edges = ShellEdges(planner.certifier, radius)
    across = np.array([[7, 1, 0], [8, 1, 0]])  # x = 1.875 → 2.125: through the plate
    nodes = edges.points(across)
    assert np.all(np.abs(nodes[:, 0] - 2.0) > 0.125 + 0.1)  # both climbed away from the plate
    free, blocked = edges.counts
    assert blocked > 0  # known before any search asked
    assert edges.check(across) == 1 and edges.counts == (free, blocked)  # known blocked: nothing certified anew


def _plate_scene() -> tuple[Planner, float]:
    """A room 4 × 4 and 0.5 high, two voxels of h = 0.25, crossed at x = 2 by a plate 0.02 thick open only at y > 3; r = 0.05.

    No voxel keeps r + h·√3/2 = 0.27 under the low ceiling, so the whole room is a gap, in the
    shell. The voxels next to the plate keep d = 0.115 on both sides, so every edge across it has
    two shell ends and fails its check.
    """
    spec = {
        "bounds": [[0, 0, 0], [4, 4, 0.5]],
        "pitch": 0.25,
        "obstacles": [box_obstacle("plate", [1.99, -0.1, -0.1], [2.01, 3.0, 0.6])],
    }
    return Planner(scene_from_dict(spec)), 0.05


def _every_shell_edge(planner: Planner, radius: float, region: np.ndarray) -> BlockedEdges:
    """The slow reference: every edge with a shell end, certified one by one; those that fail."""
    grid = planner.grid
    core = planner.region(radius)
    voxels = np.argwhere(region)
    u_all, v_all = [], []
    for offset in OFFSETS[13:]:  # one direction of each edge
        v = voxels + offset
        inside = np.all((v >= 0) & (v < np.array(grid.shape)), axis=1)
        u, v = voxels[inside], v[inside]
        keep = region[tuple(v.T)] & ~(core[tuple(u.T)] & core[tuple(v.T)])
        u_all.append(u[keep])
        v_all.append(v[keep])
    u, v = np.concatenate(u_all), np.concatenate(v_all)
    nodes = planner.shell_edges(radius).points
    free = planner.certifier.segments_are_free(nodes(u), nodes(v), np.full(len(u), radius))
    return BlockedEdges.of(grid.shape, u[~free], v[~free])


def test_the_lazy_search_finds_the_least_cost_path_of_the_eagerly_certified_graph() -> None:
    planner, radius = _plate_scene()
    region = planner.ball_region(radius, shell=True)
    cost = np.ones(planner.grid.shape, dtype=np.float32)
    pairs = [((1, 1, 0), (14, 1, 1)), ((1, 8, 1), (14, 8, 0)), ((1, 1, 0), (6, 6, 1)), ((14, 14, 1), (1, 1, 0))]
    eager = _every_shell_edge(planner, radius, region)
    assert len(eager) > 0  # the edges across the plate
    edges = ShellEdges(planner.certifier, radius)
    rounds = []
    for source, target in pairs:
        expected = least_cost_path(region, cost, source, target, pitch=planner.grid.pitch, blocked=eager)
        search = partial(least_cost_path, region, cost, source, target, pitch=planner.grid.pitch)
        outcome = lazy_least_cost_path(lambda cut: search(blocked=cut), edges)  # noqa: B023 - called here, in the loop
        assert outcome.complete and outcome.found is not None and expected is not None
        assert outcome.found.cost == pytest.approx(expected.cost, rel=1e-12)
        nodes = edges.points(outcome.found.ijk)
        check_path(nodes, world_meshes(planner), planner.scene.bounds, radius)  # every edge, the checker's own way
        rounds.append(outcome.rounds)
    free, blocked = edges.counts
    assert free > 0 and blocked > 0 and max(rounds) > 1  # the lazy search did meet edges that fail …
    assert max(rounds) <= 3  # … and certified the plate's sheet of them at the first, not one crossing a round


def test_the_shell_lies_in_the_gaps_its_nodes_an_eighth_of_a_voxel_above_the_radius(slot: Planner) -> None:
    """In the slot and at its mouths, not along the open faces of the wall; each node keeps r + h/8 at its point."""
    radius, h = 0.25, slot.grid.pitch
    edges = slot.shell_edges(radius)
    shell = edges.region & ~slot.region(radius)
    ijk = np.argwhere(shell)
    assert slot.fields.clearance[shell].max() < radius + shell_margin(h)
    assert slot.certifier.clearance(edges.points(ijk)).min() >= radius + h / 8
    x = slot.grid.centres(ijk)[:, 0]
    assert shell.sum() > 0 and np.all(np.abs(x - 5.0) <= 0.2 + 3 * h)  # the wall's half-thickness and the mouths
    candidates = (slot.fields.clearance >= radius + h / 8 - climb_reach(h)) & ~slot.region(radius)
    assert shell.sum() < candidates.sum() / 20  # the rest lies along the walls and the bounds
    assert np.array_equal(slot.ball_region(radius, shell=False), slot.region(radius))


def test_a_lazy_search_out_of_rounds_plans_again_without_the_shell(monkeypatch: pytest.MonkeyPatch) -> None:
    """Cut to one round, the lazy search gives up at the plate; planned again without the shell, the low room has no voxel for the ball."""
    planner, radius = _plate_scene()
    start, goal = [0.5, 0.5, 0.25], [3.5, 0.5, 0.25]  # the first voxel path crosses the plate
    original = planner_module.lazy_least_cost_path
    calls = itertools.count()

    def one_round(search, edges):  # type: ignore[no-untyped-def]
        next(calls)
        return original(search, edges, rounds=1)

    monkeypatch.setattr(planner_module, "lazy_least_cost_path", one_round)
    with pytest.raises(PointBlockedError, match=r"reaches no grid voxel with clearance ≥ r \+ h·√3/2 = 0\.2665"):
        planner.plan(start, goal, radius=radius, mode="shortest")
    assert next(calls) == 1
    monkeypatch.undo()
    full = planner.plan(start, goal, radius=radius, mode="shortest")  # all the rounds it needs: round the plate
    assert full.settings["certified_shell"] is True and full.path[:, 1].max() > 3.0
    check_path(full.path, world_meshes(planner), planner.scene.bounds, radius)


def test_a_point_robot_plans_without_the_shell(slot: Planner) -> None:
    """At r = 0: the core alone (d ≥ h·√3/2), the same path as with the option off, and the settings say so."""
    point = slot.plan([1, 2.5, 1], [9, 2.5, 1], radius=0.0, mode="shortest")
    off = slot.plan([1, 2.5, 1], [9, 2.5, 1], radius=0.0, mode="shortest", certified_shell=False)
    assert point.settings["certified_shell"] is False and np.array_equal(point.path, off.path)
    assert slot.caches.shells.peek(0.0) is None


def test_an_edge_found_blocked_fails_again_on_a_path_searched_before_it_was() -> None:
    """Two plans on one radius: a path found with an older snapshot still fails on the edge the other found blocked."""
    planner, radius = _plate_scene()
    edges = ShellEdges(planner.certifier, radius)
    across = np.array([[7, 1, 0], [8, 1, 0]])  # x = 1.875 → 2.125: through the plate
    assert edges.check(across) > 0  # the first plan finds it blocked …
    assert edges.check(across) > 0  # … and a second plan's stale path through it is refused, not taken as known
    assert len(edges.blocked) > 0
