"""``/viewer``: the browser page that draws a scene, its medial zone and a path, and plans from controls.

The page and its scripts are files under ``service/viewer/static``; three.js is
the npm package ``three`` that the set-up installs under
``service/viewer/node_modules`` (``npm ci --prefix service/viewer``), served
from here so the page needs no internet access. The page itself holds no data:
it calls the API with the key the user types in, so it is not behind the key.
Nor is ``/viewer/palette.json``, the colours it draws with
(:func:`rfvol.render.palette`, so a snapshot and the page agree).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any
from urllib.parse import quote

from fastapi import APIRouter, FastAPI
from fastapi import Path as PathParam
from fastapi.responses import FileResponse, HTMLResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles

from rfvol.render import palette
from service.bodies import JsonRoute
from service.problems import error_responses

__all__ = ["THREE_DIR", "VIEWER_DIR", "assets_missing", "mount_assets", "router"]

VIEWER_DIR = Path(__file__).resolve().parent.parent / "viewer"
"""The viewer's page, scripts and npm manifest."""
THREE_DIR = VIEWER_DIR / "node_modules" / "three"
"""The npm package three, installed by the set-up."""
_NEEDED = (
    VIEWER_DIR / "static" / "index.html",
    THREE_DIR / "build" / "three.module.js",
    THREE_DIR / "examples" / "jsm" / "controls" / "OrbitControls.js",
)

router = APIRouter(tags=["viewer"], route_class=JsonRoute)

_MISSING_PAGE = """<!doctype html><html lang="en"><meta charset="utf-8"><title>rfvol viewer: scripts missing</title>
<body style="font: 15px system-ui, sans-serif; margin: 2em; max-width: 46em">
<h1>The viewer's scripts are not installed</h1>
<p>The page draws with three.js, which the service serves itself (no CDN). It is missing from this install:
<code>{missing}</code>.</p>
<p>Install it with <code>npm ci --prefix service/viewer</code> (Node.js and npm; <code>make setup</code> runs it),
then reload. The API works without it, and <code>GET /scenes/{{id}}/snapshot.png</code> draws a scene on the server.</p>
</body></html>"""


def assets_missing() -> list[Path]:
    """The files the page needs (its own and three.js's) that are missing from this install."""
    return [path for path in _NEEDED if not path.is_file()]


@router.get(
    "/viewer",
    response_class=HTMLResponse,
    responses={
        503: {"description": "The page's assets are not installed (the page says which)", "content": {"text/html": {}}}
    },
    summary="The 3-D viewer page (?scene=ID opens a scene)",
)
def viewer_page() -> Response:
    missing = assets_missing()
    if missing:
        names = ", ".join(str(p.relative_to(VIEWER_DIR.parent.parent)) for p in missing)
        return HTMLResponse(_MISSING_PAGE.format(missing=names), status_code=503)
    return FileResponse(VIEWER_DIR / "static" / "index.html", media_type="text/html")


@router.get("/viewer/palette.json", summary="The colours the viewer draws with: those of the server's snapshots")
def viewer_palette() -> dict[str, Any]:
    return palette()


@router.get(
    "/scenes/{scene_id}/view",
    status_code=307,
    response_class=RedirectResponse,
    responses=error_responses(422),
    summary="Open a scene in the viewer (redirects to /viewer?scene=ID)",
)
def view_scene(scene_id: Annotated[str, PathParam(max_length=100)]) -> RedirectResponse:
    return RedirectResponse(f"/viewer?scene={quote(scene_id, safe='')}", status_code=307)


def mount_assets(app: FastAPI) -> None:
    """Serve the page's own scripts and the parts of three.js it imports."""
    app.mount("/viewer/static", StaticFiles(directory=VIEWER_DIR / "static", check_dir=False), name="viewer-static")
    for part in ("build", "examples/jsm"):
        app.mount(
            f"/viewer/vendor/three/{part}",
            StaticFiles(directory=THREE_DIR / part, check_dir=False),
            name=f"three-{part}",
        )
