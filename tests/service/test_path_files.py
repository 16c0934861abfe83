"""``GET /scenes/{id}/plans/{pid}/path``: a stored plan's path as a file, in each format, with its errors."""

from __future__ import annotations

import csv
import io
from typing import Any

import numpy as np
import pytest
import trimesh
from fastapi.testclient import TestClient
from service_helpers import SLOT_QUERY, assert_problem

from rfvol.path_export import FORMATS, resample


@pytest.fixture
def plan(client: TestClient, slot_scene: dict[str, Any]) -> dict[str, Any]:
    response = client.post(f"/scenes/{slot_scene['id']}/plans", json=SLOT_QUERY)
    assert response.status_code == 201, response.text
    return dict(response.json())


@pytest.mark.parametrize("fmt", sorted(FORMATS))
def test_each_format_comes_with_its_type_and_a_filename(client: TestClient, plan: dict[str, Any], fmt: str) -> None:
    response = client.get(f"/scenes/{plan['scene_id']}/plans/{plan['id']}/path", params={"format": fmt})
    media, extension = FORMATS[fmt]
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].split(";")[0] == media
    assert response.headers["content-disposition"] == f'attachment; filename="{plan["id"]}.{extension}"'
    path = np.array(plan["path"])
    if fmt == "csv":
        rows = list(csv.reader(io.StringIO(response.text)))
        assert rows[0] == ["x", "y", "z"] and np.array_equal(np.array(rows[1:], dtype=float), path)
    elif fmt == "json":
        assert np.array_equal(np.array(response.json()["path"]), path)
    elif fmt == "ompl":
        states = np.array([line.split() for line in response.text.splitlines()], dtype=float)
        assert np.array_equal(states[:, :3], path) and np.all(states[:, 3:] == [0, 0, 0, 1])
    else:
        loaded = trimesh.load(io.BytesIO(response.content), file_type=fmt)
        line = loaded if isinstance(loaded, trimesh.path.Path3D) else next(iter(loaded.geometry.values()))  # type: ignore[attr-defined]
        points = line.vertices[line.entities[0].points]
        points = points[np.concatenate([[True], np.any(np.diff(points, axis=0) != 0, axis=1)])]
        np.testing.assert_allclose(points, path, rtol=1e-7, atol=1e-6)


def test_spacing_resamples_the_path_evenly(client: TestClient, plan: dict[str, Any]) -> None:
    response = client.get(
        f"/scenes/{plan['scene_id']}/plans/{plan['id']}/path", params={"format": "json", "spacing": 0.5}
    )
    assert response.status_code == 200
    assert np.array_equal(np.array(response.json()["path"]), resample(np.array(plan["path"]), 0.5))


def test_an_unknown_plan_format_or_spacing_is_a_clear_error(client: TestClient, plan: dict[str, Any]) -> None:
    base = f"/scenes/{plan['scene_id']}/plans"
    assert_problem(client.get(f"{base}/plan_nope/path"), 404, "not_found", detail="has no plan 'plan_nope'")
    path = f"{base}/{plan['id']}/path"
    assert_problem(
        client.get(path, params={"format": "obj"}),
        422,
        "validation_error",
        detail="query.format: Input should be 'json', 'csv', 'ply', 'glb' or 'ompl'",
    )
    assert_problem(
        client.get(path, params={"spacing": 0}),
        422,
        "validation_error",
        detail="query.spacing: Input should be greater than 0",
    )
    too_fine = assert_problem(
        client.get(path, params={"spacing": 1e-9}), 422, "invalid_parameter", detail="spacing 1e-09 would make"
    )
    assert "at most 1000000" in too_fine["detail"]
