"""The scene store: meshes, scenes, their versions and plans in an embedded SQLite file.

Every write is one transaction on a connection opened with ``synchronous=FULL``
in WAL mode, so a write that returned has reached the disk and a crash in the
middle of one leaves the previous state. Fields are not stored: they are caches
that :mod:`service.registry` rebuilds from a version's scene spec on demand.

A version's spec is stored by its top-level keys, each as JSON under its hash
(``spec_parts``): a change to one obstacle writes the new ``obstacles`` list and
nothing else, so a large ``query`` is stored once however many versions keep it.
Each version also keeps its ``summary`` (grid shape, obstacles as the planner
sees them), so listing scenes reads no mesh. Listing meshes reads no file.

The store is one class behind a small interface (no SQL leaves this module), so
another database can replace SQLite when several replicas share scenes.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any

__all__ = ["BuildStatus", "MeshRecord", "PlanRecord", "SceneRecord", "Store", "VersionConflict"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meshes (
    id TEXT PRIMARY KEY, name TEXT NOT NULL, file_type TEXT NOT NULL, data BLOB NOT NULL,
    triangles INTEGER NOT NULL, bounds TEXT NOT NULL, watertight INTEGER NOT NULL, created REAL NOT NULL);
CREATE TABLE IF NOT EXISTS scenes (
    id TEXT PRIMARY KEY, name TEXT NOT NULL, version INTEGER NOT NULL, created REAL NOT NULL, updated REAL NOT NULL);
CREATE TABLE IF NOT EXISTS versions (
    scene_id TEXT NOT NULL REFERENCES scenes(id) ON DELETE CASCADE, version INTEGER NOT NULL,
    spec TEXT NOT NULL, change TEXT NOT NULL, created REAL NOT NULL,
    status TEXT NOT NULL DEFAULT 'building', error TEXT,
    PRIMARY KEY (scene_id, version));
CREATE TABLE IF NOT EXISTS plans (
    id TEXT PRIMARY KEY, scene_id TEXT NOT NULL REFERENCES scenes(id) ON DELETE CASCADE,
    version INTEGER NOT NULL, request TEXT NOT NULL, result TEXT NOT NULL, created REAL NOT NULL);
CREATE INDEX IF NOT EXISTS plans_by_scene ON plans (scene_id, created);
CREATE TABLE IF NOT EXISTS spec_parts (hash TEXT PRIMARY KEY, body TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS version_parts (
    scene_id TEXT NOT NULL, version INTEGER NOT NULL, position INTEGER NOT NULL, key TEXT NOT NULL,
    hash TEXT NOT NULL REFERENCES spec_parts(hash),
    PRIMARY KEY (scene_id, version, position),
    FOREIGN KEY (scene_id, version) REFERENCES versions(scene_id, version) ON DELETE CASCADE);
CREATE INDEX IF NOT EXISTS version_parts_by_hash ON version_parts (hash);
"""

_COLUMNS_ADDED = {"versions": {"summary": "TEXT"}}
"""Columns later releases added to tables an older database already has."""

_CURRENT = (
    "SELECT s.*, v.spec, v.status, v.error, v.summary FROM scenes s "
    "JOIN versions v ON v.scene_id = s.id AND v.version = s.version"
)
"""Scenes joined with their current version."""

_MESH_FACTS = "id, name, file_type, triangles, bounds, watertight, created"
"""A mesh's columns without its file."""

_PRAGMAS = ("journal_mode", "synchronous", "foreign_keys")
"""The connection settings :meth:`Store.pragma` reports."""


class BuildStatus(StrEnum):
    """Where the build of a scene version stands (a string in JSON and in the database)."""

    BUILDING = "building"
    READY = "ready"
    FAILED = "failed"


class VersionConflict(Exception):
    """The scene changed between reading its version and writing the next one."""


@dataclass(frozen=True)
class MeshRecord:
    """An uploaded mesh (its bytes are read separately with :meth:`Store.mesh_data`)."""

    id: str
    name: str
    file_type: str
    triangles: int
    bounds: list[list[float]]
    watertight: bool
    created: float


