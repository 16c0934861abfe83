"""End to end on the generated scenes of ``meshes/`` with the traits of OMPL.app's: doorways, a bug trap, a twisting passage, a basement.

Every returned path is certified along every segment by the independent checker, and each
scene's trait is checked against the dimensions ``meshes/make_meshes.py`` built it with: the
bottleneck r* is what the geometry allows, a ball wider than r* gets no path, the narrow way
bounds the clearance of a path that takes it, and a plan that keeps more clearance than the
narrow way allows takes the wide way round. Lengths are bounded below by what the geometry
forces and above by a hand-made path that the checker certifies here.
"""

from __future__ import annotations

import itertools
import json
from typing import Any

import numpy as np
import pytest
import trimesh
from checker import check_path, sampled_min_clearance, world_meshes
from conftest import MESHES, import_script
from numpy.typing import NDArray

from rfvol.errors import NoPathError
from rfvol.planner import Planner, PlanResult
from rfvol.scene_file import load_scene

make_meshes = import_script(MESHES / "make_meshes.py")


@pytest.fixture(scope="module")
def planners() -> dict[str, Planner]:
    return {name: Planner(load_scene(MESHES / f"{name}.json")) for name in make_meshes.SCENES}


def certified(planner: Planner, result: PlanResult, radius: float, start: Any, goal: Any) -> float:
    """Check the path and the voxel path with the independent checker; return the path's clearance sampled at h/8."""
    np.testing.assert_array_equal(result.path[0], start)
    np.testing.assert_array_equal(result.path[-1], goal)
    meshes = world_meshes(planner)
    check_path(result.path, meshes, planner.grid.bounds, radius)
    check_path(result.voxel_path, meshes, planner.grid.bounds, radius)
    return sampled_min_clearance(result.path, meshes, planner.grid.bounds, planner.grid.pitch / 8)


def samples(path: NDArray[np.float64], spacing: float) -> NDArray[np.float64]:
    """Points every ``spacing`` or less along ``path``, its vertices included."""
    pieces = [path[:1]]
    for a, b in itertools.pairwise(path):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        pieces.append(a + (np.arange(1, n + 1) / n)[:, None] * (b - a))
    return np.concatenate(pieces)


def polyline_length(points: Any) -> float:
    return float(np.linalg.norm(np.diff(np.asarray(points, dtype=float), axis=0), axis=1).sum())


def reference_length(planner: Planner, points: list[tuple[float, float, float]], radius: float) -> float:
    """The length of a hand-made path, after the checker certifies it for ``radius``: the shortest path is no longer."""
    check_path(points, world_meshes(planner), planner.grid.bounds, radius)
    return polyline_length(points)


# ---------------------------------------------------------------- the files


def test_the_bundled_files_are_what_the_generator_makes() -> None:
    """Each scene's PLY (float32 coordinates) and scene file, and nothing else bundled beside the demo's meshes."""
    for name, make in make_meshes.SCENES.items():
        mesh, spec = make()
        bundled = trimesh.load(MESHES / f"{name}.ply", force="mesh", process=False)
        assert isinstance(bundled, trimesh.Trimesh)
        np.testing.assert_allclose(bundled.vertices, mesh.vertices, rtol=0, atol=1e-6, err_msg=name)
        np.testing.assert_array_equal(bundled.faces, mesh.faces, err_msg=name)
        assert json.loads((MESHES / f"{name}.json").read_text()) == spec
        assert len(mesh.faces) <= 500  # small enough to keep the tests quick
    meshes = {p.name for p in MESHES.iterdir() if p.suffix in (".stl", ".obj", ".ply", ".off", ".glb", ".gltf", ".dae")}
    assert meshes == {"wall.stl", "torus.obj", "canopy.ply"} | {f"{name}.ply" for name in make_meshes.SCENES}
    readme = (MESHES / "README.md").read_text()
    assert all(f"`{name}`" in readme for name in meshes | {f"{name}.json" for name in make_meshes.SCENES})


def test_cells_surface_is_closed_and_faces_out() -> None:
    solid = np.zeros((3, 2, 2), dtype=bool)
    solid[0] = solid[2] = True
    solid[1, 0, 0] = True  # an L of cells joined face to face
    mesh = make_meshes.cells_surface(solid, origin=(1.0, 2.0, 3.0), size=0.5)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(solid.sum() * 0.5**3)  # positive: the normals point out
    np.testing.assert_allclose(mesh.bounds, [[1.0, 2.0, 3.0], [2.5, 3.0, 4.0]])


# ---------------------------------------------------------------- rooms (Home)


