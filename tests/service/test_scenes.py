"""``/scenes``: create, read, list, delete, history; every problem the body can cause."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import numpy as np
import pytest
from conftest import MESHES
from fastapi.testclient import TestClient
from scenes import translate
from service_helpers import SLOT_SPEC, assert_problem, make_settings, slot_spec, wait_idle, wait_ready

from service.app import create_app


def test_create_small_scene_answers_201_ready(client: TestClient) -> None:
    response = client.post("/scenes", json=SLOT_SPEC)
    assert response.status_code == 201
    assert response.headers["content-type"] == "application/json"
    body = response.json()
    assert response.headers["location"] == f"/scenes/{body['id']}"
    assert body["status"] == "ready" and body["progress"] == 1.0 and body["loaded"] is True
    assert body["version"] == 1 and body["name"] == "slot"
    assert body["shape"] == [40, 16, 8] and body["pitch"] == pytest.approx(0.25) and body["voxels"] == 40 * 16 * 8
    assert [o["id"] for o in body["obstacles"]] == ["left", "right"]
    left = body["obstacles"][0]
    assert left["source"] == "box" and left["watertight"] is True and left["triangles"] == 12
    assert np.allclose(left["bounds"], [[4.8, 0.0, -0.1], [5.2, 1.5, 2.1]])
    assert body["spec"]["obstacles"][0]["transform"] == translate(5, 0.75, 1)


def test_bundled_mesh_scene_is_the_cli_scene_file(client: TestClient) -> None:
    spec = json.loads((MESHES / "demo.json").read_text())
    spec["resolution"] = 32
    body = client.post("/scenes", json=spec).json()
    assert body["status"] == "ready"
    assert sorted(o["id"] for o in body["obstacles"]) == ["canopy", "pillar", "torus", "wall"]
    torus = next(o for o in body["obstacles"] if o["id"] == "torus")
    assert torus["source"] == "torus.obj" and torus["weight"] == pytest.approx(0.8390996)  # tan 40°
    assert body["spec"]["query"] == spec["query"]


def test_obstacles_without_id_get_stable_ids(client: TestClient) -> None:
    spec = slot_spec()
    for obstacle in spec["obstacles"]:
        del obstacle["id"]
    body = client.post("/scenes", json=spec).json()
    assert [o["id"] for o in body["spec"]["obstacles"]] == ["obstacle0", "obstacle1"]


def test_get_list_and_versions(client: TestClient, slot_scene: dict) -> None:
    sid = slot_scene["id"]
    got = client.get(f"/scenes/{sid}")
    assert got.status_code == 200 and got.json()["id"] == sid and got.json()["status"] == "ready"
    listed = client.get("/scenes").json()
    assert [s["id"] for s in listed] == [sid]
    versions = client.get(f"/scenes/{sid}/versions").json()
    assert [(v["version"], v["change"]) for v in versions] == [(1, {"op": "create"})]


def test_delete_scene(client: TestClient, slot_scene: dict) -> None:
    sid = slot_scene["id"]
    response = client.delete(f"/scenes/{sid}")
    assert response.status_code == 204 and response.content == b""
    assert_problem(client.get(f"/scenes/{sid}"), 404, "not_found", detail=f"no scene '{sid}'")
    assert_problem(client.delete(f"/scenes/{sid}"), 404, "not_found")
    assert client.get("/scenes").json() == []


def test_large_scene_answers_202_and_reports_progress(tmp_path: Path) -> None:
    settings = make_settings(tmp_path, sync_build_voxels=1000, backend="reference")
    with TestClient(create_app(settings)) as client:
        response = client.post("/scenes", json=slot_spec(resolution=80))  # about a second on the reference backend
        assert response.status_code == 202 and response.headers["location"] == f"/scenes/{response.json()['id']}"
        body = response.json()
        assert body["status"] == "building" and 0.0 <= body["progress"] < 1.0 and body["loaded"] is False
        done = wait_ready(client, body["id"])
        assert done["status"] == "ready" and done["progress"] == 1.0 and done["loaded"] is True


@pytest.mark.parametrize(
    ("body", "status", "kind", "detail"),
    [
        ({"resolution": 8}, 422, "validation_error", "body.bounds: Field required"),
        ({**SLOT_SPEC, "colour": "red"}, 422, "validation_error", "body.colour: Extra inputs are not permitted"),
        ({**SLOT_SPEC, "bounds": [[0, 0, 0], [1, 1]]}, 422, "validation_error", "body.bounds.1"),
        ({**SLOT_SPEC, "bounds": [[0, 0, 0], [-1, 1, 1]]}, 422, "invalid_parameter", "bounds"),
        ({**SLOT_SPEC, "alpha": 1.5}, 422, "invalid_parameter", "alpha"),
        ({**SLOT_SPEC, "tau": -1}, 422, "invalid_parameter", "tau must be a number >= 0, got -1"),
        ({**SLOT_SPEC, "resolution": 5000}, 422, "grid_too_large", "over the limit of 32000000"),
        (
            {**SLOT_SPEC, "obstacles": [{"id": "x", "mesh": "nope.stl"}]},
            422,
            "bad_scene",
            "mesh 'nope.stl' is neither an uploaded mesh id nor a bundled mesh",
        ),
        (
            {**SLOT_SPEC, "obstacles": [{"id": "x", "mesh": "../pyproject.toml"}]},
            422,
            "bad_scene",
            "neither an uploaded mesh id nor a bundled mesh",
        ),
        ({**SLOT_SPEC, "obstacles": [{"id": "x"}]}, 422, "bad_scene", "needs exactly one of 'mesh' and 'primitive'"),
        ({**SLOT_SPEC, "obstacles": [{"id": "x", "primitive": {"type": "cone"}}]}, 422, "bad_scene", "cone"),
        (
            {
                **SLOT_SPEC,
                "obstacles": [
                    {
                        "id": "x",
                        "primitive": {"type": "box", "extents": [1, 1, 1]},
                        "transform": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
                    }
                ],
            },
            422,
            "invalid_parameter",
            "obstacle 'x' transform",
        ),
        (
            {**SLOT_SPEC, "obstacles": [SLOT_SPEC["obstacles"][0], SLOT_SPEC["obstacles"][0]]},
            422,
            "bad_scene",
            "obstacle ids must be unique",
        ),
        ({**SLOT_SPEC, "obstacles": [{**SLOT_SPEC["obstacles"][0], "weight": 0}]}, 422, "invalid_parameter", "weight"),
    ],
)
def test_scene_problems(client: TestClient, body: dict, status: int, kind: str, detail: str) -> None:
    assert_problem(client.post("/scenes", json=body), status, kind, detail=detail)
    assert client.get("/scenes").json() == []  # nothing stored


def test_nan_and_broken_json_are_problems(client: TestClient) -> None:
    nan = client.post(
        "/scenes", content=b'{"bounds": [[0, 0, 0], [NaN, 1, 1]]}', headers={"content-type": "application/json"}
    )
    body = assert_problem(nan, 422, "invalid_parameter", detail="bounds must be finite")
    assert body["value"] == [[0.0, 0.0, 0.0], ["nan", 1.0, 1.0]]  # JSON has no NaN: echoed as a string
    broken = client.post("/scenes", content=b'{"bounds": [[0, 0', headers={"content-type": "application/json"})
    assert_problem(broken, 422, "validation_error", detail="JSON")
    assert_problem(
        client.post("/scenes", content=b"[]", headers={"content-type": "application/json"}), 422, "validation_error"
    )


def test_too_many_obstacles(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path, max_obstacles=1))) as client:
        body = assert_problem(
            client.post("/scenes", json=SLOT_SPEC), 422, "limit_exceeded", detail="at most 1 obstacles, got 2"
        )
        assert body["limit"] == 1 and body["parameter"] == "obstacles"


def test_full_build_queue_answers_503(tmp_path: Path) -> None:
    """With one worker and no queue, a second build while one runs is refused, and nothing is stored."""
    settings = make_settings(tmp_path, max_builds=1, max_queued_builds=0, sync_build_voxels=0, backend="reference")
    big = slot_spec(resolution=160)  # 160 × 64 × 32 on the slow reference backend: seconds of work
    with TestClient(create_app(settings)) as client:
        first = client.post("/scenes", json=big)
        assert first.status_code == 202
        refused = assert_problem(client.post("/scenes", json=SLOT_SPEC), 503, "busy", detail="builds are pending")
        assert refused["detail"].endswith("retry later")
        assert [s["id"] for s in client.get("/scenes").json()] == [first.json()["id"]]
        assert client.delete(f"/scenes/{first.json()['id']}").status_code == 204  # cancels the build
        wait_idle(client)
        assert client.get("/scenes").json() == []
        assert client.post("/scenes", json=SLOT_SPEC).status_code == 202  # the place is free again


def test_unknown_route_and_method_are_problems(client: TestClient) -> None:
    assert_problem(client.get("/nowhere"), 404, "http_error")
    assert_problem(client.put("/scenes"), 405, "http_error")


def test_health_answers_while_a_large_build_runs(tmp_path: Path) -> None:
    settings = make_settings(tmp_path, sync_build_voxels=0, backend="reference")
    with TestClient(create_app(settings)) as client:
        sid = client.post("/scenes", json=slot_spec(resolution=160)).json()["id"]
        seen_building = threading.Event()
        for _ in range(50):
            health = client.get("/health")
            assert health.status_code == 200 and health.json()["status"] == "ok"
            state = client.get(f"/scenes/{sid}").json()
            if state["status"] == "building" and health.json()["builds_running"] == 1:
                seen_building.set()
                assert 0.0 <= state["progress"] < 1.0
                break
        assert seen_building.is_set(), "the build finished before /health was asked; make it larger"
        client.delete(f"/scenes/{sid}")


def test_failed_build_is_reported_and_kept_across_restarts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import service.registry

    def out_of_memory(*args: object, **kwargs: object) -> None:
        raise MemoryError("cannot allocate the distance fields")

    settings = make_settings(tmp_path)
    with TestClient(create_app(settings)) as client:
        monkeypatch.setattr(service.registry, "Planner", out_of_memory)
        response = client.post("/scenes", json=SLOT_SPEC)
        assert response.status_code == 201
        body = response.json()
        assert body["status"] == "failed" and body["loaded"] is False
        assert body["error"] == "build failed: MemoryError: cannot allocate the distance fields"
        refused = assert_problem(
            client.post(f"/scenes/{body['id']}/plans", json={"start": [1, 1, 1], "goal": [9, 3, 1]}),
            409,
            "scene_not_ready",
            detail="failed to build",
        )
        assert refused["scene_status"] == "failed" and refused["error"] == body["error"]
        monkeypatch.undo()
    with TestClient(create_app(settings)) as client:
        again = client.get(f"/scenes/{body['id']}").json()
        assert again["status"] == "failed" and again["error"] == body["error"]
        # a change makes a new version, which builds
        fixed = client.patch(f"/scenes/{body['id']}/obstacles/left", json={"weight": 1.0})
        assert fixed.status_code == 200 and fixed.json()["status"] == "ready" and fixed.json()["version"] == 2


@pytest.mark.parametrize("oid", ["障害", "a\r\nX-Evil: 1", "a/b", "", ".hidden", "x" * 101])
def test_obstacle_ids_must_be_url_safe(client: TestClient, oid: str) -> None:
    spec = slot_spec()
    spec["obstacles"][0]["id"] = oid
    assert_problem(client.post("/scenes", json=spec), 422, "validation_error", detail="body.obstacles.0.id")


def test_huge_or_tiny_bounds_are_refused(client: TestClient) -> None:
    for bounds in ([[0, 0, 0], [1e200, 1e200, 1e200]], [[0, 0, 0], [1e-9, 1, 1]]):
        assert_problem(
            client.post("/scenes", json={"bounds": bounds, "resolution": 4}),
            422,
            "invalid_parameter",
            detail="bounds must lie within ±1e+09",
        )


def test_echoed_values_are_cut_short(client: TestClient) -> None:
    big = {"type": "box", "extents": list(range(100_000))}
    response = client.post("/scenes", json={**SLOT_SPEC, "obstacles": [{"id": "x", "primitive": big}]})
    body = assert_problem(response, 422, "bad_scene")
    assert len(response.content) < 5000 and len(body["detail"]) <= 2000


def test_restart_with_lower_limits_keeps_listing_and_resumes(tmp_path: Path) -> None:
    """A scene left building under generous limits is still listed and built after a restart with lower ones."""
    from service.store import open_store

    store = open_store(make_settings(tmp_path).database)
    record = store.add_scene(SLOT_SPEC)  # two obstacles, stored mid-build
    store.close()
    with TestClient(create_app(make_settings(tmp_path, max_obstacles=1, sync_build_voxels=0))) as client:
        assert wait_ready(client, record.id)["status"] == "ready"
        assert [s["id"] for s in client.get("/scenes").json()] == [record.id]
    with TestClient(create_app(make_settings(tmp_path, max_voxels=100))) as client:
        listed = client.get("/scenes")
        assert listed.status_code == 200 and listed.json()[0]["voxels"] == 40 * 16 * 8
        refused = assert_problem(
            client.post(f"/scenes/{record.id}/plans", json={"start": [1, 1, 1], "goal": [9, 3, 1]}),
            409,
            "scene_not_ready",
        )
        assert "over the limit of 100" in refused["error"]


def test_a_removed_bundled_mesh_lists_the_scene_as_failed(tmp_path: Path) -> None:
    import shutil

    meshes = tmp_path / "meshes"
    meshes.mkdir()
    shutil.copy(MESHES / "wall.stl", meshes / "wall.stl")
    spec = slot_spec(obstacles=[{"id": "wall", "mesh": "wall.stl", "transform": translate(5, 0, 0)}])
    with TestClient(create_app(make_settings(tmp_path, meshes_dir=meshes))) as client:
        sid = client.post("/scenes", json=spec).json()["id"]
    (meshes / "wall.stl").unlink()
    with TestClient(create_app(make_settings(tmp_path, meshes_dir=meshes))) as client:
        listed = client.get("/scenes")
        assert listed.status_code == 200
        scene = listed.json()[0]
        assert scene["id"] == sid and scene["status"] == "failed" and scene["shape"] is None
        assert (
            "the stored scene no longer loads: mesh 'wall.stl' is neither an uploaded mesh id nor a bundled mesh"
            in scene["error"]
        )
