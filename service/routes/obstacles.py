"""``/scenes/{id}/obstacles``: add, move, re-weight and remove obstacles; each makes a new version."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter
from fastapi import Path as PathParam
from fastapi.responses import Response

from service.bodies import JsonRoute
from service.changes import new_version, with_ids
from service.deps import CatalogueDep, RegistryDep, SceneDep, StoreDep
from service.problems import NotFound, error_responses
from service.records import SceneRecord
from service.schemas import ObstacleOut, ObstaclePatch, ObstacleSpec, SceneOut
from service.views import obstacle_list

__all__ = ["router"]

router = APIRouter(prefix="/scenes/{scene_id}/obstacles", tags=["obstacles"], route_class=JsonRoute)

ObstacleId = Annotated[str, PathParam(max_length=200)]
_CHANGED: dict[int | str, dict[str, Any]] = {
    200: {"model": SceneOut, "description": "Changed and rebuilt (small scene)"},
    202: {"model": SceneOut, "description": "Changed; the new version builds in the background"},
    **error_responses(404, 409, 422, 503),
}
_CHANGED_WITH_BODY = {**_CHANGED, **error_responses(400, 413)}


def _edited(spec: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``spec`` whose obstacle list and entries may be changed: nothing else is copied (user JSON is never deep-copied)."""
    return {**spec, "obstacles": [dict(o) for o in spec.get("obstacles", [])]}


def _index(record: SceneRecord, obstacle_id: str) -> int:
    for index, obstacle in enumerate(record.spec.get("obstacles", [])):
        if obstacle.get("id") == obstacle_id:
            return index
    ids = [o.get("id") for o in record.spec.get("obstacles", [])]
    raise NotFound(
        f"scene {record.id!r} has no obstacle {obstacle_id!r}; obstacles: {ids}",
        extra={"scene_id": record.id, "obstacle_id": obstacle_id},
    )


@router.get(
    "",
    response_model=list[ObstacleOut],
    responses=error_responses(404, 422),
    summary="The obstacles of a scene's current version",
)
def list_obstacles(record: SceneDep, registry: RegistryDep, catalogue: CatalogueDep) -> list[ObstacleOut]:
    return obstacle_list(record, registry, catalogue)


@router.post(
    "", status_code=201, response_model=SceneOut, responses=_CHANGED_WITH_BODY, summary="Add an obstacle (new version)"
)
def add_obstacle(
    body: ObstacleSpec, record: SceneDep, store: StoreDep, registry: RegistryDep, catalogue: CatalogueDep
) -> Response:
    spec = _edited(record.spec)
    obstacles = spec.setdefault("obstacles", [])
    entry = body.model_dump(exclude_none=True)
    obstacles.append(entry)
    with_ids(spec)  # names the new entry as POST /scenes would
    change = {"op": "add", "obstacle": entry["id"]}
    location = f"/scenes/{record.id}/obstacles/{entry['id']}"
    return new_version(
        record, spec, change, store=store, registry=registry, catalogue=catalogue, ok=201, location=location
    )


@router.patch(
    "/{obstacle_id}",
    response_model=SceneOut,
    responses=_CHANGED_WITH_BODY,
    summary="Move and/or re-weight an obstacle (new version)",
)
def patch_obstacle(
    obstacle_id: ObstacleId,
    body: ObstaclePatch,
    record: SceneDep,
    store: StoreDep,
    registry: RegistryDep,
    catalogue: CatalogueDep,
) -> Response:
    spec = _edited(record.spec)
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
    return new_version(
        record,
        spec,
        change,
        store=store,
        registry=registry,
        catalogue=catalogue,
        ok=200,
        location=f"/scenes/{record.id}",
    )


@router.delete(
    "/{obstacle_id}", response_model=SceneOut, responses=_CHANGED, summary="Remove an obstacle (new version)"
)
def delete_obstacle(
    obstacle_id: ObstacleId, record: SceneDep, store: StoreDep, registry: RegistryDep, catalogue: CatalogueDep
) -> Response:
    spec = _edited(record.spec)
    del spec["obstacles"][_index(record, obstacle_id)]
    change = {"op": "remove", "obstacle": obstacle_id}
    return new_version(
        record,
        spec,
        change,
        store=store,
        registry=registry,
        catalogue=catalogue,
        ok=200,
        location=f"/scenes/{record.id}",
    )