@dataclass(frozen=True)
class SceneRecord:
    """A scene at its current version."""

    id: str
    name: str
    version: int
    spec: dict[str, Any]
    status: BuildStatus
    error: str | None
    created: float
    updated: float
    summary: dict[str, Any] | None = None
    """What listing shows without loading meshes (None for a version stored before summaries)."""


@dataclass(frozen=True)
class PlanRecord:
    """A plan answered on one version of a scene."""

    id: str
    scene_id: str
    version: int
    request: dict[str, Any]
    result: dict[str, Any]
    created: float


def new_id(prefix: str) -> str:
    """A random id such as ``scene_3f2a…`` (16 hex digits)."""
    return f"{prefix}_{uuid.uuid4().hex[:16]}"


class Store:
    """SQLite-backed store; safe to share between threads.

    Parameters
    ----------
    path : path
        The database file (created with its parent directory if missing);
        ``":memory:"`` for a throw-away store.
    plans_kept : int, optional
        Plans kept per scene; adding one beyond drops the oldest (default: all).
    """

    def __init__(self, path: str | Path, *, plans_kept: int | None = None) -> None:
        self.plans_kept = plans_kept
        self.path = str(path)
        if self.path != ":memory:":
            Path(self.path).parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.RLock()
        self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA foreign_keys = ON")
        self._db.execute("PRAGMA journal_mode = WAL")
        self._db.execute("PRAGMA synchronous = FULL")
        self._db.executescript(_SCHEMA)
        for table, columns in _COLUMNS_ADDED.items():
            have = {row["name"] for row in self._db.execute(f"PRAGMA table_info({table})")}
            for name, kind in columns.items():
                if name not in have:
                    self._db.execute(f"ALTER TABLE {table} ADD COLUMN {name} {kind}")

    def close(self) -> None:
        """Close the connection (the store is unusable afterwards)."""
        with self._lock:
            self._db.close()

    def pragma(self, name: str) -> Any:
        """The value of one setting of the store's connection: ``journal_mode``, ``synchronous`` or ``foreign_keys``.

        Raises
        ------
        ValueError
            For any other name.
        """
        if name not in _PRAGMAS:
            raise ValueError(f"name must be one of {list(_PRAGMAS)}, got {name!r}")
        return self._read(f"PRAGMA {name}")[0][0]

    @contextmanager
    def traced(self, callback: Callable[[str], object]) -> Iterator[None]:
        """Pass the text of every SQL statement the store runs to ``callback`` while the block runs."""
        with self._lock:
            self._db.set_trace_callback(callback)
        try:
            yield
        finally:
            with self._lock:
                self._db.set_trace_callback(None)

    @contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        """One transaction: committed when the block ends, rolled back if it raises."""
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield self._db
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")

    def _read(self, sql: str, args: tuple[Any, ...] = ()) -> list[sqlite3.Row]:
        with self._lock:
            return list(self._db.execute(sql, args))

    # ------------------------------------------------------------------ meshes
    def add_mesh(
        self, *, name: str, file_type: str, data: bytes, triangles: int, bounds: list[list[float]], watertight: bool
    ) -> MeshRecord:
        """Store an uploaded mesh; returns its record with a new id."""
        record = MeshRecord(new_id("mesh"), name, file_type, triangles, bounds, watertight, time.time())
        with self._write() as db:
            db.execute(
                "INSERT INTO meshes VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (record.id, name, file_type, data, triangles, json.dumps(bounds), int(watertight), record.created),
            )
        return record

    def mesh(self, mesh_id: str) -> MeshRecord | None:
        """The uploaded mesh with this id, or None."""
        rows = self._read(f"SELECT {_MESH_FACTS} FROM meshes WHERE id = ?", (mesh_id,))
        return _mesh(rows[0]) if rows else None

    def mesh_data(self, mesh_id: str) -> tuple[bytes, str] | None:
        """(file bytes, file type) of an uploaded mesh, or None."""
        rows = self._read("SELECT data, file_type FROM meshes WHERE id = ?", (mesh_id,))
        return (bytes(rows[0]["data"]), rows[0]["file_type"]) if rows else None

    def meshes(self) -> list[MeshRecord]:
        """Every uploaded mesh, oldest first (their files are not read)."""
        return [_mesh(r) for r in self._read(f"SELECT {_MESH_FACTS} FROM meshes ORDER BY created, id")]

    # ------------------------------------------------------------------ scenes
    def add_scene(self, spec: dict[str, Any], *, summary: dict[str, Any] | None = None) -> SceneRecord:
        """Store a new scene at version 1 (status ``building``), with the summary listing shows."""
        now = time.time()
        scene_id = new_id("scene")
        name = str(spec.get("name", ""))
        with self._write() as db:
            db.execute("INSERT INTO scenes VALUES (?, ?, 1, ?, ?)", (scene_id, name, now, now))
            _insert_version(db, scene_id, 1, spec, {"op": "create"}, now, summary)
        return SceneRecord(scene_id, name, 1, spec, BuildStatus.BUILDING, None, now, now, summary)

    def set_summary(self, scene_id: str, version: int, summary: dict[str, Any]) -> None:
        """Keep the summary of a version stored before summaries were (a no-op if it is gone)."""
        with self._write() as db:
            db.execute(
                "UPDATE versions SET summary = ? WHERE scene_id = ? AND version = ?",
                (json.dumps(summary), scene_id, version),
            )

    def scene(self, scene_id: str) -> SceneRecord | None:
        """The scene at its current version, or None."""
        with self._lock:
            rows = list(self._db.execute(_CURRENT + " WHERE s.id = ?", (scene_id,)))
            return _scene(self._db, rows[0]) if rows else None

    def scenes(self) -> list[SceneRecord]:
        """Every scene at its current version, oldest first."""
        with self._lock:
            return [_scene(self._db, r) for r in self._db.execute(_CURRENT + " ORDER BY s.created, s.id").fetchall()]

    def versions(self, scene_id: str) -> list[dict[str, Any]]:
        """The history of a scene: version, change and time, oldest first."""
        rows = self._read(
            "SELECT version, change, created FROM versions WHERE scene_id = ? ORDER BY version", (scene_id,)
        )
        return [{"version": r["version"], "change": json.loads(r["change"]), "created": r["created"]} for r in rows]

    def add_version(
        self,
        scene_id: str,
        *,
        after: int,
        spec: dict[str, Any],
        change: dict[str, Any],
        summary: dict[str, Any] | None = None,
    ) -> SceneRecord:
        """Make version ``after + 1`` current, if ``after`` is still the current version.

        Only the top-level keys of ``spec`` whose value is new are written.

        Raises
        ------
        VersionConflict
            When another change got there first (or the scene is gone).
        """
        now = time.time()
        with self._write() as db:
            row = db.execute("SELECT version, name, created FROM scenes WHERE id = ?", (scene_id,)).fetchone()
            if row is None or row["version"] != after:
                raise VersionConflict(scene_id)
            db.execute("UPDATE scenes SET version = ?, updated = ? WHERE id = ?", (after + 1, now, scene_id))
            _insert_version(db, scene_id, after + 1, spec, change, now, summary)
        # the record of exactly the version written (a later change may already be current)
        return SceneRecord(
            scene_id, row["name"], after + 1, spec, BuildStatus.BUILDING, None, row["created"], now, summary
        )

    def set_status(self, scene_id: str, version: int, status: BuildStatus, error: str | None = None) -> None:
        """Record the build outcome of one version (a no-op if the scene is gone)."""
        with self._write() as db:
            db.execute(
                "UPDATE versions SET status = ?, error = ? WHERE scene_id = ? AND version = ?",
                (status.value, error, scene_id, version),
            )

    def delete_scene(self, scene_id: str) -> bool:
        """Delete a scene with its versions and plans; False if there was none."""
        with self._write() as db:
            deleted = db.execute("DELETE FROM scenes WHERE id = ?", (scene_id,)).rowcount > 0
            db.execute("DELETE FROM spec_parts WHERE hash NOT IN (SELECT hash FROM version_parts)")
            return deleted

    # ------------------------------------------------------------------- plans
    def add_plan(
        self, scene_id: str, version: int, request: dict[str, Any], result: dict[str, Any]
    ) -> PlanRecord | None:
        """Store a plan's request and result; None when the scene was deleted meanwhile."""
        record = PlanRecord(new_id("plan"), scene_id, version, request, result, time.time())
        try:
            with self._write() as db:
                db.execute(
                    "INSERT INTO plans VALUES (?, ?, ?, ?, ?, ?)",
                    (record.id, scene_id, version, json.dumps(request), json.dumps(result), record.created),
                )
                if self.plans_kept is not None:  # the newest are kept
                    db.execute(
                        # rowid is the order of insertion under the write lock: the plan just written is always kept
                        "DELETE FROM plans WHERE scene_id = ? AND rowid NOT IN "
                        "(SELECT rowid FROM plans WHERE scene_id = ? ORDER BY rowid DESC LIMIT ?)",
                        (scene_id, scene_id, self.plans_kept),
                    )
        except sqlite3.IntegrityError:  # the scene row is gone (foreign key)
            return None
        return record

    def plan(self, scene_id: str, plan_id: str) -> PlanRecord | None:
        """One stored plan of a scene, or None."""
        rows = self._read("SELECT * FROM plans WHERE id = ? AND scene_id = ?", (plan_id, scene_id))
        return _plan(rows[0]) if rows else None

    def latest_plan(self, scene_id: str, version: int) -> PlanRecord | None:
        """The newest plan of one version of a scene, or None."""
        rows = self._read(
            "SELECT * FROM plans WHERE scene_id = ? AND version = ? ORDER BY created DESC, id LIMIT 1",
            (scene_id, version),
        )
        return _plan(rows[0]) if rows else None

    def plans(self, scene_id: str, *, limit: int = 100) -> list[PlanRecord]:
        """The latest ``limit`` plans of a scene, newest first."""
        rows = self._read("SELECT * FROM plans WHERE scene_id = ? ORDER BY created DESC, id LIMIT ?", (scene_id, limit))
        return [_plan(r) for r in rows]


