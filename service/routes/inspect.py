"""What the planner sees: the roadmap graph and slices of the field, clearance and zone."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query
from fastapi.responses import Response

from rfvol.png import encode_png
from rfvol.slices import colourise
from service.bodies import JsonRoute
from service.deps import RegistryDep, SceneDep
from service.problems import LimitExceeded, error_responses
from service.schemas import RoadmapOut, SliceOut
from service.views import json_response, roadmap_view, slice_view

__all__ = ["MAX_JSON_VALUES", "MAX_PICTURE_SIDE", "router"]

router = APIRouter(prefix="/scenes/{scene_id}", tags=["inspection"], route_class=JsonRoute)

MAX_PICTURE_SIDE = 4096
"""Largest side of a slice picture, in pixels."""
MAX_JSON_VALUES = 1_000_000
"""Most values in a JSON slice."""


@router.get(
    "/roadmap",
    response_model=RoadmapOut,
    responses=error_responses(404, 409, 422, 503),
    summary="The skeleton graph as node-link JSON (networkx)",
)
def roadmap(
    record: SceneDep,
    registry: RegistryDep,
    tau: Annotated[float | None, Query(description="Zone threshold (default the scene's)")] = None,
) -> Response:
    planner, state = registry.planner(record)
    graph = state.roadmap if tau is None else None  # only the scene's own threshold is kept
    if graph is None:
        graph = registry.run(lambda: planner.roadmap(tau=tau))
        if tau is None:
            state.roadmap = graph
    return json_response(roadmap_view(record, graph))


@router.get(
    "/slices",
    summary="One layer of the field, clearance or zone, as a PNG picture or JSON",
    responses={200: {"model": SliceOut, "content": {"image/png": {}}}, **error_responses(404, 409, 422, 503)},
)
def slices(
    record: SceneDep,
    registry: RegistryDep,
    axis: Literal["x", "y", "z"] = "z",
    index: Annotated[
        int | None,
        Query(
            description="Layer along the axis, 0 to the grid's size there − 1 (default the middle)",
            json_schema_extra={"minimum": 0},
        ),
    ] = None,
    quantity: Literal["field", "clearance", "zone"] = "field",
    format: Literal["png", "json"] = "png",
    alpha: float | None = None,
    tau: float | None = None,
    scale: Annotated[int, Query(ge=1, le=16, description="Pixels per voxel in the PNG")] = 4,
) -> Response:
    planner, _ = registry.planner(record)
    layer = registry.run(lambda: planner.slice(quantity, axis=axis, index=index, alpha=alpha, tau=tau))
    width, height = layer.values.shape
    if format == "json" and width * height > MAX_JSON_VALUES:
        raise LimitExceeded(
            f"a {width}×{height} layer is over {MAX_JSON_VALUES} values as JSON; ask for format=png",
            extra={"parameter": "format", "limit": MAX_JSON_VALUES},
        )
    if format == "png" and max(width, height) * scale > MAX_PICTURE_SIDE:
        raise LimitExceeded(
            f"scale {scale} makes a {width * scale}×{height * scale} picture, over {MAX_PICTURE_SIDE} pixels a side; "
            f"use scale ≤ {max(1, MAX_PICTURE_SIDE // max(width, height))}",
            extra={"parameter": "scale", "limit": MAX_PICTURE_SIDE},
        )
    if format == "json":
        return json_response(slice_view(record, layer))
    pixels = colourise(layer).repeat(scale, axis=0).repeat(scale, axis=1)  # each voxel a scale × scale block
    headers = {"X-Rfvol-Version": str(record.version), "X-Rfvol-Coordinate": repr(layer.coordinate)}
    return Response(encode_png(pixels), media_type="image/png", headers=headers)
