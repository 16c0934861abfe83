"""The scene store: meshes, scenes, their versions and plans, in SQLite or PostgreSQL.

:class:`Store` holds every query (no SQL leaves the store modules), on the records of
:mod:`service.records`; its two
implementations supply the connections and transactions: :class:`service.store_sqlite.SqliteStore`,
the embedded default (one file, WAL, ``synchronous=FULL``), and
:class:`service.store_postgres.PostgresStore` (psycopg 3 with a connection pool), for several API
processes sharing one database. :func:`open_store` picks one from ``RFVOL_DATABASE``. The schema
is versioned (:mod:`service.migrations`) and brought up to date when a store opens.

Every write is one transaction: a write that returned has been committed, and one that
failed midway leaves the previous state. Fields are not stored: they are caches that
:mod:`service.registry` rebuilds from a version's scene spec on demand.

A version's spec is stored by its top-level keys, each as JSON under its hash
(``spec_parts``): a change to one obstacle writes the new ``obstacles`` list and
nothing else, so a large ``query`` is stored once however many versions keep it.
Each version also keeps its ``summary`` (grid shape, obstacles as the planner
sees them), so listing scenes reads no mesh. Listing meshes reads no file.
"""

from __future__ import annotations

import hashlib
import json
import re
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any, Protocol

from service.records import (
    BuildStatus,
    Lease,
    MeshRecord,
    PlanRecord,
    SceneRecord,
    StoreUnavailable,
    VersionConflict,
    new_id,
)

__all__ = ["Sql", "Store", "open_store", "without_password"]

_CURRENT = (
    "SELECT s.*, v.spec, v.status, v.error, v.summary FROM scenes s "
    "JOIN versions v ON v.scene_id = s.id AND v.version = s.version"
)
"""Scenes joined with their current version."""

_MESH_FACTS = "id, name, file_type, triangles, bounds, watertight, created"
"""A mesh's columns without its file."""

_PLAN = "id, scene_id, version, request, result, created"
"""A plan's columns (PostgreSQL's table also has its insertion order, seq)."""

_RELEASE = "DELETE FROM build_leases WHERE scene_id = ? AND version = ? AND owner = ?"
"""Give back ``owner``'s lease of one version's build."""


class Sql(Protocol):
    """A connection in a transaction: ``execute`` with ``?`` placeholders, rows indexable by column name."""

    def execute(self, sql: str, args: tuple[Any, ...] = ..., /) -> Any:
        """Run one statement; returns its cursor (``fetchone``, ``fetchall``, ``rowcount``)."""
        ...


