"""``POST /scenes/{id}/plans`` with ``alternatives``: certified paths in distinct homotopy classes, stored and read back."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from scenes import pillar_windings, pillars_spec
from service_helpers import SLOT_QUERY, assert_problem, check_plan, wait_ready

SPEC = pillars_spec()
QUERY = {"start": [0.5, 0.5, 1.5], "goal": [7.5, 5.5, 1.5], "radius": 0.1, "alternatives": 4}


def test_alternatives_come_back_certified_in_distinct_classes_and_are_stored(client: TestClient) -> None:
    scene = client.post("/scenes", json=SPEC).json()
    wait_ready(client, scene["id"])
    response = client.post(f"/scenes/{scene['id']}/plans", json=QUERY)
    assert response.status_code == 201, response.text
    plan = response.json()
    assert len(plan["alternatives"]) == 4 and plan["path"] == plan["alternatives"][0]["path"]
    for alternative in plan["alternatives"]:
        check_plan(alternative, SPEC, QUERY)
        assert alternative["passes"] and alternative["route"]
    assert len({pillar_windings(a["path"]) for a in plan["alternatives"]}) == 4
    lengths = [a["length"] for a in plan["alternatives"]]
    assert lengths == sorted(lengths)
    stored = client.get(f"/scenes/{scene['id']}/plans/{plan['id']}").json()
    assert stored["alternatives"] == plan["alternatives"]
    single = client.post(f"/scenes/{scene['id']}/plans", json={**QUERY, "alternatives": 1}).json()
    assert single["alternatives"] == []


@pytest.mark.parametrize(
    ("extra", "kind", "detail"),
    [
        ({"alternatives": 0}, "invalid_parameter", "alternatives must be an integer from 1 to 8, got 0"),
        ({"alternatives": 9}, "invalid_parameter", "alternatives must be an integer from 1 to 8, got 9"),
        (
            {"alternatives": 2, "via": [[5.0, 2.0, 1.0]]},
            "invalid_parameter",
            "alternatives (2) take a start and a goal only, got 1 via sites",
        ),
        ({"alternatives": "two"}, "validation_error", "body.alternatives"),
    ],
)
def test_alternatives_problems(client: TestClient, slot_scene: dict, extra: dict, kind: str, detail: str) -> None:
    body = assert_problem(
        client.post(f"/scenes/{slot_scene['id']}/plans", json={**SLOT_QUERY, **extra}), 422, kind, detail=detail
    )
    if kind == "invalid_parameter":
        assert body["parameter"] == "alternatives"
