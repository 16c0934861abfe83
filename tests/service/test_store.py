"""The store's contract, run against both implementations: SQLite and a real PostgreSQL server.

Each test takes ``database`` (a SQLite file, or a fresh database on the session's PostgreSQL
server) and opens it with :func:`service.store.open_store`, as the service does. The last tests
are each store's own: SQLite's adoption of a database made before numbered migrations,
PostgreSQL's errors and its pool surviving a server restart.
"""

from __future__ import annotations

import sqlite3
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from postgres_server import PostgresServer
from scenes import translate
from service_helpers import SLOT_QUERY, SLOT_SPEC, assert_problem, check_plan, make_settings, registry_of

from service.app import create_app
from service.migrations import SchemaTooNew, migrations
from service.records import BuildStatus, Lease, StoreRefused, StoreUnavailable, VersionConflict
from service.store import Store, open_store, without_password

BOX = {"bounds": [[0, 0, 0], [1, 1, 1]]}


def test_the_schema_is_migrated_once_and_recorded(database: str) -> None:
    store = open_store(database)
    numbers = [m.number for m in migrations(store.dialect)]
    assert numbers == [1, 2, 3] and [m.number for m in migrations("sqlite")] == numbers  # the same changes in both
    recorded = store.schema()
    names = [(r["number"], r["name"]) for r in recorded]
    assert names == [(1, "initial"), (2, "version_summaries"), (3, "build_leases")]
    record = store.add_scene(BOX, summary={"shape": [2, 2, 2]})
    store.close()
    again = open_store(database)  # a restart applies nothing again and keeps the data
    assert again.schema() == recorded
    kept = again.scene(record.id)
    assert kept is not None and kept.spec == BOX and kept.summary == {"shape": [2, 2, 2]}
    again.close()


def test_a_schema_newer_than_this_release_is_refused(database: str) -> None:
    store = open_store(database)
    with store._write() as db:
        db.execute("INSERT INTO schema_migrations (number, name, applied) VALUES (?, ?, ?)", (99, "future", 0.0))
    store.close()
    with pytest.raises(SchemaTooNew, match=r"schema is at migration 99, this rfvol knows up to 3: run a newer rfvol"):
        open_store(database)


def test_meshes_come_back_byte_for_byte_and_listing_reads_no_file(database: str) -> None:
    store = open_store(database)
    data = bytes(range(256)) * 7
    mesh = store.add_mesh(
        name="cube.stl", file_type="stl", data=data, triangles=12, bounds=[[0, 0, 0], [1, 1, 1]], watertight=True
    )
    assert store.mesh(mesh.id) == mesh and store.meshes() == [mesh]
    assert store.mesh_data(mesh.id) == (data, "stl")
    assert store.mesh("mesh_none") is None and store.mesh_data("mesh_none") is None
    queries: list[str] = []
    with store.traced(queries.append):
        store.meshes()
    assert queries and not [q for q in queries if "data" in q]
    store.close()


def test_versions_keep_their_specs_and_a_stale_writer_conflicts(database: str) -> None:
    store = open_store(database)
    record = store.add_scene({**BOX, "name": "n", "query": {"start": [0, 0, 0]}})
    new = store.add_version(record.id, after=1, spec={**BOX, "name": "n", "alpha": 0.8}, change={"op": "x"})
    assert (new.version, new.name, new.created) == (2, "n", record.created)
    with pytest.raises(VersionConflict):
        store.add_version(record.id, after=1, spec={"bounds": [[0, 0, 0], [3, 3, 3]]}, change={"op": "late"})
    with pytest.raises(VersionConflict):
        store.add_version("scene_gone", after=1, spec={}, change={})
    current = store.scene(record.id)
    assert current is not None and current.version == 2 and current.spec == {**BOX, "name": "n", "alpha": 0.8}
    assert [(v["version"], v["change"]) for v in store.versions(record.id)] == [(1, {"op": "create"}), (2, {"op": "x"})]
    store.close()


