"""``/meshes``: bundled listing, uploads, and hostile uploads that must get a clear 4xx."""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import trimesh
from conftest import MESHES
from fastapi.testclient import TestClient
from scenes import translate
from service_helpers import assert_problem, check_plan, make_settings, slot_spec

from service.app import create_app


def binary_stl(triangles: np.ndarray) -> bytes:
    """A binary STL of (n, 3, 3) triangles, written here byte by byte."""
    tri = np.asarray(triangles, dtype="<f4").reshape(-1, 9)
    records = np.zeros(len(tri), dtype=[("normal", "<f4", 3), ("vertices", "<f4", 9), ("attr", "<u2")])
    records["vertices"] = tri
    return b"\0" * 80 + struct.pack("<I", len(tri)) + records.tobytes()


def cube_stl(size: float = 1.0) -> bytes:
    return bytes(trimesh.creation.box(extents=[size] * 3).export(file_type="stl"))


def test_bundled_meshes_are_listed(client: TestClient) -> None:
    listed = client.get("/meshes")
    assert listed.status_code == 200
    names = sorted(p.name for p in MESHES.iterdir() if p.suffix in (".stl", ".obj", ".ply"))
    bundled = [m for m in listed.json() if m["kind"] == "bundled"]
    assert [m["id"] for m in bundled] == names
    torus = client.get("/meshes/torus.obj").json()
    reference = trimesh.load_mesh(MESHES / "torus.obj")
    assert torus["triangles"] == len(reference.faces) and torus["watertight"] is True
    assert np.allclose(torus["bounds"], reference.bounds)
    assert_problem(client.get("/meshes/nope.stl"), 404, "not_found", detail="no mesh 'nope.stl'")


def test_upload_then_use_in_a_scene(client: TestClient) -> None:
    data = cube_stl(1.0)
    response = client.post("/meshes", files={"file": ("cube.stl", data, "application/octet-stream")})
    assert response.status_code == 201
    mesh = response.json()
    assert mesh["kind"] == "uploaded" and mesh["triangles"] == 12 and mesh["watertight"] is True
    assert mesh["name"] == "cube.stl" and mesh["file_type"] == "stl"
    assert np.allclose(mesh["bounds"], [[-0.5] * 3, [0.5] * 3])
    assert response.headers["location"] == f"/meshes/{mesh['id']}"
    assert client.get(f"/meshes/{mesh['id']}").json() == mesh
    assert mesh["id"] in [m["id"] for m in client.get("/meshes").json()]
    spec = slot_spec(obstacles=[{"id": "cube", "mesh": mesh["id"], "transform": translate(5, 2, 1)}])
    scene = client.post("/scenes", json=spec)
    assert scene.status_code == 201 and scene.json()["obstacles"][0]["source"] == mesh["id"]
    query = {"start": [1.0, 2.0, 1.0], "goal": [9.0, 2.0, 1.0]}
    plan = client.post(f"/scenes/{scene.json()['id']}/plans", json=query).json()
    check_plan(plan, spec, query, uploads={mesh["id"]: data})


def test_upload_with_explicit_format_and_name(client: TestClient) -> None:
    obj = (MESHES / "torus.obj").read_bytes()
    response = client.post("/meshes", files={"file": ("blob", obj)}, data={"file_type": "obj", "name": "ring"})
    assert response.status_code == 201 and response.json()["name"] == "ring" and response.json()["file_type"] == "obj"


HOSTILE = {
    "truncated binary STL": ("t.stl", cube_stl()[:200], "bad_mesh", "has no triangles"),
    "binary garbage": ("g.ply", bytes(range(256)) * 40, "bad_mesh", "could not be read as ply"),
    "text garbage": ("g.obj", b"this is not a mesh\n" * 20, "bad_mesh", "has no triangles"),
    "empty file": ("e.stl", b"", "bad_mesh", "the uploaded file is empty"),
    "zero-area triangles": ("z.stl", binary_stl(np.zeros((10, 3, 3))), "bad_mesh", "no triangle"),
    "unknown format": ("m.xyz", b"1 2 3", "bad_mesh", "mesh format 'xyz' is not one of"),
}


@pytest.mark.parametrize("case", list(HOSTILE))
def test_hostile_uploads(client: TestClient, case: str) -> None:
    filename, data, kind, detail = HOSTILE[case]
    assert_problem(client.post("/meshes", files={"file": (filename, data)}), 422, kind, detail=detail)
    assert [m for m in client.get("/meshes").json() if m["kind"] == "uploaded"] == []


def test_nan_coordinates_are_refused(client: TestClient) -> None:
    tri = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[np.nan, 0, 0], [1, 0, 0], [0, 1, 0]]])
    response = client.post("/meshes", files={"file": ("n.stl", binary_stl(tri))})
    assert_problem(response, 422, "bad_mesh", detail="mesh 'n.stl' has 1 vertices with NaN or infinite coordinates")


def test_missing_file_field(client: TestClient) -> None:
    assert_problem(client.post("/meshes", data={"name": "x"}), 422, "validation_error", detail="body.file")


def test_over_the_upload_limit_is_413(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path, max_upload_bytes=500, max_json_bytes=700))) as client:
        body = assert_problem(client.post("/meshes", files={"file": ("c.stl", cube_stl())}), 413, "payload_too_large")
        assert body["limit"] == 500 and "over the limit of 500" in body["detail"]

        def chunks() -> Iterator[bytes]:  # no Content-Length: the body is counted as it streams in
            for _ in range(10):
                yield b"x" * 500

        streamed = client.post("/scenes", content=chunks(), headers={"content-type": "application/json"})
        streamed_body = assert_problem(
            streamed, 413, "payload_too_large", detail="over the limit of 700"
        )  # JSON's own limit
        assert streamed_body["limit"] == 700 and streamed.headers["connection"] == "close"
        assert client.get("/meshes").json()[-1]["kind"] == "bundled"


def test_triangle_limit(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path, max_triangles=10))) as client:
        body = assert_problem(
            client.post("/meshes", files={"file": ("c.stl", cube_stl())}), 422, "limit_exceeded", detail="12 triangles"
        )
        assert body["limit"] == 10


@pytest.mark.slow
def test_a_million_tiny_triangles_within_the_limit(client: TestClient) -> None:
    """1M disjoint triangles of side 1e-3 (a 50 MB binary STL): accepted, counted, nothing else breaks."""
    rng = np.random.default_rng(7)
    corners = rng.uniform(0, 10, size=(1_000_000, 1, 3))
    tri = corners + np.array([[0, 0, 0], [1e-3, 0, 0], [0, 1e-3, 0]])
    response = client.post("/meshes", files={"file": ("dust.stl", binary_stl(tri))})
    assert response.status_code == 201, response.text
    assert response.json()["triangles"] == 1_000_000 and response.json()["watertight"] is False
    assert client.get("/health").status_code == 200
