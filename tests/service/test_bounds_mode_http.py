"""``bounds_mode`` over HTTP: a scene whose bounds confine only the centre plans from a site on its face."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient
from service_helpers import SLOT_SPEC, assert_problem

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
