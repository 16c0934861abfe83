"""``/scenes/{id}/plans``: every returned path is checked independently; every problem row."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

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
    registry_of,
    slot_spec,
    store_of,
)

from rfvol.options import OPTION_FIELDS, PlanOptions, weights_key
from service.app import create_app
from service.schemas import PlanRequest


def test_plan_returns_a_free_path_through_the_slot(client: TestClient, slot_scene: dict) -> None:
    response = client.post(f"/scenes/{slot_scene['id']}/plans", json=SLOT_QUERY)
    assert response.status_code == 201 and response.headers["content-type"] == "application/json"
    plan = response.json()
    assert response.headers["location"] == f"/scenes/{slot_scene['id']}/plans/{plan['id']}"
    assert plan["scene_id"] == slot_scene["id"] and plan["version"] == 1
    clearance = check_plan(plan, SLOT_SPEC, SLOT_QUERY)
    assert clearance >= plan["min_clearance"] - 0.25 / 4  # rfvol's own figure is sampled at h/4
    # the only way through is the slot: 1.5 < y < 2.5 where the path crosses x = 5
    path = np.asarray(plan["path"])
    crossing = next(k for k in range(len(path) - 1) if path[k, 0] <= 5 <= path[k + 1, 0])
    a, b = path[crossing], path[crossing + 1]
    y = a[1] + (5 - a[0]) / (b[0] - a[0]) * (b[1] - a[1]) if b[0] != a[0] else a[1]
    assert 1.5 < y < 2.5
    for key in (
        "voxel_path",
        "zone_fraction",
        "timings",
        "legs",
        "mode",
        "alpha",
        "tau",
        "radius",
        "pitch",
        "shape",
        "settings",
    ):
        assert key in plan
    assert plan["mode"] == "zone" and plan["alpha"] == 0.9 and plan["timings"]["total"] > 0
    assert 0.0 <= plan["zone_fraction"] <= 1.0


@pytest.mark.parametrize("mode", ["zone", "skeleton", "shortest"])
def test_modes_with_a_ball_and_a_via_site(client: TestClient, slot_scene: dict, mode: str) -> None:
    query = {**SLOT_QUERY, "via": [[2.0, 3.0, 1.0]], "radius": 0.15, "mode": mode}
    plan = client.post(f"/scenes/{slot_scene['id']}/plans", json=query).json()
    check_plan(plan, SLOT_SPEC, query)
    path = np.asarray(plan["path"])
    assert np.min(np.linalg.norm(path - [2.0, 3.0, 1.0], axis=1)) < 1e-9  # the via site is a vertex
    assert len(plan["legs"]) == 2 and plan["mode"] == mode
    assert plan["alpha"] == (1.0 if mode == "skeleton" else 0.9)


def test_shortest_is_no_longer_than_zone(client: TestClient, slot_scene: dict) -> None:
    url = f"/scenes/{slot_scene['id']}/plans"
    zone = client.post(url, json=SLOT_QUERY).json()
    shortest = client.post(url, json={**SLOT_QUERY, "mode": "shortest"}).json()
    assert shortest["length"] <= zone["length"] + 1e-9


def test_weights_override_moves_the_path(client: TestClient) -> None:
    """Repelling the left half of the wall (λ < 1) pushes the crossing towards the right half."""
    spec = slot_spec(
        obstacles=[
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

    def crossing_y(weights: dict) -> float:
        plan = client.post(f"/scenes/{sid}/plans", json={**query, "weights": weights}).json()
        check_plan(plan, spec, query)
        assert plan["settings"]["weights"] == weights
        path = np.asarray(plan["voxel_path"])
        return float(path[np.argmin(np.abs(path[:, 0] - 5)), 1])

    plain, repelled = crossing_y({}), crossing_y({"left": 0.5})
    assert abs(plain - 2.0) <= 0.25  # the gap's mid-plane, within a voxel
    assert repelled > plain + 0.1


def test_stored_plans_are_read_back(client: TestClient, slot_scene: dict) -> None:
    url = f"/scenes/{slot_scene['id']}/plans"
    made = client.post(url, json=SLOT_QUERY).json()
    again = client.get(f"{url}/{made['id']}")
    assert again.status_code == 200 and again.json() == made
    listed = client.get(url).json()
    assert [p["id"] for p in listed] == [made["id"]]
    assert listed[0]["length"] == made["length"] and listed[0]["request"]["start"] == SLOT_QUERY["start"]
    assert_problem(client.get(f"{url}/plan_nope"), 404, "not_found", detail="has no plan 'plan_nope'")


@pytest.mark.parametrize(
    ("query", "kind", "detail", "fields"),
    [
        (
            {**SLOT_QUERY, "start": [5.0, 0.5, 1.0]},
            "point_blocked",
            "start [5.0, 0.5, 1.0] is blocked",
            {"obstacle": "left", "parameter": "start"},
        ),
        (
            {**SLOT_QUERY, "goal": [9.0, 3.7, 1.0], "radius": 0.5},
            "point_blocked",
            "goal [9.0, 3.7, 1.0] is blocked",
            {"radius": 0.5, "obstacle": None},
        ),
        (
            {**SLOT_QUERY, "goal": [11.0, 3.0, 1.0]},
            "point_outside_bounds",
            "goal [11.0, 3.0, 1.0] lies outside the bounds",
            {"parameter": "goal"},
        ),
        ({**SLOT_QUERY, "via": [[5.0, 2.0, 5.0]]}, "point_outside_bounds", "via[0]", {"parameter": "via[0]"}),
        (
            {**SLOT_QUERY, "radius": 0.6},
            "no_path",
            "no path on leg 0 (start → goal) for radius 0.6: they lie in different free components",
            {"leg": 0, "separated": True},
        ),
        ({**SLOT_QUERY, "radius": -1}, "invalid_parameter", "radius", {"parameter": "radius"}),
        (
            {**SLOT_QUERY, "weights": {"nope": 2.0}},
            "invalid_parameter",
            "weights name unknown obstacles ['nope']",
            {"parameter": "weights"},
        ),
        ({**SLOT_QUERY, "weights": {"left": -2.0}}, "invalid_parameter", "weights['left']", {}),
        ({**SLOT_QUERY, "alpha": 1.5}, "invalid_parameter", "alpha", {"parameter": "alpha"}),
        ({**SLOT_QUERY, "outside_penalty": 0.5}, "invalid_parameter", "outside_penalty must be >= 1", {}),
        (
            {**SLOT_QUERY, "clearance_cap": 0.5},
            "invalid_parameter",
            "clearance_cap must be a finite number >= 1, got 0.5",
            {"parameter": "clearance_cap"},
        ),
        ({**SLOT_QUERY, "mode": "fastest"}, "validation_error", "body.mode", {}),
        ({"start": [1, 1], "goal": [9, 3, 1]}, "validation_error", "body.start", {}),
        ({**SLOT_QUERY, "speed": 3}, "validation_error", "body.speed: Extra inputs are not permitted", {}),
    ],
)
def test_plan_problems(client: TestClient, slot_scene: dict, query: dict, kind: str, detail: str, fields: dict) -> None:
    body = assert_problem(client.post(f"/scenes/{slot_scene['id']}/plans", json=query), 422, kind, detail=detail)
    for key, value in fields.items():
        assert body[key] == value


def test_plan_request_defaults_are_the_options() -> None:
    """A request that leaves an option out plans as the library's own default does; the schema states its ranges."""
    properties = PlanRequest.model_json_schema()["properties"]
    for option in OPTION_FIELDS:
        default = PlanRequest.model_fields[option.name].get_default(call_default_factory=True)
        assert (weights_key(default) if option.name == "weights" else default) == option.default, option.name
        schema = properties[option.name]
        assert schema.get("minimum") == option.minimum and schema.get("maximum") == option.maximum, option.name
        assert schema["description"] == option.description
        assert schema.get("enum") == (list(option.choices) if option.choices is not None else None), option.name
    assert PlanRequest(start=[1.0, 1.0, 1.0], goal=[9.0, 3.0, 1.0]).to_options() == PlanOptions()