class Store(ABC):
    """The store's queries over the connections and transactions an implementation supplies.

    Safe to share between threads. Implementations: :class:`service.store_sqlite.SqliteStore`,
    :class:`service.store_postgres.PostgresStore`; :func:`open_store` picks one.
    """

    dialect: str
    """``'sqlite'`` or ``'postgresql'``: which migrations the store runs."""
    plans_kept: int | None
    """Plans kept per scene; adding one beyond drops the oldest (None: all)."""
    _plan_order: str
    """The column that orders plans by insertion."""
    _missing_parent: tuple[type[BaseException], ...]
    """What a write raises when the row it refers to (a scene) is gone."""
    _sweep_lock: str | None = None
    """A statement run before unused spec parts are deleted, so no concurrent version can still want one."""
    _now: str
    """SQL for now in seconds since 1970 on the database's clock (leases compare times from one clock)."""
    shared: bool
    """Whether several processes may use the database at once (PostgreSQL); SQLite's file has one."""

    @abstractmethod
    def _write(self) -> AbstractContextManager[Sql]:
        """One transaction: committed when the block ends, rolled back if it raises."""

    @abstractmethod
    def _reading(self) -> AbstractContextManager[Sql]:
        """A connection for reads (each statement sees committed data)."""

    @abstractmethod
    def close(self) -> None:
        """Close the connections (the store is unusable afterwards)."""

    @abstractmethod
    def traced(self, callback: Callable[[str], object]) -> AbstractContextManager[None]:
        """Pass the text of every SQL statement the store runs to ``callback`` while the block runs."""

    @abstractmethod
    def location(self) -> str:
        """Where the data lives, for logs: a file path, or the database URL without its password."""

    def _read(self, sql: str, args: tuple[Any, ...] = ()) -> list[Any]:
        with self._reading() as db:
            return list(db.execute(sql, args).fetchall())

    def schema(self) -> list[dict[str, Any]]:
        """The migrations applied to the database: ``number``, ``name`` and ``applied`` (seconds), in order."""
        rows = self._read("SELECT number, name, applied FROM schema_migrations ORDER BY number")
        return [{"number": r["number"], "name": r["name"], "applied": r["applied"]} for r in rows]

    # ------------------------------------------------------------------ meshes
    def add_mesh(
        self, *, name: str, file_type: str, data: bytes, triangles: int, bounds: list[list[float]], watertight: bool
    ) -> MeshRecord:
        """Store an uploaded mesh; returns its record with a new id."""
        record = MeshRecord(new_id("mesh"), name, file_type, triangles, bounds, watertight, time.time())
        with self._write() as db:
            db.execute(
                "INSERT INTO meshes (id, name, file_type, data, triangles, bounds, watertight, created) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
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
    def add_scene(
        self, spec: dict[str, Any], *, summary: dict[str, Any] | None = None, lease: tuple[str, float] | None = None
    ) -> SceneRecord:
        """Store a new scene at version 1 (status ``building``), with the summary listing shows.

        ``lease``: ``(owner, seconds)``, the build's lease taken in the same transaction, so no
        other process sees the new version without its builder.
        """
        now = time.time()
        scene_id = new_id("scene")
        name = str(spec.get("name", ""))
        with self._write() as db:
            db.execute(
                "INSERT INTO scenes (id, name, version, created, updated) VALUES (?, ?, 1, ?, ?)",
                (scene_id, name, now, now),
            )
            _insert_version(db, scene_id, 1, spec, {"op": "create"}, now, summary)
            if lease is not None:
                self._insert_lease(db, scene_id, 1, lease)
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
        with self._reading() as db:
            rows = db.execute(_CURRENT + " WHERE s.id = ?", (scene_id,)).fetchall()
            return _scene(db, rows[0]) if rows else None

    def scenes(self) -> list[SceneRecord]:
        """Every scene at its current version, oldest first."""
        with self._reading() as db:
            return [_scene(db, r) for r in db.execute(_CURRENT + " ORDER BY s.created, s.id").fetchall()]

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
        lease: tuple[str, float] | None = None,
    ) -> SceneRecord:
        """Make version ``after + 1`` current, if ``after`` is still the current version.

        Only the top-level keys of ``spec`` whose value is new are written. The check and the
        write are one conditional update, so of two writers (threads or processes) that read
        the same version, exactly one succeeds. ``lease`` as for :meth:`add_scene`.

        Raises
        ------
        VersionConflict
            When another change got there first (or the scene is gone).
        """
        now = time.time()
        with self._write() as db:
            row = db.execute(
                "UPDATE scenes SET version = ?, updated = ? WHERE id = ? AND version = ? RETURNING name, created",
                (after + 1, now, scene_id, after),
            ).fetchone()
            if row is None:
                raise VersionConflict(scene_id)
            _insert_version(db, scene_id, after + 1, spec, change, now, summary)
            if lease is not None:
                self._insert_lease(db, scene_id, after + 1, lease)
        # the record of exactly the version written (a later change may already be current)
        return SceneRecord(
            scene_id, row["name"], after + 1, spec, BuildStatus.BUILDING, None, row["created"], now, summary
        )

    def set_status(
        self, scene_id: str, version: int, status: BuildStatus, error: str | None = None, *, owner: str | None = None
    ) -> bool:
        """Record the build outcome of one version; whether it was written (False: the scene is gone).

        With ``owner``: only while ``owner`` holds the version's build lease (expired or not, as
        long as no other process claimed it), and the lease is given back in the same transaction,
        so a process whose build was taken over writes nothing over its successor's.
        """
        sql = "UPDATE versions SET status = ?, error = ? WHERE scene_id = ? AND version = ?"
        args: tuple[Any, ...] = (status.value, error, scene_id, version)
        if owner is not None:
            sql += " AND EXISTS (SELECT 1 FROM build_leases l WHERE l.scene_id = ? AND l.version = ? AND l.owner = ?)"
            args += (scene_id, version, owner)
        with self._write() as db:
            written = db.execute(sql, args).rowcount
            if owner is not None:
                db.execute(_RELEASE, (scene_id, version, owner))
            return bool(written)

    def delete_scene(self, scene_id: str) -> bool:
        """Delete a scene with its versions and plans; False if there was none."""
        with self._write() as db:
            deleted = bool(db.execute("DELETE FROM scenes WHERE id = ?", (scene_id,)).rowcount > 0)
            if self._sweep_lock is not None:
                db.execute(self._sweep_lock)
            db.execute("DELETE FROM spec_parts WHERE hash NOT IN (SELECT hash FROM version_parts)")
            return deleted

    # ------------------------------------------------------------------ leases
    def _lease_insert(self) -> str:
        """SQL inserting a lease ``(scene_id, version, owner, seconds from now)``."""
        return f"INSERT INTO build_leases (scene_id, version, owner, expires) VALUES (?, ?, ?, {self._now} + ?)"

    def _insert_lease(self, db: Sql, scene_id: str, version: int, lease: tuple[str, float]) -> None:
        owner, seconds = lease
        db.execute(self._lease_insert(), (scene_id, version, owner, float(seconds)))

    def claim_build(self, scene_id: str, version: int, owner: str, seconds: float) -> bool:
        """Hold the lease of a version's build for ``seconds``: True when it was free, expired or already ``owner``'s.

        One statement (an upsert whose update is conditional), so of two processes claiming
        one build exactly one gets it. False too when the version is gone.
        """
        try:
            with self._write() as db:
                row = db.execute(
                    self._lease_insert() + " ON CONFLICT (scene_id, version) DO UPDATE "
                    "SET owner = excluded.owner, expires = excluded.expires, progress = 0 "
                    f"WHERE build_leases.owner = excluded.owner OR build_leases.expires < {self._now} "
                    "RETURNING owner",
                    (scene_id, version, owner, float(seconds)),
                ).fetchone()
        except self._missing_parent:  # the version was deleted
            return False
        return row is not None

    def renew_builds(self, owner: str, seconds: float, progress: dict[tuple[str, int], float]) -> set[tuple[str, int]]:
        """Extend ``owner``'s leases of these builds by ``seconds`` with their progress; the ones it still holds."""
        held = set()
        with self._write() as db:
            for (scene_id, version), fraction in progress.items():
                renewed = db.execute(
                    f"UPDATE build_leases SET expires = {self._now} + ?, progress = ? "
                    "WHERE scene_id = ? AND version = ? AND owner = ?",
                    (float(seconds), float(fraction), scene_id, version, owner),
                ).rowcount
                if renewed:
                    held.add((scene_id, version))
        return held

    def release_all_builds(self) -> None:
        """Forget every lease: for a database only this process uses, whose leases a stopped run left."""
        with self._write() as db:
            db.execute("DELETE FROM build_leases")

    def release_build(self, scene_id: str, version: int, owner: str) -> None:
        """Give up ``owner``'s lease of a build (it finished, failed or was called off)."""
        with self._write() as db:
            db.execute(_RELEASE, (scene_id, version, owner))

    def build_lease(self, scene_id: str, version: int) -> Lease | None:
        """The live lease of a version's build, or None (none, or expired)."""
        rows = self._read(
            f"SELECT owner, expires - {self._now} AS seconds_left, progress FROM build_leases "
            f"WHERE scene_id = ? AND version = ? AND expires >= {self._now}",
            (scene_id, version),
        )
        return Lease(rows[0]["owner"], float(rows[0]["seconds_left"]), float(rows[0]["progress"])) if rows else None

    def orphaned_builds(self) -> list[tuple[str, int]]:
        """Current versions still building that no live lease covers (their process died): ``(scene_id, version)``."""
        rows = self._read(
            "SELECT s.id, s.version FROM scenes s "
            "JOIN versions v ON v.scene_id = s.id AND v.version = s.version "
            "LEFT JOIN build_leases l ON l.scene_id = s.id AND l.version = s.version "
            f"AND l.expires >= {self._now} "
            "WHERE v.status = 'building' AND l.owner IS NULL ORDER BY s.created, s.id"
        )
        return [(r["id"], int(r["version"])) for r in rows]

    # ------------------------------------------------------------------- plans
    def add_plan(
        self, scene_id: str, version: int, request: dict[str, Any], result: dict[str, Any]
    ) -> PlanRecord | None:
        """Store a plan's request and result; None when the scene was deleted meanwhile."""
        record = PlanRecord(new_id("plan"), scene_id, version, request, result, time.time())
        order = self._plan_order
        try:
            with self._write() as db:
                db.execute(
                    "INSERT INTO plans (id, scene_id, version, request, result, created) VALUES (?, ?, ?, ?, ?, ?)",
                    (record.id, scene_id, version, json.dumps(request), json.dumps(result), record.created),
                )
                if self.plans_kept is not None:  # the newest are kept, the one just written among them
                    db.execute(
                        f"DELETE FROM plans WHERE scene_id = ? AND {order} NOT IN "
                        f"(SELECT {order} FROM plans WHERE scene_id = ? ORDER BY {order} DESC LIMIT ?)",
                        (scene_id, scene_id, self.plans_kept),
                    )
        except self._missing_parent:  # the scene row is gone (foreign key)
            return None
        return record

    def plan(self, scene_id: str, plan_id: str) -> PlanRecord | None:
        """One stored plan of a scene, or None."""
        rows = self._read(f"SELECT {_PLAN} FROM plans WHERE id = ? AND scene_id = ?", (plan_id, scene_id))
        return _plan(rows[0]) if rows else None

    def latest_plan(self, scene_id: str, version: int) -> PlanRecord | None:
        """The newest plan of one version of a scene, or None."""
        rows = self._read(
            f"SELECT {_PLAN} FROM plans WHERE scene_id = ? AND version = ? ORDER BY created DESC, id LIMIT 1",
            (scene_id, version),
        )
        return _plan(rows[0]) if rows else None

    def plans(self, scene_id: str, *, limit: int = 100) -> list[PlanRecord]:
        """The latest ``limit`` plans of a scene, newest first."""
        rows = self._read(
            f"SELECT {_PLAN} FROM plans WHERE scene_id = ? ORDER BY created DESC, id LIMIT ?", (scene_id, limit)
        )
        return [_plan(r) for r in rows]


