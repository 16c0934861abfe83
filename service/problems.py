"""Errors as RFC 9457 problem details (``application/problem+json``), in one table.

The library raises :class:`rfvol.errors.RfvolError` subclasses that know nothing
of HTTP; the service adds its own :class:`ServiceError` subclasses (unknown
scene, upload too large, ...). :data:`LIBRARY_PROBLEMS` maps each library class
to a status and title, and :func:`install_problem_handlers` registers every
handler in one loop. A body always carries ``type``, ``title``, ``status``,
``detail`` and ``instance``, plus ``kind`` and the error's own fields
(``parameter``, ``value``, the blocked point's ``clearance``, the failing
``leg``...).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Mapping
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from pydantic import BaseModel, ConfigDict, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

from rfvol.errors import (
    GridTooLargeError,
    InvalidParameterError,
    LimitExceededError,
    MeshError,
    NoPathError,
    PointBlockedError,
    PointOutsideBoundsError,
    RfvolError,
    SceneFileError,
)
from service.records import StoreRefused, StoreUnavailable
from service.schemas import json_safe

__all__ = [
    "LIBRARY_PROBLEMS",
    "PROBLEM_JSON",
    "Busy",
    "Conflict",
    "DatabaseUnavailable",
    "LimitExceeded",
    "NamedProblemType",
    "NotFound",
    "PayloadTooLarge",
    "Problem",
    "ProblemType",
    "SceneNotReady",
    "ServiceError",
    "Unauthorized",
    "UnstorableText",
    "allowed_methods",
    "error_responses",
    "install_problem_handlers",
    "problem_body",
    "problem_response",
    "problem_type",
    "problem_types",
]

PROBLEM_JSON = "application/problem+json"
_log = logging.getLogger("rfvol.service")

LIBRARY_PROBLEMS: dict[type[RfvolError], tuple[int, str]] = {
    PointBlockedError: (422, "A site is too close to an obstacle"),
    NoPathError: (422, "No collision-free path"),
    PointOutsideBoundsError: (422, "A site lies outside the bounds"),
    GridTooLargeError: (422, "The grid is too large"),
    LimitExceededError: (422, "Over a configured limit"),
    SceneFileError: (422, "The scene description is invalid"),
    MeshError: (422, "The mesh cannot be used"),
    InvalidParameterError: (422, "A parameter is invalid"),
    RfvolError: (422, "The request cannot be planned"),
}
"""Library error class → (HTTP status, title); the most specific class wins."""


class ServiceError(Exception):
    """An error of the service itself (not of the library).

    Parameters
    ----------
    message : str
        The problem's ``detail``.
    extra : mapping, optional
        Further members of the problem body.
    headers : mapping, optional
        Response headers (``Retry-After``...).
    """

    status = 400
    kind = "bad_request"
    title = "Bad request"

    def __init__(
        self, message: str, *, extra: Mapping[str, Any] | None = None, headers: Mapping[str, str] | None = None
    ) -> None:
        super().__init__(message)
        self.message = message
        self.extra = dict(extra or {})
        self.headers = dict(headers or {})


class NotFound(ServiceError):
    """An unknown scene, obstacle, mesh or plan."""

    status, kind, title = 404, "not_found", "Not found"


class PayloadTooLarge(ServiceError):
    """A request body over the upload limit."""

    status, kind, title = 413, "payload_too_large", "Request body too large"


class Unauthorized(ServiceError):
    """A missing or wrong API key."""

    status, kind, title = 401, "unauthorized", "API key missing or wrong"


class SceneNotReady(ServiceError):
    """The scene is still building, or its build failed."""

    status, kind, title = 409, "scene_not_ready", "The scene is not ready"


class Busy(ServiceError):
    """The build queue or the drawing queue is full."""

    status, kind, title = 503, "busy", "Too much work queued"


class Conflict(ServiceError):
    """The scene changed while a change to it was being made."""

    status, kind, title = 409, "conflict", "The scene changed meanwhile"


class DatabaseUnavailable(ServiceError):
    """The store's database did not answer (a PostgreSQL server restarting, a pool exhausted)."""

    status, kind, title = 503, "database_unavailable", "The database is unavailable"


class UnstorableText(ServiceError):
    """Text the database cannot hold (a NUL character, on PostgreSQL)."""

    status, kind, title = 422, "unstorable_text", "The text cannot be stored"


class LimitExceeded(ServiceError):
    """A request over a configured limit (obstacles, triangles)."""

    status, kind, title = 422, "limit_exceeded", "Over a configured limit"


class Problem(BaseModel):
    """An RFC 9457 problem: the standard members, ``kind``, and the error's own fields."""

    model_config = ConfigDict(extra="allow")

    type: str = Field(description="/problems/{kind}: where the kind is documented")
    title: str
    status: int = Field(ge=400, le=599)
    detail: str = Field(description="What is wrong, naming the parameter and its value")
    instance: str = Field(description="The request's path")
    kind: str = Field(description="One of GET /problems")


