"""Pulling a path taut: around a ball whose shortest detour is known in closed form, and in the planner."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from checker import check_path, sampled_min_clearance, world_meshes
from scenes import translate

from rfvol.planner import Planner
from rfvol.scene_file import scene_from_dict
from rfvol.segments import segments_are_free
from rfvol.tighten import _STEPS, _towards_chords, tighten

RHO = 2.0  # obstacle radius plus the robot's: the centre must stay this far from the origin


def _free(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Segments certified to keep |x| ≥ RHO (exact clearance of the ball of radius RHO at the origin)."""
    return segments_are_free(
        p, q, np.zeros(len(p)), lambda points, _r: np.linalg.norm(points, axis=1) - RHO, spacing=0.25, give_up=1e-9
    )


def _segment_distance(p: np.ndarray, q: np.ndarray) -> float:
    d = q - p
    t = float(np.clip(-(p @ d) / (d @ d), 0.0, 1.0))
    return float(np.linalg.norm(p + t * d))


def _geodesic(a: np.ndarray, b: np.ndarray) -> float:
    """Shortest length from a to b outside the ball |x| < RHO: tangent, great-circle arc, tangent."""
    da, db = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    angle = math.acos(float(a @ b) / (da * db))
    wrap = angle - math.acos(RHO / da) - math.acos(RHO / db)
    return math.sqrt(da * da - RHO * RHO) + math.sqrt(db * db - RHO * RHO) + RHO * max(wrap, 0.0)


@pytest.mark.parametrize("height", [0.0, 0.7, 1.5])
def test_a_detour_round_a_ball_is_pulled_to_the_shortest_length(height: float) -> None:
    a, b = np.array([-6.0, 0.0, height]), np.array([6.0, 0.5, -height])
    detour = np.array([a, [-4.0, 5.0, height], [4.0, 5.0, 0.0], b])  # a wide box-shaped detour
    assert _free(detour[:-1], detour[1:]).all()
    taut = tighten(detour, _free, piece=0.5)
    assert taut[0].tolist() == a.tolist() and taut[-1].tolist() == b.tolist()
    assert all(_segment_distance(p, q) >= RHO for p, q in itertools.pairwise(taut))
    length = float(np.linalg.norm(np.diff(taut, axis=0), axis=1).sum())
    shortest = _geodesic(a, b)
    assert shortest <= length <= 1.005 * shortest  # no path outside the ball is shorter; this one is within 0.5%
    assert length < 0.9 * float(np.linalg.norm(np.diff(detour, axis=0), axis=1).sum())


def test_a_straight_free_path_loses_its_inner_vertices_and_a_blocked_vertex_stays() -> None:
    line = np.array([[-6.0, 3.0, 0.0], [-2.0, 4.0, 0.0], [2.0, 3.5, 0.0], [6.0, 3.0, 0.0]])
    assert tighten(line, _free, piece=100.0).tolist() == [line[0].tolist(), line[-1].tolist()]
    # the chord through the ball is never certified: the vertex above it only slides down to the ball
    bent = np.array([[-3.0, 0.0, 0.0], [0.0, 4.0, 0.0], [3.0, 0.0, 0.0]])
    taut = tighten(bent, _free, piece=100.0)
    assert len(taut) == 3 and RHO <= taut[1][1] < 4.0


def test_shortest_plans_are_pulled_against_their_radius() -> None:
    # a wall across the middle with a gap round its side: the voxel path keeps up to h·√3/2 extra clearance
    scene = scene_from_dict(
        {
            "bounds": [[0, 0, 0], [10, 10, 6]],
            "resolution": 40,
            "obstacles": [
                {"id": "wall", "primitive": {"type": "box", "extents": [2, 7, 6.4]}, "transform": translate(5, 3.5, 3)}
            ],
        }
    )
    planner = Planner(scene)
    radius = 0.5
    taut = planner.plan([1.0, 1.0, 3.0], [9.0, 1.0, 3.0], radius=radius, mode="shortest")
    loose = planner.plan([1.0, 1.0, 3.0], [9.0, 1.0, 3.0], radius=radius, mode="shortest", smooth=False)
    meshes = world_meshes(planner)
    check_path(taut.path, meshes, scene.bounds, radius)
    clearance = sampled_min_clearance(taut.path, meshes, scene.bounds, planner.grid.pitch / 16)
    assert radius <= clearance <= radius + 0.05 * planner.grid.pitch  # touching the wall's corner, not a voxel away
    assert taut.length < loose.length


def test_each_vertex_takes_its_largest_certified_step_whether_or_not_the_full_step_is_certified() -> None:
    # Three vertices above the ball: the full step to the chord is free for the far one only,
    # the others stop short of the ball. The reference checks every step of each vertex alone.
    a = np.array([[-3.0, 0.0, 0.0], [-3.0, 0.0, 1.0], [-8.0, 9.0, 0.0]])
    b = np.array([[0.0, 4.0, 0.0], [0.0, 3.0, 1.0], [0.0, 10.0, 0.0]])
    c = np.array([[3.0, 0.0, 0.0], [3.0, 0.0, 1.0], [8.0, 9.0, 0.0]])
    foot = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 9.0, 0.0]])
    batches: list[int] = []

    def counted(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        batches.append(len(p))
        return _free(p, q)

    moved = _towards_chords(a, b, c, counted)
    for k in range(3):
        candidates = [b[k] + s * (foot[k] - b[k]) for s in _STEPS]
        free = [bool(_free(np.array([a[k], x]), np.array([x, c[k]])).all()) for x in candidates]
        largest = free.index(True)
        assert (largest == 0) == (k == 2)  # only the far one reaches its chord
        np.testing.assert_array_equal(moved[k], candidates[largest])
    assert moved[0][1] < b[0][1] and moved[1][1] < b[1][1]  # the near ones still moved down
    # the full steps of all three in one batch, then the shorter steps of the two it failed
    assert batches == [2 * 3, 2 * 2 * (len(_STEPS) - 1)]


def test_a_vertex_with_no_certified_step_stays() -> None:
    # the vertex touches the ball already: every step towards the chord through the ball is blocked
    a, b, c = np.array([[-3.0, 0.0, 0.0]]), np.array([[0.0, RHO, 0.0]]), np.array([[3.0, 0.0, 0.0]])
    np.testing.assert_array_equal(_towards_chords(a, b, c, _free), b)