def without_password(url: str) -> str:
    """``url`` with its password, if any, replaced by ``***`` (for logs and errors).

    The user information is everything between ``://`` and the last ``@``, whatever characters
    an unencoded password holds; a ``password=`` parameter is masked too. Nothing is parsed that
    could fail on an unusual URL (several hosts, a port that is no number).
    """
    scheme, sep, rest = url.partition("://")
    if not sep:
        return url
    at = rest.rfind("@")
    if at >= 0 and ":" in rest[:at]:
        rest = rest[: rest.index(":")] + ":***" + rest[at:]
    return scheme + sep + re.sub(r"(?i)(password=)[^&\s]*", r"\1***", rest)


def open_store(
    database: str | Path, *, plans_kept: int | None = None, pool_size: int = 10, timeout: float = 10.0
) -> Store:
    """The store ``RFVOL_DATABASE`` names, opened and migrated.

    Parameters
    ----------
    database : str or path
        ``postgresql://user:password@host:port/name`` (or ``postgres://``) for PostgreSQL; a
        file path or ``sqlite:///path`` for the embedded SQLite store (``:memory:`` for a
        throw-away one).
    plans_kept : int, optional
    pool_size : int
        Most connections a PostgreSQL store holds open.
    timeout : float
        Seconds a PostgreSQL store waits for its server (at start-up, and for each connection).

    Raises
    ------
    StoreUnavailable
        When the database cannot be opened, naming ``RFVOL_DATABASE`` (the password left out).
    """
    text = str(database)
    scheme = text.split("://", 1)[0].lower() if "://" in text else ""
    if scheme in ("postgresql", "postgres"):
        from service.store_postgres import PostgresStore

        return PostgresStore(text, plans_kept=plans_kept, pool_size=pool_size, timeout=timeout)
    from service.store_sqlite import SqliteStore

    if scheme == "sqlite":
        path = text.split("://", 1)[1]
        if not path.startswith("/"):
            raise StoreUnavailable(
                f"RFVOL_DATABASE {text!r}: write sqlite:///relative/path or sqlite:////absolute/path"
            )
        return SqliteStore(path[1:], plans_kept=plans_kept)
    if scheme:
        raise StoreUnavailable(
            f"RFVOL_DATABASE {text!r}: unknown scheme {scheme!r}; use a file path, sqlite:///path or postgresql://…"
        )
    return SqliteStore(text, plans_kept=plans_kept)