def test_rooms_doorway_is_the_short_way_and_its_half_width_bounds_the_clearance(planners: dict[str, Planner]) -> None:
    planner = planners["rooms"]
    start, goal, door = make_meshes.ROOMS_START, make_meshes.ROOMS_GOAL, make_meshes.ROOMS_DOOR_HALF_WIDTH
    h = planner.grid.pitch
    straight = float(np.linalg.norm(np.subtract(goal, start)))  # through the middle of the doorway
    shortest = planner.plan(start, goal, mode="shortest")
    assert certified(planner, shortest, 0.0, start, goal) <= door + 1e-6
    assert shortest.length <= 1.001 * straight
    # with the floor below door / r* = 0.5, the zone path keeps the doorway, on its mid-line
    through = planner.plan(start, goal, bottleneck_fraction=0.4)
    lowest = certified(planner, through, 0.0, start, goal)
    assert lowest <= door + 1e-6
    assert lowest >= 0.4 * through.legs[0].bottleneck - h / 8 - h / 16
    assert through.length <= 1.02 * straight
    points = samples(through.path, h / 8)
    in_door = points[np.abs(points[:, 0] - 8.0) <= 0.1]
    assert len(in_door) > 0
    assert np.abs(in_door[:, 1] - 8.0).max() <= h and np.abs(in_door[:, 2] - 1.5).max() <= h


def _around_the_jambs() -> float:
    """The shortest way round for a point, a lower bound for any.

    Taut from the start over the outer corners of the outer doors' inner jambs to the goal (the walls are
    full height, so a path is no shorter than its plan view).
    """
    corners = [(6.5, 4.0, 1.5), (9.5, 4.0, 1.5)]
    return polyline_length([make_meshes.ROOMS_START, *corners, make_meshes.ROOMS_GOAL])


def _round_trip() -> list[tuple[float, float, float]]:
    """Through the middles of the outer doors and along the yard."""
    doors = make_meshes.ROOMS_OUTER_DOORS
    return [make_meshes.ROOMS_START, doors[0], (5.5, 2.0, 1.5), (10.5, 2.0, 1.5), doors[1], make_meshes.ROOMS_GOAL]


def test_rooms_default_plan_goes_round_for_the_clearance_the_doorway_lacks(planners: dict[str, Planner]) -> None:
    planner = planners["rooms"]
    start, goal, r_star = make_meshes.ROOMS_START, make_meshes.ROOMS_GOAL, make_meshes.ROOMS_OUTER_HALF_WIDTH
    h = planner.grid.pitch
    result = planner.plan(start, goal)
    lowest = certified(planner, result, 0.0, start, goal)
    assert r_star - h <= result.legs[0].bottleneck <= r_star + 1e-6  # the outer doors, found on the grid
    assert lowest >= 0.8 * result.legs[0].bottleneck - h / 8 - h / 16  # the default floor
    assert lowest > make_meshes.ROOMS_DOOR_HALF_WIDTH  # so it did not take the doorway
    assert _around_the_jambs() <= result.length <= 1.2 * reference_length(planner, _round_trip(), 0.9 * r_star)


def test_rooms_ball_wider_than_the_doorway_goes_round_and_none_wider_than_the_outer_doors_passes(
    planners: dict[str, Planner],
) -> None:
    planner = planners["rooms"]
    start, goal = make_meshes.ROOMS_START, make_meshes.ROOMS_GOAL
    radius = 0.6
    result = planner.plan(start, goal, mode="shortest", radius=radius)
    assert certified(planner, result, radius, start, goal) >= radius
    assert _around_the_jambs() <= result.length <= reference_length(planner, _round_trip(), radius)
    with pytest.raises(NoPathError):
        planner.plan(start, goal, radius=make_meshes.ROOMS_OUTER_HALF_WIDTH + 0.05)


# ---------------------------------------------------------------- bug trap (bugtrap)


def _leaves_through_the_exit(path: NDArray[np.float64]) -> None:
    """Every crossing of the exit wall's mid-plane x = 2.1 within the trap's walls lies in the hole."""
    x = 2.1
    a, b = path[:-1], path[1:]
    crossing = (a[:, 0] - x) * (b[:, 0] - x) <= 0
    t = (x - a[crossing, 0]) / np.where(b[crossing, 0] != a[crossing, 0], b[crossing, 0] - a[crossing, 0], 1.0)
    points = a[crossing] + t[:, None] * (b[crossing] - a[crossing])
    in_wall = np.all(np.abs(points[:, 1:]) <= 2.2, axis=1)
    assert in_wall.any(), "the path never crosses the exit wall"
    assert np.all(np.abs(points[in_wall, 1:]) < make_meshes.TRAP_EXIT_HALF_WIDTH)


