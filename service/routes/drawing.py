"""What the viewer draws: the obstacles' triangles, the medial zone's voxels and a PNG snapshot.

The browser viewer (:mod:`service.routes.viewer`) reads ``/geometry`` and
``/zone`` and draws them itself; ``/snapshot.png`` renders the same scene and a
plan on the server (:func:`rfvol.render.render_scene`) for reports.
"""

from __future__ import annotations

import asyncio
from typing import Annotated, Any

from fastapi import APIRouter, Query
from fastapi.responses import Response

from rfvol.png import encode_png
from rfvol.render import render_scene
from rfvol.rfunctions import check_alpha
from rfvol.scene import check_tau
from rfvol.scene_export import scene_glb
from service.bodies import JsonRoute
from service.deps import RegistryDep, SceneDep, StoreDep
from service.problems import Conflict, LimitExceeded, NotFound, error_responses
from service.records import PlanRecord, SceneRecord
from service.schemas import GeometryOut, ZoneOut
from service.store import Store
from service.views import geometry_view, json_response, zone_view

__all__ = ["DEFAULT_ZONE_POINTS", "MAX_GEOMETRY_TRIANGLES", "MAX_ZONE_POINTS", "router"]

router = APIRouter(prefix="/scenes/{scene_id}", tags=["inspection"], route_class=JsonRoute)

MAX_GEOMETRY_TRIANGLES = 500_000
"""Most triangles ``/geometry`` sends (about 30 MB of JSON)."""
MAX_ZONE_POINTS = 1_000_000
"""Most zone voxels ``/zone`` sends."""
DEFAULT_ZONE_POINTS = 200_000


@router.get(
    "/geometry",
    response_model=GeometryOut,
    responses=error_responses(404, 422),
    summary="The obstacles' triangles in world coordinates, the bounds and the grid (for drawing)",
)
def geometry(record: SceneDep, registry: RegistryDep) -> Response:
    scene = registry.run(lambda: registry.scene_of(record))
    triangles = sum(len(o.faces) for o in scene.obstacles)
    if triangles > MAX_GEOMETRY_TRIANGLES:
        raise LimitExceeded(
            f"the scene has {triangles} triangles, over the {MAX_GEOMETRY_TRIANGLES} /geometry sends; "
            "use GET /scenes/{id}/snapshot.png to look at it",
            extra={"parameter": "triangles", "limit": MAX_GEOMETRY_TRIANGLES},
        )
    return json_response(registry.run(lambda: geometry_view(record, scene)))


@router.get(
    "/zone",
    response_model=ZoneOut,
    responses=error_responses(404, 409, 422, 503),
    summary="The medial zone's voxels as flat indices into the grid (sampled evenly when many)",
)
def zone(
    record: SceneDep,
    registry: RegistryDep,
    alpha: Annotated[float | None, Query(description="R-function α (default the scene's)")] = None,
    tau: Annotated[float | None, Query(description="Zone threshold (default the scene's)")] = None,
    max_points: Annotated[
        int, Query(ge=1, le=MAX_ZONE_POINTS, description="Most voxels to send")
    ] = DEFAULT_ZONE_POINTS,
) -> Response:
    planner, state = registry.planner(record)
    a = check_alpha(planner.scene.alpha if alpha is None else alpha)
    t = check_tau(planner.scene.tau if tau is None else tau)
    return json_response(registry.run(lambda: zone_view(record, state, planner, alpha=a, tau=t, max_points=max_points)))


def _plan_to_draw(store: Store, record: SceneRecord, plan_id: str | None) -> PlanRecord | None:
    """The plan named, the newest plan of the current version by default, or none for ``plan=none``."""
    if plan_id == "none":
        return None
    if plan_id is None:
        return store.latest_plan(record.id, record.version)
    plan = store.plan(record.id, plan_id)
    if plan is None:
        raise NotFound(
            f"scene {record.id!r} has no plan {plan_id!r}", extra={"scene_id": record.id, "plan_id": plan_id}
        )
    if plan.version != record.version:
        raise Conflict(
            f"plan {plan_id!r} was made on version {plan.version}; the scene is now at version {record.version}: "
            "plan again, or leave out plan to draw the scene alone",
            extra={"scene_id": record.id, "plan_id": plan_id, "version": record.version},
        )
    return plan


