"""Hostile and careless input: limits before work, bounded caches, small work never behind big.

Each test pins one fix: it fails when the work it guards is done before the
limit (the expensive step is replaced by one that fails the test), when a cache
keeps more than its budget, or when a cheap request waits behind a blocked
expensive one.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh
from fastapi.testclient import TestClient
from scenes import translate
from service_helpers import SLOT_QUERY, SLOT_SPEC, assert_problem, catalogue_of, make_settings, slot_spec, store_of
from test_meshes import binary_stl, cube_stl

import service.bodies
import service.catalogue
import service.registry
import service.routes.drawing
from service.app import create_app
from service.store import open_store


def _fail(*_: Any, **__: Any) -> Any:
    raise AssertionError("this work should not have been done: a cheaper fact decides")


def _loose_triangles(count: int) -> bytes:
    rng = np.random.default_rng(3)
    corners = rng.uniform(0, 10, size=(count, 1, 3))
    return binary_stl(corners + np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]]))


# ------------------------------------------------------------- limits before work
def test_a_split_over_the_obstacle_limit_is_refused_before_splitting(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    with TestClient(create_app(make_settings(tmp_path, max_obstacles=4))) as client:
        mesh = client.post("/meshes", files={"file": ("dust.stl", _loose_triangles(2000))}).json()["id"]
        monkeypatch.setattr(trimesh.Trimesh, "split", _fail)
        spec = slot_spec(obstacles=[{"id": "dust", "mesh": mesh, "split": True}])
        body = assert_problem(client.post("/scenes", json=spec), 422, "limit_exceeded", detail="splits into 2000 parts")
        assert body["limit"] == 4 and body["parameter"] == "split"


def test_an_upload_over_the_triangle_limit_is_refused_from_its_header(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(service.catalogue, "load_mesh", _fail)
    faces = "\n".join(f"f {i + 1} {i + 2} {i + 3}" for i in range(50))
    obj = ("\n".join(f"v {i} {i % 3} {i % 5}" for i in range(60)) + "\n" + faces + "\n").encode()
    with TestClient(create_app(make_settings(tmp_path, max_triangles=40))) as client:
        for name, data in [("c.stl", _loose_triangles(41)), ("c.obj", obj)]:
            body = assert_problem(
                client.post("/meshes", files={"file": (name, data)}), 422, "limit_exceeded", detail="at least"
            )
            assert body["limit"] == 40
        assert store_of(client).meshes() == []  # nothing stored


def test_a_scene_over_the_triangle_limit_is_refused_from_stored_counts(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    with TestClient(create_app(make_settings(tmp_path, max_triangles=20))) as client:
        cube = client.post("/meshes", files={"file": ("c.stl", cube_stl())}).json()["id"]  # 12 triangles
        monkeypatch.setattr(catalogue_of(client), "resolve_mesh", _fail)
        spec = slot_spec(
            obstacles=[{"id": "a", "mesh": cube}, {"id": "b", "mesh": cube, "transform": translate(2, 2, 1)}]
        )
        assert_problem(client.post("/scenes", json=spec), 422, "limit_exceeded", detail="24 triangles in all")


def test_the_grid_is_checked_before_any_mesh_is_read(client: TestClient, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(catalogue_of(client), "resolve_mesh", _fail)
    spec = slot_spec(resolution=100_000, obstacles=[{"id": "wall", "mesh": "wall.stl"}])
    assert_problem(client.post("/scenes", json=spec), 422, "grid_too_large")


@pytest.mark.parametrize(
    ("obstacle", "detail"),
    [
        (
            {"primitive": {"type": "sphere", "radius": 0.5}, "transform": translate(1e308, 0, 0)},
            "translation must lie within",
        ),
        ({"primitive": {"type": "sphere", "radius": 1e12}}, "needs 0 < radius <= 1e+09"),
        ({"primitive": {"type": "box", "extents": [1, 1e12, 1]}}, "0 < each <= 1e+09"),
    ],
)
def test_numbers_entering_the_geometry_are_range_checked(client: TestClient, obstacle: dict, detail: str) -> None:
    spec = slot_spec(obstacles=[{"id": "far", **obstacle}])
    kind = "invalid_parameter" if "translation" in detail else "bad_scene"
    assert_problem(client.post("/scenes", json=spec), 422, kind, detail=detail)


def test_a_mesh_with_huge_coordinates_is_refused(client: TestClient) -> None:
    huge = np.array([[[0, 0, 0], [1e12, 0, 0], [0, 1, 0]]])
    assert_problem(
        client.post("/meshes", files={"file": ("far.stl", binary_stl(huge))}), 422, "bad_mesh", detail="beyond ±1e+09"
    )


# ------------------------------------------------------------- bodies and JSON
def test_a_request_without_the_key_is_refused_before_its_body_is_read(tmp_path: Path) -> None:
    sent = []

    def chunks() -> Iterator[bytes]:
        for _ in range(64):
            sent.append(1)
            yield b" " * 65536

    with TestClient(create_app(make_settings(tmp_path, api_key="sesame"))) as client:
        response = client.post("/scenes", content=chunks(), headers={"content-type": "application/json"})
        assert_problem(response, 401, "unauthorized", detail="needs header X-API-Key")
        assert len(sent) <= 1, f"{len(sent)} chunks of the body were read before the 401"
        wrong = client.post("/scenes", json=SLOT_SPEC, headers={"X-API-Key": "wrong"})
        assert_problem(wrong, 401, "unauthorized", detail="the key given is wrong")
        assert client.post("/scenes", json=SLOT_SPEC, headers={"X-API-Key": "sesame"}).status_code == 201
    sent.clear()
    behind_a_proxy = TestClient(create_app(make_settings(tmp_path, api_key="sesame")), root_path="/api")
    with behind_a_proxy as client:  # the path carries the root path: still refused before the body
        response = client.post("/api/scenes", content=chunks(), headers={"content-type": "application/json"})
        assert_problem(response, 401, "unauthorized", detail="needs header X-API-Key")
        assert len(sent) <= 1, f"{len(sent)} chunks of the body were read before the 401"


def test_a_json_body_over_its_own_limit_is_413(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path, max_json_bytes=1000))) as client:
        body = json.dumps(slot_spec(name="x" * 190, query={"note": "y" * 2000})).encode()
        response = client.post("/scenes", content=body, headers={"content-type": "application/json"})
        assert assert_problem(response, 413, "payload_too_large", detail="over the limit of 1000")["limit"] == 1000
        assert client.post("/meshes", files={"file": ("c.stl", cube_stl())}).status_code == 201  # uploads keep theirs
        # a second Content-Type saying multipart lends the JSON body no upload limit (Starlette reads the first)
        twice = [("content-type", "application/json"), ("content-type", "multipart/form-data; boundary=x")]
        lying = client.post("/scenes", content=body, headers=twice)
        assert_problem(lying, 413, "payload_too_large", detail="over the limit of 1000")


def test_large_bodies_are_parsed_off_the_event_loop(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    threads: list[bool] = []
    real = service.bodies.parse_json

    def recording(body: bytes, limit: int) -> Any:
        threads.append(threading.current_thread() is not loop_thread)
        return real(body, limit)

    monkeypatch.setattr(service.bodies, "parse_json", recording)
    with TestClient(create_app(make_settings(tmp_path, max_text_bytes=2**20))) as client:
        loop_thread = client.portal.call(threading.current_thread)  # type: ignore[union-attr]
        small = client.post("/scenes", json=SLOT_SPEC)
        large = client.post("/scenes", json=slot_spec(query={**SLOT_QUERY, "notes": ["z" * 1000] * 100}))
        assert small.status_code == 201 and large.status_code == 201, large.text
    assert threads == [False, True]  # the small one on the loop, the large one (over 64 KiB) on a worker


def test_free_text_is_capped(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path, max_text_bytes=1000))) as client:
        spec = slot_spec(query={**SLOT_QUERY, "note": "n" * 2000})
        body = assert_problem(client.post("/scenes", json=spec), 422, "limit_exceeded", detail="the scene's query is")
        assert body["parameter"] == "query" and body["limit"] == 1000
        assert client.post("/scenes", json=slot_spec(query={**SLOT_QUERY, "note": "n" * 500})).status_code == 201


def _nested(depth: int) -> Any:
    value: Any = 1
    for _ in range(depth - 1):
        value = {"a": value}
    return value


def test_deep_json_is_refused_at_input(client: TestClient, slot_scene: dict) -> None:
    assert client.post("/scenes", json=slot_spec(query=_nested(30))).status_code == 201  # 32 levels with the body's own
    deep = client.post("/scenes", json=slot_spec(query=_nested(500)))
    assert_problem(deep, 422, "validation_error", detail="more than 32 levels deep")
    abyss = client.post(
        "/scenes", content=b"[" * 100_000 + b"]" * 100_000, headers={"content-type": "application/json"}
    )
    assert_problem(abyss, 422, "validation_error", detail="more than 32 levels deep")
    assert_problem(
        client.post("/scenes", content=b'{"bounds": "\xff"}', headers={"content-type": "application/json"}),
        400,
        "bad_request",
    )


def test_changes_never_deep_copy_the_spec(client: TestClient, monkeypatch: pytest.MonkeyPatch) -> None:
    import copy

    scene = client.post("/scenes", json=slot_spec(query=_nested(31))).json()
    monkeypatch.setattr(copy, "deepcopy", _fail)
    sid = scene["id"]
    assert client.patch(f"/scenes/{sid}/obstacles/left", json={"weight": 2.0}).status_code == 200
    added = client.post(
        f"/scenes/{sid}/obstacles",
        json={"id": "ball", "primitive": {"type": "sphere", "radius": 0.3}, "transform": translate(2, 2, 1)},
    )
    assert added.status_code == 201
    assert client.delete(f"/scenes/{sid}/obstacles/ball").status_code == 200
    assert client.get(f"/scenes/{sid}").json()["spec"]["query"] == _nested(31)


# ------------------------------------------------------------- storage and caches
def test_unchanged_spec_values_are_stored_once(tmp_path: Path) -> None:
    settings = make_settings(tmp_path)
    query = {**SLOT_QUERY, "note": "q" * 20_000}
    with TestClient(create_app(settings)) as client:
        sid = client.post("/scenes", json=slot_spec(query=query)).json()["id"]
        for weight in (2.0, 3.0, 4.0):
            assert client.patch(f"/scenes/{sid}/obstacles/left", json={"weight": weight}).status_code == 200
    store = open_store(settings.database)  # the tables themselves, on either database
    copies = store._read("SELECT COUNT(*) AS n FROM spec_parts WHERE body LIKE '%qqqq%'")[0]["n"]
    lists = store._read("SELECT COUNT(*) AS n FROM spec_parts WHERE body LIKE '[{%'")[0]["n"]
    store.close()
    assert copies == 1 and lists == 4  # the query once; one obstacle list per version
    with TestClient(create_app(settings)) as client:  # and every version reads back whole
        scene = client.get(f"/scenes/{sid}").json()
        assert scene["version"] == 4 and scene["spec"]["query"] == query
        assert [o["weight"] for o in scene["spec"]["obstacles"] if o["id"] == "left"] == [4.0]


def test_listing_after_a_restart_reads_no_mesh(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    settings = make_settings(tmp_path)
    with TestClient(create_app(settings)) as client:
        cube = client.post("/meshes", files={"file": ("c.stl", cube_stl())}).json()["id"]
        spec = slot_spec(
            obstacles=[*SLOT_SPEC["obstacles"], {"id": "cube", "mesh": cube, "transform": translate(2, 2, 1)}]
        )
        created = client.post("/scenes", json=spec).json()
    with monkeypatch.context() as no_mesh:
        no_mesh.setattr(service.catalogue.MeshCatalogue, "resolve_mesh", _fail)
        no_mesh.setattr(service.catalogue, "load_mesh", _fail)
        with TestClient(create_app(settings)) as client:  # starting reads no mesh either
            listed = client.get("/scenes").json()
            assert [s["obstacles"] for s in listed] == [created["obstacles"]] and listed[0]["shape"] == created["shape"]
            no_mesh.undo()  # listing meshes reads the bundled files (for their facts), never an upload's
            queries: list[str] = []
            with store_of(client).traced(queries.append):
                assert client.get("/meshes").json()[-1]["id"] == cube
            assert queries and not [q for q in queries if "meshes" in q and "data" in q], (
                queries
            )  # no file read to list


def test_a_bundled_file_that_does_not_load_is_listed_as_unreadable(tmp_path: Path) -> None:
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    (meshes / "broken.stl").write_bytes(b"")
    (meshes / "cube.stl").write_bytes(cube_stl())
    with TestClient(create_app(make_settings(tmp_path, meshes_dir=meshes))) as client:
        listed = client.get("/meshes")
        assert listed.status_code == 200
        broken, cube = listed.json()
        assert broken["id"] == "broken.stl" and broken["readable"] is False and "broken.stl" in broken["error"]
        assert broken["triangles"] is None and broken["bounds"] is None
        assert (
            cube["id"] == "cube.stl" and cube["readable"] is True and cube["triangles"] == 12 and cube["error"] is None
        )
        assert client.get("/meshes/broken.stl").json()["readable"] is False


def test_planners_are_evicted_by_bytes_and_health_says_what_is_held(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path, loaded_bytes=1, loaded_scenes=8))) as client:
        first = client.post("/scenes", json=SLOT_SPEC).json()["id"]
        second = client.post("/scenes", json=slot_spec(name="second")).json()["id"]
        assert client.get(f"/scenes/{first}").json()["loaded"] is False  # over the budget: freed
        assert client.get(f"/scenes/{second}").json()["loaded"] is True  # the newest stays
        caches = client.get("/health").json()["caches"]
        assert (
            caches["planners"]["entries"] == 1
            and caches["planners"]["bytes"] > 1_000
            and caches["planners"]["max_bytes"] == 1
        )
        assert set(caches) == {"planners", "meshes", "scenes", "facts"}
        for cache in caches.values():
            assert cache["bytes"] <= cache["max_bytes"] or cache is caches["planners"]


def test_stored_plans_are_trimmed_to_the_newest(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path, plans_kept=2))) as client:
        sid = client.post("/scenes", json=SLOT_SPEC).json()["id"]
        ids = [
            client.post(f"/scenes/{sid}/plans", json={**SLOT_QUERY, "radius": r}).json()["id"] for r in (0.0, 0.05, 0.1)
        ]
        listed = [p["id"] for p in client.get(f"/scenes/{sid}/plans").json()]
        assert listed == [ids[2], ids[1]]
        assert_problem(client.get(f"/scenes/{sid}/plans/{ids[0]}"), 404, "not_found")


# ------------------------------------------------------------- small work never behind big
def test_a_small_scene_builds_while_a_large_build_holds_the_build_thread(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    release, started = threading.Event(), threading.Event()
    real = service.registry.Planner

    def planner(scene: Any, **kwargs: Any) -> Any:
        if scene.name == "big":
            started.set()
            assert release.wait(60)
        return real(scene, **kwargs)

    monkeypatch.setattr(service.registry, "Planner", planner)
    settings = make_settings(tmp_path, max_builds=1, sync_build_voxels=6000)
    with TestClient(create_app(settings)) as client:
        try:
            big = client.post("/scenes", json=slot_spec(name="big", resolution=60))
            assert big.status_code == 202 and started.wait(30)
            small = client.post("/scenes", json=slot_spec(name="small", resolution=40))  # 5120 voxels
            assert small.status_code == 201 and small.json()["status"] == "ready"
            assert client.get(f"/scenes/{big.json()['id']}").json()["status"] == "building"
        finally:
            release.set()


def test_drawings_have_their_own_bounded_pool(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    release, started = threading.Event(), threading.Event()
    real = service.routes.drawing.render_scene

    def blocked(*args: Any, **kwargs: Any) -> Any:
        started.set()
        assert release.wait(60)
        return real(*args, **kwargs)

    monkeypatch.setattr(service.routes.drawing, "render_scene", blocked)
    with TestClient(create_app(make_settings(tmp_path, render_workers=1, max_queued_renders=0))) as client:
        sid = client.post("/scenes", json=SLOT_SPEC).json()["id"]
        first: list[Any] = []
        drawing = threading.Thread(
            target=lambda: first.append(client.get(f"/scenes/{sid}/snapshot.png?width=32&height=32"))
        )
        drawing.start()
        try:
            assert started.wait(30)
            assert_problem(client.get(f"/scenes/{sid}/snapshot.png"), 503, "busy", detail="drawings are under way")
            assert client.get(f"/scenes/{sid}/versions").status_code == 200  # cheap requests still answered
            assert client.get("/health").json()["drawings"] == 1
        finally:
            release.set()
            drawing.join(60)
        assert first[0].status_code == 200 and first[0].headers["content-type"] == "image/png"


# ------------------------------------------------------------- the documentation
def test_every_operation_documents_its_errors_as_problems(client: TestClient) -> None:
    schema = client.get("/openapi.json").json()
    for path, operations in schema["paths"].items():
        for method, operation in operations.items():
            errors = {code: answer for code, answer in operation["responses"].items() if code.startswith(("4", "5"))}
            assert "422" in errors or path in ("/health", "/problems", "/viewer", "/viewer/palette.json"), (
                method,
                path,
            )  # no parameters
            for code, answer in errors.items():
                if (path, code) == ("/viewer", "503"):  # the page says in HTML which assets to install
                    assert list(answer["content"]) == ["text/html"]
                    continue
                assert code in ("400", "401", "404", "409", "413", "422", "503"), (method, path, code)
                assert list(answer["content"]) == ["application/problem+json"], (method, path, code)
                assert answer["content"]["application/problem+json"]["schema"]["required"] == [
                    "type",
                    "title",
                    "status",
                    "detail",
                    "instance",
                    "kind",
                ]
            if path.startswith(("/meshes", "/scenes")) and not path.endswith("/view"):
                assert "401" in errors, (method, path)
            if operation.get("requestBody"):
                assert {"400", "413"} <= set(errors), (method, path)
    patch = schema["components"]["schemas"]["ObstaclePatch"]
    assert patch["minProperties"] == 1 and patch["not"] == {"required": ["weight", "angle"]}
    plan = schema["components"]["schemas"]["PlanRequest"]["properties"]
    assert (
        plan["radius"]["minimum"] == 0
        and plan["clearance_cap"]["minimum"] == 1
        and plan["bottleneck_fraction"]["maximum"] == 1
    )
    index = next(p for p in schema["paths"]["/scenes/{scene_id}/slices"]["get"]["parameters"] if p["name"] == "index")
    assert index["schema"]["minimum"] == 0
    links = schema["paths"]["/scenes"]["post"]["responses"]["201"]["links"]
    assert {link["parameters"]["scene_id"] for link in links.values()} == {"$response.body#/id"} and len(links) >= 10


def test_method_not_allowed_and_options_list_every_method_of_the_path(client: TestClient, slot_scene: dict) -> None:
    sid = slot_scene["id"]
    cases = {
        "/scenes": "GET, HEAD, OPTIONS, POST",
        f"/scenes/{sid}": "DELETE, GET, HEAD, OPTIONS",
        f"/scenes/{sid}/obstacles": "GET, HEAD, OPTIONS, POST",
        f"/scenes/{sid}/obstacles/left": "DELETE, OPTIONS, PATCH",
        "/meshes": "GET, HEAD, OPTIONS, POST",
        f"/scenes/{sid}/plans": "GET, HEAD, OPTIONS, POST",
    }
    for path, allow in cases.items():
        refused = assert_problem(client.put(path, json={}), 405, "http_error", detail=f"allowed: {allow}")
        assert refused["status"] == 405
        assert client.put(path, json={}).headers["allow"] == allow
        options = client.options(path)
        assert options.status_code == 204 and options.headers["allow"] == allow and options.content == b""