def _out_and_round() -> list[tuple[float, float, float]]:
    """Out of the trap along the tube's axis, then round the +y side to the goal."""
    return [
        make_meshes.TRAP_START,
        (0.6, 0.0, 0.0),
        (2.8, 0.0, 0.0),
        (3.1, 3.1, 0.0),
        (-3.1, 3.1, 0.0),
        make_meshes.TRAP_GOAL,
    ]


def test_bug_trap_path_leaves_through_the_exit_on_its_axis(planners: dict[str, Planner]) -> None:
    planner = planners["bug_trap"]
    start, goal, r_star = make_meshes.TRAP_START, make_meshes.TRAP_GOAL, make_meshes.TRAP_EXIT_HALF_WIDTH
    h = planner.grid.pitch
    result = planner.plan(start, goal)
    lowest = certified(planner, result, 0.0, start, goal)
    assert r_star - h <= result.legs[0].bottleneck <= r_star + 1e-6  # the exit, found on the grid
    assert lowest >= 0.75 * r_star
    _leaves_through_the_exit(result.path)
    points = samples(result.path, h / 8)
    in_tube = points[(points[:, 0] > 1.0) & (points[:, 0] < 2.0) & np.all(np.abs(points[:, 1:]) < 2.2, axis=1)]
    assert len(in_tube) > 0 and np.abs(in_tube[:, 1:]).max() <= h  # within the trap only in the tube, on its axis
    assert result.length <= 1.2 * reference_length(planner, _out_and_round(), 0.9 * r_star)


def test_bug_trap_ball_leaves_through_the_exit_and_none_wider_than_it_gets_out(planners: dict[str, Planner]) -> None:
    planner = planners["bug_trap"]
    start, goal = make_meshes.TRAP_START, make_meshes.TRAP_GOAL
    radius = 0.2
    result = planner.plan(start, goal, mode="shortest", radius=radius)
    assert certified(planner, result, radius, start, goal) >= radius
    _leaves_through_the_exit(result.path)
    assert result.length <= reference_length(planner, _out_and_round(), radius)
    with pytest.raises(NoPathError):  # the trap has no other way out
        planner.plan(start, goal, radius=make_meshes.TRAP_EXIT_HALF_WIDTH + 0.05)


# ---------------------------------------------------------------- twisty passage (Twistycooler)


def _along_the_channel() -> list[tuple[float, float, float]]:
    """The channel's centre line, from hall to hall."""
    return [
        make_meshes.TWISTY_START,
        (5.5, 1.5, 1.5),
        (5.5, 4.5, 1.5),
        (6.5, 4.5, 1.5),
        (6.5, 4.5, 4.5),
        make_meshes.TWISTY_GOAL,
    ]


def test_twisty_passage_path_follows_the_channel_on_its_centre_line(planners: dict[str, Planner]) -> None:
    planner = planners["twisty_passage"]
    start, goal, r_star = make_meshes.TWISTY_START, make_meshes.TWISTY_GOAL, make_meshes.TWISTY_HALF_WIDTH
    h = planner.grid.pitch
    result = planner.plan(start, goal)
    lowest = certified(planner, result, 0.0, start, goal)
    assert r_star - h <= result.legs[0].bottleneck <= r_star + 1e-6
    assert lowest >= 0.75 * r_star
    points = samples(result.path, h / 8)
    inside = points[(points[:, 0] > 4.0) & (points[:, 0] < 8.0)]
    cells = np.floor((inside - np.asarray(make_meshes.TWISTY_ORIGIN)) / make_meshes.TWISTY_CELL).astype(int)
    assert {tuple(c) for c in cells} <= set(make_meshes.TWISTY_CHANNEL)  # within the wall, only in the channel
    along_y = points[(np.abs(points[:, 0] - 5.5) < 0.3) & (points[:, 1] > 2.3) & (points[:, 1] < 3.7)]
    along_z = points[(np.abs(points[:, 0] - 6.5) < 0.3) & (points[:, 2] > 2.3) & (points[:, 2] < 3.7)]
    assert len(along_y) > 0 and len(along_z) > 0
    assert np.abs(along_y[:, [0, 2]] - [5.5, 1.5]).max() <= h  # square runs: the path on their axes
    assert np.abs(along_z[:, [0, 1]] - [6.5, 4.5]).max() <= h
    assert result.length <= 1.2 * reference_length(planner, _along_the_channel(), 0.9 * r_star)


