"""Nothing acknowledged is lost: restarts, crashes mid-write, rolled-back transactions."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from conftest import translate
from fastapi.testclient import TestClient
from service_helpers import SLOT_QUERY, SLOT_SPEC, check_plan, make_settings, slot_spec, wait_ready

from service.app import create_app
from service.store import Store, VersionConflict


def test_restart_serves_every_scene_and_plans_the_same_path(tmp_path: Path) -> None:
    settings = make_settings(tmp_path)
    with TestClient(create_app(settings)) as first:
        cube = first.post(
            "/meshes", files={"file": ("cube.stl", (Path(__file__).parents[2] / "meshes" / "wall.stl").read_bytes())}
        ).json()
        sid = first.post("/scenes", json=SLOT_SPEC).json()["id"]
        first.patch(f"/scenes/{sid}/obstacles/right", json={"transform": translate(5, 3.5, 1)})
        before = first.post(f"/scenes/{sid}/plans", json=SLOT_QUERY).json()
        other = first.post("/scenes", json=slot_spec(name="second")).json()["id"]
    with TestClient(create_app(settings)) as second:
        listed = second.get("/scenes").json()
        assert [s["id"] for s in listed] == [sid, other]
        scene = second.get(f"/scenes/{sid}").json()
        assert scene["version"] == 2 and scene["status"] == "ready" and scene["loaded"] is False
        assert second.get(f"/meshes/{cube['id']}").json() == cube
        assert second.get(f"/scenes/{sid}/plans/{before['id']}").json() == before
        after = second.post(f"/scenes/{sid}/plans", json=SLOT_QUERY).json()  # rebuilt on demand
        assert after["version"] == 2
        assert np.allclose(after["path"], before["path"]) and after["length"] == pytest.approx(before["length"])
        spec = second.get(f"/scenes/{sid}").json()["spec"]
        check_plan(after, spec, SLOT_QUERY)
        assert second.get(f"/scenes/{sid}").json()["loaded"] is True


def test_interrupted_build_resumes_on_restart(tmp_path: Path) -> None:
    settings = make_settings(tmp_path, sync_build_voxels=0)
    store = Store(settings.database)
    record = store.add_scene(SLOT_SPEC)  # stored, never built: as if the service died mid-build
    store.close()
    with TestClient(create_app(settings)) as client:
        assert wait_ready(client, record.id)["status"] == "ready"


def test_acknowledged_writes_survive_a_killed_process(tmp_path: Path) -> None:
    """A process that stores a scene and dies without closing anything loses nothing it was told was stored."""
    database = tmp_path / "crash.sqlite3"
    script = textwrap.dedent(
        f"""
        import os
        from service.store import Store
        store = Store({str(database)!r})
        record = store.add_scene({{"bounds": [[0, 0, 0], [1, 1, 1]], "name": "kept"}})
        print(record.id, flush=True)
        os._exit(9)  # no close, no commit hooks: the acknowledged write must already be on disk
        """
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 9, done.stderr
    scene_id = done.stdout.strip()
    store = Store(database)
    record = store.scene(scene_id)
    assert record is not None and record.name == "kept" and record.version == 1
    store.close()


def test_failed_write_rolls_back(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.sqlite3")
    record = store.add_scene({"bounds": [[0, 0, 0], [1, 1, 1]]})
    store.add_version(record.id, after=1, spec={"bounds": [[0, 0, 0], [2, 2, 2]]}, change={"op": "x"})
    with pytest.raises(VersionConflict):
        store.add_version(record.id, after=1, spec={"bounds": [[0, 0, 0], [3, 3, 3]]}, change={"op": "late"})
    current = store.scene(record.id)
    assert current is not None and current.version == 2 and current.spec["bounds"][1] == [2, 2, 2]
    assert [v["version"] for v in store.versions(record.id)] == [1, 2]
    with pytest.raises(VersionConflict):
        store.add_version("scene_gone", after=1, spec={}, change={})
    store.close()


def test_a_write_that_fails_midway_leaves_nothing(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.sqlite3")
    record = store.add_scene({"bounds": [[0, 0, 0], [1, 1, 1]]})
    with pytest.raises(TypeError):  # the version row cannot be written after the scene row was updated
        store.add_version(record.id, after=1, spec={"bounds": object()}, change={"op": "x"})
    current = store.scene(record.id)
    assert current is not None and current.version == 1 and len(store.versions(record.id)) == 1
    store.close()


def test_the_database_is_durable_by_configuration(tmp_path: Path) -> None:
    """WAL with synchronous=FULL: a committed transaction survives power loss, not only a killed process."""
    import sqlite3

    store = Store(tmp_path / "s.sqlite3")
    store.add_scene({"bounds": [[0, 0, 0], [1, 1, 1]]})
    assert store.pragma("journal_mode") == "wal"
    assert store.pragma("synchronous") == 2  # FULL
    assert store.pragma("foreign_keys") == 1
    with pytest.raises(ValueError, match="name must be one of"):
        store.pragma("cache_size; DROP TABLE scenes")
    store.close()
    assert sqlite3.connect(tmp_path / "s.sqlite3").execute("SELECT count(*) FROM scenes").fetchone()[0] == 1


def test_deleting_a_scene_deletes_its_versions_and_plans(tmp_path: Path) -> None:
    store = Store(tmp_path / "s.sqlite3")
    record = store.add_scene({"bounds": [[0, 0, 0], [1, 1, 1]]})
    plan = store.add_plan(record.id, 1, {"start": [0, 0, 0]}, {"length": 1.0})
    assert plan is not None and store.plan(record.id, plan.id) is not None
    assert store.delete_scene(record.id) is True
    assert store.scene(record.id) is None and store.versions(record.id) == [] and store.plan(record.id, plan.id) is None
    assert store.delete_scene(record.id) is False
    store.close()


def test_a_new_version_is_returned_as_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """add_version answers with the version it wrote, without reading the scene again (a later change may be current)."""
    store = Store(tmp_path / "s.sqlite3")
    record = store.add_scene({"bounds": [[0, 0, 0], [1, 1, 1]], "name": "n"})

    def no_reads(self: Store, scene_id: str) -> None:
        raise AssertionError("add_version read the scene back")

    monkeypatch.setattr(Store, "scene", no_reads)
    new = store.add_version(record.id, after=1, spec={"bounds": [[0, 0, 0], [2, 2, 2]]}, change={"op": "x"})
    assert (new.id, new.version, new.name, new.status, new.created) == (record.id, 2, "n", "building", record.created)
    assert new.spec == {"bounds": [[0, 0, 0], [2, 2, 2]]}
    monkeypatch.undo()
    store.close()
