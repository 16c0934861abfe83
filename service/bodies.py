"""JSON request bodies: parsed off the event loop when large, and refused when nested too deep.

FastAPI parses a route's JSON body with ``json.loads`` on the event loop; a
4 MB body holds the loop (and every other request, ``/health`` included) for
the parse. :class:`JsonRoute` is the route class of every router: its requests
parse bodies over :data:`OFF_LOOP_BYTES` on a worker thread, and refuse a body
nested deeper than ``max_json_depth`` with a 422 problem before any model sees
it (deep user JSON is what makes a later ``json.dumps`` or copy recurse).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Coroutine
from typing import Any

import anyio.to_thread
from fastapi.routing import APIRoute
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import Response

__all__ = ["OFF_LOOP_BYTES", "BodyNotText", "JsonRoute", "JsonTooDeep", "json_depth", "parse_json"]

OFF_LOOP_BYTES = 64 * 2**10
"""Bodies larger than this are parsed on a worker thread."""


class JsonTooDeep(HTTPException):
    """A JSON body nested deeper than the limit (an HTTP error, so body parsing lets it through)."""

    kind = "validation_error"

    def __init__(self, limit: int) -> None:
        super().__init__(422, f"the JSON body nests arrays and objects more than {limit} levels deep (the limit)")
        self.limit = limit


class BodyNotText(HTTPException):
    """A JSON body that is not UTF-8 text (400: no JSON parser can read it)."""

    kind = "bad_request"

    def __init__(self, reason: str) -> None:
        super().__init__(400, f"the body is not UTF-8 JSON text: {reason}")


def json_depth(value: Any, limit: int) -> int:
    """The nesting depth of parsed JSON, counted without recursion and given up past ``limit``.

    Returns
    -------
    int
        ``1`` for a scalar or an empty container, one more per level of arrays and
        objects; ``limit + 1`` as soon as a level past ``limit`` is seen.
    """
    deepest = 0
    stack: list[tuple[Any, int]] = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        deepest = max(deepest, depth)
        if deepest > limit:
            return limit + 1
        if isinstance(item, dict):
            stack.extend((child, depth + 1) for child in item.values() if isinstance(child, dict | list))
        elif isinstance(item, list):
            stack.extend((child, depth + 1) for child in item if isinstance(child, dict | list))
    return deepest


def parse_json(body: bytes, limit: int) -> Any:
    """A request body parsed as JSON, nested at most ``limit`` levels deep.

    Raises
    ------
    JsonTooDeep
        Nested deeper than ``limit`` (422).
    BodyNotText
        Not UTF-8 text (400).
    """
    try:
        value = json.loads(body)
    except RecursionError:  # deeper than the interpreter can parse: far past the limit
        raise JsonTooDeep(limit) from None
    except UnicodeDecodeError as exc:
        raise BodyNotText(str(exc)) from None
    if json_depth(value, limit) > limit:
        raise JsonTooDeep(limit)
    return value


class _JsonRequest(Request):
    """A request whose ``json()`` parses large bodies on a thread and checks the depth."""

    async def json(self) -> Any:
        if not hasattr(self, "_json"):
            body = await self.body()
            limit = self.app.state.settings.max_json_depth
            if len(body) > OFF_LOOP_BYTES:
                self._json = await anyio.to_thread.run_sync(parse_json, body, limit)
            else:
                self._json = parse_json(body, limit)
        return self._json


class JsonRoute(APIRoute):
    """The route class of the service's routers (see the module docstring)."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        """FastAPI's handler, given requests whose ``json()`` is :func:`parse_json` (off the loop when large)."""
        handler = super().get_route_handler()

        async def parsed_off_loop(request: Request) -> Response:
            return await handler(_JsonRequest(request.scope, request.receive))

        return parsed_off_loop
