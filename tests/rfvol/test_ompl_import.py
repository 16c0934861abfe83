"""``rfvol import-ompl``: an OMPL.app problem becomes a scene whose bounds confine the centre.

On the OMPL.app files beside the repository (``raw/`` of the scenes folder; skipped without
them, since OMPL.app's licence forbids shipping them): the imported world is in OMPL.app's
frame — the solutions OMPL.app stores (``.path``) run inside the volume and through free space
of the imported mesh, segment by segment — and the imported problem plans a certified path.
Bad cfgs are refused naming the key, on small files written here.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from checker import check_path
from ompl_scenes import TINY_PROBLEM as PROBLEM
from ompl_scenes import scenes_dir

from rfvol.cli import main
from rfvol.errors import SceneFileError
from rfvol.ompl_problem import import_problem, read_world, robot_radius
from rfvol.planner import Planner
from rfvol.scene_file import load_scene

RAW = scenes_dir() / "raw"
needs_raw = pytest.mark.skipif(not (RAW / "Easy.cfg").is_file(), reason=f"no OMPL.app raw files at {RAW}")


@needs_raw
@pytest.mark.parametrize("name", ["Easy", "Twistycooler", "cubicles"])
def test_ompl_apps_stored_solutions_are_free_in_the_imported_frame(name: str, tmp_path: Path) -> None:
    spec, ply = import_problem(RAW / f"{name}.cfg", tmp_path / f"{name}.json")
    world = trimesh.load(ply, process=False, force="mesh")
    assert isinstance(world, trimesh.Trimesh)
    states = np.loadtxt(RAW / f"{name}.path")[:, :3]
    box = np.array(spec["bounds"])
    assert np.all(states >= box[0]) and np.all(states <= box[1])
    far = np.array([box[0] - 1e6, box[1] + 1e6])  # the volume confines the centre only
    check_path(states, [world], far, 0.0)  # 0 colliding states: the robot's origin never meets the world


@needs_raw
def test_an_imported_problem_plans_a_certified_path(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "easy.json"
    bounding = tmp_path / "bounding.json"
    assert main(["import-ompl", str(RAW / "Easy.cfg"), "--out", str(bounding), "--radius", "bounding"]) == 0
    robot = robot_radius(read_world(RAW / "Easy_robot.dae"))  # about its origin: 470, wider than Easy's passages
    assert json.loads(capsys.readouterr().out)["query"]["radius"] == pytest.approx(robot)
    assert main(["import-ompl", str(RAW / "Easy.cfg"), "--out", str(out), "--radius", "15", "--resolution", "48"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads(out.read_text()) and printed["query"]["radius"] == 15.0
    assert printed["bounds_mode"] == "centre" and printed["obstacles"] == [{"id": "world", "mesh": "easy_world.ply"}]
    scene = load_scene(out)
    planner = Planner(scene)
    query = printed["query"]
    result = planner.plan(query["start"], query["goal"], radius=query["radius"])
    world = trimesh.load(tmp_path / "easy_world.ply", process=False, force="mesh")
    assert isinstance(world, trimesh.Trimesh)
    box = scene.bounds
    check_path(result.path, [world], np.array([box[0] - 1e6, box[1] + 1e6]), query["radius"])
    assert np.all(result.path >= box[0]) and np.all(result.path <= box[1])


@pytest.mark.parametrize(
    ("change", "parameter", "message"),
    [
        (lambda t: t.replace("world = world.dae\n", ""), "world", r"tiny\.cfg: \[problem\] has no world"),
        (lambda t: t, "world", r"tiny\.cfg: \[problem\] world world\.dae not found beside it"),
        (lambda t: t + "colour = red\n", "colour", r"\[problem\] has unknown keys \['colour'\]"),
        (
            lambda t: t.replace("start.x = 1", "start.x = 11"),
            "start",
            r"\[problem\] start \[11\.0, 1\.0, 1\.0\] lies outside the volume",
        ),
        (lambda t: t.replace("goal.y = 9", "goal.y = nine"), None, r"\[problem\] goal is not three numbers"),
    ],
)
def test_bad_cfgs_are_refused_naming_the_key(
    change: object, parameter: str | None, message: str, tmp_path: Path
) -> None:
    cfg = tmp_path / "tiny.cfg"
    cfg.write_text(change(PROBLEM))  # type: ignore[operator]
    with pytest.raises(SceneFileError, match=message) as caught:
        import_problem(cfg, tmp_path / "scene.json")
    if parameter is not None:
        assert caught.value.parameter == parameter
    assert not (tmp_path / "scene.json").exists()  # nothing written


def test_the_command_line_reports_a_bad_radius_and_a_missing_cfg(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert main(["import-ompl", str(tmp_path / "none.cfg"), "--out", str(tmp_path / "s.json")]) == 1
    assert json.loads(capsys.readouterr().out)["parameter"] == "cfg"
    assert main(["import-ompl", str(tmp_path / "none.cfg"), "--out", str(tmp_path / "s.json"), "--radius", "big"]) == 1
    assert json.loads(capsys.readouterr().out)["detail"] == "--radius must be a number or 'bounding', got 'big'"


def test_a_rotated_start_is_carried_into_the_scene_and_the_path_text(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """start.theta about start.axis becomes the query's quaternion, and the .path of the query's plan starts with it."""
    from rfvol.ompl_problem import parse_cfg

    rotated = PROBLEM.replace(
        "start.z = 1\n", "start.z = 1\nstart.theta = 1.5707963267948966\nstart.axis.x = 0\nstart.axis.z = 2\n"
    )
    problem = parse_cfg(rotated, source="tiny.cfg", strict=True)
    np.testing.assert_allclose(problem.start_rotation, [0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)])
    assert problem.goal_rotation == (0.0, 0.0, 0.0, 1.0)
    with pytest.raises(SceneFileError, match=r"start\.axis must be a nonzero finite vector"):
        parse_cfg(rotated.replace("start.axis.z = 2", "start.axis.z = 0"), source="tiny.cfg")


@needs_raw
def test_the_command_lines_path_text_turns_an_imported_start(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    (tmp_path / "Easy.cfg").write_text((RAW / "Easy.cfg").read_text().replace("start.theta = 0", "start.theta = 1.0"))
    (tmp_path / "Easy_env.dae").symlink_to(RAW / "Easy_env.dae")
    scene = tmp_path / "easy.json"
    assert (
        main(["import-ompl", str(tmp_path / "Easy.cfg"), "--out", str(scene), "--radius", "15", "--resolution", "40"])
        == 0
    )
    query = json.loads(capsys.readouterr().out)["query"]
    out = tmp_path / "easy.path"
    ends = [*["--start", *map(str, query["start"])], *["--goal", *map(str, query["goal"])]]
    assert main(["plan", str(scene), *ends, "--radius", "15", "--quiet", "--out", str(out)]) == 0
    capsys.readouterr()
    states = np.loadtxt(out)
    np.testing.assert_allclose(states[0, 3:], [np.sin(0.5), 0.0, 0.0, np.cos(0.5)])
    np.testing.assert_allclose(states[-1, 3:], [0.0, 0.0, 0.0, 1.0], atol=1e-12)