@router.get(
    "/snapshot.png",
    summary="A picture of the scene with a plan (the newest of the current version unless one is named)",
    responses={200: {"content": {"image/png": {}}}, **error_responses(404, 409, 422, 503)},
)
async def snapshot(
    record: SceneDep,
    registry: RegistryDep,
    store: StoreDep,
    plan: Annotated[
        str | None,
        Query(
            max_length=100, description="Plan id (default: the newest of the current version; none: the scene alone)"
        ),
    ] = None,
    width: Annotated[int, Query(ge=16, le=4096)] = 960,
    height: Annotated[int, Query(ge=16, le=4096)] = 720,
    azimuth: Annotated[float, Query(ge=-360, le=360, description="Degrees round z from +x")] = -60.0,
    elevation: Annotated[float, Query(ge=-90, le=90, description="Degrees above the x–y plane")] = 30.0,
    voxel_path: Annotated[bool, Query(description="Also draw the raw voxel path")] = False,
) -> Response:
    # Every step runs on the bounded render pool (503 busy when it is full): waiting
    # drawings hold no thread of the pool that cheap requests are answered on.

    def draw() -> tuple[bytes, PlanRecord | None]:
        drawn = _plan_to_draw(store, record, plan)
        scene = registry.scene_of(record)
        options: dict[str, Any] = {}
        if drawn is not None:
            request, result = drawn.request, drawn.result
            options = {
                "path": result["path"],
                "start": request["start"],
                "goal": request["goal"],
                "via": request.get("via", []),
            }
            if voxel_path:
                options["voxel_path"] = result["voxel_path"]
        pixels = render_scene(scene, width=width, height=height, azimuth=azimuth, elevation=elevation, **options)
        return encode_png(pixels), drawn

    png, drawn = await asyncio.wrap_future(registry.render(draw))
    headers = {"X-Rfvol-Version": str(record.version), "X-Rfvol-Plan": drawn.id if drawn is not None else ""}
    return Response(png, media_type="image/png", headers=headers)


@router.get(
    "/export",
    summary="The scene as one glTF binary: its obstacles named by id, its bounds and a plan's path",
    responses={
        200: {"content": {"model/gltf-binary": {}}, "description": "glTF 2.0 binary"},
        **error_responses(404, 409, 413, 422, 503),
    },
)
async def export(
    record: SceneDep,
    registry: RegistryDep,
    store: StoreDep,
    plan: Annotated[
        str | None,
        Query(max_length=100, description="Plan id (default: the newest of the current version; none: no path)"),
    ] = None,
) -> Response:
    def write() -> tuple[bytes, PlanRecord | None]:
        drawn = _plan_to_draw(store, record, plan)
        scene = registry.scene_of(record)
        triangles = sum(len(o.faces) for o in scene.obstacles)
        if triangles > MAX_GEOMETRY_TRIANGLES:  # checked before the file is made
            raise LimitExceeded(
                f"the scene has {triangles} triangles, over the {MAX_GEOMETRY_TRIANGLES} an export writes",
                extra={"parameter": "triangles", "limit": MAX_GEOMETRY_TRIANGLES},
            )
        return scene_glb(scene, path=None if drawn is None else drawn.result["path"]), drawn

    data, drawn = await asyncio.wrap_future(registry.render(write))
    headers = {
        "Content-Disposition": f'attachment; filename="{record.id}-v{record.version}.glb"',
        "X-Rfvol-Version": str(record.version),
        "X-Rfvol-Plan": drawn.id if drawn is not None else "",
    }
    return Response(data, media_type="model/gltf-binary", headers=headers)
