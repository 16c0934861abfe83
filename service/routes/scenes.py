"""``/scenes``: create (201 when built, 202 while building), list, read, delete, history."""

from __future__ import annotations

import io
from typing import Annotated

import trimesh
from fastapi import APIRouter, File, Form, UploadFile
from fastapi.responses import Response

from rfvol.errors import SceneFileError
from rfvol.ompl_problem import ball_radius, parse_cfg, read_world, scene_spec
from service.bodies import JsonRoute
from service.changes import new_scene, with_ids
from service.deps import CatalogueDep, RegistryDep, SceneDep, StoreDep
from service.problems import LimitExceeded, error_responses
from service.schemas import SceneOut, SceneSpec, VersionOut
from service.views import scene_view, version_list

__all__ = ["router"]

router = APIRouter(prefix="/scenes", tags=["scenes"], route_class=JsonRoute)

_CREATED = {
    202: {"model": SceneOut, "description": "Accepted: a large scene builds in the background"},
    **error_responses(400, 413, 422, 503),
}
"""The answers of a scene's creation besides its 201 (both ways of creating one)."""


@router.post(
    "",
    status_code=201,
    response_model=SceneOut,
    responses=_CREATED,
    summary="Create a scene (the library's scene file)",
)
def create_scene(body: SceneSpec, store: StoreDep, registry: RegistryDep, catalogue: CatalogueDep) -> Response:
    return new_scene(with_ids(body.to_library()), store=store, registry=registry, catalogue=catalogue)


MAX_CFG_BYTES = 1 << 20
"""Largest OMPL.app cfg accepted (theirs are a few kilobytes)."""


@router.post(
    "/ompl",
    status_code=201,
    response_model=SceneOut,
    responses=_CREATED,
    summary="Create a scene from an OMPL.app problem: its .cfg, its world mesh (COLLADA), optionally its robot",
)
def import_ompl(
    cfg: Annotated[UploadFile, File(description="The OMPL.app problem (.cfg)")],
    world: Annotated[UploadFile, File(description="The environment mesh the cfg's world names (.dae)")],
    store: StoreDep,
    registry: RegistryDep,
    catalogue: CatalogueDep,
    robot: Annotated[UploadFile | None, File(description="The robot mesh (.dae), for radius=bounding")] = None,
    radius: Annotated[
        str, Form(max_length=40, description="The ball's radius, or 'bounding': the robot's bounding sphere")
    ] = "0",
    resolution: Annotated[int, Form(ge=2, le=100_000, description="Voxels along the bounds' longest side")] = 128,
) -> Response:
    text = cfg.file.read(MAX_CFG_BYTES + 1)
    if len(text) > MAX_CFG_BYTES:
        raise LimitExceeded(
            f"the cfg is over {MAX_CFG_BYTES} bytes", extra={"parameter": "cfg", "limit": MAX_CFG_BYTES}
        )
    try:
        decoded = text.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SceneFileError(f"the cfg is not UTF-8 text: {exc}", parameter="cfg", value=cfg.filename) from None
    problem = parse_cfg(decoded, source=cfg.filename or "cfg", strict=True)  # the cheap checks before any mesh

    def robot_mesh() -> trimesh.Trimesh:
        if robot is None:
            raise SceneFileError("radius 'bounding' needs the robot mesh (a robot file)", parameter="robot", value=None)
        return catalogue.check(lambda: read_world(robot.filename or "robot.dae", robot.file.read()))

    ball = ball_radius(radius, robot_mesh, text=True)
    name = world.filename or problem.world
    mesh = catalogue.check(lambda: read_world(name, world.file.read()))
    exported = mesh.export(file_type="ply", encoding="binary")
    ply = io.BytesIO(exported if isinstance(exported, bytes) else str(exported).encode())
    record = catalogue.add_upload(
        ply, filename=f"{problem.name}_world.ply", file_type="ply", name=f"{problem.name} world"
    )
    spec = scene_spec(problem, mesh=record.id, radius=ball, resolution=resolution)
    return new_scene(with_ids(spec), store=store, registry=registry, catalogue=catalogue)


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
