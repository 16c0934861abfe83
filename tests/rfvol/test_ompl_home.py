"""End to end on OMPL.app's Home scene (bundled in meshes/), against OMPL's own figures.

OMPL 2.0.1 with a 5 s budget (shared scenes table): best point-robot median
length 1034.6 at clearance 0.07; best ball (r = 10.864) median length 1088.7
at clearance 12.2. The bottleneck radius r* is about 21.73.
"""

from __future__ import annotations

import json

import pytest
from checker import check_path, world_meshes
from conftest import MESHES

from rfvol.planner import Planner
from rfvol.scene import load_scene

R_STAR = 21.728
BALL = 10.864
OMPL_BALL_LENGTH = 1088.7332


@pytest.fixture(scope="module")
def home() -> tuple[Planner, dict]:
    query = json.loads((MESHES / "ompl_home.json").read_text())["query"]
    return Planner(load_scene(MESHES / "ompl_home.json")), query


@pytest.mark.slow
def test_zone_path_keeps_most_of_the_achievable_clearance(home: tuple[Planner, dict]) -> None:
    planner, query = home
    result = planner.plan(query["start"], query["goal"])
    lowest = check_path(result.path, world_meshes(planner), planner.grid.bounds, 0.0)
    assert lowest >= 0.75 * R_STAR
    assert result.length <= 1.2 * OMPL_BALL_LENGTH


@pytest.mark.slow
def test_shortest_ball_path_is_as_short_as_ompl(home: tuple[Planner, dict]) -> None:
    planner, query = home
    result = planner.plan(query["start"], query["goal"], mode="shortest", radius=BALL)
    lowest = check_path(result.path, world_meshes(planner), planner.grid.bounds, BALL)
    assert lowest >= BALL
    assert result.length <= 1.02 * OMPL_BALL_LENGTH
