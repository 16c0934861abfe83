"""What the store holds and answers with: the records of meshes, scenes, plans and build leases, and its errors.

:mod:`service.store` reads and writes them; the rest of the service passes them around.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

__all__ = [
    "BuildStatus",
    "Lease",
    "MeshRecord",
    "PlanRecord",
    "SceneRecord",
    "StoreRefused",
    "StoreUnavailable",
    "VersionConflict",
    "new_id",
]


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


@dataclass(frozen=True)
class Lease:
    """Who builds one version now, and how far they said they were."""

    owner: str
    seconds_left: float
    progress: float


def new_id(prefix: str) -> str:
    """A random id such as ``scene_3f2a…`` (16 hex digits)."""
    return f"{prefix}_{uuid.uuid4().hex[:16]}"


class StoreUnavailable(RuntimeError):
    """The database cannot be reached (at start-up, or while a request uses it)."""


class StoreRefused(ValueError):
    """The database refuses a value (PostgreSQL stores no NUL character in text)."""
