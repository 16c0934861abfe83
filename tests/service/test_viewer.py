"""The viewer's page and the data it draws: geometry, zone voxels, snapshots (no browser here).

The browser itself is driven in test_viewer_browser.py.
"""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import slot_scene as library_slot_scene
from fastapi.testclient import TestClient
from PIL import Image
from scenes import translate
from service_helpers import SLOT_QUERY, SLOT_SPEC, assert_problem, make_settings, spec_meshes

from rfvol import Planner
from rfvol.render import GOAL_COLOUR, OBSTACLE_COLOURS, PATH_COLOUR, palette, project
from service.app import create_app
from service.routes import drawing, viewer

STATIC = viewer.VIEWER_DIR / "static"


def _rgb(colour: str) -> tuple[int, int, int]:
    return int(colour[1:3], 16), int(colour[3:5], 16), int(colour[5:7], 16)


def _picture(content: bytes) -> np.ndarray:
    picture = Image.open(io.BytesIO(content))
    assert picture.format == "PNG"
    return np.asarray(picture.convert("RGB")).astype(int)


def _count(
    pixels: np.ndarray,
    colour: str,
    tolerance: int = 0,
    *,
    away_from: list[float] | None = None,
    bounds: list | None = None,
) -> int:
    """Pixels of ``colour``; with ``away_from``, only those more than 10 px from where that point is drawn."""
    hits = np.all(np.abs(pixels - _rgb(colour)) <= tolerance, axis=-1)
    if away_from is not None:
        height, width = hits.shape
        column, row = project([away_from], np.asarray(bounds, dtype=float), width=width, height=height)[0]
        rows, columns = np.indices(hits.shape)
        hits &= np.hypot(rows + 0.5 - row, columns + 0.5 - column) > 10
    return int(hits.sum())


# ------------------------------------------------------------------ the page
def test_page_and_every_script_it_loads_come_from_the_service(client: TestClient) -> None:
    if viewer.assets_missing():
        pytest.skip("the viewer's three.js is not installed: run `npm ci --prefix service/viewer`")
    page = client.get("/viewer")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    html = page.text
    # every URL the page and its modules name is local, and each one is served
    urls = set(re.findall(r'(?:src|href)="(/[^"]*)"', html)) | set(re.findall(r'"(/viewer/vendor/[^"]+\.js)"', html))
    for module in STATIC.glob("*.js"):
        text = module.read_text()
        assert "http://" not in text and "https://" not in text, module.name
        urls |= {"/viewer/static/" + name[2:] for name in re.findall(r'from "(\./[^"]+)"', text)}
    assert "http://" not in html and "https://" not in html
    urls |= {"/viewer/vendor/three/examples/jsm/controls/OrbitControls.js"}  # imported as three/addons/…
    assert {
        "/viewer/static/viewer.js",
        "/viewer/static/api.js",
        "/viewer/static/scene3d.js",
        "/viewer/static/slice.js",
    } <= urls
    for url in sorted(urls):
        response = client.get(url)
        assert response.status_code == 200, url
        if url.endswith(".js"):
            assert "javascript" in response.headers["content-type"], url
    # three.module.js imports three.core.js beside it: the whole build folder is served
    assert client.get("/viewer/vendor/three/build/three.core.js").status_code == 200


