"""Roadmap and slices: what the service shows is what the planner sees."""

from __future__ import annotations

import io

import numpy as np
import pytest
import trimesh
from conftest import slot_scene as library_slot_scene
from fastapi.testclient import TestClient
from PIL import Image
from service_helpers import SLOT_SPEC, assert_problem, spec_meshes, wait_ready

from rfvol import Planner


def test_roadmap_is_node_link_json(client: TestClient, slot_scene: dict) -> None:
    response = client.get(f"/scenes/{slot_scene['id']}/roadmap")
    assert response.status_code == 200
    graph = response.json()
    assert graph["version"] == 1 and graph["scene_id"] == slot_scene["id"]
    assert graph["nodes"] and graph["links"]
    ids = {n["id"] for n in graph["nodes"]}
    assert all(link["source"] in ids and link["target"] in ids for link in graph["links"])
    reference = Planner(library_slot_scene(40)).roadmap().to_node_link()
    assert len(graph["nodes"]) == len(reference["nodes"]) and len(graph["links"]) == len(reference["links"])


def test_clearance_slice_matches_exact_distances(client: TestClient, slot_scene: dict) -> None:
    response = client.get(
        f"/scenes/{slot_scene['id']}/slices",
        params={"axis": "z", "index": 3, "quantity": "clearance", "format": "json"},
    )
    assert response.status_code == 200
    layer = response.json()
    assert layer["axis"] == "z" and layer["index"] == 3 and layer["axes"] == ["x", "y"]
    assert layer["shape"] == [40, 16] and layer["coordinate"] == pytest.approx(0.125 + 3 * 0.25)
    values = np.asarray(layer["values"])
    # independent check at every voxel centre of the layer: trimesh distance to the boxes and the walls
    x = 0.125 + 0.25 * np.arange(40)
    y = 0.125 + 0.25 * np.arange(16)
    gx, gy = np.meshgrid(x, y, indexing="ij")
    points = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, layer["coordinate"])], axis=1)
    box = np.asarray(SLOT_SPEC["bounds"], dtype=float)
    expected = np.minimum((points - box[0]).min(axis=1), (box[1] - points).min(axis=1))
    for mesh in spec_meshes(SLOT_SPEC):
        expected = np.minimum(expected, -trimesh.proximity.signed_distance(mesh, points))
    assert np.allclose(values.ravel(), expected, atol=1e-5)
    assert layer["min"] == pytest.approx(values.min()) and layer["max"] == pytest.approx(values.max())


def test_field_and_zone_slices_match_the_library(client: TestClient, slot_scene: dict) -> None:
    planner = Planner(library_slot_scene(40))
    for quantity in ("field", "zone"):
        layer = client.get(
            f"/scenes/{slot_scene['id']}/slices",
            params={"axis": "y", "quantity": quantity, "format": "json", "alpha": 0.8},
        ).json()
        reference = planner.slice(quantity, axis="y", alpha=0.8)
        assert layer["index"] == 8 == reference.index  # the middle layer by default
        assert np.allclose(layer["values"], reference.values, atol=1e-6)
    zone = np.asarray(layer["values"])
    assert set(np.unique(zone)) <= {0.0, 1.0} and zone.any()


def test_png_slice(client: TestClient, slot_scene: dict) -> None:
    response = client.get(
        f"/scenes/{slot_scene['id']}/slices", params={"axis": "z", "index": 3, "quantity": "zone", "scale": 2}
    )
    assert response.status_code == 200 and response.headers["content-type"] == "image/png"
    assert response.headers["x-rfvol-version"] == "1"
    picture = Image.open(io.BytesIO(response.content))
    assert picture.format == "PNG" and picture.size == (80, 32)  # x to the right, y upwards, 2 pixels per voxel
    pixels = np.asarray(picture.convert("RGB"))
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) == 2  # zone and not-zone


@pytest.mark.parametrize(
    ("params", "kind", "detail"),
    [
        ({"axis": "w"}, "validation_error", "query.axis"),
        ({"index": 99}, "invalid_parameter", "index along z must be in [0, 7], got 99"),
        ({"index": -1}, "invalid_parameter", "index along z must be in [0, 7]"),
        ({"quantity": "speed"}, "validation_error", "query.quantity"),
        ({"alpha": 2}, "invalid_parameter", "alpha"),
        ({"format": "gif"}, "validation_error", "query.format"),
        ({"scale": 100}, "validation_error", "query.scale"),
    ],
)
def test_slice_problems(client: TestClient, slot_scene: dict, params: dict, kind: str, detail: str) -> None:
    assert_problem(client.get(f"/scenes/{slot_scene['id']}/slices", params=params), 422, kind, detail=detail)


def test_picture_size_limit(client: TestClient) -> None:
    sid = client.post("/scenes", json={**SLOT_SPEC, "resolution": 300}).json()["id"]  # 300 × 120 × 60
    assert wait_ready(client, sid)["status"] == "ready"
    body = assert_problem(
        client.get(f"/scenes/{sid}/slices", params={"scale": 16}),
        422,
        "limit_exceeded",
        detail="scale 16 makes a 4800×1920 picture",
    )
    assert body["limit"] == 4096 and "use scale ≤ 13" in body["detail"]
    assert client.get(f"/scenes/{sid}/slices", params={"scale": 13}).status_code == 200


def test_inspection_of_unknown_scene(client: TestClient) -> None:
    assert_problem(client.get("/scenes/scene_nope/roadmap"), 404, "not_found")
    assert_problem(client.get("/scenes/scene_nope/slices"), 404, "not_found")