def test_blocked_point_reports_its_clearance(client: TestClient, slot_scene: dict) -> None:
    body = client.post(f"/scenes/{slot_scene['id']}/plans", json={**SLOT_QUERY, "start": [5.0, 0.5, 1.0]}).json()
    assert body["clearance"] == pytest.approx(-0.2, abs=1e-6)  # 0.2 deep inside the 0.4-thick wall
    assert body["radius"] == 0.0


def test_plan_on_unknown_scene(client: TestClient) -> None:
    assert_problem(
        client.post("/scenes/scene_nope/plans", json=SLOT_QUERY), 404, "not_found", detail="no scene 'scene_nope'"
    )


def test_plan_while_building_is_409_with_retry(tmp_path: Path) -> None:
    settings = make_settings(tmp_path, sync_build_voxels=0, backend="reference")
    with TestClient(create_app(settings)) as client:
        sid = client.post("/scenes", json=slot_spec(resolution=160)).json()["id"]
        response = client.post(f"/scenes/{sid}/plans", json=SLOT_QUERY)
        body = assert_problem(response, 409, "scene_not_ready", detail="is building")
        assert body["scene_status"] == "building" and response.headers["retry-after"] == "2"
        client.delete(f"/scenes/{sid}")


def test_via_limit(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path, max_via=2))) as client:
        sid = client.post("/scenes", json=SLOT_SPEC).json()["id"]
        via = [[2.0, 1.0, 1.0], [2.0, 2.0, 1.0], [2.0, 3.0, 1.0]]
        body = assert_problem(
            client.post(f"/scenes/{sid}/plans", json={**SLOT_QUERY, "via": via}),
            422,
            "limit_exceeded",
            detail="at most 2 via sites, got 3",
        )
        assert body["limit"] == 2 and body["parameter"] == "via"
        assert client.post(f"/scenes/{sid}/plans", json={**SLOT_QUERY, "via": via[:2]}).status_code == 201


