"""Bounded fuzzing over the OpenAPI schema: nothing a client sends gives a 5xx or an undocumented answer.

Schemathesis generates requests for every operation from the app's own schema
(valid and invalid bodies, queries and paths); each is sent to a live app that
holds one real scene, so plan, slice and obstacle operations reach the library
and not only the 404 path. Every error must be an RFC 9457 problem.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, settings
from schemathesis.checks import content_type_conformance, response_schema_conformance, status_code_conformance
from service_helpers import PROBLEM, SLOT_SPEC, make_settings

from service.app import create_app
from service.config import Settings

schema = schemathesis.openapi.from_asgi("/openapi.json", create_app(Settings(database=":memory:")))

_REAL_SCENE = ("/plans", "/slices", "/roadmap", "/obstacles", "/versions")


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[TestClient, str]]:
    limits = {
        "max_voxels": 20_000,
        "sync_build_voxels": 20_000,
        "max_obstacles": 4,
        "max_upload_bytes": 200_000,
        "max_queued_builds": 2,
    }
    with TestClient(
        create_app(make_settings(tmp_path_factory.mktemp("fuzz"), **limits)), raise_server_exceptions=False
    ) as client:
        scene = client.post("/scenes", json=SLOT_SPEC)
        assert scene.status_code == 201
        yield client, scene.json()["id"]


@schema.parametrize()
@settings(
    max_examples=30,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.function_scoped_fixture],
)
def test_no_request_gives_a_server_error(case: schemathesis.Case, live: tuple[TestClient, str]) -> None:
    client, scene_id = live
    if "scene_id" in (case.path_parameters or {}) and any(part in case.path for part in _REAL_SCENE):
        case.path_parameters["scene_id"] = scene_id
    kwargs = case.as_transport_kwargs(base_url="http://testserver")
    kwargs.pop("cookies", None)  # the schema declares none; the client deprecates the argument
    if isinstance(kwargs.get("data"), bytes | str):
        kwargs["content"] = kwargs.pop("data")
    response = client.request(**kwargs, follow_redirects=False)  # a redirect is the answer documented
    assert response.status_code < 500, (
        f"{case.method} {case.formatted_path}: {response.status_code} {response.text[:500]}"
    )
    # every status and content type an operation answers is in its documentation
    try:
        response.request.read()  # a streamed (multipart) request body, for the checks' report
    except (AttributeError, TypeError):  # a fuzzed "file" that is no file: the report keeps no body
        response.request._content = b""
    case.validate_response(
        response, checks=[status_code_conformance, content_type_conformance, response_schema_conformance]
    )
    if response.status_code >= 400:
        assert response.headers["content-type"] == PROBLEM, response.text[:300]
        body = response.json()
        assert body["status"] == response.status_code and body["detail"]
