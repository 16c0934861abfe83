"""Scene snapshots: the camera, z-buffered triangles, depth-tested strokes, palette, validation."""

from __future__ import annotations

import math
from typing import Any, TypedDict

import numpy as np
import pytest
from conftest import Size, View
from numpy.typing import ArrayLike, NDArray
from scenes import translate
from scipy.spatial import ConvexHull

from rfvol.errors import InvalidParameterError
from rfvol.render import (
    BACKGROUND,
    BOUNDS_COLOUR,
    GOAL_COLOUR,
    OBSTACLE_COLOURS,
    PATH_COLOUR,
    START_COLOUR,
    VIA_COLOUR,
    VOXEL_PATH_COLOUR,
    project,
    render_scene,
)
from rfvol.scene import Obstacle, Scene
from rfvol.scene_file import scene_from_dict


class Sites(TypedDict):
    start: list[float]
    goal: list[float]


CUBE = [[-2.0, -2.0, -2.0], [2.0, 2.0, 2.0]]
SIZE: Size = {"width": 120, "height": 90}
# camera on +x looking at -x: picture right is +y, picture up is +z
FRONT: View = {**SIZE, "azimuth": 0.0, "elevation": 0.0}


def rgb(colour: str) -> NDArray[np.int64]:
    return np.array([int(colour[k : k + 2], 16) for k in (1, 3, 5)])


def is_shade_of(pixel: NDArray[np.generic], colour: str) -> bool:
    """True when ``pixel`` is ``colour`` scaled by one brightness in [0.3, 1], to within rounding."""
    base = rgb(colour).astype(float)
    p = np.asarray(pixel, dtype=float)
    k = float(p @ base / (base @ base))
    return 0.3 <= k <= 1.0 + 1e-9 and float(np.max(np.abs(p - k * base))) <= 1.0


def pixel_at(image: NDArray[np.uint8], point: ArrayLike, bounds: Any = CUBE, **view: Any) -> NDArray[np.uint8]:
    """The pixel a world point falls on."""
    col, row = np.floor(project(point, bounds, **view)[0]).astype(int)
    return image[row, col]


def mask_of(image: NDArray[np.uint8], colour: str) -> NDArray[np.bool_]:
    return np.all(image == rgb(colour), axis=-1)


def box_scene(*centres: tuple[float, float, float], extents: float = 1.0, bounds: Any = CUBE) -> Scene:
    """Boxes ``b00``, ``b01``, … (scene order = argument order) with the given centres."""
    return scene_from_dict(
        {
            "bounds": bounds,
            "resolution": 16,
            "obstacles": [
                {"id": f"b{i:02d}", "primitive": {"type": "box", "extents": [extents] * 3}, "transform": translate(*c)}
                for i, c in enumerate(centres)
            ],
        }
    )


@pytest.mark.parametrize(("width", "height"), [(120, 90), (16, 16), (40, 200)])
def test_output_is_a_height_by_width_rgb_picture(width: int, height: int) -> None:
    image = render_scene(box_scene((0, 0, 0)), width=width, height=height)
    assert image.shape == (height, width, 3)
    assert image.dtype == np.uint8


def test_project_follows_the_documented_camera() -> None:
    # the cube's bounds seen face-on fill 90 % of the height (5 % margin each side), centred, square
    corners = project([[2, 2, 2], [2, -2, -2], [0, 0, 0]], CUBE, **FRONT)
    assert np.allclose(corners, [[60 + 40.5, 45 - 40.5], [60 - 40.5, 45 + 40.5], [60.0, 45.0]])
    # a wide box fills 90 % of the width instead, aspect kept: 8 × 2 units → 108 × 27 px
    wide = project([[0, 4, 1], [0, -4, -1]], [[-1, -4, -1], [1, 4, 1]], **FRONT)
    assert np.allclose(wide, [[60 + 54, 45 - 13.5], [60 - 54, 45 + 13.5]])
    # from +y (azimuth 90) +x runs leftwards; from straight above at azimuth -90, +x right and +y up
    assert project([1, 0, 0], CUBE, **SIZE, azimuth=90.0, elevation=0.0)[0, 0] < 60
    above = project([[1, 0, 0], [0, 1, 0]], CUBE, **SIZE, azimuth=-90.0, elevation=90.0) - [60, 45]
    assert above[0, 0] > 0 and abs(above[0, 1]) < 1e-9
    assert above[1, 1] < 0 and abs(above[1, 0]) < 1e-9


