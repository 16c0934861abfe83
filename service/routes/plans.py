"""``/scenes/{id}/plans``: plan a path on the scene's current version; read plans back."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query
from fastapi import Path as PathParam
from fastapi.responses import Response

from rfvol.errors import InvalidParameterError
from rfvol.path_export import FORMATS, export_path, query_orientation
from service.bodies import JsonRoute
from service.deps import RegistryDep, SceneDep, SettingsDep, StoreDep
from service.problems import LimitExceeded, NotFound, error_responses
from service.records import PlanRecord
from service.schemas import PRINTABLE, PlanOut, PlanRequest, PlanSummary, json_safe
from service.store import Store
from service.views import json_response, plan_list, plan_view

__all__ = ["router"]

router = APIRouter(prefix="/scenes/{scene_id}/plans", tags=["plans"], route_class=JsonRoute)


@router.post(
    "",
    status_code=201,
    response_model=PlanOut,
    responses=error_responses(400, 404, 409, 413, 422, 503),
    summary="Plan a path (start, goal, ordered via sites, radius, mode, α, weights)",
)
def create_plan(
    body: PlanRequest, record: SceneDep, store: StoreDep, registry: RegistryDep, settings: SettingsDep
) -> Response:
    if len(body.via) > settings.max_via:
        raise LimitExceeded(
            f"a plan may have at most {settings.max_via} via sites, got {len(body.via)}",
            extra={"parameter": "via", "limit": settings.max_via},
        )
    planner, state = registry.planner(record)
    options = body.to_options()  # after the scene is known to be ready: a 409 comes before a 422 on an option
    if body.alternatives == 1:
        result = registry.run(lambda: planner.plan(body.start, body.goal, via=body.via, options=options)).as_dict()
    else:
        if body.via:
            raise InvalidParameterError(
                f"alternatives ({body.alternatives}) take a start and a goal only, got {len(body.via)} via sites",
                parameter="alternatives",
                value=body.alternatives,
            )
        found = registry.run(lambda: planner.alternatives(body.start, body.goal, body.alternatives, options=options))
        result = {**found[0].result.as_dict(), "alternatives": [a.as_dict() for a in found]}
    registry.settle(state)  # the planner's caches grew: measure it again against loaded_bytes
    plan = store.add_plan(record.id, state.version, json_safe(body.model_dump()), json_safe(result))
    if plan is None:
        raise NotFound(f"scene {record.id!r} was deleted while the plan was computed", extra={"scene_id": record.id})
    return json_response(plan_view(plan), status_code=201, headers={"Location": f"/scenes/{record.id}/plans/{plan.id}"})


@router.get(
    "",
    response_model=list[PlanSummary],
    responses=error_responses(404, 422),
    summary="The latest plans of a scene, newest first (without their paths)",
)
def list_plans(
    record: SceneDep, store: StoreDep, limit: Annotated[int, Query(ge=1, le=1000)] = 100
) -> list[PlanSummary]:
    return plan_list(store.plans(record.id, limit=limit))


@router.get("/{plan_id}", response_model=PlanOut, responses=error_responses(404, 422), summary="One stored plan")
def get_plan(
    record: SceneDep, store: StoreDep, plan_id: Annotated[str, PathParam(max_length=100, pattern=PRINTABLE)]
) -> PlanOut:
    return plan_view(_stored(store, record.id, plan_id))


@router.get(
    "/{plan_id}/path",
    responses={
        200: {
            "description": "The path as a file of the format asked for",
            "content": {media: {} for media, _ in FORMATS.values()},
        },
        **error_responses(404, 422),
    },
    response_class=Response,
    summary="One stored plan's path as a file: JSON, CSV, PLY, glTF binary or OMPL's path text",
)
def get_plan_path(
    record: SceneDep,
    store: StoreDep,
    plan_id: Annotated[str, PathParam(max_length=100, pattern=PRINTABLE)],
    format: Annotated[
        Literal["json", "csv", "ply", "glb", "ompl"], Query(description="json, csv, ply, glb or ompl")
    ] = "json",
    spacing: Annotated[
        float | None, Query(gt=0, description="Resample the path at this even arc length (its ends kept)")
    ] = None,
) -> Response:
    plan = _stored(store, record.id, plan_id)
    # an imported OMPL.app problem's poses turn along its own query's path
    orientation = query_orientation(record.spec.get("query"), plan.request["start"], plan.request["goal"])
    exported = export_path(plan.result["path"], format, spacing=spacing, orientation=orientation)
    disposition = f'attachment; filename="{plan.id}.{exported.extension}"'
    return Response(exported.data, media_type=exported.media_type, headers={"Content-Disposition": disposition})


def _stored(store: Store, scene_id: str, plan_id: str) -> PlanRecord:
    """The stored plan, or a 404 naming it."""
    plan = store.plan(scene_id, plan_id)
    if plan is None:
        raise NotFound(f"scene {scene_id!r} has no plan {plan_id!r}", extra={"scene_id": scene_id, "plan_id": plan_id})
    return plan
