"""``/scenes/{id}/obstacles``: each change makes a version, and plans after it see the change."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient
from scenes import translate
from service_helpers import (
    SLOT_QUERY,
    SLOT_SPEC,
    assert_problem,
    check_plan,
    make_settings,
    slot_spec,
    store_of,
    wait_ready,
)

from service.app import create_app
from service.records import SceneRecord

BLOCK = {"id": "block", "primitive": {"type": "box", "extents": [0.4, 1.2, 2.2]}, "transform": translate(5, 2.0, 1)}


def _spec_with(obstacles: list[dict]) -> dict:
    return slot_spec(obstacles=obstacles)


def test_move_makes_a_version_and_the_next_plan_sees_it(client: TestClient, slot_scene: dict) -> None:
    sid = slot_scene["id"]
    before = client.post(f"/scenes/{sid}/plans", json=SLOT_QUERY).json()
    # move the right half of the wall up by 0.25: the slot widens to 1.5 < y < 2.75
    moved = translate(5, 3.5, 1)
    response = client.patch(f"/scenes/{sid}/obstacles/right", json={"transform": moved})
    assert response.status_code == 200 and response.headers["content-type"] == "application/json"
    body = response.json()
    assert body["version"] == 2 and body["status"] == "ready"
    assert next(o for o in body["obstacles"] if o["id"] == "right")["transform"] == moved
    assert body["build"]["distances"] == {"left": "reused", "right": "moved"}  # only the moved one was queried
    after = client.post(f"/scenes/{sid}/plans", json=SLOT_QUERY).json()
    assert after["version"] == 2 and before["version"] == 1
    spec = copy.deepcopy(SLOT_SPEC)
    spec["obstacles"][1]["transform"] = moved
    check_plan(after, spec, SLOT_QUERY)
    assert after["path"] != before["path"]
    versions = client.get(f"/scenes/{sid}/versions").json()
    assert versions[1]["change"] == {"op": "patch", "obstacle": "right", "transform": moved}


def test_add_closes_the_slot_and_remove_opens_it(client: TestClient, slot_scene: dict) -> None:
    sid = slot_scene["id"]
    added = client.post(f"/scenes/{sid}/obstacles", json=BLOCK)
    assert added.status_code == 201 and added.headers["location"] == f"/scenes/{sid}/obstacles/block"
    assert added.json()["build"]["distances"] == {"block": "computed", "left": "reused", "right": "reused"}
    assert added.json()["version"] == 2 and [o["id"] for o in added.json()["obstacles"]] == ["block", "left", "right"]
    blocked = client.post(f"/scenes/{sid}/plans", json=SLOT_QUERY)
    assert_problem(blocked, 422, "no_path", detail="different free components")
    removed = client.delete(f"/scenes/{sid}/obstacles/block")
    assert removed.status_code == 200 and removed.json()["version"] == 3
    plan = client.post(f"/scenes/{sid}/plans", json=SLOT_QUERY).json()
    assert plan["version"] == 3
    check_plan(plan, SLOT_SPEC, SLOT_QUERY)
    ops = [v["change"]["op"] for v in client.get(f"/scenes/{sid}/versions").json()]
    assert ops == ["create", "add", "remove"]


def test_reweight_changes_the_weight_and_the_path(client: TestClient) -> None:
    spec = _spec_with(
        [
            {"id": "left", "primitive": {"type": "box", "extents": [0.4, 1.0, 2.2]}, "transform": translate(5, 0.5, 1)},
            {
                "id": "right",
                "primitive": {"type": "box", "extents": [0.4, 1.0, 2.2]},
                "transform": translate(5, 3.5, 1),
            },
        ]
    )
    sid = client.post("/scenes", json=spec).json()["id"]
    query = {"start": [1.0, 2.0, 1.0], "goal": [9.0, 2.0, 1.0]}
    before = client.post(f"/scenes/{sid}/plans", json=query).json()
    response = client.patch(f"/scenes/{sid}/obstacles/left", json={"weight": 0.5})
    assert response.status_code == 200
    assert response.json()["build"]["distances"] == {"left": "reused", "right": "reused"}  # weights touch no distance
    assert next(o for o in response.json()["obstacles"] if o["id"] == "left")["weight"] == 0.5
    after = client.post(f"/scenes/{sid}/plans", json=query).json()
    check_plan(after, spec, query)

    def crossing(plan: dict) -> float:
        path = np.asarray(plan["voxel_path"])
        return float(path[np.argmin(np.abs(path[:, 0] - 5)), 1])

    assert crossing(after) > crossing(before) + 0.1  # repelled by the left block
    angle = client.patch(f"/scenes/{sid}/obstacles/left", json={"angle": 45})
    assert next(o for o in angle.json()["obstacles"] if o["id"] == "left")["weight"] == np.tan(np.pi / 4)
    assert "weight" not in angle.json()["spec"]["obstacles"][0]


def test_added_obstacle_without_id_gets_one(client: TestClient, slot_scene: dict) -> None:
    entry = {k: v for k, v in BLOCK.items() if k != "id"}
    entry["transform"] = translate(2, 2, 1)
    body = client.post(f"/scenes/{slot_scene['id']}/obstacles", json=entry).json()
    assert "obstacle2" in [o["id"] for o in body["obstacles"]]


def test_obstacle_problems(client: TestClient, slot_scene: dict) -> None:
    sid = slot_scene["id"]
    url = f"/scenes/{sid}/obstacles"
    assert_problem(
        client.patch(f"{url}/nope", json={"weight": 2}),
        404,
        "not_found",
        detail="has no obstacle 'nope'; obstacles: ['left', 'right']",
    )
    assert_problem(client.delete(f"{url}/nope"), 404, "not_found")
    assert_problem(
        client.patch(f"{url}/left", json={}), 422, "validation_error", detail="give transform, weight or angle"
    )
    assert_problem(
        client.patch(f"{url}/left", json={"weight": 2, "angle": 30}), 422, "validation_error", detail="not both"
    )
    assert_problem(client.patch(f"{url}/left", json={"weight": -1}), 422, "invalid_parameter", detail="weight")
    shear = [[1, 0.5, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    assert_problem(
        client.patch(f"{url}/left", json={"transform": shear}),
        422,
        "invalid_parameter",
        detail="obstacle 'left' transform",
    )
    assert_problem(
        client.post(url, json={**BLOCK, "id": "left"}), 422, "bad_scene", detail="obstacle ids must be unique"
    )
    assert_problem(client.post(url, json={"id": "x", "mesh": "nope.ply"}), 422, "bad_scene", detail="mesh 'nope.ply'")
    assert_problem(client.post("/scenes/scene_nope/obstacles", json=BLOCK), 404, "not_found")
    # nothing of the refused changes was stored
    assert client.get(f"/scenes/{sid}").json()["version"] == 1
    assert len(client.get(f"/scenes/{sid}/versions").json()) == 1


def test_obstacle_limit_applies_to_additions(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path, max_obstacles=2))) as client:
        sid = client.post("/scenes", json=SLOT_SPEC).json()["id"]
        assert_problem(
            client.post(f"/scenes/{sid}/obstacles", json=BLOCK), 422, "limit_exceeded", detail="at most 2 obstacles"
        )


def test_change_to_a_large_scene_answers_202_and_plans_wait(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path, sync_build_voxels=1000))) as client:
        sid = client.post("/scenes", json=SLOT_SPEC).json()["id"]
        wait_ready(client, sid)
        response = client.patch(f"/scenes/{sid}/obstacles/right", json={"transform": translate(5, 3.5, 1)})
        assert response.status_code == 202 and response.json()["version"] == 2
        assert wait_ready(client, sid)["status"] == "ready"
        assert client.post(f"/scenes/{sid}/plans", json=SLOT_QUERY).json()["version"] == 2


def test_list_obstacles(client: TestClient, slot_scene: dict) -> None:
    listed = client.get(f"/scenes/{slot_scene['id']}/obstacles")
    assert listed.status_code == 200
    assert [(o["id"], o["spec_id"], o["triangles"]) for o in listed.json()] == [
        ("left", "left", 12),
        ("right", "right", 12),
    ]


def test_a_change_that_loses_the_race_is_409(
    client: TestClient, slot_scene: dict, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Another writer makes version 2 between this request's read and its write: 409, nothing lost."""
    store = store_of(client)
    real = store.add_version

    def racing(
        scene_id: str, *, after: int, spec: dict, change: dict, summary: dict, lease: tuple[str, float]
    ) -> SceneRecord:
        real(scene_id, after=after, spec=spec, change={"op": "patch", "obstacle": "other writer"}, summary=summary)
        return real(scene_id, after=after, spec=spec, change=change, summary=summary, lease=lease)

    monkeypatch.setattr(store, "add_version", racing)
    sid = slot_scene["id"]
    body = assert_problem(
        client.patch(f"/scenes/{sid}/obstacles/left", json={"weight": 2.0}),
        409,
        "conflict",
        detail="read it again and retry",
    )
    assert body["version"] == 1
    monkeypatch.undo()
    versions = client.get(f"/scenes/{sid}/versions").json()
    assert [v["change"]["obstacle"] for v in versions[1:]] == ["other writer"]


