"""``POST /scenes/ompl``: an OMPL.app problem uploaded (cfg, world mesh, robot), planned; its bad inputs."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from checker import check_path
from fastapi.testclient import TestClient
from ompl_scenes import TINY_PROBLEM, scenes_dir
from service_helpers import assert_problem

from rfvol.ompl_problem import read_world

RAW = scenes_dir() / "raw"


def _files(cfg: bytes, world: bytes, robot: bytes | None = None) -> dict[str, Any]:
    files: dict[str, Any] = {"cfg": ("Easy.cfg", cfg), "world": ("Easy_env.dae", world)}
    if robot is not None:
        files["robot"] = ("Easy_robot.dae", robot)
    return files


@pytest.mark.skipif(not (RAW / "Easy.cfg").is_file(), reason=f"no OMPL.app raw files at {RAW}")
def test_an_uploaded_problem_becomes_a_centre_bounded_scene_that_plans(client: TestClient) -> None:
    cfg, world, robot = ((RAW / n).read_bytes() for n in ("Easy.cfg", "Easy_env.dae", "Easy_robot.dae"))
    created = client.post("/scenes/ompl", files=_files(cfg, world), data={"radius": "15", "resolution": "40"})
    assert created.status_code in (201, 202), created.text
    scene = created.json()
    assert scene["spec"]["bounds_mode"] == "centre" and scene["spec"]["query"]["radius"] == 15.0
    query = scene["spec"]["query"]
    planned = client.post(
        f"/scenes/{scene['id']}/plans", json={"start": query["start"], "goal": query["goal"], "radius": 15.0}
    )
    assert planned.status_code == 201, planned.text
    mesh_id = scene["spec"]["obstacles"][0]["mesh"]
    assert client.get(f"/meshes/{mesh_id}").status_code == 200  # the world is stored as an upload
    world_mesh = read_world("Easy_env.dae", world)
    box = np.array(scene["spec"]["bounds"])
    check_path(planned.json()["path"], [world_mesh], np.array([box[0] - 1e6, box[1] + 1e6]), 15.0)
    bounded = client.post("/scenes/ompl", files=_files(cfg, world, robot), data={"radius": "bounding"})
    assert bounded.status_code in (201, 202), bounded.text
    assert bounded.json()["spec"]["query"]["radius"] == pytest.approx(
        float(np.linalg.norm(read_world("r.dae", robot).vertices, axis=1).max())
    )


CFG = TINY_PROBLEM.encode()


@pytest.mark.parametrize(
    ("cfg", "data", "parameter", "detail"),
    [
        (CFG.replace(b"world = world.dae\n", b""), {}, "world", "[problem] has no world"),
        (CFG + b"colour = red\n", {}, "colour", "[problem] has unknown keys ['colour']"),
        (
            CFG.replace(b"start.x = 1", b"start.x = 11"),
            {},
            "start",
            "[problem] start [11.0, 1.0, 1.0] lies outside the volume",
        ),
        (CFG, {"radius": "bounding"}, "robot", "radius 'bounding' needs the robot mesh"),
        (CFG, {"radius": "-1"}, "radius", "radius must be a number >= 0 or 'bounding', got '-1'"),
        (CFG, {}, "world", "not a COLLADA file"),
    ],
)
def test_bad_uploads_are_a_422_naming_the_key(
    client: TestClient, cfg: bytes, data: dict[str, str], parameter: str, detail: str
) -> None:
    response = client.post("/scenes/ompl", files=_files(cfg, b"not xml"), data=data)
    body = assert_problem(response, 422, "bad_scene", detail=detail)
    assert body["parameter"] == parameter


@pytest.mark.skipif(not (RAW / "Easy.cfg").is_file(), reason=f"no OMPL.app raw files at {RAW}")
def test_the_query_plans_path_text_carries_the_imported_rotations(client: TestClient) -> None:
    cfg = (RAW / "Easy.cfg").read_text().replace("start.theta = 0", "start.theta = 1.0")
    created = client.post(
        "/scenes/ompl",
        files=_files(cfg.encode(), (RAW / "Easy_env.dae").read_bytes()),
        data={"radius": "15", "resolution": "40"},
    )
    scene = created.json()
    query = scene["spec"]["query"]
    rotation = [np.sin(0.5), 0.0, 0.0, np.cos(0.5)]  # 1 rad about x
    np.testing.assert_allclose(query["orientation"]["start"], rotation)

    def states(start: list[float]) -> np.ndarray:
        plan = client.post(f"/scenes/{scene['id']}/plans", json={"start": start, "goal": query["goal"], "radius": 15.0})
        assert plan.status_code == 201, plan.text
        text = client.get(f"/scenes/{scene['id']}/plans/{plan.json()['id']}/path", params={"format": "ompl"}).text
        return np.array([line.split() for line in text.splitlines()], dtype=float)

    own = states(query["start"])
    np.testing.assert_allclose(own[0, 3:], rotation)
    np.testing.assert_allclose(own[-1, 3:], [0, 0, 0, 1], atol=1e-12)
    other = states([query["start"][0] + 5.0, *query["start"][1:]])  # not the problem's start: no pose of its own
    assert np.all(other[:, 3:] == [0, 0, 0, 1])