def test_a_write_that_fails_midway_leaves_nothing(database: str) -> None:
    store = open_store(database)
    record = store.add_scene(BOX)
    with pytest.raises(TypeError):  # the version row cannot be written after the scene row was updated
        store.add_version(record.id, after=1, spec={"bounds": object()}, change={"op": "x"})
    current = store.scene(record.id)
    assert current is not None and current.version == 1 and len(store.versions(record.id)) == 1
    store.add_version(record.id, after=1, spec=BOX, change={"op": "y"})  # the connection is usable afterwards
    store.close()


def test_of_writers_racing_from_separate_stores_exactly_one_wins(database: str) -> None:
    """Four stores (as four API processes would hold) change one scene from the same version at once."""
    stores = [open_store(database) for _ in range(4)]
    record = stores[0].add_scene(BOX)
    for round_ in range(1, 6):
        start = threading.Barrier(len(stores))
        outcomes: list[str] = []

        def change(
            store: Store, k: int, after: int = round_, start: threading.Barrier = start, outcomes: list[str] = outcomes
        ) -> None:
            start.wait()
            try:
                store.add_version(record.id, after=after, spec={**BOX, "name": str(k)}, change={"op": str(k)})
                outcomes.append("won")
            except VersionConflict:
                outcomes.append("conflict")

        threads = [threading.Thread(target=change, args=(s, k)) for k, s in enumerate(stores)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout=60)
        assert sorted(outcomes) == ["conflict"] * 3 + ["won"], outcomes
        current = stores[-1].scene(record.id)
        assert current is not None and current.version == round_ + 1
        assert store_change(stores[0], record.id, round_ + 1) == {"op": current.spec["name"]}  # the winner's, whole
    assert [v["version"] for v in stores[1].versions(record.id)] == list(range(1, 7))
    for store in stores:
        store.close()


def test_a_build_lease_has_one_holder_until_it_expires(database: str) -> None:
    a, b = open_store(database), open_store(database)
    record = a.add_scene(BOX, lease=("process_a", 60.0))  # born leased: never seen without its builder
    assert a.orphaned_builds() == [] and b.claim_build(record.id, 1, "process_b", 60.0) is False
    lease = b.build_lease(record.id, 1)
    assert lease is not None and lease.owner == "process_a" and 55 < lease.seconds_left <= 60
    assert a.renew_builds("process_a", 0.3, {(record.id, 1): 0.25}) == {(record.id, 1)}
    assert b.build_lease(record.id, 1) == Lease("process_a", pytest.approx(0.3, abs=0.25), 0.25)  # type: ignore[arg-type]
    time.sleep(0.5)  # process a stops renewing: its lease runs out
    assert b.build_lease(record.id, 1) is None and b.orphaned_builds() == [(record.id, 1)]
    assert b.claim_build(record.id, 1, "process_b", 60.0) is True and b.orphaned_builds() == []
    assert a.renew_builds("process_a", 60.0, {(record.id, 1): 0.5}) == set()  # a learns it lost the build
    assert a.claim_build(record.id, 1, "process_a", 60.0) is False
    a.release_build(record.id, 1, "process_a")  # not a's to give back: nothing happens
    assert b.build_lease(record.id, 1) is not None
    b.set_status(record.id, 1, BuildStatus.READY)
    b.release_build(record.id, 1, "process_b")
    assert b.build_lease(record.id, 1) is None and b.orphaned_builds() == []  # ready: nothing to take over
    assert a.claim_build("scene_gone", 1, "process_a", 60.0) is False
    newer = a.add_version(record.id, after=1, spec=BOX, change={"op": "x"})  # no lease: orphaned at once
    assert b.orphaned_builds() == [(record.id, newer.version)]
    a.close()
    b.close()