def test_a_change_during_a_build_supersedes_it(tmp_path: Path) -> None:
    from service_helpers import wait_idle

    settings = make_settings(tmp_path, sync_build_voxels=0, backend="reference")
    with TestClient(create_app(settings)) as client:
        sid = client.post("/scenes", json=slot_spec(resolution=160)).json()["id"]  # seconds of work
        changed = client.patch(f"/scenes/{sid}/obstacles/left", json={"weight": 2.0})
        assert changed.status_code == 202 and changed.json()["version"] == 2
        done = wait_ready(client, sid, timeout=120)
        assert done["status"] == "ready" and done["version"] == 2
        assert next(o for o in done["obstacles"] if o["id"] == "left")["weight"] == 2.0
        wait_idle(client)
        assert client.post(f"/scenes/{sid}/plans", json=SLOT_QUERY).json()["version"] == 2


def test_a_full_queue_refuses_a_change_and_stores_nothing(tmp_path: Path) -> None:
    settings = make_settings(tmp_path, sync_build_voxels=0, max_builds=1, max_queued_builds=0, backend="reference")
    with TestClient(create_app(settings)) as client:
        sid = client.post("/scenes", json=slot_spec(resolution=160)).json()["id"]
        assert_problem(client.patch(f"/scenes/{sid}/obstacles/left", json={"weight": 2.0}), 503, "busy")
        assert client.get(f"/scenes/{sid}").json()["version"] == 1
        assert len(client.get(f"/scenes/{sid}/versions").json()) == 1
        client.delete(f"/scenes/{sid}")
