"""The request-body limits, enforced before the body is read into memory.

A mesh upload (``multipart/form-data``) may have ``max_upload_bytes``; any other
body — JSON above all, which is parsed whole — ``max_bytes``. A request whose
``Content-Length`` is over its limit is refused at once; a streamed body is
counted as it arrives and refused as soon as it passes the limit. Both answers
are ``413`` problem details.
"""

from __future__ import annotations

from starlette.exceptions import HTTPException
from starlette.responses import JSONResponse
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.problems import PROBLEM_JSON, PayloadTooLarge, problem_body

__all__ = ["BodyLimit", "BodyTooLarge"]


class BodyTooLarge(HTTPException):
    """Raised while a streamed body is read (an HTTP error, so body parsing lets it through)."""

    def __init__(self, max_bytes: int) -> None:
        super().__init__(413, f"the request body is over the limit of {max_bytes} bytes")
        self.max_bytes = max_bytes


class BodyLimit:
    """ASGI middleware refusing request bodies over their limit with 413.

    Parameters
    ----------
    app : ASGI app
    max_bytes : int
        Limit of every body but a multipart upload.
    max_upload_bytes : int, optional
        Limit of a ``multipart/form-data`` body (default ``max_bytes``).
    """

    def __init__(self, app: ASGIApp, *, max_bytes: int, max_upload_bytes: int | None = None) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.max_upload_bytes = max_bytes if max_upload_bytes is None else max_upload_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Pass an HTTP request on with its body counted against its limit (413 beyond)."""
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        raw = list(scope.get("headers") or [])
        headers = dict(reversed(raw))  # the first of a repeated header, as Starlette reads it
        types = [value for name, value in raw if name == b"content-type"]
        # the upload limit only for one multipart Content-Type: a second one cannot lend it to a JSON body
        upload = len(types) == 1 and types[0].split(b";", 1)[0].strip().lower() == b"multipart/form-data"
        limit = self.max_upload_bytes if upload else self.max_bytes
        await self._limited(scope, receive, send, headers, limit)

    async def _limited(
        self, scope: Scope, receive: Receive, send: Send, headers: dict[bytes, bytes], limit: int
    ) -> None:
        declared = headers.get(b"content-length")
        if declared is not None:
            try:
                length = int(declared)
            except ValueError:
                length = -1
            if length > limit:
                await self._refuse(
                    scope, receive, send, f"the request body has {length} bytes, over the limit of {limit}", limit
                )
                return
        received = 0
        started = False

        async def counted() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise BodyTooLarge(limit)
            return message

        async def tracked(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, counted, tracked)
        except BodyTooLarge as exc:
            if not started:
                await self._refuse(scope, receive, send, str(exc.detail), limit)

    async def _refuse(self, scope: Scope, receive: Receive, send: Send, detail: str, limit: int) -> None:
        body = problem_body(
            status=PayloadTooLarge.status,
            kind=PayloadTooLarge.kind,
            title=PayloadTooLarge.title,
            detail=detail,
            instance=scope.get("path", ""),
            extra={"limit": limit},
        )
        response = JSONResponse(body, status_code=413, media_type=PROBLEM_JSON, headers={"Connection": "close"})
        await response(scope, receive, send)
