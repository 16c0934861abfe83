"""``bounds_mode`` over HTTP: a scene whose bounds confine only the centre plans from a site on its face."""

from __future__ import annotations

from typing import Any, get_args

from fastapi.testclient import TestClient
from service_helpers import SLOT_SPEC, assert_problem

from rfvol.scene import BOUNDS_MODES
from service.schemas import BoundsMode

ON_THE_FACE = {"start": [0.0, 1.0, 1.0], "goal": [10.0, 3.0, 1.0]}


def _scene(client: TestClient, **changes: Any) -> Any:
    return client.post("/scenes", json={**SLOT_SPEC, **changes})


def test_centre_mode_plans_from_the_face_that_walls_refuse(client: TestClient) -> None:
    walls = _scene(client).json()
    assert_problem(
        client.post(f"/scenes/{walls['id']}/plans", json=ON_THE_FACE), 422, "point_blocked", detail="to the bounds"
    )
    created = _scene(client, bounds_mode="centre")
    assert created.status_code == 201, created.text
    planned = client.post(f"/scenes/{created.json()['id']}/plans", json=ON_THE_FACE)
    assert planned.status_code == 201, planned.text
    assert planned.json()["path"][0] == ON_THE_FACE["start"] and planned.json()["path"][-1] == ON_THE_FACE["goal"]


def test_an_unknown_bounds_mode_is_a_422_naming_it(client: TestClient) -> None:
    assert_problem(_scene(client, bounds_mode="center"), 422, "validation_error", detail="bounds_mode")


def test_the_geometry_names_the_bounds_mode_the_viewer_draws(client: TestClient) -> None:
    assert get_args(BoundsMode) == BOUNDS_MODES  # the schema's choices are the library's
    for mode in BOUNDS_MODES:
        scene = _scene(client, bounds_mode=mode).json()
        geometry = client.get(f"/scenes/{scene['id']}/geometry")
        assert geometry.status_code == 200 and geometry.json()["bounds_mode"] == mode
    default = _scene(client).json()
    assert client.get(f"/scenes/{default['id']}/geometry").json()["bounds_mode"] == "walls"
