"""Planning end to end: every returned path is certified by the independent checker."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from checker import check_path, clearance_at, sampled_min_clearance, world_meshes
from conftest import slot_scene
from numpy.typing import ArrayLike, NDArray
from scenes import translate

from rfvol import search as search_module
from rfvol.errors import (
    GridTooLargeError,
    InvalidParameterError,
    NoPathError,
    PointBlockedError,
    PointOutsideBoundsError,
)
from rfvol.planner import Planner, PlanResult
from rfvol.scene_file import scene_from_dict
from rfvol.smoothing import PathSimplifier

START, GOAL = [1.0, 0.8, 0.5], [9.0, 3.2, 1.5]


def certify(planner: Planner, result: PlanResult, radius: float) -> float:
    """Check the path with the independent checker and return its sampled minimum clearance."""
    meshes = world_meshes(planner)
    check_path(result.path, meshes, planner.grid.bounds, radius)
    check_path(result.voxel_path, meshes, planner.grid.bounds, radius)
    return sampled_min_clearance(result.path, meshes, planner.grid.bounds, planner.grid.pitch / 8)


@pytest.mark.parametrize("mode", ["zone", "skeleton", "shortest"])
@pytest.mark.parametrize("radius", [0.0, 0.2])
def test_every_mode_returns_a_certified_path(slot_planner: Planner, mode: str, radius: float) -> None:
    result = slot_planner.plan(START, GOAL, mode=mode, radius=radius)
    np.testing.assert_array_equal(result.path[0], START)
    np.testing.assert_array_equal(result.path[-1], GOAL)
    lowest = certify(slot_planner, result, radius)
    assert result.min_clearance >= radius
    # rfvol samples at h/4, the checker at h/8: each of rfvol's samples is within h/16 of one of
    # the checker's, and the clearance is 1-Lipschitz
    assert lowest <= result.min_clearance + slot_planner.grid.pitch / 16 + 1e-6
    assert lowest >= result.min_clearance - slot_planner.grid.pitch / 4
    assert result.length == pytest.approx(np.linalg.norm(np.diff(result.path, axis=0), axis=1).sum())
    assert result.length >= np.linalg.norm(np.subtract(GOAL, START))
    assert 0.0 <= result.zone_fraction <= 1.0
    assert set(result.timings) >= {"zone", "costs", "search", "smooth", "total"}


def test_zone_path_crosses_the_slot_on_its_mid_plane(slot_planner: Planner) -> None:
    result = slot_planner.plan([1.0, 2.0, 1.0], [9.0, 2.0, 1.0], mode="zone")
    samples = np.concatenate([np.linspace(a, b, 200) for a, b in zip(result.path[:-1], result.path[1:], strict=True)])
    at_wall = samples[np.abs(samples[:, 0] - 5.0) < 0.2]
    assert len(at_wall) > 0
    h = slot_planner.grid.pitch
    assert np.abs(at_wall[:, 1] - 2.0).max() <= h
    assert np.abs(at_wall[:, 2] - 1.0).max() <= h


def test_zone_keeps_more_clearance_than_shortest(slot_planner: Planner) -> None:
    zone = slot_planner.plan(START, GOAL, mode="zone")
    shortest = slot_planner.plan(START, GOAL, mode="shortest")
    meshes = world_meshes(slot_planner)
    bounds = slot_planner.grid.bounds
    spacing = slot_planner.grid.pitch / 8

    # compare clearance away from the ends (both start and goal are close to walls)
    def middle(path: NDArray[np.float64]) -> NDArray[np.float64]:
        return path[1:-1] if len(path) > 3 else path

    assert sampled_min_clearance(middle(zone.path), meshes, bounds, spacing) > sampled_min_clearance(
        middle(shortest.path), meshes, bounds, spacing
    )
    assert shortest.length <= zone.length + 1e-9


def _two_slots() -> Planner:
    """A wall across x = 5 with a narrow slot (0.55 < y < 0.95) on the straight line and a wide one (y > 2.2)."""
    return Planner(
        scene_from_dict(
            {
                "bounds": [[0, 0, 0], [10, 4, 2]],
                "resolution": 96,
                "obstacles": [
                    {
                        "id": "low",
                        "primitive": {"type": "box", "extents": [0.4, 0.55, 2.2]},
                        "transform": translate(5, 0.275, 1),
                    },
                    {
                        "id": "mid",
                        "primitive": {"type": "box", "extents": [0.4, 1.25, 2.2]},
                        "transform": translate(5, 1.575, 1),
                    },
                ],
            }
        )
    )


def test_bottleneck_fraction_keeps_that_share_of_the_widest_clearance() -> None:
    planner = _two_slots()
    start, goal = [1.0, 0.75, 1.0], [9.0, 0.75, 1.0]  # clearance 0.75 (the floor y = 0)
    h = planner.grid.pitch
    # no floor and almost no clearance term: the short way, through the narrow slot
    narrow = planner.plan(start, goal, clearance_weight=0.01, bottleneck_fraction=0.0)
    assert certify(planner, narrow, 0.0) < 0.25
    for fraction in (0.5, 0.8, 1.0):
        wide = planner.plan(start, goal, clearance_weight=0.01, bottleneck_fraction=fraction)
        (leg,) = wide.legs
        assert leg.bottleneck == pytest.approx(0.75, abs=h)  # the ends are the narrowest part of the wide way
        lowest = certify(planner, wide, 0.0)
        assert lowest >= min(fraction * leg.bottleneck - h / 8, 0.75) - 1e-6, (
            fraction
        )  # shortcuts may give up h/8; the ends have 0.75
        assert wide.length > narrow.length + 1.0  # the detour through the wide slot
        assert wide.settings["bottleneck_fraction"] == fraction


def _slot_then_pillar() -> Planner:
    """A wall across x = 3 with a slot 0.6 wide round y = 4 (the bottleneck), then a room whose far side a pillar blocks above y = 3.5."""
    return Planner(
        scene_from_dict(
            {
                "bounds": [[0, 0, 0], [12, 8, 2]],
                "resolution": 96,
                "obstacles": [
                    {
                        "id": "below",
                        "primitive": {"type": "box", "extents": [0.4, 3.7, 2.2]},
                        "transform": translate(3, 1.85, 1),
                    },
                    {
                        "id": "above",
                        "primitive": {"type": "box", "extents": [0.4, 3.7, 2.2]},
                        "transform": translate(3, 6.15, 1),
                    },
                    {
                        "id": "pillar",
                        "primitive": {"type": "box", "extents": [1.0, 4.5, 2.2]},
                        "transform": translate(6.5, 5.75, 1),
                    },
                ],
            }
        )
    )


def test_clearance_cap_keeps_each_segment_at_the_capped_voxel_clearance() -> None:
    planner = _slot_then_pillar()
    start, goal = [1.0, 4.0, 1.0], [10.0, 6.5, 1.0]
    meshes, bounds, h = world_meshes(planner), planner.grid.bounds, planner.grid.pitch
    results = {}
    for cap in (1.25, 1e6):
        result = planner.plan(start, goal, clearance_cap=cap)
        (leg,) = result.legs
        assert leg.bottleneck == pytest.approx(0.3 - h / 2, abs=1e-5)  # the slot's voxel centres
        certify(planner, result, 0.0)
        # a segment between voxel-path points i < j keeps min(kept[i..j], cap·bottleneck) − h/8 (the shortcuts);
        # one from a vertex pulled off the voxel path keeps cap·bottleneck − h/8 (the pulling, where the path runs wider)
        kept = clearance_at(result.voxel_path, meshes, bounds)
        index = [next(iter(np.flatnonzero((result.voxel_path == v).all(axis=1))), None) for v in result.path]
        for (a, b), (i, j) in zip(itertools.pairwise(result.path), itertools.pairwise(index), strict=True):
            level = cap * leg.bottleneck
            if i is not None and j is not None and i < j:
                level = min(kept[i : j + 1].min(), level)
            check_path([a, b], meshes, bounds, level - h / 8 - 1e-5)
        results[cap] = (result, index)
        assert result.settings["clearance_cap"] == cap
    (capped, capped_index), (kept_all, kept_all_index) = results[1.25], results[1e6]
    assert None not in kept_all_index  # nothing runs wider than a cap of 10⁶: the shortcuts' path as it is
    assert None in capped_index  # pulled taut in the room

    # past the slot the uncapped path keeps the room's clearance round the pillar; the capped one cuts closer
    def room_clearance(path: NDArray[np.float64]) -> float:
        samples = np.concatenate([np.linspace(a, b, 400) for a, b in itertools.pairwise(path)])
        return clearance_at(samples[samples[:, 0] > 4.0], meshes, bounds).min()

    assert room_clearance(capped.path) < room_clearance(kept_all.path) - 0.2
    assert room_clearance(capped.path) >= 1.25 * capped.legs[0].bottleneck - h / 8 - 1e-5
    assert capped.length < kept_all.length - 0.3
    assert capped.min_clearance == pytest.approx(kept_all.min_clearance, abs=h / 8)  # the slot decides both


def test_the_shortcuts_alone_honour_the_cap(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the pulling, the capped shortcuts still jump further round the pillar than the uncapped ones."""
    planner = _slot_then_pillar()
    monkeypatch.setattr(PathSimplifier, "pull_wide", lambda self, points, level, keeps: points)
    start, goal = [1.0, 4.0, 1.0], [10.0, 6.5, 1.0]
    capped, kept_all = planner.plan(start, goal), planner.plan(start, goal, clearance_cap=1e6)
    assert capped.length < kept_all.length - 0.1
    meshes, bounds, h = world_meshes(planner), planner.grid.bounds, planner.grid.pitch
    kept = clearance_at(capped.voxel_path, meshes, bounds)
    index = [int(np.flatnonzero((capped.voxel_path == v).all(axis=1))[0]) for v in capped.path]  # no vertex is pulled
    for i, j in itertools.pairwise(index):
        check_path(
            capped.voxel_path[[i, j]],
            meshes,
            bounds,
            min(kept[i : j + 1].min(), 1.25 * capped.legs[0].bottleneck) - h / 8 - 1e-5,
        )


