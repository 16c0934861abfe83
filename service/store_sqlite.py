"""The embedded store: one SQLite file, the default with nothing else installed.

Every write is one ``BEGIN IMMEDIATE`` transaction on a connection opened with
``synchronous=FULL`` in WAL mode, so a write that returned has reached the disk and a crash
in the middle of one leaves the previous state. One connection serves the process's threads
under a lock: SQLite is a single writer.
"""

from __future__ import annotations

import sqlite3
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from service.migrations import migrate
from service.records import StoreUnavailable
from service.store import Store

__all__ = ["SqliteStore"]

_PRAGMAS = ("journal_mode", "synchronous", "foreign_keys")
"""The connection settings :meth:`SqliteStore.pragma` reports."""


class SqliteStore(Store):
    """SQLite-backed store.

    Parameters
    ----------
    path : path
        The database file (created with its parent directory if missing);
        ``":memory:"`` for a throw-away store.
    plans_kept : int, optional
        Plans kept per scene; adding one beyond drops the oldest (default: all).

    Raises
    ------
    StoreUnavailable
        When the file cannot be opened or is not an rfvol database SQLite can read.
    """

    dialect = "sqlite"
    _plan_order = "rowid"  # the order of insertion under the write lock
    _missing_parent = (sqlite3.IntegrityError,)
    _now = "((julianday('now') - 2440587.5) * 86400.0)"
    shared = False

    def __init__(self, path: str | Path, *, plans_kept: int | None = None) -> None:
        self.plans_kept = plans_kept
        self.path = str(path)
        self._lock = threading.RLock()
        try:
            if self.path != ":memory:":
                Path(self.path).parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
            self._db.row_factory = sqlite3.Row
            self._db.execute("PRAGMA foreign_keys = ON")
            self._db.execute("PRAGMA journal_mode = WAL")
            self._db.execute("PRAGMA synchronous = FULL")
            with self._write() as db:
                migrate(db, self.dialect, adopt=_adopt)
        except (OSError, sqlite3.DatabaseError) as error:
            raise StoreUnavailable(
                f"RFVOL_DATABASE {self.path!r}: cannot open the SQLite database ({error})"
            ) from error

    def close(self) -> None:
        """Close the connection (the store is unusable afterwards)."""
        with self._lock:
            self._db.close()

    def location(self) -> str:
        """The database file."""
        return self.path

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

    @contextmanager
    def _reading(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            yield self._db


def _adopt(db: sqlite3.Connection, recorded: set[int]) -> set[int]:
    """For a database made before migrations were numbered: 1 if it has the tables, 2 if versions has summaries.

    Migration 1 creates its tables only where missing, so only 2 (a column) must not run twice.
    """
    if db.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'scenes'").fetchone() is None:
        return recorded  # a new database: every migration runs
    columns = {row["name"] for row in db.execute("PRAGMA table_info(versions)")}
    return recorded | {1} | ({2} if "summary" in columns else set())
