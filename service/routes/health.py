"""``/health`` (no numerics, no API key) and the problem-type documentation."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Request
from fastapi import Path as PathParam

import rfvol
from service.bodies import JsonRoute
from service.problems import NotFound, error_responses, problem_types
from service.registry import Registry
from service.schemas import CacheStats, Health

router = APIRouter(tags=["service"], route_class=JsonRoute)


@router.get("/health", response_model=Health, summary="Liveness: answers while builds run")
async def health(request: Request) -> Health:
    registry: Registry = request.app.state.registry
    load = registry.load()
    return Health(
        status="ok",
        version=rfvol.__version__,
        scenes_loaded=load["loaded"],
        builds_running=load["running"],
        builds_queued=load["queued"],
        drawings=load["rendering"],
        caches={name: CacheStats(**stats) for name, stats in registry.caches().items()},
    )


@router.get("/problems", summary="Every problem type this service answers with")
async def problems() -> dict[str, dict[str, Any]]:
    return problem_types()


@router.get("/problems/{kind}", responses=error_responses(404, 422), summary="One problem type (the target of a problem's `type`)")
async def problem(kind: Annotated[str, PathParam(max_length=100)]) -> dict[str, Any]:
    kinds = problem_types()
    if kind not in kinds:
        raise NotFound(f"no problem type {kind!r}; GET /problems lists them")
    return {"kind": kind, **kinds[kind]}