def _mesh(row: sqlite3.Row) -> MeshRecord:
    return MeshRecord(
        row["id"],
        row["name"],
        row["file_type"],
        row["triangles"],
        json.loads(row["bounds"]),
        bool(row["watertight"]),
        row["created"],
    )


def _insert_version(
    db: sqlite3.Connection,
    scene_id: str,
    version: int,
    spec: dict[str, Any],
    change: dict[str, Any],
    created: float,
    summary: dict[str, Any] | None,
) -> None:
    """Write one version: its spec's top-level values by hash (each new one once), its row and summary."""
    db.execute(
        "INSERT INTO versions (scene_id, version, spec, change, created, summary) VALUES (?, ?, '', ?, ?, ?)",
        (scene_id, version, json.dumps(change), created, None if summary is None else json.dumps(summary)),
    )
    for position, (key, value) in enumerate(spec.items()):
        body = json.dumps(value)
        digest = hashlib.sha256(body.encode()).hexdigest()
        db.execute("INSERT OR IGNORE INTO spec_parts VALUES (?, ?)", (digest, body))
        db.execute("INSERT INTO version_parts VALUES (?, ?, ?, ?, ?)", (scene_id, version, position, key, digest))


def _spec(db: sqlite3.Connection, row: sqlite3.Row) -> dict[str, Any]:
    """A version's spec: from its parts, or from the whole spec a version stored before parts holds."""
    if row["spec"]:
        spec: dict[str, Any] = json.loads(row["spec"])
        return spec
    parts = db.execute(
        "SELECT p.key, b.body FROM version_parts p JOIN spec_parts b ON b.hash = p.hash "
        "WHERE p.scene_id = ? AND p.version = ? ORDER BY p.position",
        (row["id"], row["version"]),
    )
    return {key: json.loads(body) for key, body in parts}


def _scene(db: sqlite3.Connection, row: sqlite3.Row) -> SceneRecord:
    summary = json.loads(row["summary"]) if row["summary"] else None
    status = BuildStatus(row["status"])
    return SceneRecord(
        row["id"],
        row["name"],
        row["version"],
        _spec(db, row),
        status,
        row["error"],
        row["created"],
        row["updated"],
        summary,
    )


def _plan(row: sqlite3.Row) -> PlanRecord:
    return PlanRecord(
        row["id"],
        row["scene_id"],
        row["version"],
        json.loads(row["request"]),
        json.loads(row["result"]),
        row["created"],
    )
