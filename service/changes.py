"""Writes that make a scene version: admit the spec, reserve a build, store it, queue it, answer.

A new scene (``POST /scenes``) and every change of its obstacles go the same
way. The spec is admitted (:func:`service.admission.admit_scene`) before
anything is written; a place in the build queue is reserved before the
version is stored, so a full queue (503) leaves nothing half-done. A small
scene is built before the answer (``ok``: 201 or 200), a large one answers
202 while it builds.
"""

from __future__ import annotations

from typing import Any

from fastapi.responses import Response

from rfvol import Scene
from service.admission import admit_scene
from service.catalogue import MeshCatalogue
from service.problems import Conflict, NotFound
from service.records import SceneRecord, VersionConflict
from service.registry import BuildState, Registry
from service.store import Store
from service.views import json_response, scene_summary, scene_view

__all__ = ["new_scene", "new_version", "with_ids"]


def with_ids(spec: dict[str, Any]) -> dict[str, Any]:
    """The spec with every obstacle's id written out (``obstacle<n>``), so ids survive later removals."""
    obstacles = spec.get("obstacles", [])
    taken = {o["id"] for o in obstacles if "id" in o}
    for index, obstacle in enumerate(obstacles):
        if "id" not in obstacle:
            name, n = f"obstacle{index}", index
            while name in taken:
                n += 1
                name = f"obstacle{n}"
            obstacle["id"] = name
            taken.add(name)
    return spec


def new_scene(spec: dict[str, Any], *, store: Store, registry: Registry, catalogue: MeshCatalogue) -> Response:
    """Store a new scene at version 1 and queue its build; 201 once built when small, else 202."""
    scene = catalogue.check(lambda: admit_scene(spec, catalogue=catalogue, limits=registry.settings))
    with registry.reserved() as slot:
        record = store.add_scene(spec, summary=scene_summary(scene, spec).model_dump(), lease=registry.lease())
        state = registry.submit(record, scene, slot, leased=True)  # the lease came with the write
    return _answer(
        record,
        state,
        scene,
        store=store,
        registry=registry,
        catalogue=catalogue,
        ok=201,
        location=f"/scenes/{record.id}",
    )


def new_version(
    record: SceneRecord,
    spec: dict[str, Any],
    change: dict[str, Any],
    *,
    store: Store,
    registry: Registry,
    catalogue: MeshCatalogue,
    ok: int,
    location: str,
) -> Response:
    """Make ``spec`` the version after ``record``'s and queue its build; ``ok`` once built when small, else 202.

    Raises
    ------
    Conflict
        When the scene changed (or was deleted) since ``record`` was read.
    """
    scene = catalogue.check(lambda: admit_scene(spec, catalogue=catalogue, limits=registry.settings))
    with registry.reserved() as slot:
        try:
            new = store.add_version(
                record.id,
                after=record.version,
                spec=spec,
                change=change,
                summary=scene_summary(scene, spec).model_dump(),
                lease=registry.lease(),
            )
        except VersionConflict:
            raise Conflict(
                f"scene {record.id!r} changed (or was deleted) while this change was made; read it again and retry",
                extra={"scene_id": record.id, "version": record.version},
            ) from None
        state = registry.submit(new, scene, slot, leased=True)  # the lease came with the write
    return _answer(new, state, scene, store=store, registry=registry, catalogue=catalogue, ok=ok, location=location)


def _answer(
    record: SceneRecord,
    state: BuildState,
    scene: Scene,
    *,
    store: Store,
    registry: Registry,
    catalogue: MeshCatalogue,
    ok: int,
    location: str,
) -> Response:
    """Answer a write that queued a build: ``ok`` once built when the scene is small, else 202."""
    code = 202
    if registry.is_small(scene):
        registry.wait(state)
        code = ok
    current = store.scene(record.id)
    if current is None:
        raise NotFound(f"scene {record.id!r} was deleted meanwhile", extra={"scene_id": record.id})
    view = scene_view(current, registry, catalogue, scene if current.version == record.version else None)
    return json_response(view, status_code=code, headers={"Location": location})
