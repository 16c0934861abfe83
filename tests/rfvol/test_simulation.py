"""Moving obstacles: every step's path is free against that step's obstacles."""

from __future__ import annotations

import dataclasses
import itertools
import json

import numpy as np
import pytest
from checker import check_path, world_meshes
from conftest import MESHES

from rfvol.cli import main
from rfvol.errors import InvalidParameterError, SceneFileError
from rfvol.planner import Planner
from rfvol.scene_file import load_scene
from rfvol.simulation import Trajectory, point_along, simulate, trajectories_from_spec

SPEC = json.loads((MESHES / "moving.json").read_text())


@pytest.fixture(scope="module")
def moving_planner() -> Planner:
    return Planner(dataclasses.replace(load_scene(MESHES / "moving.json"), resolution=40))


def test_every_step_plans_a_free_path_around_that_steps_obstacles(moving_planner: Planner) -> None:
    trajectories = trajectories_from_spec(SPEC["trajectories"], moving_planner.scene)
    query = SPEC["query"]
    steps = list(
        simulate(moving_planner, trajectories, start=query["start"], goal=query["goal"], steps=6, speed=1.5, radius=0.1)
    )
    assert len(steps) >= 4
    base = {o.id: o for o in moving_planner.scene.obstacles}
    for step in steps:
        fraction = step.index / 5
        pillar = step.planner.scene.obstacle("pillar")
        expected = base["pillar"].transform[:3, 3] + trajectories[0].offset(fraction)
        assert np.allclose(pillar.transform[:3, 3], expected)
        assert step.error is None and step.result is not None, step.error
        path = step.result.path
        assert np.allclose(path[0], step.position) and np.allclose(path[-1], query["goal"])
        check_path(path, world_meshes(step.planner), step.planner.scene.bounds, 0.1)
        if step.index > 0:
            provenance = step.planner.fields.provenance
            assert provenance["wall"] == "reused" and step.update_seconds > 0
            assert {provenance["pillar"], provenance["torus"]} <= {"moved", "reused"}
    # the robot moves along each path by the speed, towards the goal
    for before, after in itertools.pairwise(steps):
        assert before.result is not None
        assert np.linalg.norm(after.position - point_along(before.result.path, 1.5)) < 1e-12
    assert np.linalg.norm(steps[-1].position - query["goal"]) < np.linalg.norm(steps[0].position - query["goal"])


def test_a_run_ends_at_the_goal(moving_planner: Planner) -> None:
    steps = list(simulate(moving_planner, (), start=[1, 1, 1], goal=[1.5, 1, 1], steps=10, speed=5.0))
    assert len(steps) == 1 and steps[0].update_seconds == 0.0


def test_trajectory_interpolates_between_offsets() -> None:
    trajectory = Trajectory("x", np.array([[0.0, 0, 0], [2.0, 0, 0], [2.0, 4.0, 0]]))
    assert np.allclose(trajectory.offset(0.0), [0, 0, 0])
    assert np.allclose(trajectory.offset(0.25), [1, 0, 0])
    assert np.allclose(trajectory.offset(0.75), [2, 2, 0])
    assert np.allclose(trajectory.offset(1.0), [2, 4, 0]) and np.allclose(trajectory.offset(7.0), [2, 4, 0])


def test_point_along_a_polyline() -> None:
    path = np.array([[0.0, 0, 0], [3.0, 0, 0], [3.0, 4.0, 0]])
    assert np.allclose(point_along(path, 0.0), [0, 0, 0])
    assert np.allclose(point_along(path, 5.0), [3, 2, 0])
    assert np.allclose(point_along(path, 100.0), [3, 4, 0])


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        (
            [{"obstacle": "nope", "offsets": [[0, 0, 0]]}],
            r"^trajectories\[0\] moves unknown obstacle 'nope'; ids are \['pillar', 'torus', 'wall'\]$",
        ),
        ([{"obstacle": "wall", "offsets": []}], r"^trajectories\[0\]\.offsets must be a non-empty list of finite"),
        ([{"obstacle": "wall", "offsets": [[0, 0]]}], r"^trajectories\[0\]\.offsets must be"),
        ([{"obstacle": "wall", "offsets": [[0, 0, float("nan")]]}], r"^trajectories\[0\]\.offsets must be"),
        ([{"obstacle": "wall"}], r"^trajectories\[0\] must be \{'obstacle': id, 'offsets'"),
        ({"obstacle": "wall"}, r"^trajectories must be a list"),
    ],
)
def test_bad_trajectories(moving_planner: Planner, spec: object, message: str) -> None:
    with pytest.raises(SceneFileError, match=message):
        trajectories_from_spec(spec, moving_planner.scene)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"steps": 0}, r"^steps must be an integer >= 1, got 0$"),
        ({"speed": -1.0}, r"^speed must be a number > 0, got -1.0$"),
    ],
)
def test_bad_run_settings(moving_planner: Planner, kwargs: dict, message: str) -> None:
    options = {"start": [1, 1, 1], "goal": [9, 5, 3], "steps": 3, "speed": 1.0, **kwargs}
    with pytest.raises(InvalidParameterError, match=message):
        list(simulate(moving_planner, (), **options))


def test_simulate_command_prints_a_line_per_step(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", str(MESHES / "moving.json"), "--steps", "3", "--quiet"]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [line["step"] for line in lines] == [0, 1, 2]
    assert lines[0]["recomputed"] == ["pillar", "torus", "wall"] and lines[1]["recomputed"] == ["pillar", "torus"]
    assert all(line["path"][-1] == [9, 5, 3] and line["min_clearance"] >= 0.1 for line in lines)
