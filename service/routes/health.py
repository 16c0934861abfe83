"""``/health`` (no numerics, no API key) and the problem-type documentation."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Request
from fastapi import Path as PathParam

from service.bodies import JsonRoute
from service.problems import NamedProblemType, ProblemType, error_responses, problem_type, problem_types
from service.schemas import Health
from service.views import health_view

__all__ = ["router"]

router = APIRouter(tags=["service"], route_class=JsonRoute)


@router.get("/health", response_model=Health, summary="Liveness: answers while builds run")
async def health(request: Request) -> Health:
    # app.state read here, not through a dependency: those run on the thread pool, which may be full
    return health_view(request.app.state.registry, request.app.state.catalogue)


@router.get("/problems", response_model=dict[str, ProblemType], summary="Every problem type this service answers with")
async def problems() -> dict[str, ProblemType]:
    return problem_types()


@router.get(
    "/problems/{kind}",
    response_model=NamedProblemType,
    responses=error_responses(404, 422),
    summary="One problem type (the target of a problem's `type`)",
)
async def problem(kind: Annotated[str, PathParam(max_length=100)]) -> NamedProblemType:
    return problem_type(kind)
