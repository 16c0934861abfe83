"""The family of paths (paper §2): λ and α shape the path returned, not just the search.

A corridor 3 wide between two walls, A below and B above, floor to ceiling, h = 0.2; start and
goal on its middle line. λ_A < 1 makes A's distance count less, so the weighted skeleton (where
λ_A·d_A = d_B) moves away from A: d_A = 3 / (1 + λ_A), 2.31 at λ_A = 0.3; λ_A > 1 moves it
towards A (1.0 at λ_A = 2). With the shortcuts held to the zone (``stay_in_zone``) the returned
path follows it; with only the clearance rules (the default) it runs straight down the middle,
the shortest way, whatever λ is. Every path is certified by the independent checker.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from checker import check_path, world_meshes

from rfvol.planner import Planner
from rfvol.results import PlanResult
from rfvol.scene_file import scene_from_dict
from rfvol.segments import sample_polyline

START, GOAL = [0.5, 2.5, 3.0], [11.5, 2.5, 3.0]
WALL_A = 1.0
"""The corridor's side on A: y = 1, so a point's distance to A is y − 1."""


def _wall(oid: str, low: float, high: float) -> dict[str, object]:
    return {
        "id": oid,
        "primitive": {"type": "box", "extents": [12.0, high - low, 6.0]},
        "transform": [[1, 0, 0, 6], [0, 1, 0, (low + high) / 2], [0, 0, 1, 3], [0, 0, 0, 1]],
    }


@pytest.fixture(scope="module")
def corridor() -> Planner:
    spec = {"bounds": [[0, 0, 0], [12, 5, 6]], "pitch": 0.2, "obstacles": [_wall("A", -0.5, 1.0), _wall("B", 4.0, 5.5)]}
    return Planner(scene_from_dict(spec))


def _distance_to_a(path: np.ndarray) -> float:
    """Median distance to A along the middle of the corridor (away from the ends' detours)."""
    samples = sample_polyline(path, 0.05)
    middle = samples[(samples[:, 0] > 3) & (samples[:, 0] < 9)]
    return float(np.median(middle[:, 1] - WALL_A))


def _plan(planner: Planner, **options: Any) -> PlanResult:
    """A certified plan from START to GOAL, held to the zone unless ``stay_in_zone`` says otherwise."""
    result = planner.plan(START, GOAL, **{"stay_in_zone": True, **options})
    check_path(result.path, world_meshes(planner), planner.scene.bounds, 0.0)
    return result


def test_a_weight_below_one_repels_the_returned_path(corridor: Planner) -> None:
    """λ_A = 0.3: the weighted skeleton at d_A = 2.31; the path follows it in zone and skeleton modes."""
    for mode in ("zone", "skeleton"):
        result = _plan(corridor, mode=mode, weights={"A": 0.3})
        assert _distance_to_a(result.path) >= 2.1, mode
        assert result.zone_fraction >= 0.95, mode
    free = _plan(corridor, mode="zone", weights={"A": 0.3}, stay_in_zone=False)
    assert _distance_to_a(free.path) == pytest.approx(1.5, abs=0.05)  # the clearance rules alone: straight
    assert free.zone_fraction < 0.2 and free.length < _plan(corridor, weights={"A": 0.3}).length


def test_a_weight_above_one_attracts_the_skeleton_path(corridor: Planner) -> None:
    """λ_A = 2: the skeleton at d_A = 1.0; the skeleton-mode path follows it, the unweighted one stays at 1.5."""
    attracted = _plan(corridor, mode="skeleton", weights={"A": 2.0})
    assert _distance_to_a(attracted.path) == pytest.approx(1.1, abs=0.15)
    assert attracted.zone_fraction >= 0.75
    plain = _plan(corridor, mode="skeleton")
    assert _distance_to_a(plain.path) == pytest.approx(1.5, abs=0.1)
    free = _plan(corridor, mode="skeleton", weights={"A": 2.0}, stay_in_zone=False)
    assert _distance_to_a(free.path) == pytest.approx(1.5, abs=0.05)


def test_zone_paths_stay_in_their_weighted_zone(corridor: Planner) -> None:
    """At every weight, the zone-mode path lies in the zone it was planned in (the zone at λ_A = 2 spans d_A 0.3–1.5).

    The sites sit half a unit from the end walls, where the zone does not reach: the 5–6% of the
    length outside it is where the path leaves and joins them (through the voxel path's own voxels).
    """
    for lam in (0.3, 1.0, 2.0, 11.43):
        result = _plan(corridor, weights={"A": lam})
        assert result.zone_fraction >= 0.93, lam
        assert result.settings["stay_in_zone"] is True


def test_shortest_mode_is_the_free_baseline(corridor: Planner) -> None:
    """``shortest`` ignores the zone and the weights: the straight middle line, the shortest path."""
    for lam in (0.3, 2.0):
        result = _plan(corridor, mode="shortest", weights={"A": lam})
        assert result.length == pytest.approx(11.0, abs=1e-6)