def test_a_build_whose_process_died_is_taken_over(postgres_server: PostgresServer, tmp_path: Path) -> None:
    """A process stores a scene under its lease (as POST /scenes does before answering 202) and dies.

    While the lease lives the running service says the scene builds elsewhere; within 4/3 of
    the lease after it stops being renewed, the service takes the build over and plans on it.
    """
    url = postgres_server.database()
    lease = 3.0  # the 409 below must come while it lives, on a loaded machine too
    script = textwrap.dedent(
        f"""
        import os
        from service.store import open_store
        store = open_store({url!r})
        record = store.add_scene({SLOT_SPEC!r}, lease=("process_dead", {lease}))
        print(record.id, flush=True)
        os._exit(9)  # died before building
        """
    )
    with TestClient(create_app(make_settings(tmp_path, database=url, build_lease=lease))) as client:
        done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
        died = time.monotonic()
        assert done.returncode == 9, done.stderr
        sid = done.stdout.strip()
        refused = assert_problem(client.post(f"/scenes/{sid}/plans", json=SLOT_QUERY), 409, "scene_not_ready")
        assert "is building on another process" in refused["detail"]
        while client.get(f"/scenes/{sid}").json()["status"] != "ready":
            assert time.monotonic() - died < lease * 4 / 3 + 30, "not taken over"
            time.sleep(0.05)
        took = time.monotonic() - died
        assert took >= lease * 0.9  # not before the lease ran out
        planned = client.post(f"/scenes/{sid}/plans", json=SLOT_QUERY)
        assert planned.status_code == 201
        check_plan(planned.json(), client.get(f"/scenes/{sid}").json()["spec"], SLOT_QUERY)


