"""The API key, checked from the request's headers before its body is read.

:func:`service.deps.require_api_key` checks the key as a route dependency, but
FastAPI reads and parses a route's body before it solves the dependencies: a
57 MB body without the key would cost its parse before the 401. This ASGI
middleware answers 401 from the headers alone for every path under
:data:`SECURED_PREFIXES`, so an unauthenticated client costs nothing more.
"""

from __future__ import annotations

import secrets

from starlette.responses import JSONResponse
from starlette.types import ASGIApp, Receive, Scope, Send

from service.problems import PROBLEM_JSON, Unauthorized, problem_body

__all__ = ["SECURED_PREFIXES", "KeyGate", "key_matches", "key_problem"]

SECURED_PREFIXES = ("/meshes", "/scenes")
"""Paths that need the key (the routers mounted with :func:`service.deps.require_api_key`)."""


def key_matches(given: str | None, expected: str) -> bool:
    """Whether ``given`` is the configured key (compared in constant time)."""
    return given is not None and secrets.compare_digest(given.encode(), expected.encode())


def key_problem(given: str | None) -> Unauthorized:
    """The 401 for a missing or wrong key."""
    return Unauthorized(
        "this service needs header X-API-Key" + (" (the key given is wrong)" if given is not None else ""),
        headers={"WWW-Authenticate": "ApiKey"},
    )


def _secured(path: str) -> bool:
    parts = path.strip("/").split("/")
    if len(parts) == 3 and parts[0] == "scenes" and parts[2] == "view":  # the viewer's redirect, as open as the page
        return False
    return any(path == prefix or path.startswith(prefix + "/") for prefix in SECURED_PREFIXES)


class KeyGate:
    """ASGI middleware: a request to a secured path without the right ``X-API-Key`` gets 401 before its body is read.

    ``OPTIONS`` passes (it reads no body and says only which methods a path allows).
    """

    def __init__(self, app: ASGIApp, *, api_key: str) -> None:
        self.app = app
        self.api_key = api_key

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Refuse a secured request whose ``X-API-Key`` is missing or wrong; pass every other one on."""
        path = scope.get("path", "")
        root = scope.get("root_path", "")
        if root and path.startswith(root):  # behind a proxy the path carries the root path (uvicorn --root-path)
            path = path[len(root) :]
        if scope["type"] != "http" or scope.get("method") == "OPTIONS" or not _secured(path):
            await self.app(scope, receive, send)
            return
        raw = dict(reversed(list(scope.get("headers") or []))).get(
            b"x-api-key"
        )  # the first, as the dependency reads it
        given = raw.decode("latin-1") if raw is not None else None
        if key_matches(given, self.api_key):
            await self.app(scope, receive, send)
            return
        problem = key_problem(given)
        body = problem_body(
            status=problem.status,
            kind=problem.kind,
            title=problem.title,
            detail=problem.message,
            instance=scope.get("path", ""),
        )
        headers = {**problem.headers, "Connection": "close"}
        await JSONResponse(body, status_code=problem.status, media_type=PROBLEM_JSON, headers=headers)(
            scope, receive, send
        )
