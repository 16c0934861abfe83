"""Service settings, read from ``RFVOL_*`` environment variables.

Nothing is read at import time: :func:`service.app.create_app` takes a
:class:`Settings` (tests pass one explicitly; the console entry point builds
one from the environment).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from rfvol.field import DEFAULT_BAND
from rfvol.grid import DEFAULT_MAX_VOXELS

__all__ = ["BUNDLED_MESHES", "Settings"]

BUNDLED_MESHES = Path(__file__).resolve().parent.parent / "meshes"
"""The sample meshes shipped with the project (``meshes/`` beside ``service/``)."""


class Settings(BaseSettings):
    """Every knob of the service; the environment variable is ``RFVOL_`` + the upper-case name."""

    model_config = SettingsConfigDict(env_prefix="RFVOL_", extra="ignore", frozen=True)

    host: str = Field(default="127.0.0.1", description="Address uvicorn listens on.")
    port: int = Field(default=8000, ge=1, le=65535, description="Port uvicorn listens on.")
    database: str = Field(
        default="rfvol.sqlite3",
        description="Where meshes, scenes, versions and plans are kept: a SQLite file path (or sqlite:///path), the embedded default; or postgresql://user:password@host:port/name for a PostgreSQL database that several API processes share (needs rfvol[postgresql]).",
    )
    database_pool: int = Field(
        default=10, ge=1, description="Most connections one process holds open to a PostgreSQL database."
    )
    database_timeout: float = Field(
        default=10.0,
        gt=0,
        description="Seconds to wait for a PostgreSQL server at start-up, and for a working connection afterwards (503 beyond).",
    )
    meshes_dir: Path = Field(default=BUNDLED_MESHES, description="Directory of bundled meshes served by GET /meshes.")
    backend: Literal["auto", "open3d", "reference"] = Field(
        default="auto", description="Distance backend for scene builds."
    )
    field_band: float = Field(
        default=DEFAULT_BAND,
        ge=0,
        description="An obstacle's exact distance is kept only where it may be below this many times the clearance of everything else (0: at every voxel).",
    )
    max_voxels: int = Field(
        default=DEFAULT_MAX_VOXELS, ge=1, description="Largest grid a scene may ask for (checked before allocation)."
    )
    dask_scheduler: str | None = Field(
        default=None,
        description="Address (tcp://host:port) of a Dask scheduler: scene builds compute their distance queries (the blocks' centres, the exact blocks) on its workers (unset: on this process's threads; needs rfvol[dask]).",
    )
    dask_fallback: bool = Field(
        default=True,
        description="When the Dask cluster fails during a build, compute its remaining jobs and later rounds here instead of failing the build.",
    )
    sync_build_voxels: int = Field(
        default=300_000,
        ge=0,
        description="Scenes up to this many voxels are built before POST /scenes answers 201; larger ones answer 202.",
    )
    max_upload_bytes: int = Field(
        default=64 * 2**20, ge=1, description="Largest mesh upload (a multipart body) in bytes."
    )
    max_json_bytes: int = Field(
        default=4 * 2**20,
        ge=1,
        description="Largest JSON (or any other non-multipart) request body in bytes: 413 beyond, before it is read.",
    )
    max_json_depth: int = Field(
        default=32, ge=4, le=200, description="Deepest nesting of arrays and objects in a JSON body (422 beyond)."
    )
    max_text_bytes: int = Field(
        default=64 * 2**10,
        ge=1,
        description="Largest free-form value kept with a scene (its query, its trajectories), as JSON bytes (422 beyond).",
    )
    max_triangles: int = Field(
        default=2_000_000, ge=1, description="Most triangles in one uploaded mesh, and in all the meshes of one scene."
    )
    max_obstacles: int = Field(default=64, ge=1, description="Most obstacles in one scene.")
    max_via: int = Field(default=32, ge=0, description="Most via sites in one plan (each is a leg of search).")
    max_builds: int = Field(default=1, ge=1, description="Scene builds running at once.")
    build_lease: float = Field(
        default=30.0,
        gt=0,
        description="Seconds a process's claim on a build lasts unless renewed (every third of it while it runs); a process that dies has its builds taken over by another within about 4/3 of this.",
    )
    max_queued_builds: int = Field(
        default=8, ge=0, description="Builds waiting for a worker before new ones are refused with 503."
    )
    plan_workers: int = Field(default=2, ge=1, description="Threads computing plans, roadmaps and slices.")
    small_build_workers: int = Field(
        default=1,
        ge=1,
        description="Threads building scenes up to sync_build_voxels, so that they never queue behind large builds.",
    )
    render_workers: int = Field(default=2, ge=1, description="Threads drawing PNG snapshots and slices.")
    max_queued_renders: int = Field(
        default=8, ge=0, description="Drawings waiting for a render thread before new ones are refused with 503."
    )
    loaded_scenes: int = Field(
        default=8, ge=1, description="Built scenes kept in memory; others are rebuilt on demand."
    )
    loaded_bytes: int = Field(
        default=4 * 2**30,
        ge=1,
        description="Bytes of built scenes (fields and planner caches) kept in memory; the least recently used beyond are freed.",
    )
    mesh_cache_bytes: int = Field(default=256 * 2**20, ge=0, description="Bytes of parsed meshes kept in memory.")
    scene_cache_bytes: int = Field(
        default=512 * 2**20, ge=0, description="Bytes of validated scenes (their obstacles' arrays) kept in memory."
    )
    plans_kept: int = Field(
        default=1000, ge=1, description="Plans stored per scene; a new one beyond drops the oldest."
    )
    api_key: str | None = Field(
        default=None, description="When set, every request except /health needs header X-API-Key with this value."
    )
    cors_origins: list[str] = Field(
        default_factory=list, description="Origins allowed by CORS (JSON list); empty turns CORS off."
    )

    @field_validator("field_band")
    @classmethod
    def _band_off_or_at_least_one(cls, value: float) -> float:
        if 0 < value < 1:
            raise ValueError("field_band must be 0 (off) or >= 1: below 1 the clearance would no longer be exact")
        return value

    @field_validator("database", mode="before")
    @classmethod
    def _path_as_text(cls, value: object) -> object:
        """A :class:`pathlib.Path` (as the tests pass) is a SQLite file."""
        return str(value) if isinstance(value, Path) else value

    @field_validator("api_key", "dask_scheduler", mode="before")
    @classmethod
    def _empty_key_is_none(cls, value: object) -> object:
        """``RFVOL_API_KEY=`` or ``RFVOL_DASK_SCHEDULER=`` (empty, as compose passes an unset variable) turns it off."""
        return None if value == "" else value