def test_an_empty_scene_shows_only_the_background_and_the_bounds() -> None:
    image = render_scene(Scene(bounds=np.array(CUBE)), **SIZE)
    colours = {tuple(c) for c in image.reshape(-1, 3)}
    assert colours == {tuple(rgb(BACKGROUND)), tuple(rgb(BOUNDS_COLOUR))}
    # every corner of the bounds has a bounds pixel next to it; the picture's corners are blank
    edges = mask_of(image, BOUNDS_COLOUR)
    corners = [[x, y, z] for x in (-2, 2) for y in (-2, 2) for z in (-2, 2)]
    for col, row in np.floor(project(corners, CUBE, **SIZE)).astype(int):
        assert edges[row - 1 : row + 2, col - 1 : col + 2].any()
    for row, col in [(0, 0), (0, -1), (-1, 0), (-1, -1)]:
        assert tuple(image[row, col]) == tuple(rgb(BACKGROUND))


def test_a_box_covers_its_centre_with_a_shade_of_its_colour_and_leaves_the_corners_blank() -> None:
    image = render_scene(box_scene((0, 0, 0)), **FRONT)
    assert is_shade_of(pixel_at(image, [0, 0, 0], **FRONT), OBSTACLE_COLOURS[0])
    # the unit box seen face-on is a 20.25 px square: 10 px off the centre is still box, 11 px is not
    assert is_shade_of(image[45, 60 + 9], OBSTACLE_COLOURS[0])
    assert tuple(image[45, 60 + 11]) == tuple(rgb(BACKGROUND))
    for row, col in [(0, 0), (0, -1), (-1, 0), (-1, -1)]:
        assert tuple(image[row, col]) == tuple(rgb(BACKGROUND))


def test_the_triangles_fill_exactly_the_silhouette_of_a_convex_obstacle() -> None:
    # brute-force reference: a pixel is covered iff its centre lies in the convex hull of the
    # projected vertices (bounds lines in front of the box may overdraw it)
    view: View = {**SIZE, "azimuth": 35.0, "elevation": 25.0}
    scene = box_scene((0.3, -0.2, 0.1), extents=1.7)
    image = render_scene(scene, **view)
    hull = ConvexHull(project(scene.obstacles[0].world_vertices(), CUBE, **view))
    rows, cols = np.mgrid[0:90, 0:120]
    centres = np.stack([cols.ravel() + 0.5, rows.ravel() + 0.5], axis=1)
    signed = centres @ hull.equations[:, :2].T + hull.equations[:, 2]  # ≤ 0 inside every edge
    inside = np.all(signed <= 0, axis=1).reshape(90, 120)
    on_edge = (np.min(np.abs(signed), axis=1) < 1e-6).reshape(90, 120)
    covered = ~mask_of(image, BACKGROUND) & ~mask_of(image, BOUNDS_COLOUR)
    assert inside.sum() > 500
    assert np.array_equal(covered[~on_edge], inside[~on_edge] & ~mask_of(image, BOUNDS_COLOUR)[~on_edge])


@pytest.mark.parametrize("front", [0, 1])
def test_the_nearer_of_two_overlapping_boxes_wins_whatever_the_drawing_order(front: int) -> None:
    centres = [(1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)]
    if front == 1:
        centres.reverse()
    image = render_scene(box_scene(*centres), **FRONT)
    assert is_shade_of(pixel_at(image, [0, 0, 0], **FRONT), OBSTACLE_COLOURS[front])


def test_a_box_shows_three_shades_of_its_colour_from_an_oblique_view() -> None:
    view: View = {**SIZE, "azimuth": 30.0, "elevation": 40.0}
    image = render_scene(box_scene((0, 0, 0), extents=2.0), **view)
    # the centres of the three visible faces: +x, +y and the top
    shades = [tuple(pixel_at(image, p, **view)) for p in ([1, 0, 0], [0, 1, 0], [0, 0, 1])]
    assert all(is_shade_of(np.array(s), OBSTACLE_COLOURS[0]) for s in shades)
    assert len(set(shades)) == 3


