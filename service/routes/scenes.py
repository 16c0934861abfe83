"""``/scenes``: create (201 when built, 202 while building), list, read, delete, history."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter
from fastapi.responses import JSONResponse, Response

from rfvol import Scene
from rfvol.errors import RfvolError
from service.bodies import JsonRoute
from service.deps import RegistryDep, SceneDep, StoreDep
from service.problems import NotFound, error_responses
from service.registry import BuildState, Registry, unknown_mesh
from service.schemas import SceneOut, SceneSpec, json_safe
from service.store import SceneRecord, Store

router = APIRouter(prefix="/scenes", tags=["scenes"], route_class=JsonRoute)


def scene_summary(scene: Scene, spec: dict[str, Any]) -> dict[str, Any]:
    """What a scene's view shows of its grid and obstacles, stored with its version so that listing reads no mesh."""
    grid = scene.grid(max_voxels=2**62)  # no allocation: shape only
    spec_ids = {o.get("id") for o in spec.get("obstacles", [])}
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
    return {"shape": list(grid.shape), "pitch": grid.pitch, "voxels": grid.size, "obstacles": obstacles}


def scene_view(record: SceneRecord, registry: Registry, scene: Scene | None = None) -> SceneOut:
    """The public view of a scene at its current version (from its stored summary: no mesh is read)."""
    broken = None
    summary = record.summary if scene is None else scene_summary(scene, record.spec)
    if summary is None:  # a version stored before summaries: load it once, keep its summary
        try:
            summary = scene_summary(registry.scene_of(record), record.spec)
            registry.store.set_summary(record.id, record.version, summary)
        except RfvolError as exc:  # e.g. a bundled mesh it names was removed
            broken = f"the stored scene no longer loads: {exc}"
    else:
        missing = registry.missing_meshes(record.spec)
        if missing:
            broken, summary = f"the stored scene no longer loads: {unknown_mesh(missing[0])}", None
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
    return SceneOut(
        id=record.id,
        name=record.name,
        version=record.version,
        status=status,  # type: ignore[arg-type]
        progress=progress,
        stage=stage,
        error=error,
        loaded=loaded,
        shape=summary["shape"] if summary is not None else None,
        pitch=summary["pitch"] if summary is not None else None,
        voxels=summary["voxels"] if summary is not None else None,
        created=record.created,
        updated=record.updated,
        spec=json_safe(record.spec),
        obstacles=summary["obstacles"] if summary is not None else [],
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
    responses={202: {"model": SceneOut, "description": "Accepted: a large scene builds in the background"}, **error_responses(400, 413, 422, 503)},
    summary="Create a scene (the library's scene file)",
)
def create_scene(body: SceneSpec, store: StoreDep, registry: RegistryDep) -> Response:
    spec = with_ids(body.to_library())
    scene = registry.check(lambda: registry.scene_from_spec(spec))
    with registry.reserved() as slot:
        record = store.add_scene(spec, summary=scene_summary(scene, spec))
        state = registry.submit(record, scene, slot)
    return built_response(store, registry, record, state, scene, ok=201, location=f"/scenes/{record.id}")


@router.get("", response_model=list[SceneOut], summary="List scenes")
def list_scenes(store: StoreDep, registry: RegistryDep) -> list[SceneOut]:
    return [scene_view(record, registry) for record in store.scenes()]


@router.get("/{scene_id}", response_model=SceneOut, responses=error_responses(404, 422), summary="A scene with its build status and progress")
def get_scene(record: SceneDep, registry: RegistryDep) -> SceneOut:
    return scene_view(record, registry)


@router.get("/{scene_id}/versions", responses=error_responses(404, 422), summary="The history of a scene's changes")
def scene_versions(record: SceneDep, store: StoreDep) -> list[dict[str, Any]]:
    return json_safe(store.versions(record.id))  # type: ignore[no-any-return]


@router.delete("/{scene_id}", status_code=204, responses=error_responses(404, 422), summary="Delete a scene, its versions and plans (cancels its build)")
def delete_scene(record: SceneDep, store: StoreDep, registry: RegistryDep) -> Response:
    store.delete_scene(record.id)
    registry.forget(record.id)
    return Response(status_code=204)
