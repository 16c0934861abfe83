"""``/scenes/{id}/obstacles``: add, move, re-weight and remove obstacles; each makes a new version."""

from __future__ import annotations

import copy
from typing import Annotated, Any

from fastapi import APIRouter
from fastapi import Path as PathParam
from fastapi.responses import Response

from service.deps import RegistryDep, SceneDep, StoreDep
from service.problems import Conflict, NotFound
from service.registry import Registry
from service.routes.scenes import built_response, scene_view, with_ids
from service.schemas import ObstaclePatch, ObstacleSpec, SceneOut
from service.store import SceneRecord, Store, VersionConflict

router = APIRouter(prefix="/scenes/{scene_id}/obstacles", tags=["obstacles"])

ObstacleId = Annotated[str, PathParam(max_length=200)]
_CHANGED: dict[int | str, dict[str, Any]] = {
    200: {"model": SceneOut, "description": "Changed and rebuilt (small scene)"},
    202: {"model": SceneOut, "description": "Changed; the new version builds in the background"},
}


def _index(record: SceneRecord, obstacle_id: str) -> int:
    for index, obstacle in enumerate(record.spec.get("obstacles", [])):
        if obstacle.get("id") == obstacle_id:
            return index
    ids = [o.get("id") for o in record.spec.get("obstacles", [])]
    raise NotFound(
        f"scene {record.id!r} has no obstacle {obstacle_id!r}; obstacles: {ids}",
        extra={"scene_id": record.id, "obstacle_id": obstacle_id},
    )


def _change(
    record: SceneRecord, store: Store, registry: Registry, spec: dict[str, Any], change: dict[str, Any], *, ok: int, location: str
) -> Response:
    scene = registry.check(lambda: registry.scene_from_spec(spec))
    with registry.reserved() as slot:
        try:
            new = store.add_version(record.id, after=record.version, spec=spec, change=change)
        except VersionConflict:
            raise Conflict(
                f"scene {record.id!r} changed (or was deleted) while this change was made; read it again and retry",
                extra={"scene_id": record.id, "version": record.version},
            ) from None
        state = registry.submit(new, scene, slot)
    return built_response(store, registry, new, state, scene, ok=ok, location=location)


@router.get("", summary="The obstacles of a scene's current version")
def list_obstacles(record: SceneDep, registry: RegistryDep) -> list[dict[str, Any]]:
    return [o.model_dump() for o in scene_view(record, registry).obstacles]


@router.post("", status_code=201, response_model=SceneOut, responses=_CHANGED, summary="Add an obstacle (new version)")
def add_obstacle(body: ObstacleSpec, record: SceneDep, store: StoreDep, registry: RegistryDep) -> Response:
    spec = copy.deepcopy(record.spec)
    obstacles = spec.setdefault("obstacles", [])
    entry = body.model_dump(exclude_none=True)
    obstacles.append(entry)
    with_ids(spec)  # names the new entry as POST /scenes would
    change = {"op": "add", "obstacle": entry["id"]}
    return _change(record, store, registry, spec, change, ok=201, location=f"/scenes/{record.id}/obstacles/{entry['id']}")


@router.patch("/{obstacle_id}", response_model=SceneOut, responses=_CHANGED, summary="Move and/or re-weight an obstacle (new version)")
def patch_obstacle(
    obstacle_id: ObstacleId, body: ObstaclePatch, record: SceneDep, store: StoreDep, registry: RegistryDep
) -> Response:
    spec = copy.deepcopy(record.spec)
    entry = spec["obstacles"][_index(record, obstacle_id)]
    change: dict[str, Any] = {"op": "patch", "obstacle": obstacle_id}
    if body.transform is not None:
        entry["transform"] = change["transform"] = body.transform
    if body.weight is not None:
        entry.pop("angle", None)
        entry["weight"] = change["weight"] = body.weight
    if body.angle is not None:
        entry.pop("weight", None)
        entry["angle"] = change["angle"] = body.angle
    return _change(record, store, registry, spec, change, ok=200, location=f"/scenes/{record.id}")


@router.delete("/{obstacle_id}", response_model=SceneOut, responses=_CHANGED, summary="Remove an obstacle (new version)")
def delete_obstacle(obstacle_id: ObstacleId, record: SceneDep, store: StoreDep, registry: RegistryDep) -> Response:
    spec = copy.deepcopy(record.spec)
    del spec["obstacles"][_index(record, obstacle_id)]
    change = {"op": "remove", "obstacle": obstacle_id}
    return _change(record, store, registry, spec, change, ok=200, location=f"/scenes/{record.id}")
