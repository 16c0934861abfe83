"""``/scenes``: create (201 when built, 202 while building), list, read, delete, history."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import Response

from service.bodies import JsonRoute
from service.changes import new_scene, with_ids
from service.deps import CatalogueDep, RegistryDep, SceneDep, StoreDep
from service.problems import error_responses
from service.schemas import SceneOut, SceneSpec, VersionOut
from service.views import scene_view, version_list

__all__ = ["router"]

router = APIRouter(prefix="/scenes", tags=["scenes"], route_class=JsonRoute)


@router.post(
    "",
    status_code=201,
    response_model=SceneOut,
    responses={
        202: {"model": SceneOut, "description": "Accepted: a large scene builds in the background"},
        **error_responses(400, 413, 422, 503),
    },
    summary="Create a scene (the library's scene file)",
)
def create_scene(body: SceneSpec, store: StoreDep, registry: RegistryDep, catalogue: CatalogueDep) -> Response:
    return new_scene(with_ids(body.to_library()), store=store, registry=registry, catalogue=catalogue)


@router.get("", response_model=list[SceneOut], summary="List scenes")
def list_scenes(store: StoreDep, registry: RegistryDep, catalogue: CatalogueDep) -> list[SceneOut]:
    return [scene_view(record, registry, catalogue) for record in store.scenes()]


@router.get(
    "/{scene_id}",
    response_model=SceneOut,
    responses=error_responses(404, 422),
    summary="A scene with its build status and progress",
)
def get_scene(record: SceneDep, registry: RegistryDep, catalogue: CatalogueDep) -> SceneOut:
    return scene_view(record, registry, catalogue)


@router.get(
    "/{scene_id}/versions",
    response_model=list[VersionOut],
    responses=error_responses(404, 422),
    summary="The history of a scene's changes",
)
def scene_versions(record: SceneDep, store: StoreDep) -> list[VersionOut]:
    return version_list(store.versions(record.id))


@router.delete(
    "/{scene_id}",
    status_code=204,
    responses=error_responses(404, 422),
    summary="Delete a scene, its versions and plans (cancels its build)",
)
def delete_scene(record: SceneDep, store: StoreDep, registry: RegistryDep) -> Response:
    store.delete_scene(record.id)
    registry.forget(record.id)
    return Response(status_code=204)