def test_a_build_longer_than_its_lease_is_renewed_not_taken_over(
    postgres_server: PostgresServer, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Process a builds for over three lease lengths; b, looking every third of one, never takes it over."""
    import service.registry

    real = service.registry.Planner

    def slow(*args: object, **kwargs: object) -> object:  # the same build, five seconds late
        time.sleep(5.0)
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(service.registry, "Planner", slow)
    url = postgres_server.database()
    lease = 1.5  # renewed every 0.5 s: a loaded machine may delay a renewal by a second, not by the lease
    settings = {"database": url, "build_lease": lease, "sync_build_voxels": 0}
    with (
        TestClient(create_app(make_settings(tmp_path / "a", **settings))) as a,
        TestClient(create_app(make_settings(tmp_path / "b", **settings))) as b,
    ):
        created = a.post("/scenes", json=SLOT_SPEC)
        assert created.status_code == 202, created.text
        sid = created.json()["id"]
        started = time.monotonic()
        store = open_store(url)
        holders = set()
        while True:
            lease_now = store.build_lease(sid, 1)
            refused = b.post(f"/scenes/{sid}/plans", json=SLOT_QUERY)
            record = store.scene(sid)
            assert record is not None
            if record.status != BuildStatus.BUILDING:  # a wrote ready: b may now build its own copy
                break
            assert refused.status_code == 409 and "is building on another process" in refused.json()["detail"]
            holders.add(None if lease_now is None else lease_now.owner)
            time.sleep(0.1)
        took = time.monotonic() - started
        assert took > 3 * lease, f"the build took {took:.2f} s: too short to need renewing"
        assert holders == {registry_of(a).owner}  # a held the lease throughout: renewed, never lapsed
        assert record.status == BuildStatus.READY
        store.close()


def test_control_characters_are_refused_before_either_store_sees_them(database: str, tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path, database=database))) as client:
        assert_problem(client.post("/scenes", json={**SLOT_SPEC, "name": "a\u0000b"}), 422, "validation_error")
        assert_problem(client.get("/scenes/scene_a%00b"), 422, "validation_error")
        assert_problem(client.get("/meshes/a%00b.stl"), 422, "validation_error")
    store = open_store(database)
    if store.dialect == "postgresql":  # and what reaches the store anyway is a 4xx's error, not a 500's
        with pytest.raises(StoreRefused, match="cannot store or look up this text"):
            store.plan("scene_x", "plan_a\x00b")
    else:
        assert store.plan("scene_x", "plan_a\x00b") is None
    store.close()


@pytest.mark.parametrize(
    ("url", "shown"),
    [
        ("postgresql://rfvol:secret@db:5432/rfvol", "postgresql://rfvol:***@db:5432/rfvol"),
        ("postgresql://rfvol:se/c#r?et@db/rfvol", "postgresql://rfvol:***@db/rfvol"),
        ("postgresql://rfvol:p@ss@h1:5432,h2:5433/rfvol", "postgresql://rfvol:***@h1:5432,h2:5433/rfvol"),
        ("postgresql://db:port/rfvol?user=rfvol&password=secret", "postgresql://db:port/rfvol?user=rfvol&password=***"),
        ("postgresql://rfvol@db/rfvol", "postgresql://rfvol@db/rfvol"),
        ("rfvol.sqlite3", "rfvol.sqlite3"),
    ],
)
def test_a_password_is_never_shown(url: str, shown: str) -> None:
    assert without_password(url) == shown


def store_change(store: Store, scene_id: str, version: int) -> dict[str, object]:
    return next(v["change"] for v in store.versions(scene_id) if v["version"] == version)


def test_plans_beyond_the_limit_drop_the_oldest(database: str) -> None:
    store = open_store(database, plans_kept=3)
    record = store.add_scene(BOX)
    written = [store.add_plan(record.id, 1, {"k": k}, {"length": float(k)}) for k in range(5)]
    assert all(p is not None for p in written)
    kept = {p.request["k"] for p in store.plans(record.id)}
    assert kept == {2, 3, 4}
    latest = store.latest_plan(record.id, 1)
    assert latest is not None and latest.request == {"k": 4} and latest.result == {"length": 4.0}
    store.close()


def test_deleting_a_scene_deletes_its_versions_and_plans(database: str) -> None:
    store = open_store(database)
    record = store.add_scene({**BOX, "query": {"shared": True}})
    other = store.add_scene({**BOX, "query": {"shared": True}})  # one stored value, two scenes
    plan = store.add_plan(record.id, 1, {"start": [0, 0, 0]}, {"length": 1.0})
    assert plan is not None and store.plan(record.id, plan.id) == plan
    assert store.delete_scene(record.id) is True
    assert store.scene(record.id) is None and store.versions(record.id) == [] and store.plan(record.id, plan.id) is None
    assert store.delete_scene(record.id) is False
    assert store.add_plan(record.id, 1, {}, {}) is None  # the scene is gone: nothing stored, no error
    kept = store.scene(other.id)
    assert kept is not None and kept.spec["query"] == {"shared": True}  # the other scene's parts stay
    store.close()


def test_the_service_answers_from_either_store_after_a_restart(database: str, tmp_path: Path) -> None:
    settings = make_settings(tmp_path, database=database)
    with TestClient(create_app(settings)) as first:
        sid = first.post("/scenes", json=SLOT_SPEC).json()["id"]
        before = first.post(f"/scenes/{sid}/plans", json=SLOT_QUERY).json()
    with TestClient(create_app(settings)) as second:
        assert [s["id"] for s in second.get("/scenes").json()] == [sid]
        assert second.get(f"/scenes/{sid}/plans/{before['id']}").json() == before
        assert second.post(f"/scenes/{sid}/plans", json=SLOT_QUERY).json()["path"] == before["path"]


# ------------------------------------------------------------------ SQLite's own
def test_a_database_made_before_numbered_migrations_is_adopted(tmp_path: Path) -> None:
    """Tables from before migrations were numbered: 1 is recorded as done, 2 runs only where the column is missing."""
    initial = migrations("sqlite")[0].statements
    for name, with_summary in (("summaries.sqlite3", True), ("bare.sqlite3", False)):
        path = tmp_path / name
        with sqlite3.connect(path) as db:
            for statement in initial:
                db.execute(statement)
            if with_summary:
                db.execute("ALTER TABLE versions ADD COLUMN summary TEXT")
            db.execute("INSERT INTO scenes VALUES ('scene_old', 'old', 1, 0, 0)")
            db.execute(
                "INSERT INTO versions (scene_id, version, spec, change, created) VALUES (?, 1, ?, ?, 0)",
                ("scene_old", '{"bounds": [[0, 0, 0], [1, 1, 1]]}', '{"op": "create"}'),
            )
        store = open_store(path)
        assert [r["number"] for r in store.schema()] == [1, 2, 3]
        old = store.scene("scene_old")
        assert old is not None and old.spec == BOX and old.summary is None
        store.set_summary("scene_old", 1, {"shape": [1, 1, 1]})
        store.close()


def test_a_file_that_is_not_a_database_names_the_setting(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("not a database" * 100)
    with pytest.raises(StoreUnavailable, match=r"RFVOL_DATABASE '.*notes\.txt': cannot open the SQLite database"):
        open_store(tmp_path / "notes.txt")
    with pytest.raises(StoreUnavailable, match=r"unknown scheme 'mysql'"):
        open_store("mysql://localhost/rfvol")
    assert open_store(f"sqlite:///{tmp_path / 'by-url.sqlite3'}").location() == str(tmp_path / "by-url.sqlite3")


# -------------------------------------------------------------- PostgreSQL's own
def test_an_unreachable_server_is_refused_naming_the_setting_without_the_password(tmp_path: Path) -> None:
    url = "postgresql://rfvol:secret@127.0.0.1:9/rfvol"
    with pytest.raises(StoreUnavailable) as caught:
        open_store(url, timeout=2)
    message = str(caught.value)
    assert message.startswith(
        "RFVOL_DATABASE 'postgresql://rfvol:***@127.0.0.1:9/rfvol': cannot connect to PostgreSQL ("
    )
    assert "secret" not in message
    with pytest.raises(StoreUnavailable, match=r"RFVOL_DATABASE 'postgresql://rfvol:\*\*\*@127\.0\.0\.1:9/rfvol'"):
        with TestClient(create_app(make_settings(tmp_path, database=url, database_timeout=2))):
            pass  # the service does not start


def test_the_pool_survives_a_server_restart(postgres_server: PostgresServer, tmp_path: Path) -> None:
    url = postgres_server.database()
    settings = make_settings(tmp_path, database=url, database_timeout=2, database_pool=2)
    with TestClient(create_app(settings)) as client:
        sid = client.post("/scenes", json=SLOT_SPEC).json()["id"]
        postgres_server.restart()  # every pooled connection is broken
        assert client.get(f"/scenes/{sid}").json()["id"] == sid  # checked out, found broken, replaced
        postgres_server.stop()
        try:
            down = client.get(f"/scenes/{sid}")
            body = assert_problem(down, 503, "database_unavailable")
            assert down.headers["retry-after"] == "1" and "database" in body["detail"]
        finally:
            postgres_server.start()
        assert client.post(f"/scenes/{sid}/plans", json=SLOT_QUERY).status_code == 201
        assert client.get("/health").status_code == 200


def test_two_services_on_one_database_see_each_others_changes_and_lose_none(
    postgres_server: PostgresServer, tmp_path: Path
) -> None:
    """Two API processes (two apps, each with its own pool and fields) behind one PostgreSQL database."""
    url = postgres_server.database()
    with (
        TestClient(create_app(make_settings(tmp_path / "a", database=url))) as a,
        TestClient(create_app(make_settings(tmp_path / "b", database=url))) as b,
    ):
        sid = a.post("/scenes", json=SLOT_SPEC).json()["id"]
        first = b.post(f"/scenes/{sid}/plans", json=SLOT_QUERY).json()  # b builds its own fields
        assert first["version"] == 1
        moved = a.patch(f"/scenes/{sid}/obstacles/right", json={"transform": translate(5, 3.6, 1)})
        assert moved.status_code == 200 and moved.json()["version"] == 2
        again = b.post(f"/scenes/{sid}/plans", json=SLOT_QUERY)  # b's fields are of version 1: it builds 2
        assert again.status_code == 201 and again.json()["version"] == 2
        check_plan(again.json(), b.get(f"/scenes/{sid}").json()["spec"], SLOT_QUERY)

        # both change the scene at once, round after round: each change is answered 200 or 409, none is lost
        answers: list[int] = []

        def patch(client: TestClient, y: float) -> None:
            response = client.patch(f"/scenes/{sid}/obstacles/left", json={"transform": translate(5, y, 1)})
            if response.status_code == 409:
                assert response.json()["kind"] == "conflict", response.text
            answers.append(response.status_code)

        for round_ in range(6):
            threads = [
                threading.Thread(target=patch, args=(client, 0.7 - 0.01 * (2 * round_ + k)))
                for k, client in enumerate((a, b))
            ]
            for thread in threads:
                thread.start()
            for thread in threads:
                thread.join(timeout=120)
        assert set(answers) <= {200, 409} and len(answers) == 12
        versions = a.get(f"/scenes/{sid}/versions").json()
        assert len(versions) == 2 + answers.count(200) and versions[-1]["version"] == len(versions)
        assert b.get(f"/scenes/{sid}").json()["version"] == len(versions)
