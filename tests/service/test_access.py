"""API key and CORS, from settings."""

from __future__ import annotations

from pathlib import Path

from fastapi.testclient import TestClient
from service_helpers import SLOT_SPEC, assert_problem, make_settings

from service.app import create_app


def test_api_key_guards_everything_but_health(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path, api_key="s3cret"))) as client:
        assert client.get("/health").status_code == 200
        missing = assert_problem(client.get("/scenes"), 401, "unauthorized", detail="needs header X-API-Key")
        assert "wrong" not in missing["detail"]
        wrong = client.post("/scenes", json=SLOT_SPEC, headers={"X-API-Key": "guess"})
        assert_problem(wrong, 401, "unauthorized", detail="the key given is wrong")
        assert wrong.headers["www-authenticate"] == "ApiKey"
        assert client.get("/scenes", headers={"X-API-Key": "guess"}).status_code == 401
        good = client.post("/scenes", json=SLOT_SPEC, headers={"X-API-Key": "s3cret"})
        assert good.status_code == 201
        assert len(client.get("/scenes", headers={"X-API-Key": "s3cret"}).json()) == 1


def test_no_key_configured_means_open(client: TestClient) -> None:
    assert client.get("/scenes").status_code == 200


def test_cors_origins(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path, cors_origins=["https://app.example"]))) as client:
        allowed = client.options(
            "/scenes", headers={"Origin": "https://app.example", "Access-Control-Request-Method": "POST"}
        )
        assert allowed.status_code == 200 and allowed.headers["access-control-allow-origin"] == "https://app.example"
        other = client.get("/health", headers={"Origin": "https://evil.example"})
        assert "access-control-allow-origin" not in other.headers


def test_cors_off_by_default(client: TestClient) -> None:
    response = client.get("/health", headers={"Origin": "https://app.example"})
    assert "access-control-allow-origin" not in response.headers


def test_problem_types_are_documented(client: TestClient) -> None:
    kinds = client.get("/problems").json()
    assert kinds["point_blocked"] == {"status": 422, "title": "A site is too close to an obstacle"}
    assert kinds["payload_too_large"]["status"] == 413 and kinds["not_found"]["status"] == 404
    assert client.get("/problems/no_path").json() == {
        "kind": "no_path",
        "status": 422,
        "title": "No collision-free path",
    }
    assert_problem(client.get("/problems/nope"), 404, "not_found")