def test_page_says_how_to_install_missing_scripts(
    client: TestClient, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setattr(viewer, "_NEEDED", (viewer.VIEWER_DIR / "node_modules" / "three" / "no-such-file.js",))
    page = client.get("/viewer")
    assert page.status_code == 503
    assert "npm ci --prefix service/viewer" in page.text and "no-such-file.js" in page.text


def test_the_page_draws_with_the_snapshots_colours_and_holds_no_copy_of_them(client: TestClient) -> None:
    served = client.get("/viewer/palette.json")
    assert served.status_code == 200 and served.json() == palette()
    assert served.json()["obstacles"] == list(OBSTACLE_COLOURS) and served.json()["path"] == PATH_COLOUR
    # no script spells a shared colour itself (as "#rrggbb" or 0xrrggbb); the background's white is
    # left out, as the lights are white too
    shared = {
        c.lower()
        for c in [*palette()["obstacles"], *(v for k, v in palette().items() if k not in ("obstacles", "background"))]
    }
    for module in STATIC.glob("*.js"):
        spelled = {m.lower() for m in re.findall(r"(?:#|0x)([0-9a-fA-F]{6})\b", module.read_text())}
        assert not {"#" + m for m in spelled} & shared, module.name


def test_scene_view_redirects_to_the_viewer(client: TestClient, slot_scene: dict) -> None:
    response = client.get(f"/scenes/{slot_scene['id']}/view", follow_redirects=False)
    assert response.status_code == 307
    assert response.headers["location"] == f"/viewer?scene={slot_scene['id']}"
    # an id is quoted into the query, so it cannot add parameters of its own
    odd = client.get("/scenes/a%26x%3D1/view", follow_redirects=False)
    assert odd.headers["location"] == "/viewer?scene=a%26x%3D1"


def test_the_page_needs_no_key_but_its_data_does(tmp_path: Path) -> None:
    with TestClient(create_app(make_settings(tmp_path, api_key="sesame"))) as client:
        assert client.get("/viewer").status_code in (200, 503)  # 503 only when three.js is not installed
        assert client.get("/viewer/static/viewer.js").status_code == 200
        assert client.get("/viewer/palette.json").status_code == 200
        created = client.post("/scenes", json=SLOT_SPEC, headers={"X-API-Key": "sesame"})
        assert created.status_code == 201
        for path in ("geometry", "zone", "snapshot.png"):
            assert_problem(
                client.get(f"/scenes/{created.json()['id']}/{path}"), 401, "unauthorized", detail="X-API-Key"
            )


# ------------------------------------------------------------------ geometry
def test_geometry_is_the_scene_in_world_coordinates(client: TestClient, slot_scene: dict) -> None:
    response = client.get(f"/scenes/{slot_scene['id']}/geometry")
    assert response.status_code == 200
    body = response.json()
    assert body["version"] == 1 and body["bounds"] == SLOT_SPEC["bounds"]
    scene = library_slot_scene(40)
    grid = scene.grid()
    assert body["grid"] == {"origin": grid.origin.tolist(), "pitch": grid.pitch, "shape": list(grid.shape)}
    assert [o["id"] for o in body["obstacles"]] == [o.id for o in scene.obstacles]
    # independent: the same boxes made and placed by trimesh alone
    by_id = dict(zip([o["id"] for o in SLOT_SPEC["obstacles"]], spec_meshes(SLOT_SPEC), strict=True))
    for index, obstacle in enumerate(body["obstacles"]):
        vertices = np.asarray(obstacle["vertices"]).reshape(-1, 3)
        faces = np.asarray(obstacle["faces"]).reshape(-1, 3)
        assert obstacle["triangles"] == len(faces) == 12
        reference = by_id[obstacle["id"]]
        assert np.allclose(np.sort(vertices, axis=0), np.sort(reference.vertices, axis=0))
        corners = vertices[faces]
        area = (
            0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1).sum()
        )
        assert area == pytest.approx(reference.area)
        assert obstacle["colour"] == OBSTACLE_COLOURS[index] and obstacle["weight"] == 1.0


def test_geometry_follows_a_move(client: TestClient, slot_scene: dict) -> None:
    moved = client.patch(f"/scenes/{slot_scene['id']}/obstacles/left", json={"transform": translate(5, 0.5, 1)})
    assert moved.status_code == 200
    body = client.get(f"/scenes/{slot_scene['id']}/geometry").json()
    left = next(o for o in body["obstacles"] if o["id"] == "left")
    vertices = np.asarray(left["vertices"]).reshape(-1, 3)
    assert body["version"] == 2
    assert np.allclose(vertices.min(axis=0), [4.8, -0.25, -0.1]) and np.allclose(vertices.max(axis=0), [5.2, 1.25, 2.1])