def test_an_open_surface_is_shaded_the_same_from_both_sides() -> None:
    square = Obstacle(
        id="sheet",
        vertices=np.array([[0.0, -1, -1], [0, 1, -1], [0, 1, 1], [0, -1, 1]]),
        faces=np.array([[0, 1, 2], [0, 2, 3]]),
    )
    scene = Scene(bounds=np.array(CUBE), obstacles=(square,))
    front = render_scene(scene, **FRONT)
    behind: View = {**FRONT, "azimuth": 180.0}
    back = render_scene(scene, **behind)
    assert is_shade_of(front[45, 60], OBSTACLE_COLOURS[0])
    assert tuple(front[45, 60]) == tuple(back[45, 60])


def test_obstacle_i_is_painted_in_palette_colour_i() -> None:
    # twelve boxes in a row along y (more than the palette, so it wraps), seen face-on
    count = 12
    centres = [(0.0, y, 0.0) for y in np.arange(count) - (count - 1) / 2]
    bounds = [[-1, -6.5, -1], [1, 6.5, 1]]
    view: View = {"width": 240, "height": 60, "azimuth": 0.0, "elevation": 0.0}
    image = render_scene(box_scene(*centres, extents=0.6, bounds=bounds), **view)
    for i, centre in enumerate(centres):
        pixel = pixel_at(image, list(centre), bounds, **view)
        matches = [j for j, colour in enumerate(OBSTACLE_COLOURS) if is_shade_of(pixel, colour)]
        assert matches == [i % len(OBSTACLE_COLOURS)], (i, pixel)


def test_a_path_in_front_of_a_box_is_drawn_over_it() -> None:
    path = [[1.5, -1.8, 0.0], [1.5, 1.8, 0.0]]
    image = render_scene(box_scene((0, 0, 0)), path=path, **FRONT)
    assert tuple(pixel_at(image, [0, 0, 0], **FRONT)) == tuple(rgb(PATH_COLOUR))
    assert tuple(pixel_at(image, [1.5, 1.2, 0], **FRONT)) == tuple(rgb(PATH_COLOUR))


def test_a_path_behind_a_box_is_hidden_by_it_but_visible_beside_it() -> None:
    path = [[-1.5, -1.8, 0.0], [-1.5, 1.8, 0.0]]
    image = render_scene(box_scene((0, 0, 0)), path=path, **FRONT)
    assert is_shade_of(pixel_at(image, [0, 0, 0], **FRONT), OBSTACLE_COLOURS[0])
    assert tuple(pixel_at(image, [-1.5, 1.2, 0], **FRONT)) == tuple(rgb(PATH_COLOUR))
    assert tuple(pixel_at(image, [-1.5, -1.2, 0], **FRONT)) == tuple(rgb(PATH_COLOUR))
    # the box hides the whole stretch it covers (|y| ≤ 0.5 → columns 50..69)
    assert not mask_of(image, PATH_COLOUR)[:, 51:69].any()


def test_the_path_is_about_3_px_wide_and_the_voxel_path_thin() -> None:
    # two horizontal lines across an empty scene; count their pixels down each column
    path = [[0.0, -1.5, 1.0], [0.0, 1.5, 1.0]]
    voxel_path = [[0.0, -1.5, -1.0], [0.0, 0.0, -1.0], [0.0, 1.5, -1.0]]
    image = render_scene(Scene(bounds=np.array(CUBE)), path=path, voxel_path=voxel_path, **FRONT)
    columns = slice(60 - 25, 60 + 25)
    assert set(mask_of(image, PATH_COLOUR)[:, columns].sum(axis=0)) <= {3, 4}
    assert set(mask_of(image, VOXEL_PATH_COLOUR)[:, columns].sum(axis=0)) <= {1, 2}
    # and each sits on its projected row
    assert mask_of(image, PATH_COLOUR)[int(np.floor(project([0, 0, 1], CUBE, **FRONT)[0, 1])), 60]
    assert mask_of(image, VOXEL_PATH_COLOUR)[int(np.floor(project([0, 0, -1], CUBE, **FRONT)[0, 1])), 60]


def test_the_path_is_drawn_over_the_voxel_path() -> None:
    line = [[0.0, -1.5, 0.0], [0.0, 1.5, 0.0]]
    image = render_scene(Scene(bounds=np.array(CUBE)), path=line, voxel_path=line, **FRONT)
    assert not mask_of(image, VOXEL_PATH_COLOUR).any()
    assert mask_of(image, PATH_COLOUR).sum() >= 3 * 60


