"""``/scenes``: create (201 when built, 202 while building), list, read, delete, history."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from fastapi.responses import JSONResponse, Response

from rfvol import Scene
from rfvol.errors import RfvolError
from service.deps import RegistryDep, SceneDep, StoreDep
from service.problems import NotFound
from service.registry import BuildState, Registry
from service.schemas import SceneOut, SceneSpec, json_safe
from service.store import SceneRecord, Store

router = APIRouter(prefix="/scenes", tags=["scenes"])


def scene_view(record: SceneRecord, registry: Registry, scene: Scene | None = None) -> SceneOut:
    """The public view of a scene at its current version."""
    broken = None
    if scene is None:
        try:
            scene = registry.scene_of(record)
        except RfvolError as exc:  # e.g. a bundled mesh it names was removed
            broken = f"the stored scene no longer loads: {exc}"
    state = registry.state(record.id)
    build = None
    if state is not None and state.version == record.version and state.stage != "cancelled":
        status, progress, stage, error, loaded = state.status, state.progress, state.stage, state.error, state.planner is not None
        planner = state.planner
        if planner is not None:
            build = {"seconds": planner.build_seconds, "distances": dict(planner.fields.provenance)}
        if status == "ready" and not loaded:
            stage = "fields freed; rebuilt on the next request that needs them"
    else:
        status, error, loaded = record.status, record.error, False
        progress = 1.0 if status == "ready" else 0.0
        stage = {
            "ready": "stored; fields rebuilt on the next request that needs them",
            "building": "not queued; built on the next request that needs it",
        }.get(status, "failed")
    if broken is not None:
        status, error, stage = "failed", broken, "failed"
    grid = scene.grid(max_voxels=2**62) if scene is not None else None  # no allocation: shape only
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
        for o in (scene.obstacles if scene is not None else ())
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
        shape=list(grid.shape) if grid is not None else None,
        pitch=grid.pitch if grid is not None else None,
        voxels=grid.size if grid is not None else None,
        created=record.created,
        updated=record.updated,
        spec=json_safe(record.spec),
        obstacles=obstacles,  # type: ignore[arg-type]
        build=build,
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


def built_response(store: Store, registry: Registry, record: SceneRecord, state: BuildState, scene: Scene, *, ok: int, location: str) -> JSONResponse:
    """Answer a write that queued a build: ``ok`` once built when the scene is small, else 202."""
    code = 202
    if registry.is_small(scene):
        registry.wait(state)
        code = ok
    current = store.scene(record.id)
    if current is None:
        raise NotFound(f"scene {record.id!r} was deleted meanwhile", extra={"scene_id": record.id})
    view = scene_view(current, registry, scene if current.version == record.version else None)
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
    scene = registry.check(lambda: registry.scene_from_spec(spec))
    with registry.reserved() as slot:
        record = store.add_scene(spec)
        state = registry.submit(record, scene, slot)
    return built_response(store, registry, record, state, scene, ok=201, location=f"/scenes/{record.id}")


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