def _weighted_clearance(points: np.ndarray, planner: Planner, weights: dict[str, float]) -> np.ndarray:
    """``F₁ = min(λ_B d_B, λ_k d_k)`` at points, from the checker's trimesh distances to each mesh."""
    lam = [weights.get(o.id, o.weight) for o in planner.scene.obstacles]
    return clearance_at(points, world_meshes(planner), planner.grid.bounds, lam, planner.scene.boundary_weight)


def test_clearance_cap_holds_leg_by_leg_with_weights() -> None:
    """Two legs with bottlenecks 4× apart, the pillar weighted: each segment keeps its own leg's capped F₁."""
    planner = _slot_then_pillar()
    weights = {"pillar": 2.0}
    # leg 0 through the slot (bottleneck ≈ 0.24); leg 1 round the pillar's foot, where the floor and ceiling allow ≈ 0.94
    result = planner.plan([1.0, 4.0, 1.0], [5.0, 6.5, 1.0], via=[[10.0, 6.5, 1.0]], weights=weights)
    certify(planner, result, 0.0)
    h = planner.grid.pitch
    assert [round(leg.bottleneck, 2) for leg in result.legs] == [0.24, 0.94]
    kept = _weighted_clearance(result.voxel_path, planner, weights)
    index: list[int | None] = []
    for vertex in result.path:  # voxel-path points in order, None for a pulled vertex
        after = index[-1] if index and index[-1] is not None else 0
        hits = np.flatnonzero((result.voxel_path[after:] == vertex).all(axis=1))
        index.append(after + int(hits[0]) if len(hits) else None)
    for leg in result.legs:
        for s in range(leg.first, leg.last):
            i, j = index[s], index[s + 1]
            level = 1.25 * leg.bottleneck
            if i is not None and j is not None and i < j:
                level = min(kept[i : j + 1].min(), level)
            a, b = result.path[s], result.path[s + 1]
            samples = a + np.linspace(0.0, 1.0, max(2, int(np.linalg.norm(b - a) / (h / 16)) + 1))[:, None] * (b - a)
            # samples h/16 apart: F₁ (2-Lipschitz here) dips at most h/16 between them
            assert _weighted_clearance(samples, planner, weights).min() >= level - h / 8 - h / 16 - 1e-5, (s, level)