def test_sites_are_discs_of_their_colours() -> None:
    sites: Sites = {"start": [0.0, -1.5, 1.0], "goal": [0.0, 1.5, -1.0]}
    via = [[0.0, 1.5, 1.0], [0.0, -1.5, -1.0]]
    image = render_scene(box_scene((0, 0, 0)), **sites, via=via, **FRONT)
    assert tuple(pixel_at(image, sites["start"], **FRONT)) == tuple(rgb(START_COLOUR))
    assert tuple(pixel_at(image, sites["goal"], **FRONT)) == tuple(rgb(GOAL_COLOUR))
    for point in via:
        assert tuple(pixel_at(image, point, **FRONT)) == tuple(rgb(VIA_COLOUR))
    # a disc, not a dot: 3 px away from the start's pixel is still the start
    col, row = np.floor(project(sites["start"], CUBE, **FRONT)[0]).astype(int)
    assert mask_of(image, START_COLOUR)[row, col - 3 : col + 4].all()
    assert mask_of(image, START_COLOUR)[row - 3 : row + 4, col].all()


def test_a_site_behind_a_box_is_hidden() -> None:
    image = render_scene(box_scene((0, 0, 0)), start=[-1.5, 0.0, 0.0], **FRONT)
    assert is_shade_of(pixel_at(image, [0, 0, 0], **FRONT), OBSTACLE_COLOURS[0])
    assert not mask_of(image, START_COLOUR).any()


@pytest.mark.parametrize(
    ("kwargs", "parameter", "message"),
    [
        ({"width": 15}, "width", r"^width must be an integer in \[16, 4096\], got 15$"),
        ({"height": 4097}, "height", r"^height must be an integer in \[16, 4096\], got 4097$"),
        ({"width": 100.5}, "width", r"^width must be an integer in \[16, 4096\], got 100\.5$"),
        ({"height": True}, "height", r"^height must be an integer in \[16, 4096\], got True$"),
        ({"azimuth": math.nan}, "azimuth", r"^azimuth must be a finite number of degrees, got nan$"),
        ({"elevation": math.inf}, "elevation", r"^elevation must be a finite number of degrees, got inf$"),
        ({"elevation": "up"}, "elevation", r"^elevation must be a finite number of degrees, got 'up'$"),
        ({"path": [0, 0, 0]}, "path", r"^path must be a \(k, 3\) array of finite numbers, got shape \(3,\)$"),
        (
            {"path": [[0, 0, 0], [1, 1]]},
            "path",
            r"^path must be a \(k, 3\) array of finite numbers, got \[\[0, 0, 0\], \[1, 1\]\]$",
        ),
        (
            {"voxel_path": [[0, 0, 0], [1, math.nan, 1]]},
            "voxel_path",
            r"^voxel_path must be a \(k, 3\) array of finite numbers, got non-finite values$",
        ),
        ({"start": [0, 0]}, "start", r"^start must be 3 finite numbers \[x, y, z\], got \[0, 0\]$"),
        ({"goal": [0, 0, math.inf]}, "goal", r"^goal must be 3 finite numbers \[x, y, z\], got \[0, 0, inf\]$"),
        ({"via": [[0, 0, 0], [1, 2]]}, "via[1]", r"^via\[1\] must be 3 finite numbers \[x, y, z\], got \[1, 2\]$"),
        ({"via": 5}, "via", r"^via must be a list of points \[x, y, z\], got 5$"),
    ],
)
def test_bad_arguments_name_the_parameter(kwargs: dict[str, Any], parameter: str, message: str) -> None:
    with pytest.raises(InvalidParameterError, match=message) as info:
        render_scene(box_scene((0, 0, 0)), **kwargs)
    assert info.value.parameter == parameter


def test_project_checks_its_arguments() -> None:
    with pytest.raises(InvalidParameterError, match=r"^points must have shape \(n, 3\), got shape \(1, 2\)$") as info:
        project([0, 0], CUBE)
    assert info.value.parameter == "points"
    with pytest.raises(InvalidParameterError, match=r"^width must be an integer") as info:
        project([0, 0, 0], CUBE, width=8)
    assert info.value.parameter == "width"