def test_twisty_passage_ball_gets_through_and_none_wider_than_the_channel(planners: dict[str, Planner]) -> None:
    planner = planners["twisty_passage"]
    start, goal = make_meshes.TWISTY_START, make_meshes.TWISTY_GOAL
    radius = 0.2
    result = planner.plan(start, goal, mode="shortest", radius=radius)
    assert certified(planner, result, radius, start, goal) >= radius
    assert result.length <= reference_length(planner, _along_the_channel(), radius)
    with pytest.raises(NoPathError):
        planner.plan(start, goal, radius=make_meshes.TWISTY_HALF_WIDTH + 0.05)


# ---------------------------------------------------------------- office (cubicles)


def _through_the_basement() -> list[tuple[float, float, float]]:
    """Down the west stairwell, along the basement's middle height, up the east one."""
    return [
        make_meshes.OFFICE_START,
        (2.0, 4.0, 3.4),
        (2.0, 4.0, 1.2),
        (12.0, 4.0, 1.2),
        (12.0, 4.0, 3.4),
        make_meshes.OFFICE_GOAL,
    ]


def _basement_lower_bound(radius: float) -> float:
    """Start and goal lie between the stairwells, which are 8 apart, and a ball under the slab has its centre ≤ its bottom − r."""
    start, goal = make_meshes.OFFICE_START, make_meshes.OFFICE_GOAL
    (_, west), (east, _) = make_meshes.OFFICE_STAIRWELL_X
    across = (start[0] - west) + (east - west) + (east - goal[0])
    down = 2 * (start[2] - (make_meshes.OFFICE_FLOOR[0] - radius))
    return float(np.hypot(across, down))


def _check_basement_route(path: NDArray[np.float64], spacing: float) -> None:
    """The path goes under the floor slab, and where it is level with the slab it is in a stairwell."""
    points = samples(path, spacing)
    bottom, top = make_meshes.OFFICE_FLOOR
    assert points[:, 2].min() < bottom
    level = points[(points[:, 2] > bottom) & (points[:, 2] < top)]
    in_well = np.zeros(len(level), dtype=bool)
    for x0, x1 in make_meshes.OFFICE_STAIRWELL_X:
        in_well |= (level[:, 0] > x0) & (level[:, 0] < x1) & (level[:, 1] > 3.0) & (level[:, 1] < 5.0)
    assert len(level) > 0 and in_well.all()


def test_office_partition_gap_is_the_short_way_and_bounds_its_clearance(planners: dict[str, Planner]) -> None:
    planner = planners["office"]
    start, goal = make_meshes.OFFICE_START, make_meshes.OFFICE_GOAL
    result = planner.plan(start, goal, mode="shortest")
    assert certified(planner, result, 0.0, start, goal) <= make_meshes.OFFICE_GAP_HALF_WIDTH + 1e-6
    assert result.length <= 1.001 * float(np.linalg.norm(np.subtract(goal, start)))
    assert result.path[:, 2].min() > make_meshes.OFFICE_FLOOR[1]  # it stays on the storey


def test_office_default_plan_takes_the_basement_for_the_clearance_the_gap_lacks(planners: dict[str, Planner]) -> None:
    planner = planners["office"]
    start, goal, r_star = make_meshes.OFFICE_START, make_meshes.OFFICE_GOAL, make_meshes.OFFICE_STAIRWELL_HALF_WIDTH
    h = planner.grid.pitch
    result = planner.plan(start, goal)
    lowest = certified(planner, result, 0.0, start, goal)
    assert r_star - h <= result.legs[0].bottleneck <= r_star + 1e-6  # the stairwells, found on the grid
    assert lowest >= 0.8 * result.legs[0].bottleneck - h / 8 - h / 16
    assert lowest > make_meshes.OFFICE_GAP_HALF_WIDTH
    _check_basement_route(result.path, h / 8)
    assert (
        _basement_lower_bound(0.0)
        <= result.length
        <= 1.2 * reference_length(planner, _through_the_basement(), 0.9 * r_star)
    )


def test_office_ball_wider_than_the_gap_takes_the_basement_and_none_wider_than_the_stairwells_passes(
    planners: dict[str, Planner],
) -> None:
    planner = planners["office"]
    start, goal = make_meshes.OFFICE_START, make_meshes.OFFICE_GOAL
    radius = 0.5
    result = planner.plan(start, goal, mode="shortest", radius=radius)
    assert certified(planner, result, radius, start, goal) >= radius
    _check_basement_route(result.path, planner.grid.pitch / 8)
    assert _basement_lower_bound(radius) <= result.length <= reference_length(planner, _through_the_basement(), radius)
    with pytest.raises(NoPathError):
        planner.plan(start, goal, radius=make_meshes.OFFICE_STAIRWELL_HALF_WIDTH + 0.05)