def _mesh(row: Any) -> MeshRecord:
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
    db: Sql,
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
        db.execute("INSERT INTO spec_parts (hash, body) VALUES (?, ?) ON CONFLICT DO NOTHING", (digest, body))
        db.execute(
            "INSERT INTO version_parts (scene_id, version, position, key, hash) VALUES (?, ?, ?, ?, ?)",
            (scene_id, version, position, key, digest),
        )


def _spec(db: Sql, row: Any) -> dict[str, Any]:
    """A version's spec: from its parts, or from the whole spec a version stored before parts holds."""
    if row["spec"]:
        spec: dict[str, Any] = json.loads(row["spec"])
        return spec
    parts = db.execute(
        "SELECT p.key, b.body FROM version_parts p JOIN spec_parts b ON b.hash = p.hash "
        "WHERE p.scene_id = ? AND p.version = ? ORDER BY p.position",
        (row["id"], row["version"]),
    ).fetchall()
    return {part["key"]: json.loads(part["body"]) for part in parts}


def _scene(db: Sql, row: Any) -> SceneRecord:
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


def _plan(row: Any) -> PlanRecord:
    return PlanRecord(
        row["id"],
        row["scene_id"],
        row["version"],
        json.loads(row["request"]),
        json.loads(row["result"]),
        row["created"],
    )
