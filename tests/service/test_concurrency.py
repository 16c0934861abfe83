"""Parallel requests: every plan succeeds with a valid path; the event loop stays free."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

from fastapi.testclient import TestClient
from service_helpers import SLOT_SPEC, check_plan


def test_parallel_plans_all_succeed(client: TestClient, slot_scene: dict) -> None:
    url = f"/scenes/{slot_scene['id']}/plans"
    queries = [
        {
            "start": [1.0, 0.5 + 0.25 * k, 1.0],
            "goal": [9.0, 3.5 - 0.25 * k, 0.5 + 0.1 * k],
            "mode": ("zone", "shortest", "skeleton")[k % 3],
        }
        for k in range(12)
    ]
    with ThreadPoolExecutor(max_workers=8) as pool:
        responses = list(pool.map(lambda q: client.post(url, json=q), queries))
    assert [r.status_code for r in responses] == [201] * len(queries)
    for query, response in zip(queries, responses, strict=True):
        check_plan(response.json(), SLOT_SPEC, query)
    assert len({r.json()["id"] for r in responses}) == len(queries)
    assert len(client.get(url).json()) == len(queries)


def test_parallel_changes_make_consecutive_versions(client: TestClient, slot_scene: dict) -> None:
    """Concurrent re-weights each either make the next version or get 409; none is lost silently."""
    sid = slot_scene["id"]
    with ThreadPoolExecutor(max_workers=4) as pool:
        responses = list(
            pool.map(lambda w: client.patch(f"/scenes/{sid}/obstacles/left", json={"weight": w}), [1.5, 2.0, 2.5, 3.0])
        )
    codes = [r.status_code for r in responses]
    assert set(codes) <= {200, 409} and 200 in codes
    accepted = [r.json()["version"] for r in responses if r.status_code == 200]
    versions = client.get(f"/scenes/{sid}/versions").json()
    assert len(versions) == 1 + len(accepted) == client.get(f"/scenes/{sid}").json()["version"]
    for r in responses:
        if r.status_code == 409:
            assert r.json()["kind"] == "conflict"
