"""Service test helpers: settings on a fresh database, the app's parts, scene specs, problem and path checks."""

from __future__ import annotations

import atexit
import copy
import os
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh
from checker import check_path
from conftest import MESHES
from fastapi import FastAPI
from fastapi.testclient import TestClient
from postgres_server import PostgresServer, postgres_binaries
from scenes import translate

from service.app import create_app
from service.catalogue import MeshCatalogue
from service.config import Settings
from service.registry import Registry
from service.store import Store

PROBLEM = "application/problem+json"

SLOT_SPEC: dict[str, Any] = {
    "name": "slot",
    "bounds": [[0, 0, 0], [10, 4, 2]],
    "resolution": 40,
    "obstacles": [
        {"id": "left", "primitive": {"type": "box", "extents": [0.4, 1.5, 2.2]}, "transform": translate(5, 0.75, 1)},
        {"id": "right", "primitive": {"type": "box", "extents": [0.4, 1.5, 2.2]}, "transform": translate(5, 3.25, 1)},
    ],
}
"""A 10 × 4 × 2 box cut at x = 5 by a wall with a slot 1.5 < y < 2.5 (40 × 16 × 8 voxels)."""

SLOT_QUERY: dict[str, Any] = {"start": [1.0, 1.0, 1.0], "goal": [9.0, 3.0, 1.0]}


def slot_spec(**changes: Any) -> dict[str, Any]:
    """A deep copy of :data:`SLOT_SPEC` with top-level keys replaced."""
    spec = copy.deepcopy(SLOT_SPEC)
    spec.update(changes)
    return spec


TEST_DATABASE = os.environ.get("RFVOL_TEST_DATABASE", "sqlite")
"""The store the service tests run on unless a test names one: ``sqlite`` (the default) or ``postgresql``
(``make test-postgresql``: each test gets a fresh database on one server started for the run)."""

_SHARED_SERVER: list[PostgresServer] = []
_DATABASES: dict[Path, str] = {}
"""The PostgreSQL database of each test's folder: settings made twice for one folder share it, as a file would."""


def shared_postgres_server() -> PostgresServer:
    """The run's one PostgreSQL server, started on first use and stopped when the run ends.

    Skipped where Debian's postgresql is missing, except in CI (whose set-up installs it) and
    under ``RFVOL_TEST_DATABASE=postgresql``, where its absence fails.
    """
    if not _SHARED_SERVER:
        binaries = postgres_binaries()
        if binaries is None:
            reason = "no PostgreSQL server binaries: run `sudo apt-get install postgresql` (.ci/setup does as root)"
            if os.environ.get("CI") or TEST_DATABASE == "postgresql":
                pytest.fail(reason)
            pytest.skip(reason)
        _SHARED_SERVER.append(PostgresServer(binaries))
        atexit.register(_SHARED_SERVER[0].close)
    return _SHARED_SERVER[0]


def _postgresql_database(tmp_path: Path) -> str:
    if tmp_path not in _DATABASES:
        _DATABASES[tmp_path] = shared_postgres_server().database()
    return _DATABASES[tmp_path]


def make_settings(tmp_path: Path, **changes: Any) -> Settings:
    """Settings on a fresh database unless ``database`` is given: SQLite in ``tmp_path``, or PostgreSQL (above)."""
    if "database" not in changes:
        if TEST_DATABASE == "postgresql":
            changes["database"] = _postgresql_database(tmp_path)
        else:
            changes["database"] = str(tmp_path / "rfvol.sqlite3")
    return Settings(**changes)


def _app(client: TestClient) -> FastAPI:
    assert isinstance(client.app, FastAPI)
    return client.app


def store_of(client: TestClient) -> Store:
    """The store of the running app a client talks to."""
    store: Store = _app(client).state.store
    return store


def catalogue_of(client: TestClient) -> MeshCatalogue:
    """The mesh catalogue of the running app a client talks to."""
    catalogue: MeshCatalogue = _app(client).state.catalogue
    return catalogue


def registry_of(client: TestClient) -> Registry:
    """The registry (planners, build queue, pools) of the running app a client talks to."""
    registry: Registry = _app(client).state.registry
    return registry


@pytest.fixture(scope="session")
def postgres_server() -> PostgresServer:
    """A real PostgreSQL server for the session: :func:`shared_postgres_server`."""
    return shared_postgres_server()


