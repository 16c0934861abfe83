"""End to end on OMPL.app's Home scene, against OMPL's own figures.

The scene is read from the OMPL scenes folder (``tests/ompl_scenes.py``: ``RFVOL_OMPL_SCENES``,
else ``../shared/scenes/ompl``; skipped without it), OMPL 2.0.1's 5 s results from
``bench/ompl_results.json``: best point-robot median length 1034.6 at clearance 0.07; best
ball (r = 10.864) median length 1088.7 at clearance 12.2. The bottleneck radius r* is about 21.7.
"""

from __future__ import annotations

from typing import Any

import pytest
from checker import check_path, world_meshes
from ompl_scenes import best_ball_length, env_scene, load_results, load_scenes, missing_reason, scenes_dir

from rfvol.planner import Planner

SCENES = scenes_dir()
REASON = missing_reason(SCENES, ("Home",))
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")
RESULTS = load_results()["Home"]


@pytest.fixture(scope="module")
def home() -> tuple[Planner, dict[str, Any]]:
    entry = load_scenes(SCENES)["Home"]
    return Planner(env_scene(entry, 128)), entry


@pytest.mark.slow
def test_zone_path_keeps_most_of_the_achievable_clearance(home: tuple[Planner, dict[str, Any]]) -> None:
    planner, entry = home
    result = planner.plan(entry["start"], entry["goal"])
    lowest = check_path(result.path, world_meshes(planner), planner.grid.bounds, 0.0)
    assert lowest >= 0.75 * entry["bottleneck_radius_estimate"]
    assert result.length <= 1.2 * best_ball_length(RESULTS)


@pytest.mark.slow
def test_shortest_ball_path_is_as_short_as_ompl(home: tuple[Planner, dict[str, Any]]) -> None:
    planner, entry = home
    ball = RESULTS["ball_radius"]  # the radius OMPL's ball results were measured at
    result = planner.plan(entry["start"], entry["goal"], mode="shortest", radius=ball)
    lowest = check_path(result.path, world_meshes(planner), planner.grid.bounds, ball)
    assert lowest >= ball
    assert result.length <= 1.02 * best_ball_length(RESULTS)
