"""What the planner sees: the roadmap graph and slices of the field, clearance and zone."""

from __future__ import annotations

import io
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query
from fastapi.responses import JSONResponse, Response
from PIL import Image

from rfvol.slices import colourise
from service.deps import RegistryDep, SceneDep
from service.schemas import json_safe

router = APIRouter(prefix="/scenes/{scene_id}", tags=["inspection"])


@router.get("/roadmap", summary="The skeleton graph as node-link JSON (networkx)")
def roadmap(
    record: SceneDep, registry: RegistryDep, tau: Annotated[float | None, Query(description="Zone threshold (default the scene's)")] = None
) -> dict[str, Any]:
    planner, state = registry.planner(record)
    key = ("roadmap", tau)
    if key not in state.cache:
        graph = registry.run(lambda: planner.roadmap(tau=tau))
        state.cache[key] = json_safe({"scene_id": record.id, "version": record.version, **graph.to_node_link()})
    return state.cache[key]  # type: ignore[no-any-return]


@router.get(
    "/slices",
    summary="One layer of the field, clearance or zone, as a PNG picture or JSON",
    responses={200: {"content": {"image/png": {}, "application/json": {}}}},
)
def slices(
    record: SceneDep,
    registry: RegistryDep,
    axis: Literal["x", "y", "z"] = "z",
    index: Annotated[int | None, Query(description="Layer along the axis (default the middle)")] = None,
    quantity: Literal["field", "clearance", "zone"] = "field",
    format: Literal["png", "json"] = "png",
    alpha: float | None = None,
    tau: float | None = None,
    scale: Annotated[int, Query(ge=1, le=16, description="Pixels per voxel in the PNG")] = 4,
) -> Response:
    planner, _ = registry.planner(record)
    layer = registry.run(lambda: planner.slice(quantity, axis=axis, index=index, alpha=alpha, tau=tau))
    if format == "json":
        body = {
            "scene_id": record.id,
            "version": record.version,
            "quantity": layer.quantity,
            "axis": layer.axis,
            "index": layer.index,
            "coordinate": layer.coordinate,
            "axes": list(layer.axes),
            "lower": layer.lower,
            "upper": layer.upper,
            "shape": list(layer.values.shape),
            "min": float(layer.values.min()),
            "max": float(layer.values.max()),
            "values": layer.values,
        }
        return JSONResponse(json_safe(body))
    picture = Image.fromarray(colourise(layer), mode="RGB")
    if scale > 1:
        picture = picture.resize((picture.width * scale, picture.height * scale), Image.Resampling.NEAREST)
    buffer = io.BytesIO()
    picture.save(buffer, format="PNG")
    headers = {"X-Rfvol-Version": str(record.version), "X-Rfvol-Coordinate": repr(layer.coordinate)}
    return Response(buffer.getvalue(), media_type="image/png", headers=headers)