@pytest.fixture(params=["sqlite", "postgresql"])
def database(request: pytest.FixtureRequest, tmp_path: Path) -> str:
    """``RFVOL_DATABASE`` for each store: a SQLite file in ``tmp_path``, or a fresh PostgreSQL database."""
    if request.param == "sqlite":
        return str(tmp_path / "rfvol.sqlite3")
    server: PostgresServer = request.getfixturevalue("postgres_server")
    return server.database()


@pytest.fixture
def settings(tmp_path: Path) -> Settings:
    return make_settings(tmp_path)


@pytest.fixture
def client(settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(settings)) as test_client:
        yield test_client


@pytest.fixture
def slot_scene(client: TestClient) -> dict[str, Any]:
    """The slot scene, created and ready."""
    response = client.post("/scenes", json=SLOT_SPEC)
    assert response.status_code == 201, response.text
    return dict(response.json())


def assert_problem(response: Any, status: int, kind: str, *, detail: str | None = None) -> dict[str, Any]:
    """Assert an RFC 9457 problem response; returns its body."""
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == PROBLEM
    body = dict(response.json())
    assert body["status"] == status
    assert body["kind"] == kind
    assert body["type"] == f"/problems/{kind}"
    assert isinstance(body["title"], str) and body["title"]
    assert body["instance"] == response.request.url.path
    if detail is not None:
        assert detail in body["detail"], body["detail"]
    return body


def spec_meshes(spec: Mapping[str, Any], uploads: Mapping[str, bytes] | None = None) -> list[trimesh.Trimesh]:
    """The obstacles of a scene spec placed in the world, built here with trimesh alone."""
    meshes = []
    for obstacle in spec.get("obstacles", []):
        if "primitive" in obstacle:
            p = obstacle["primitive"]
            if p["type"] == "box":
                mesh = trimesh.creation.box(extents=p["extents"])
            elif p["type"] == "sphere":
                mesh = trimesh.creation.icosphere(subdivisions=3, radius=p["radius"])
            else:
                mesh = trimesh.creation.cylinder(radius=p["radius"], height=p["height"])
        elif uploads is not None and obstacle["mesh"] in uploads:
            name = obstacle["mesh"]
            mesh = trimesh.load(trimesh.util.wrap_as_stream(uploads[name]), file_type="stl", force="mesh")
        else:
            mesh = trimesh.load(MESHES / obstacle["mesh"], force="mesh")
        mesh.apply_transform(np.asarray(obstacle.get("transform", np.eye(4)), dtype=float))
        meshes.append(mesh)
    return meshes


def check_plan(
    plan: Mapping[str, Any],
    spec: Mapping[str, Any],
    query: Mapping[str, Any],
    uploads: Mapping[str, bytes] | None = None,
) -> float:
    """Assert a plan body is a free path for the query's ball from start to goal; return its clearance."""
    path = np.asarray(plan["path"], dtype=float)
    assert np.allclose(path[0], query["start"]) and np.allclose(path[-1], query["goal"])
    radius = float(query.get("radius", 0.0))
    clearance = check_path(path, spec_meshes(spec, uploads), spec["bounds"], radius)
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    assert plan["length"] == pytest.approx(length, rel=1e-9)
    assert plan["min_clearance"] >= radius
    return clearance


def wait_ready(client: TestClient, scene_id: str, *, timeout: float = 60.0) -> dict[str, Any]:
    """Poll ``GET /scenes/{id}`` until it is no longer building; returns the last body."""
    deadline = time.monotonic() + timeout
    while True:
        body = dict(client.get(f"/scenes/{scene_id}").json())
        if body["status"] != "building":
            return body
        assert time.monotonic() < deadline, f"scene {scene_id} still building after {timeout} s: {body['stage']}"
        time.sleep(0.05)


def wait_idle(client: TestClient, *, timeout: float = 60.0) -> None:
    """Poll ``/health`` until no build runs or waits."""
    deadline = time.monotonic() + timeout
    while True:
        health = client.get("/health").json()
        if health["builds_running"] == 0 and health["builds_queued"] == 0:
            return
        assert time.monotonic() < deadline, f"builds still pending after {timeout} s: {health}"
        time.sleep(0.05)