_WHEN = {
    400: "The body cannot be read as JSON text (not UTF-8)",
    401: "X-API-Key missing or wrong (when the service sets RFVOL_API_KEY)",
    404: "No such scene, obstacle, mesh or plan",
    409: "The scene is building or failed (scene_not_ready), or changed meanwhile (conflict)",
    413: "The request body is over the limit (RFVOL_MAX_JSON_BYTES, RFVOL_MAX_UPLOAD_BYTES for uploads)",
    422: "The request does not match the schema, or the library refuses a value (the problem names it), or the database its text",
    503: "Too many builds or drawings queued (busy), or the database did not answer (database_unavailable): "
    "retry after Retry-After seconds",
}


def error_responses(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` for these error statuses, each an ``application/problem+json`` :class:`Problem`."""
    schema = Problem.model_json_schema()
    return {
        status: {"description": _WHEN[status], "content": {PROBLEM_JSON: {"schema": schema}}} for status in statuses
    }


def allowed_methods(app: Any, path: str) -> list[str]:
    """Every method the app's OpenAPI document lists for ``path`` (``HEAD`` with ``GET``, and ``OPTIONS``)."""
    methods: set[str] = set()
    for template, operations in app.openapi()["paths"].items():
        if re.fullmatch(re.sub(r"\\\{[^/]+?\\\}", "[^/]+", re.escape(template)), path):
            methods |= {method.upper() for method in operations}
    if methods:
        methods.add("OPTIONS")
        if "GET" in methods:
            methods.add("HEAD")
    return sorted(methods)


_SERVICE_ERRORS: tuple[type[ServiceError], ...] = (
    NotFound,
    PayloadTooLarge,
    Unauthorized,
    SceneNotReady,
    DatabaseUnavailable,
    UnstorableText,
    Busy,
    Conflict,
    LimitExceeded,
)


class ProblemType(BaseModel):
    """One problem ``kind``: the status and title it is answered with."""

    status: int
    title: str


class NamedProblemType(BaseModel):
    """One problem ``kind`` with its status and title (``GET /problems/{kind}``)."""

    kind: str
    status: int
    title: str


def problem_types() -> dict[str, ProblemType]:
    """Every problem ``kind`` this service answers with: its status and title."""
    kinds: dict[str, ProblemType] = {}
    for cls, (status, title) in LIBRARY_PROBLEMS.items():
        kinds[cls.kind] = ProblemType(status=status, title=title)
    for err in _SERVICE_ERRORS:
        kinds[err.kind] = ProblemType(status=err.status, title=err.title)
    kinds["validation_error"] = ProblemType(status=422, title="The request does not match the schema")
    kinds["bad_request"] = ProblemType(status=400, title="Bad request")
    kinds["http_error"] = ProblemType(status=404, title="Unknown route (404) or method not allowed (405)")
    kinds["internal_error"] = ProblemType(status=500, title="Internal error")
    return kinds


def problem_type(kind: str) -> NamedProblemType:
    """The problem type ``kind``.

    Raises
    ------
    NotFound
        When this service answers with no such kind.
    """
    known = problem_types().get(kind)
    if known is None:
        raise NotFound(f"no problem type {kind!r}; GET /problems lists them")
    return NamedProblemType(kind=kind, status=known.status, title=known.title)


_DETAIL_CHARS = 2000
_ITEMS = 16


def brief(value: Any, *, depth: int = 0) -> Any:
    """A JSON value cut short for echoing: at most 16 items per list or object, 200 characters per string."""
    if isinstance(value, str):
        return value if len(value) <= 200 else value[:199] + "…"
    if depth >= 4 and isinstance(value, list | dict):
        return "…"
    if isinstance(value, list):
        items = [brief(v, depth=depth + 1) for v in value[:_ITEMS]]
        return [*items, f"… {len(value) - _ITEMS} more"] if len(value) > _ITEMS else items
    if isinstance(value, dict):
        keys = list(value)[:_ITEMS]
        return {k: brief(value[k], depth=depth + 1) for k in keys}
    return value


def problem_body(
    *, status: int, kind: str, title: str, detail: str, instance: str, extra: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The members of a problem: the standard ones, then the error's own (JSON-safe, cut short)."""
    body: dict[str, Any] = {
        "type": f"/problems/{kind}",
        "title": title,
        "status": status,
        "detail": detail if len(detail) <= _DETAIL_CHARS else detail[: _DETAIL_CHARS - 1] + "…",
        "instance": instance,
        "kind": kind,
    }
    for key, value in json_safe(dict(extra or {})).items():
        body.setdefault(key, brief(value))  # an error's fields never replace the standard members
    return body


def problem_response(
    request: Request,
    *,
    status: int,
    kind: str,
    title: str,
    detail: str,
    extra: Mapping[str, Any] | None = None,
    headers: Mapping[str, str] | None = None,
) -> JSONResponse:
    """A problem-details response for ``request``."""
    body = problem_body(status=status, kind=kind, title=title, detail=detail, instance=request.url.path, extra=extra)
    return JSONResponse(body, status_code=status, media_type=PROBLEM_JSON, headers=dict(headers or {}))


def _library_fields(exc: RfvolError) -> dict[str, Any]:
    fields: dict[str, Any] = {"parameter": exc.parameter, "value": exc.value}
    if isinstance(exc, PointBlockedError):
        fields.update(clearance=exc.clearance, radius=exc.radius, obstacle=exc.obstacle)
    if isinstance(exc, NoPathError):
        fields.update(leg=exc.leg, separated=exc.separated)
    if isinstance(exc, LimitExceededError):
        fields.update(limit=exc.limit)
    return fields


def _status_of(exc: RfvolError) -> tuple[int, str]:
    for cls in type(exc).__mro__:
        if cls in LIBRARY_PROBLEMS:
            return LIBRARY_PROBLEMS[cls]
    return LIBRARY_PROBLEMS[RfvolError]


def install_problem_handlers(app: FastAPI) -> None:
    """Register the problem handlers: library errors, service errors, validation, HTTP, the rest."""

    async def library(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, RfvolError)
        status, title = _status_of(exc)
        return problem_response(
            request, status=status, kind=exc.kind, title=title, detail=exc.message, extra=_library_fields(exc)
        )

    async def service(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, ServiceError)
        return problem_response(
            request,
            status=exc.status,
            kind=exc.kind,
            title=exc.title,
            detail=exc.message,
            extra=exc.extra,
            headers=exc.headers,
        )

    async def database(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, StoreUnavailable)
        _log.warning("answering %s %s with 503: %s", request.method, request.url.path, exc)
        return await service(request, DatabaseUnavailable(str(exc), headers={"Retry-After": "1"}))

    async def refused(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, StoreRefused)
        return await service(request, UnstorableText(str(exc)))

    async def validation(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, RequestValidationError)
        errors = [
            {"loc": list(e.get("loc", ())), "msg": str(e.get("msg", "")), "type": str(e.get("type", ""))}
            for e in exc.errors()
        ]
        where = "; ".join(f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in errors[:5])
        return problem_response(
            request,
            status=422,
            kind="validation_error",
            title="The request does not match the schema",
            detail=where or "invalid request",
            extra={"errors": errors},
        )

    async def http(request: Request, exc: Exception) -> Response:
        assert isinstance(exc, StarletteHTTPException)
        if exc.status_code == 413:  # a streamed body passed its limit while a route read it (service.limits)
            limit = getattr(exc, "max_bytes", None)
            return problem_response(
                request,
                status=413,
                kind=PayloadTooLarge.kind,
                title=PayloadTooLarge.title,
                detail=str(exc.detail),
                extra={"limit": limit} if limit is not None else None,
                headers={"Connection": "close"},
            )
        if exc.status_code == 405:  # the router names one route's methods; a path may have several routes
            allow = ", ".join(allowed_methods(request.app, request.url.path))
            if request.method == "OPTIONS":
                return Response(status_code=204, headers={"Allow": allow})
            return problem_response(
                request,
                status=405,
                kind="http_error",
                title="Method Not Allowed",
                detail=f"{request.method} is not allowed on {request.url.path}; allowed: {allow}",
                headers={"Allow": allow},
            )
        kind = getattr(exc, "kind", None)
        if isinstance(kind, str):  # a body refused while it was parsed (service.bodies)
            title = "The request does not match the schema" if exc.status_code == 422 else "Bad request"
            return problem_response(request, status=exc.status_code, kind=kind, title=title, detail=str(exc.detail))
        if exc.status_code == 400:
            return problem_response(
                request, status=400, kind="bad_request", title="Bad request", detail=str(exc.detail)
            )
        return problem_response(
            request,
            status=exc.status_code,
            kind="http_error",
            title=str(exc.detail) if exc.status_code != 404 else "Not found",
            detail=str(exc.detail),
            headers=exc.headers,
        )

    async def internal(request: Request, exc: Exception) -> JSONResponse:
        _log.exception("unexpected error answering %s %s", request.method, request.url.path, exc_info=exc)
        return problem_response(
            request,
            status=500,
            kind="internal_error",
            title="Internal error",
            detail=f"{type(exc).__name__}; see the server log",
        )

    handlers: list[tuple[type[Exception], Any]] = [
        (RfvolError, library),
        (ServiceError, service),
        (StoreUnavailable, database),
        (StoreRefused, refused),
        (RequestValidationError, validation),
        (StarletteHTTPException, http),
        (Exception, internal),
    ]
    for exc_class, handler in handlers:
        app.add_exception_handler(exc_class, handler)
