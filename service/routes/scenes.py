"""``/scenes``: create (201 when built, 202 while building), list, read, delete, history."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from fastapi.responses import JSONResponse, Response

from rfvol import Scene
from service.deps import RegistryDep, SceneDep, StoreDep
from service.problems import Busy
from service.registry import Registry
from service.schemas import SceneOut, SceneSpec, json_safe
from service.store import SceneRecord

router = APIRouter(prefix="/scenes", tags=["scenes"])


def scene_view(record: SceneRecord, registry: Registry, scene: Scene | None = None) -> SceneOut:
    """The public view of a scene at its current version."""
    scene = scene if scene is not None else registry.scene_of(record)
    grid = scene.grid(max_voxels=registry.settings.max_voxels)
    state = registry.state(record.id)
    if state is not None and state.version == record.version:
        status, progress, stage, error, loaded = state.status, state.progress, state.stage, state.error, state.planner is not None
        if status == "ready" and not loaded:
            stage = "fields freed; rebuilt on the next plan"
    else:
        status, error, loaded = record.status, record.error, False
        progress = 1.0 if status == "ready" else 0.0
        stage = {"ready": "stored; fields rebuilt on the next plan", "building": "waiting for a worker"}.get(status, "failed")
    spec_ids = {o.get("id") for o in record.spec.get("obstacles", [])}
    obstacles = [
        {
            "id": o.id,
            "spec_id": o.id if o.id in spec_ids else o.id.rsplit(".", 1)[0],
            "source": o.source,
            "weight": o.weight,
            "watertight": o.watertight,
            "triangles": len(o.faces),
            "transform": o.transform.tolist(),
            "bounds": o.world_bounds().tolist(),
        }
        for o in scene.obstacles
    ]
    return SceneOut(
        id=record.id,
        name=record.name,
        version=record.version,
        status=status,  # type: ignore[arg-type]
        progress=progress,
        stage=stage,
        error=error,
        loaded=loaded,
        shape=list(grid.shape),
        pitch=grid.pitch,
        voxels=grid.size,
        created=record.created,
        updated=record.updated,
        spec=json_safe(record.spec),
        obstacles=obstacles,  # type: ignore[arg-type]
    )


def with_ids(spec: dict[str, Any]) -> dict[str, Any]:
    """The spec with every obstacle's id written out, so ids survive later removals."""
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


def built_response(record: SceneRecord, registry: Registry, scene: Scene, *, created: bool, location: str) -> JSONResponse:
    """Queue the build of a new version; 201/200 once built when small, 202 while a large one builds."""
    try:
        state = registry.submit(record, scene)
    except Busy:
        if created:
            raise
        state = None  # the version is stored; it is built when a request needs it
    if state is not None and registry.is_small(scene):
        registry.wait(state)
        code = 201 if created else 200
    else:
        code = 202
    view = scene_view(record, registry, scene)
    return JSONResponse(view.model_dump(mode="json"), status_code=code, headers={"Location": location})


@router.post(
    "",
    status_code=201,
    response_model=SceneOut,
    responses={202: {"model": SceneOut, "description": "Accepted: a large scene builds in the background"}},
    summary="Create a scene (the library's scene file)",
)
def create_scene(body: SceneSpec, store: StoreDep, registry: RegistryDep) -> Response:
    spec = with_ids(body.to_library())
    scene = registry.run(lambda: registry.scene_from_spec(spec))
    registry.check_capacity()
    record = store.add_scene(spec)
    try:
        return built_response(record, registry, scene, created=True, location=f"/scenes/{record.id}")
    except Busy:
        store.delete_scene(record.id)
        raise


@router.get("", response_model=list[SceneOut], summary="List scenes")
def list_scenes(store: StoreDep, registry: RegistryDep) -> list[SceneOut]:
    return [scene_view(record, registry) for record in store.scenes()]


@router.get("/{scene_id}", response_model=SceneOut, summary="A scene with its build status and progress")
def get_scene(record: SceneDep, registry: RegistryDep) -> SceneOut:
    return scene_view(record, registry)


@router.get("/{scene_id}/versions", summary="The history of a scene's changes")
def scene_versions(record: SceneDep, store: StoreDep) -> list[dict[str, Any]]:
    return json_safe(store.versions(record.id))  # type: ignore[no-any-return]


@router.delete("/{scene_id}", status_code=204, summary="Delete a scene, its versions and plans (cancels its build)")
def delete_scene(record: SceneDep, store: StoreDep, registry: RegistryDep) -> Response:
    store.delete_scene(record.id)
    registry.forget(record.id)
    return Response(status_code=204)