def test_a_repeated_plan_reads_the_cost_array_it_made() -> None:
    planner = Planner(slot_scene())
    first = planner.plan(START, GOAL, radius=0.1)
    ((_, (made, floor)),) = planner.caches.sums.items()
    again = planner.plan(START, GOAL, radius=0.1)
    ((_, (reread, _)),) = planner.caches.sums.items()
    assert reread is made  # the same array, not a new one
    np.testing.assert_array_equal(again.path, first.path)
    assert floor <= float(made.min())  # the heuristic's bound, compared in float64
    planner.plan(START, GOAL, radius=0.2)  # another ball: its own sum, and only it kept
    ((_, (other, _)),) = planner.caches.sums.items()
    assert other is not made


def test_a_leg_joined_at_its_ends_level_is_labelled_once_and_read_again(monkeypatch: pytest.MonkeyPatch) -> None:
    import rfvol.planner as planner_module

    labelled: list[object] = []
    label = planner_module.joined_above

    def counted(*args: object) -> bool:
        labelled.append(args[2:4])
        return label(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(planner_module, "joined_above", counted)
    scene = scene_from_dict(
        {
            "bounds": [[0, 0, 0], [6, 4, 2]],
            "resolution": 32,
            "obstacles": [
                {
                    "id": "ball",
                    "primitive": {"type": "sphere", "radius": 0.5},
                    "transform": [[1, 0, 0, 3], [0, 1, 0, 2], [0, 0, 1, 1], [0, 0, 0, 1]],
                }
            ],
        }
    )
    planner = Planner(scene)
    start, goal = [0.3, 0.3, 0.3], [5.7, 3.7, 1.7]  # near the corners: the walls are the narrowest there
    first = planner.plan(start, goal)
    assert len(labelled) == 1 and not planner.caches.trees.items()  # joined at the ends' level: no tree
    again = planner.plan(start, goal)
    assert len(labelled) == 1  # the leg's answer was kept
    np.testing.assert_array_equal(again.path, first.path)
    assert again.legs[0].bottleneck == first.legs[0].bottleneck > 0
    check_path(again.path, world_meshes(planner), scene.bounds, 0.0)


def test_suboptimal_search_still_returns_a_certified_path(slot_planner: Planner) -> None:
    """The cost bound itself is tested on the search (tests/rfvol/test_search.py)."""
    loose = slot_planner.plan(START, GOAL, radius=0.1, suboptimality=1.0)
    assert certify(slot_planner, loose, 0.1) >= 0.1
    np.testing.assert_array_equal(loose.path[[0, -1]], [START, GOAL])
    assert loose.settings["suboptimality"] == 1.0


@pytest.mark.parametrize("radius", [0.0, 0.2])
def test_a_grid_searched_coarse_to_fine_plans_a_certified_path_through_the_slot(
    radius: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Searched over bricks first (``coarse_from`` 1 here; 8M voxels by default), then in the corridor around that path."""
    guided = Planner(slot_scene(96), coarse_from=np.int64(1))  # type: ignore[arg-type]  # numpy's integers too
    exact = Planner(slot_scene(96), coarse_from=10**9)
    via = [[5.0, 2.0, 1.0]]
    shapes: list[tuple[int, ...]] = []
    original = search_module._search

    def counted(region: NDArray[np.bool_], *rest: object) -> object:
        shapes.append(region.shape)
        return original(region, *rest)  # type: ignore[arg-type]

    monkeypatch.setattr(search_module, "_search", counted)
    found = guided.plan(START, GOAL, via=via, radius=radius)
    bricks = tuple((n + 1) // 2 for n in guided.grid.shape)
    assert shapes.count(bricks) >= 2 and shapes.count(guided.grid.shape) >= 2  # each leg: bricks, then voxels
    full = exact.plan(START, GOAL, via=via, radius=radius)
    assert certify(guided, found, radius) >= radius
    np.testing.assert_array_equal(found.path[[0, -1]], [START, GOAL])
    assert len(guided.caches.coarse.items()) >= 1 and not exact.caches.coarse.items()  # the bricks were made and kept
    # through the slot, as the search of the whole grid: every voxel of the wall's plane in the slot
    crossing = found.voxel_path[np.argmin(np.abs(found.voxel_path[:, 0] - 5.0))]
    assert 1.5 + radius < crossing[1] < 2.5 - radius
    assert found.length == pytest.approx(full.length, rel=0.02)
    with pytest.raises(InvalidParameterError, match=r"coarse_from must be an integer >= 1, got 0"):
        Planner(slot_scene(), coarse_from=0)


def test_via_sites_are_visited_in_order(slot_planner: Planner) -> None:
    via = [[2.0, 3.5, 1.0], [7.0, 0.5, 1.0]]
    result = slot_planner.plan(START, GOAL, via=via, radius=0.1)
    certify(slot_planner, result, 0.1)
    assert len(result.legs) == 3
    ends = [START, *via, GOAL]
    for k, leg in enumerate(result.legs):
        np.testing.assert_array_equal(result.path[leg.first], ends[k])
        np.testing.assert_array_equal(result.path[leg.last], ends[k + 1])
        assert leg.length == pytest.approx(
            np.linalg.norm(np.diff(result.path[leg.first : leg.last + 1], axis=0), axis=1).sum()
        )
    assert sum(leg.length for leg in result.legs) == pytest.approx(result.length)


@pytest.mark.parametrize(("weight", "expected_y"), [(1.0, 2.0), (3.0, 1.75), (0.3, 2.95 / 1.3)])
@pytest.mark.parametrize("smooth", [False, True])
def test_weight_moves_the_slot_crossing_to_the_weighted_bisector(
    weight: float, expected_y: float, smooth: bool
) -> None:
    """In the slot (1.5 < y < 2.5) the weighted skeleton sits where λ·(y − 1.5) = 2.5 − y.

    λ > 1 attracts the path to the left block, λ < 1 repels it; shortcuts keep it.
    """
    planner = Planner(slot_scene(resolution=64))
    result = planner.plan([1.0, 2.0, 1.0], [9.0, 2.0, 1.0], mode="skeleton", smooth=smooth, weights={"left": weight})
    certify(planner, result, 0.0)
    if not smooth:
        np.testing.assert_array_equal(result.path, result.voxel_path)
    samples = np.concatenate([np.linspace(a, b, 400) for a, b in zip(result.path[:-1], result.path[1:], strict=True)])
    in_slot = samples[np.abs(samples[:, 0] - 5.0) <= 0.2]
    assert len(in_slot) > 0
    assert np.abs(in_slot[:, 1] - expected_y).max() <= planner.grid.pitch


def test_new_alpha_or_weight_recomputes_no_distance(slot_planner: Planner, monkeypatch: pytest.MonkeyPatch) -> None:
    before = dict(slot_planner.fields.fields)
    calls = []
    monkeypatch.setattr(type(slot_planner.fields), "_block_values", lambda *a, **k: calls.append(a))
    slot_planner.plan(START, GOAL, alpha=0.8, weights={"left": 0.5})
    slot_planner.plan(START, GOAL, alpha=0.95)
    assert calls == []
    assert all(slot_planner.fields.fields[k] is v for k, v in before.items())


def test_start_outside_bounds(slot_planner: Planner) -> None:
    with pytest.raises(PointOutsideBoundsError, match=r"start \[-1\.0, 1\.0, 1\.0\] lies outside the bounds"):
        slot_planner.plan([-1.0, 1.0, 1.0], GOAL)


def test_goal_inside_an_obstacle(slot_planner: Planner) -> None:
    with pytest.raises(PointBlockedError, match=r"goal .* obstacle 'left' .* inside the obstacle") as info:
        slot_planner.plan(START, [5.0, 0.5, 1.0])
    assert info.value.clearance < 0
    assert info.value.obstacle == "left"
    assert info.value.parameter == "goal"


def test_start_too_close_for_the_radius(slot_planner: Planner) -> None:
    with pytest.raises(
        PointBlockedError, match=r"start .* clearance 0\.1 to the bounds is less than the robot radius 0\.3"
    ) as info:
        slot_planner.plan([1.0, 0.1, 1.0], GOAL, radius=0.3)
    assert info.value.radius == 0.3


def test_via_site_blocked_names_the_site(slot_planner: Planner) -> None:
    with pytest.raises(PointBlockedError, match=r"via\[1\]"):
        slot_planner.plan(START, GOAL, via=[[2.0, 2.0, 1.0], [5.0, 3.0, 1.0]])


def test_ball_too_large_for_the_slot(slot_planner: Planner) -> None:
    with pytest.raises(
        NoPathError, match=r"no path on leg 0 \(start → goal\) for radius 0\.6.*different free components.*point robot"
    ) as info:
        slot_planner.plan([1.0, 2.0, 1.0], [9.0, 2.0, 1.0], radius=0.6)
    assert info.value.leg == 0
    assert info.value.separated


def test_wall_across_the_domain_separates_start_and_goal() -> None:
    scene = scene_from_dict(
        {
            "bounds": [[0, 0, 0], [4, 2, 2]],
            "resolution": 24,
            "obstacles": [
                {
                    "id": "wall",
                    "primitive": {"type": "box", "extents": [0.4, 2.5, 2.5]},
                    "transform": translate(2, 1, 1),
                }
            ],
        }
    )
    planner = Planner(scene)
    with pytest.raises(NoPathError, match=r"leg 1 \(via\[0\] → goal\).*different free components") as info:
        planner.plan([0.5, 1, 1], [3.5, 1, 1], via=[[0.5, 0.5, 0.5]])
    assert info.value.leg == 1 and info.value.separated


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mode": "fastest"}, r"mode must be one of \['zone', 'skeleton', 'shortest'\], got 'fastest'"),
        ({"radius": -1.0}, r"radius must be a finite number >= 0, got -1\.0"),
        ({"radius": float("nan")}, r"radius must be a finite number >= 0, got nan"),
        ({"alpha": 1.5}, r"alpha must lie in \[0, 1\], got 1\.5"),
        ({"tau": -0.1}, r"tau must be a number >= 0, got -0\.1"),
        ({"outside_penalty": 0.5}, r"outside_penalty must be >= 1, got 0\.5"),
        ({"weights": {"nope": 2.0}}, r"weights name unknown obstacles \['nope'\]"),
        ({"weights": {"left": 0.0}}, r"weights\['left'\] must be a number > 0 \(from 1e-06 to 1e\+06\), got 0\.0"),
        ({"via": "abc"}, r"via must be a list of points"),
        ({"bottleneck_fraction": 1.5}, r"bottleneck_fraction must be <= 1, got 1\.5"),
        ({"bottleneck_fraction": -0.1}, r"bottleneck_fraction must be a finite number >= 0, got -0\.1"),
        ({"suboptimality": float("inf")}, r"suboptimality must be a finite number >= 0, got inf"),
        ({"clearance_cap": 0.5}, r"clearance_cap must be a finite number >= 1, got 0\.5"),
        ({"clearance_cap": -1.0}, r"clearance_cap must be a finite number >= 1, got -1\.0"),
        ({"clearance_cap": float("nan")}, r"clearance_cap must be a finite number >= 1, got nan"),
    ],
)
def test_bad_parameters(slot_planner: Planner, kwargs: dict, message: str) -> None:
    with pytest.raises(InvalidParameterError, match=message):
        slot_planner.plan(START, GOAL, **kwargs)


@pytest.mark.parametrize("point", [[1.0, 2.0], [1.0, float("nan"), 1.0], "here"])
def test_malformed_points(slot_planner: Planner, point: ArrayLike) -> None:
    with pytest.raises(InvalidParameterError, match=r"start must"):
        slot_planner.plan(point, GOAL)


def test_grid_limit_is_checked_before_any_field() -> None:
    scene = slot_scene(resolution=2000)
    with pytest.raises(
        GridTooLargeError,
        match=r"resolution=2000 gives a grid of 2000×800×400 = 640000000 voxels, over the limit of 32000000",
    ):
        Planner(scene)


def test_result_is_frozen_and_serialisable(slot_planner: Planner) -> None:
    import dataclasses
    import json

    result = slot_planner.plan(START, GOAL)
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.length = 0.0  # type: ignore[misc]
    data = json.loads(json.dumps(result.as_dict()))
    assert set(data) >= {"path", "length", "min_clearance", "zone_fraction", "timings", "voxel_path", "legs"}
    assert data["path"][0] == START and data["path"][-1] == GOAL


def test_demo_scene_with_open_surface_and_split_wall(demo_planner: Planner) -> None:
    result = demo_planner.plan([1, 1, 1], [9, 5, 3], via=[[2.5, 5, 2]], radius=0.1)
    lowest = certify(demo_planner, result, 0.1)
    assert lowest >= 0.1
    assert result.zone_fraction > 0.5


def _sheet_planner(low_y: float = 0.5) -> Planner:
    """A 10 × 4 × 4 box cut at x = 5 by an open sheet (two triangles) that stops short of the walls (``low_y`` its low edge)."""
    import trimesh

    from rfvol.scene import Obstacle, Scene

    sheet = trimesh.Trimesh(
        vertices=[[5, low_y, 0.5], [5, 3.5, 0.5], [5, 3.5, 3.5], [5, low_y, 3.5]], faces=[[0, 1, 2], [0, 2, 3]]
    )
    obstacle = Obstacle(id="sheet", vertices=np.asarray(sheet.vertices), faces=np.asarray(sheet.faces))
    return Planner(Scene(bounds=np.array([[0.0, 0, 0], [10, 4, 4]]), resolution=40, obstacles=(obstacle,)))


@pytest.mark.parametrize("y", [2.0, 1.3, 3.05])
def test_a_segment_through_an_open_surface_is_never_certified(y: float) -> None:
    """Crossing a sheet square on: the sample balls on either side touch exactly at the sheet.

    With exact distances their radii sum to the gap, so a cover test that trusts them to the
    last bit passes a point robot straight through; the exact values are lower-bounded by their
    error, which leaves the crossing uncovered until it is too thin and blocked.
    """
    planner = _sheet_planner()
    for p, q in (([4.0, y, 2.0], [6.0, y, 2.0]), ([2.0, y, 2.0], [8.0, y, 2.0]), ([4.1, y, 1.7], [5.9, y, 1.7])):
        assert not planner.certifier.segment_is_free(np.array(p), np.array(q), 0.0)
    # around the sheet's edge is free
    assert planner.certifier.segment_is_free(np.array([4.0, 2.0, 3.9]), np.array([6.0, 2.0, 3.9]), 0.0)


@pytest.mark.parametrize("low_y", [0.5, -1000.0])
def test_shortest_point_path_goes_round_an_open_sheet(low_y: float) -> None:
    """Also when the sheet reaches far beyond the bounds: open3d's float32 error grows with the mesh, not the bounds."""
    planner = _sheet_planner(low_y)
    result = planner.plan([4.0, 2.0, 2.0], [6.0, 2.0, 2.0], mode="shortest")
    assert check_path(result.path, world_meshes(planner), planner.scene.bounds, 0.0) > 0
    assert result.length > 2.0 + 1e-6
    if low_y < 0:
        assert planner.fields.distance_scale > 1000 > planner.grid.scale
        for z in np.linspace(0.6, 3.4, 15):  # square-on crossings all over the sheet
            assert not planner.certifier.segment_is_free(np.array([4.0, 2.0, z]), np.array([6.0, 2.0, z]), 0.0)


def test_a_site_within_the_distance_error_of_the_radius_is_blocked() -> None:
    planner = _sheet_planner()
    error = 1e-6 * planner.fields.distance_scale
    with pytest.raises(
        PointBlockedError, match=r"less the distances' error .* is less than the robot radius 0\.1"
    ) as caught:
        planner.plan([4.9 - error / 4, 2.0, 2.0], [1.0, 2.0, 2.0], radius=0.1)
    assert caught.value.parameter == "start"
    assert planner.plan([4.9 - 4 * error, 2.0, 2.0], [1.0, 2.0, 2.0], radius=0.1).length > 0


def test_segments_are_judged_in_one_batch_and_the_grid_alone_rejects_a_crossing(
    slot_planner: Planner, monkeypatch: pytest.MonkeyPatch
) -> None:
    # through the left wall (blocked), through the slot on its mid-line (free, with 0.1 to spare: only exact
    # distances certify it), through the slot for a ball too big
    p = np.array([[2.0, 0.75, 1.0], [2.0, 2.0, 1.0], [2.0, 2.0, 1.0]])
    q = np.array([[8.0, 0.75, 1.0], [8.0, 2.0, 1.0], [8.0, 2.0, 1.0]])
    radius = np.array([0.0, 0.4, 0.6])
    alone = [slot_planner.certifier.segment_is_free(a, b, float(r)) for a, b, r in zip(p, q, radius, strict=True)]
    queried: list[np.ndarray] = []
    exact = slot_planner.fields.exact_clearance

    def counted(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        queried.append(np.array(points))
        return exact(points)

    monkeypatch.setattr(slot_planner.fields, "exact_clearance", counted)
    assert slot_planner.certifier.segments_are_free(p, q, radius).tolist() == alone == [False, True, False]
    assert queried  # the slot's mid-line for the ball of 0.4 (on the grid alone, 0.41 − 0.4 is too little)
    asked = np.concatenate(queried)
    assert np.any(np.isclose(asked[:, 1], 2.0) & np.isclose(asked[:, 2], 1.0))
    # nothing on the line through the wall was queried: samples inside it fail on the grid's upper bound
    assert not np.any(np.isclose(asked[:, 1], 0.75) & np.isclose(asked[:, 2], 1.0))
