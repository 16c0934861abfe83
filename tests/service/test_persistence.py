"""Nothing acknowledged is lost: restarts, crashes mid-write, rolled-back transactions."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient
from scenes import translate
from service_helpers import SLOT_QUERY, SLOT_SPEC, check_plan, make_settings, slot_spec, wait_ready

from service.app import create_app
from service.store import open_store
from service.store_sqlite import SqliteStore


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


def test_interrupted_build_resumes_on_restart(database: str, tmp_path: Path) -> None:
    settings = make_settings(tmp_path, database=database, sync_build_voxels=0)
    store = open_store(database)
    record = store.add_scene(SLOT_SPEC)  # stored, never built: as if the service died mid-build
    store.close()
    with TestClient(create_app(settings)) as client:
        assert wait_ready(client, record.id)["status"] == "ready"


def test_acknowledged_writes_survive_a_killed_process(database: str) -> None:
    """A process that stores a scene and dies without closing anything loses nothing it was told was stored."""
    script = textwrap.dedent(
        f"""
        import os
        from service.store import open_store
        store = open_store({database!r})
        record = store.add_scene({{"bounds": [[0, 0, 0], [1, 1, 1]], "name": "kept"}})
        print(record.id, flush=True)
        os._exit(9)  # no close, no commit hooks: the acknowledged write must already be stored
        """
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 9, done.stderr
    scene_id = done.stdout.strip()
    store = open_store(database)
    record = store.scene(scene_id)
    assert record is not None and record.name == "kept" and record.version == 1
    store.close()


def test_the_database_is_durable_by_configuration(tmp_path: Path) -> None:
    """WAL with synchronous=FULL: a committed transaction survives power loss, not only a killed process."""
    import sqlite3

    store = SqliteStore(tmp_path / "s.sqlite3")
    store.add_scene({"bounds": [[0, 0, 0], [1, 1, 1]]})
    assert store.pragma("journal_mode") == "wal"
    assert store.pragma("synchronous") == 2  # FULL
    assert store.pragma("foreign_keys") == 1
    with pytest.raises(ValueError, match="name must be one of"):
        store.pragma("cache_size; DROP TABLE scenes")
    store.close()
    assert sqlite3.connect(tmp_path / "s.sqlite3").execute("SELECT count(*) FROM scenes").fetchone()[0] == 1


def test_a_new_version_is_returned_as_written(database: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """add_version answers with the version it wrote, without reading the scene again (a later change may be current)."""
    store = open_store(database)
    record = store.add_scene({"bounds": [[0, 0, 0], [1, 1, 1]], "name": "n"})

    def no_reads(self: object, scene_id: str) -> None:
        raise AssertionError("add_version read the scene back")

    monkeypatch.setattr(type(store), "scene", no_reads)
    new = store.add_version(record.id, after=1, spec={"bounds": [[0, 0, 0], [2, 2, 2]]}, change={"op": "x"})
    assert (new.id, new.version, new.name, new.status, new.created) == (record.id, 2, "n", "building", record.created)
    assert new.spec == {"bounds": [[0, 0, 0], [2, 2, 2]]}
    monkeypatch.undo()
    store.close()
