"""Versioned schema migrations: numbered SQL files per database, applied at start-up.

``sqlite/NNNN_name.sql`` and ``postgresql/NNNN_name.sql`` hold the same changes in each
database's dialect, with the same numbers. :func:`migrate` runs, in one transaction, every file
whose number ``schema_migrations`` does not yet record, in order, and records it; a database
already past the newest file this release knows is refused (an older rfvol must not write to a
newer schema). Two processes starting at once on one PostgreSQL database serialize on an
advisory lock, so each file runs exactly once.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from typing import Any

__all__ = ["Migration", "SchemaTooNew", "migrate", "migrations"]

_NAME = re.compile(r"^(\d{4})_([a-z0-9_]+)\.sql$")
_ADVISORY_KEY = 0x72667601
"""The PostgreSQL advisory lock migrations hold ("rfv" 1)."""


class SchemaTooNew(RuntimeError):
    """The database was migrated by a newer release than this one."""


@dataclass(frozen=True)
class Migration:
    """One numbered SQL file."""

    number: int
    name: str
    statements: tuple[str, ...]


def migrations(dialect: str) -> list[Migration]:
    """The migrations of ``dialect`` (``'sqlite'`` or ``'postgresql'``), in order."""
    found = []
    for entry in resources.files(__package__).joinpath(dialect).iterdir():
        match = _NAME.match(entry.name)
        if match:
            found.append(Migration(int(match[1]), match[2], _statements(entry.read_text(encoding="utf-8"))))
    found.sort(key=lambda m: m.number)
    if [m.number for m in found] != list(range(1, len(found) + 1)):
        raise RuntimeError(f"the {dialect} migrations are not numbered 1, 2, …: {[m.number for m in found]}")
    return found


def _statements(text: str) -> tuple[str, ...]:
    """A file's statements: split at semicolons that end a line, comment-only pieces dropped."""
    pieces = re.split(r";\s*(?:\n|$)", text)
    kept = []
    for piece in pieces:
        code = "\n".join(line for line in piece.splitlines() if not line.lstrip().startswith("--")).strip()
        if code:
            kept.append(code)
    return tuple(kept)


def migrate(
    db: Any,
    dialect: str,
    *,
    adopt: Callable[[Any, set[int]], set[int]] | None = None,
) -> list[int]:
    """Bring the schema up to date inside the caller's open transaction ``db``; the numbers applied now.

    Parameters
    ----------
    db : connection
        Its ``execute(sql, args)`` runs in one transaction the caller commits.
    dialect : {'sqlite', 'postgresql'}
    adopt : callable, optional
        ``adopt(db, recorded) -> recorded``: for a database made before migrations were
        numbered, the numbers its tables already reflect.

    Raises
    ------
    SchemaTooNew
        When the database records a migration this release does not have.
    """
    if dialect == "postgresql":
        db.execute("SELECT pg_advisory_xact_lock(?)", (_ADVISORY_KEY,))
    real = "DOUBLE PRECISION" if dialect == "postgresql" else "REAL"
    db.execute(
        "CREATE TABLE IF NOT EXISTS schema_migrations "
        f"(number INTEGER PRIMARY KEY, name TEXT NOT NULL, applied {real} NOT NULL)"
    )
    recorded = {int(row["number"]) for row in db.execute("SELECT number FROM schema_migrations").fetchall()}
    known = migrations(dialect)
    if recorded and max(recorded) > len(known):
        raise SchemaTooNew(
            f"the database's schema is at migration {max(recorded)}, this rfvol knows up to {len(known)}: "
            "run a newer rfvol on it"
        )
    if adopt is not None and not recorded:
        for number in sorted(adopt(db, recorded)):
            db.execute(
                "INSERT INTO schema_migrations (number, name, applied) VALUES (?, ?, ?)",
                (number, known[number - 1].name, time.time()),
            )
            recorded.add(number)
    applied = []
    for migration in known:
        if migration.number in recorded:
            continue
        for statement in migration.statements:
            db.execute(statement)
        db.execute(
            "INSERT INTO schema_migrations (number, name, applied) VALUES (?, ?, ?)",
            (migration.number, migration.name, time.time()),
        )
        applied.append(migration.number)
    return applied