def test_plans_on_an_evicted_scene_share_one_rebuild(tmp_path: Path) -> None:
    """Only one scene fits in memory; concurrent plans on the evicted one all wait for the same rebuild."""
    with TestClient(create_app(make_settings(tmp_path, loaded_scenes=1))) as client:
        first = client.post("/scenes", json=SLOT_SPEC).json()["id"]
        second = client.post("/scenes", json=slot_spec(name="other")).json()["id"]
        assert client.get(f"/scenes/{first}").json()["loaded"] is False
        with ThreadPoolExecutor(max_workers=4) as pool:
            responses = list(pool.map(lambda _: client.post(f"/scenes/{first}/plans", json=SLOT_QUERY), range(4)))
        assert [r.status_code for r in responses] == [201] * 4, [r.text[:200] for r in responses]
        for response in responses:
            check_plan(response.json(), SLOT_SPEC, SLOT_QUERY)
        assert client.get(f"/scenes/{first}").json()["loaded"] is True
        assert client.get(f"/scenes/{second}").json()["loaded"] is False


def test_plan_request_fields_are_the_plan_options() -> None:
    """The body is the sites and the number of alternatives, then every option of PlanOptions in order: none left out, none added."""
    expected = ["start", "goal", "via", "alternatives", *(option.name for option in OPTION_FIELDS)]
    assert list(PlanRequest.model_fields) == expected
    request = PlanRequest.model_validate(
        {**SLOT_QUERY, "radius": 0.1, "mode": "shortest", "weights": {"left": 2.0}, "smooth": False}
    )
    assert request.to_options() == PlanOptions(radius=0.1, mode="shortest", weights=(("left", 2.0),), smooth=False)


def test_scene_deleted_while_planning_is_404(
    client: TestClient, slot_scene: dict, monkeypatch: pytest.MonkeyPatch
) -> None:
    registry, store = registry_of(client), store_of(client)
    real_run = registry.run

    def run_then_delete(work: Callable[[], Any]) -> Any:
        result = real_run(work)
        store.delete_scene(slot_scene["id"])
        return result

    monkeypatch.setattr(registry, "run", run_then_delete)
    response = client.post(f"/scenes/{slot_scene['id']}/plans", json=SLOT_QUERY)
    assert_problem(response, 404, "not_found", detail="was deleted while the plan was computed")
