"""``GET /scenes/{id}/export``: the scene planned on as one glTF binary, read back with trimesh."""

from __future__ import annotations

import io
import itertools
from typing import Any

import numpy as np
import trimesh
from fastapi.testclient import TestClient
from service_helpers import SLOT_QUERY, SLOT_SPEC, assert_problem

from rfvol.scene_file import scene_from_dict


def _load(response: Any) -> trimesh.Scene:
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "model/gltf-binary"
    loaded = trimesh.load(io.BytesIO(response.content), file_type="glb")
    assert isinstance(loaded, trimesh.Scene)
    return loaded


def test_the_export_holds_every_obstacle_by_id_the_bounds_and_the_plan(
    client: TestClient, slot_scene: dict[str, Any]
) -> None:
    scene_id = slot_scene["id"]
    plan = client.post(f"/scenes/{scene_id}/plans", json=SLOT_QUERY).json()
    response = client.get(f"/scenes/{scene_id}/export")
    assert response.headers["content-disposition"] == f'attachment; filename="{scene_id}-v1.glb"'
    assert response.headers["x-rfvol-plan"] == plan["id"]
    loaded = _load(response)
    scene = scene_from_dict(SLOT_SPEC)
    assert set(loaded.geometry) == {"left", "right", "bounds", "path"}
    for obstacle in scene.obstacles:  # in world coordinates, every triangle (glTF keeps float32)
        mesh = loaded.geometry[obstacle.id]
        np.testing.assert_allclose(mesh.vertices, obstacle.world_vertices(), atol=1e-5)
        assert np.array_equal(mesh.faces, obstacle.faces)
    corners = {tuple(c) for c in itertools.product(*np.asarray(SLOT_SPEC["bounds"], dtype=float).T)}
    assert {tuple(v) for v in np.asarray(loaded.geometry["bounds"].vertices, dtype=float)} == corners
    path = loaded.geometry["path"]
    points = path.vertices[path.entities[0].points]
    points = points[np.concatenate([[True], np.any(np.diff(points, axis=0) != 0, axis=1)])]
    np.testing.assert_allclose(points, plan["path"], atol=1e-5)


def test_plan_none_exports_the_scene_alone_and_a_missing_plan_is_a_404(
    client: TestClient, slot_scene: dict[str, Any]
) -> None:
    scene_id = slot_scene["id"]
    alone = client.get(f"/scenes/{scene_id}/export", params={"plan": "none"})
    assert set(_load(alone).geometry) == {"left", "right", "bounds"} and alone.headers["x-rfvol-plan"] == ""
    assert set(_load(client.get(f"/scenes/{scene_id}/export")).geometry) == {"left", "right", "bounds"}  # no plan yet
    assert_problem(
        client.get(f"/scenes/{scene_id}/export", params={"plan": "plan_nope"}), 404, "not_found", detail="plan_nope"
    )
    assert_problem(client.get("/scenes/scene_nope/export"), 404, "not_found")