def test_geometry_over_its_limit_is_refused(
    client: TestClient, slot_scene: dict, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(drawing, "MAX_GEOMETRY_TRIANGLES", 20)
    body = assert_problem(
        client.get(f"/scenes/{slot_scene['id']}/geometry"), 422, "limit_exceeded", detail="24 triangles, over the 20"
    )
    assert body["limit"] == 20 and "snapshot.png" in body["detail"]


def test_unknown_scene_is_404(client: TestClient) -> None:
    for path in ("geometry", "zone", "snapshot.png"):
        assert_problem(client.get(f"/scenes/nope/{path}"), 404, "not_found", detail="no scene 'nope'")


# ---------------------------------------------------------------------- zone
def test_zone_indices_are_the_planners_zone(client: TestClient, slot_scene: dict) -> None:
    planner = Planner(library_slot_scene(40))
    for params, alpha in (({}, planner.scene.alpha), ({"alpha": 0.7}, 0.7)):
        body = client.get(f"/scenes/{slot_scene['id']}/zone", params=params).json()
        expected = np.flatnonzero(planner.zone(alpha=alpha, tau=planner.scene.tau) & planner.region(0.0))
        assert body["alpha"] == alpha and body["tau"] == planner.scene.tau
        assert body["voxels"] == len(expected) > 0 and body["stride"] == 1
        assert body["indices"] == expected.tolist()


def test_zone_is_sampled_evenly_under_max_points(client: TestClient, slot_scene: dict) -> None:
    full = client.get(f"/scenes/{slot_scene['id']}/zone").json()
    limit = max(1, full["voxels"] // 3 - 1)
    body = client.get(f"/scenes/{slot_scene['id']}/zone", params={"max_points": limit}).json()
    assert body["voxels"] == full["voxels"] and len(body["indices"]) <= limit
    assert body["stride"] == -(-full["voxels"] // limit)
    assert body["indices"] == full["indices"][:: body["stride"]]


@pytest.mark.parametrize(
    ("params", "parameter"),
    [({"max_points": 0}, "max_points"), ({"tau": -1}, "tau"), ({"tau": "inf"}, "tau"), ({"alpha": 2}, "alpha")],
)
def test_zone_parameters_are_checked(client: TestClient, slot_scene: dict, params: dict, parameter: str) -> None:
    response = client.get(f"/scenes/{slot_scene['id']}/zone", params=params)
    assert response.status_code == 422
    body = response.json()
    assert parameter in str(body.get("parameter", "")) + str(body.get("errors", "")) + body["detail"]


# ------------------------------------------------------------------ snapshot
def test_snapshot_draws_the_newest_plan_of_the_current_version(client: TestClient, slot_scene: dict) -> None:
    url = f"/scenes/{slot_scene['id']}/snapshot.png"
    empty = client.get(url, params={"width": 200, "height": 120})
    assert empty.status_code == 200 and empty.headers["content-type"] == "image/png"
    assert empty.headers["x-rfvol-plan"] == ""
    pixels = _picture(empty.content)
    assert pixels.shape == (120, 200, 3)
    assert _count(pixels, PATH_COLOUR, 10) == 0
    plan = client.post(f"/scenes/{slot_scene['id']}/plans", json=SLOT_QUERY).json()
    drawn = client.get(url, params={"width": 200, "height": 120})
    assert drawn.headers["x-rfvol-plan"] == plan["id"] and drawn.headers["x-rfvol-version"] == "1"
    # the path's colour away from the goal's disc (drawn in the same red): the path itself
    assert GOAL_COLOUR == PATH_COLOUR
    assert (
        _count(_picture(drawn.content), PATH_COLOUR, 10, away_from=SLOT_QUERY["goal"], bounds=SLOT_SPEC["bounds"]) > 50
    )
    named = client.get(url, params={"width": 200, "height": 120, "plan": plan["id"]})
    assert named.content == drawn.content
    alone = client.get(url, params={"width": 200, "height": 120, "plan": "none"})
    assert alone.headers["x-rfvol-plan"] == "" and alone.content == empty.content


def test_snapshot_of_an_old_version_or_unknown_plan_is_refused(client: TestClient, slot_scene: dict) -> None:
    plan = client.post(f"/scenes/{slot_scene['id']}/plans", json=SLOT_QUERY).json()
    url = f"/scenes/{slot_scene['id']}/snapshot.png"
    assert_problem(client.get(url, params={"plan": "plan_nope"}), 404, "not_found", detail="has no plan 'plan_nope'")
    client.patch(f"/scenes/{slot_scene['id']}/obstacles/left", json={"weight": 2.0})
    body = assert_problem(client.get(url, params={"plan": plan["id"]}), 409, "conflict", detail="was made on version 1")
    assert "now at version 2" in body["detail"]
    # leaving the plan out draws the new version without the old path
    assert _count(_picture(client.get(url, params={"width": 160, "height": 100}).content), PATH_COLOUR, 10) == 0


@pytest.mark.parametrize("params", [{"width": 8}, {"height": 5000}, {"elevation": 100}, {"azimuth": "nan"}])
def test_snapshot_parameters_are_checked(client: TestClient, slot_scene: dict, params: dict) -> None:
    response = client.get(f"/scenes/{slot_scene['id']}/snapshot.png", params=params)
    assert_problem(response, 422, "validation_error")
