"""A snapshot of a scene and its path, drawn in software for reports.

:func:`render_scene` draws the obstacles of a :class:`~rfvol.scene.Scene`
(flat-shaded triangles behind a z-buffer), the edges of the planning bounds,
the smoothed path, the raw voxel path and the sites into an RGB array, seen
through an orthographic camera placed by an azimuth and an elevation. It needs
no GPU and no display; :func:`rfvol.png.encode_png` makes a PNG file of it.
:func:`project` maps world points to the picture's pixel coordinates with the
same camera, so callers can find where things land.

Obstacle ``i`` of ``scene.obstacles`` (sorted by id) is painted in
``OBSTACLE_COLOURS[i % len(OBSTACLE_COLOURS)]``. The colours here are the only
definition of them: the browser viewer draws with the same ones, which the
service sends it (:func:`palette`). Lines and discs are depth-tested against
the triangles, so an obstacle in front of the path hides it; they do not hide
one another (later ones are drawn over earlier ones: bounds, voxel path, path,
sites).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Iterable
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rfvol.errors import InvalidParameterError
from rfvol.grid import check_bounds, check_points
from rfvol.scene import Scene

__all__ = [
    "BACKGROUND",
    "BOUNDS_COLOUR",
    "GOAL_COLOUR",
    "MAX_SIZE",
    "MIN_SIZE",
    "OBSTACLE_COLOURS",
    "PATH_COLOUR",
    "START_COLOUR",
    "VIA_COLOUR",
    "VOXEL_PATH_COLOUR",
    "check_view",
    "obstacle_colour",
    "palette",
    "project",
    "render_scene",
]

OBSTACLE_COLOURS: tuple[str, ...] = (
    "#4e79a7",
    "#f28e2b",
    "#59a14f",
    "#b07aa1",
    "#76b7b2",
    "#edc948",
    "#9c755f",
    "#bab0ac",
    "#ff9da7",
    "#86bcb6",
)
"""Obstacle ``i`` gets ``OBSTACLE_COLOURS[i % len(OBSTACLE_COLOURS)]`` (in the browser viewer too)."""


def obstacle_colour(index: int) -> str:
    """The colour of obstacle ``index`` of a scene: the palette, repeated."""
    return OBSTACLE_COLOURS[index % len(OBSTACLE_COLOURS)]


PATH_COLOUR = "#d62728"
VOXEL_PATH_COLOUR = "#7f7f7f"
START_COLOUR = "#2ca02c"
GOAL_COLOUR = "#d62728"
VIA_COLOUR = "#1f77b4"
BOUNDS_COLOUR = "#555555"
BACKGROUND = "#ffffff"


def palette() -> dict[str, str | list[str]]:
    """The colours above by what they paint, as JSON for another drawer (the browser viewer): ``"#rrggbb"`` strings."""
    return {
        "obstacles": list(OBSTACLE_COLOURS),
        "path": PATH_COLOUR,
        "voxel_path": VOXEL_PATH_COLOUR,
        "start": START_COLOUR,
        "goal": GOAL_COLOUR,
        "via": VIA_COLOUR,
        "bounds": BOUNDS_COLOUR,
        "background": BACKGROUND,
    }


MIN_SIZE = 16
"""Smallest picture width or height, in pixels."""

MAX_SIZE = 4096
"""Largest picture width or height, in pixels."""

_MARGIN = 0.05
"""Share of the picture's width and height left blank on each side of the bounds box."""

_AMBIENT = 0.35
"""Brightness of a face turned edge-on to the light (the rest, ``1 - _AMBIENT``, is Lambert)."""

_DEPTH_BIAS = 1e-3
"""Lines and discs win against a triangle up to this share of the bounds' diagonal behind it."""

# half-widths of the strokes and radius of the site discs, in pixels
_PATH_HALF_WIDTH = 1.5
_VOXEL_PATH_HALF_WIDTH = 0.6
_BOUNDS_HALF_WIDTH = 0.6
_SITE_RADIUS = 5.0

# the 12 edges of a box, as index pairs into the corners of _box_corners
_BOX_EDGES = np.array(
    [[0, 1], [2, 3], [4, 5], [6, 7], [0, 2], [1, 3], [4, 6], [5, 7], [0, 4], [1, 5], [2, 6], [3, 7]], dtype=np.intp
)


@dataclass(frozen=True, eq=False)
class _Camera:
    """An orthographic camera looking at the centre of the bounds.

    Attributes
    ----------
    centre : (3,) float64 ndarray
        Centre of the bounds; lands on the centre of the picture.
    right, up, toward : (3,) float64 ndarray
        Orthonormal frame: picture right, picture up, and the direction from
        the centre towards the camera.
    scale : float
        Pixels per world unit.
    width, height : int
        Picture size in pixels.
    """

    centre: NDArray[np.float64]
    right: NDArray[np.float64]
    up: NDArray[np.float64]
    toward: NDArray[np.float64]
    scale: float
    width: int
    height: int

    def screen(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """(k, 3) pixel column, pixel row and depth (world units, larger is nearer) of (k, 3) world points."""
        offset = points - self.centre
        column = self.width / 2 + self.scale * (offset @ self.right)
        row = self.height / 2 - self.scale * (offset @ self.up)
        return np.stack([column, row, offset @ self.toward], axis=1)


def _camera(bounds: NDArray[np.float64], width: int, height: int, azimuth: float, elevation: float) -> _Camera:
    """The camera that fits the whole ``bounds`` box into a ``width`` × ``height`` picture."""
    az, el = math.radians(azimuth), math.radians(elevation)
    toward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    right = np.array([-math.sin(az), math.cos(az), 0.0])
    up = np.cross(toward, right)  # z-ward for elevations below 90°; defined at the pole too
    centre = bounds.mean(axis=0)
    corners = _box_corners(bounds) - centre
    # the box is symmetric about its centre, so its projection is too
    half_width = float(np.max(np.abs(corners @ right)))
    half_height = float(np.max(np.abs(corners @ up)))
    scale = min(width * (0.5 - _MARGIN) / half_width, height * (0.5 - _MARGIN) / half_height)
    return _Camera(centre=centre, right=right, up=up, toward=toward, scale=scale, width=width, height=height)


def _box_corners(bounds: NDArray[np.float64]) -> NDArray[np.float64]:
    """(8, 3) corners of the box ``bounds``; corner ``4a + 2b + c`` takes x from row a, y from b, z from c."""
    return np.array([[bounds[a, 0], bounds[b, 1], bounds[c, 2]] for a in (0, 1) for b in (0, 1) for c in (0, 1)])


def _rgb(colour: str) -> NDArray[np.uint8]:
    """(3,) uint8 of a ``'#rrggbb'`` colour."""
    return np.array([int(colour[k : k + 2], 16) for k in (1, 3, 5)], dtype=np.uint8)


def _check_size(value: object, parameter: str) -> int:
    """Check a picture dimension is an integer in [MIN_SIZE, MAX_SIZE]."""
    try:
        size = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        size = None
    if size is None or isinstance(value, bool) or not MIN_SIZE <= size <= MAX_SIZE:
        raise InvalidParameterError(
            f"{parameter} must be an integer in [{MIN_SIZE}, {MAX_SIZE}], got {value!r}",
            parameter=parameter,
            value=value,
        )
    return size


def _check_angle(value: object, parameter: str) -> float:
    """Check a view angle is a finite number of degrees."""
    try:
        angle = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        angle = math.nan
    if isinstance(value, bool) or not math.isfinite(angle):
        raise InvalidParameterError(
            f"{parameter} must be a finite number of degrees, got {value!r}", parameter=parameter, value=value
        )
    return angle


def check_view(width: object, height: object, azimuth: object, elevation: object) -> tuple[int, int, float, float]:
    """Check a picture's size and view angles before any drawing (or planning) is done.

    Returns
    -------
    width, height : int
    azimuth, elevation : float

    Raises
    ------
    InvalidParameterError
        A size outside [MIN_SIZE, MAX_SIZE] or an angle that is not finite.
    """
    return (
        _check_size(width, "width"),
        _check_size(height, "height"),
        _check_angle(azimuth, "azimuth"),
        _check_angle(elevation, "elevation"),
    )


def _check_polyline(points: ArrayLike, parameter: str) -> NDArray[np.float64]:
    """Check a polyline is a (k, 3) array of finite numbers."""
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"{parameter} must be a (k, 3) array of finite numbers, got {points!r}", parameter=parameter, value=points
        ) from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidParameterError(
            f"{parameter} must be a (k, 3) array of finite numbers, got shape {arr.shape}",
            parameter=parameter,
            value=points,
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidParameterError(
            f"{parameter} must be a (k, 3) array of finite numbers, got non-finite values",
            parameter=parameter,
            value=points,
        )
    return arr


def _check_site(point: ArrayLike, parameter: str) -> NDArray[np.float64]:
    """Check a site is three finite numbers [x, y, z]."""
    try:
        arr = np.asarray(point, dtype=np.float64)
    except (TypeError, ValueError):
        arr = np.empty(0)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InvalidParameterError(
            f"{parameter} must be 3 finite numbers [x, y, z], got {point!r}", parameter=parameter, value=point
        )
    return arr


def _check_via(via: Iterable[ArrayLike]) -> list[NDArray[np.float64]]:
    """Check ``via`` is a sequence of sites, each named ``via[k]``."""
    if isinstance(via, str | bytes) or not isinstance(via, Iterable):
        raise InvalidParameterError(f"via must be a list of points [x, y, z], got {via!r}", parameter="via", value=via)
    return [_check_site(point, f"via[{k}]") for k, point in enumerate(via)]


def project(
    points: ArrayLike,
    bounds: ArrayLike,
    *,
    width: int = 960,
    height: int = 720,
    azimuth: float = -60.0,
    elevation: float = 30.0,
) -> NDArray[np.float64]:
    """Pixel coordinates of world points in the picture :func:`render_scene` draws.

    Parameters
    ----------
    points : (k, 3) array_like
        World points (a single (3,) point is promoted).
    bounds : (2, 3) array_like
        The scene's planning bounds (they fix the camera).
    width, height, azimuth, elevation
        As for :func:`render_scene`.

    Returns
    -------
    (k, 2) float64 ndarray
        Column ``x`` (rightwards) and row ``y`` (downwards), continuous: pixel
        ``[row, col]`` covers ``col <= x < col + 1`` and ``row <= y < row + 1``,
        so ``np.floor`` gives the pixel a point falls on.

    Raises
    ------
    InvalidParameterError
        For points or bounds of the wrong shape or not finite, or a bad size or angle.
    """
    camera = _camera(
        check_bounds(bounds),
        _check_size(width, "width"),
        _check_size(height, "height"),
        _check_angle(azimuth, "azimuth"),
        _check_angle(elevation, "elevation"),
    )
    return camera.screen(check_points(points, parameter="points"))[:, :2]


def render_scene(
    scene: Scene,
    *,
    path: ArrayLike | None = None,
    voxel_path: ArrayLike | None = None,
    start: ArrayLike | None = None,
    goal: ArrayLike | None = None,
    via: Iterable[ArrayLike] = (),
    width: int = 960,
    height: int = 720,
    azimuth: float = -60.0,
    elevation: float = 30.0,
) -> NDArray[np.uint8]:
    """Draw a scene, its path and its sites into an RGB picture.

    The camera is orthographic and looks at the centre of ``scene.bounds``
    from the direction ``(cos e cos a, cos e sin a, sin e)`` (z up), scaled so
    the bounds box fits with a margin of 5 % of the picture on each side.

    Parameters
    ----------
    scene : Scene
    path : (k, 3) array_like, optional
        The smoothed path, drawn as a polyline about 3 px wide.
    voxel_path : (m, 3) array_like, optional
        The raw voxel path, drawn as a thin polyline.
    start, goal : (3,) array_like, optional
        Sites drawn as discs.
    via : sequence of (3,) array_like
        Via sites drawn as discs.
    width, height : int
        Picture size in pixels, each in [16, 4096].
    azimuth : float
        Degrees in the x–y plane from +x to the camera's direction.
    elevation : float
        Degrees of the camera above the x–y plane.

    Returns
    -------
    (height, width, 3) uint8 ndarray
        Row 0 at the top of the picture.

    Raises
    ------
    InvalidParameterError
        For a size outside [16, 4096] or not an integer, a non-finite angle, a
        path that is not a (k, 3) array of finite numbers, or a site that is
        not 3 finite numbers; the error names the parameter.
    """
    width = _check_size(width, "width")
    height = _check_size(height, "height")
    azimuth = _check_angle(azimuth, "azimuth")
    elevation = _check_angle(elevation, "elevation")
    polylines = [
        (_check_polyline(points, name), colour, half_width)
        for points, name, colour, half_width in (
            (voxel_path, "voxel_path", VOXEL_PATH_COLOUR, _VOXEL_PATH_HALF_WIDTH),
            (path, "path", PATH_COLOUR, _PATH_HALF_WIDTH),
        )
        if points is not None
    ]
    sites = [(_check_site(start, "start"), START_COLOUR)] if start is not None else []
    sites += [(point, VIA_COLOUR) for point in _check_via(via)]
    sites += [(_check_site(goal, "goal"), GOAL_COLOUR)] if goal is not None else []

    camera = _camera(scene.bounds, width, height, azimuth, elevation)
    bias = _DEPTH_BIAS * float(np.linalg.norm(scene.bounds[1] - scene.bounds[0]))
    image = np.empty((height, width, 3), dtype=np.uint8)
    image[:] = _rgb(BACKGROUND)
    depth = np.full((height, width), -np.inf)

    screen, faces, face_rgb = _shaded_triangles(scene, camera)
    _fill_triangles(screen, faces, face_rgb, depth, image)

    corners = camera.screen(_box_corners(scene.bounds))
    _stroke(corners[_BOX_EDGES[:, 0]], corners[_BOX_EDGES[:, 1]], _BOUNDS_HALF_WIDTH, BOUNDS_COLOUR, bias, depth, image)
    for points, colour, half_width in polylines:
        ends = camera.screen(points)
        if len(ends) == 1:  # a single point still shows, as a dot
            ends = np.concatenate([ends, ends])
        _stroke(ends[:-1], ends[1:], half_width, colour, bias, depth, image)
    for point, colour in sites:
        centre = camera.screen(point[None, :])
        _stroke(centre, centre, _SITE_RADIUS, colour, bias, depth, image)
    return image


def _shaded_triangles(
    scene: Scene, camera: _Camera
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.uint8]]:
    """Every obstacle's triangles in screen space with their flat-shaded colours.

    Returns
    -------
    screen : (v, 3) float64 ndarray
        Column, row and depth of every vertex of every obstacle.
    faces : (f, 3) int64 ndarray
        Triangles, indexing ``screen``.
    face_rgb : (f, 3) uint8 ndarray
        The colour of each triangle.
    """
    # Strategy: stack all obstacles into one vertex and one face array (faces
    # offset by the vertices before them), then shade each face once with
    # two-sided Lambert from a light just above the camera.
    vertices = [o.world_vertices() for o in scene.obstacles]
    offsets = np.cumsum([0, *(len(v) for v in vertices)])
    world = np.concatenate([np.empty((0, 3)), *vertices])
    faces = np.concatenate(
        [
            np.empty((0, 3), dtype=np.int64),
            *(o.faces.astype(np.int64) + k for o, k in zip(scene.obstacles, offsets[:-1], strict=True)),
        ]
    )
    base = np.concatenate(
        [
            np.empty((0, 3)),
            *(
                np.tile(_rgb(obstacle_colour(i)).astype(np.float64), (len(o.faces), 1))
                for i, o in enumerate(scene.obstacles)
            ),
        ]
    )
    # unit normal of each face (either side: meshes may be open surfaces)
    corners = world[faces]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    lengths = np.linalg.norm(normals, axis=1)
    normals = normals / np.where(lengths > 0, lengths, 1.0)[:, None]
    # the light comes from the camera's side, a little above it
    light = camera.toward + 0.3 * camera.up
    light /= np.linalg.norm(light)
    brightness = _AMBIENT + (1.0 - _AMBIENT) * np.abs(normals @ light)
    face_rgb = np.rint(base * brightness[:, None]).astype(np.uint8)
    return np.ascontiguousarray(camera.screen(world)), np.ascontiguousarray(faces), face_rgb


def _stroke(
    ends_a: NDArray[np.float64],
    ends_b: NDArray[np.float64],
    half_width: float,
    colour: str,
    bias: float,
    depth: NDArray[np.float64],
    image: NDArray[np.uint8],
) -> None:
    """Draw segments ``ends_a[s]`` → ``ends_b[s]`` (screen space, (k, 3)) with round caps, in place."""
    _draw_segments(
        np.ascontiguousarray(ends_a),
        np.ascontiguousarray(ends_b),
        float(half_width),
        _rgb(colour),
        float(bias),
        depth,
        image,
    )


@numba.njit(cache=True, nogil=True)
def _fill_triangles(screen, faces, face_rgb, depth, image):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Fill triangles into ``image`` where they are nearer than ``depth`` (updated), sampling pixel centres.

    ``screen`` (v, 3) holds column, row and depth (larger is nearer); a pixel
    ``[i, j]`` is covered when its centre ``(j + 0.5, i + 0.5)`` lies inside
    the triangle or on its edge, whichever way the triangle winds.
    """
    height, width = depth.shape
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        ax, ay, az = screen[a, 0], screen[a, 1], screen[a, 2]
        bx, by, bz = screen[b, 0], screen[b, 1], screen[b, 2]
        cx, cy, cz = screen[c, 0], screen[c, 1], screen[c, 2]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)  # twice the signed area
        if area == 0.0:
            continue  # seen edge-on
        # pixels whose centres lie in the triangle's bounding box
        j0 = max(math.ceil(min(ax, bx, cx) - 0.5), 0)
        j1 = min(math.floor(max(ax, bx, cx) - 0.5), width - 1)
        i0 = max(math.ceil(min(ay, by, cy) - 0.5), 0)
        i1 = min(math.floor(max(ay, by, cy) - 0.5), height - 1)
        for i in range(i0, i1 + 1):
            py = i + 0.5
            for j in range(j0, j1 + 1):
                px = j + 0.5
                # barycentric weights of a, b and c (dividing by area makes them winding-free)
                wa = ((bx - px) * (cy - py) - (by - py) * (cx - px)) / area
                wb = ((cx - px) * (ay - py) - (cy - py) * (ax - px)) / area
                wc = 1.0 - wa - wb
                if wa < 0.0 or wb < 0.0 or wc < 0.0:
                    continue
                z = wa * az + wb * bz + wc * cz
                if z > depth[i, j]:
                    depth[i, j] = z
                    image[i, j, 0] = face_rgb[f, 0]
                    image[i, j, 1] = face_rgb[f, 1]
                    image[i, j, 2] = face_rgb[f, 2]


@numba.njit(cache=True, nogil=True)
def _draw_segments(ends_a, ends_b, half_width, rgb, bias, depth, image):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Paint every pixel centre within ``half_width`` of a segment, unless a triangle is nearer.

    A pixel takes the segment's depth at its closest point; it is painted when
    that depth plus ``bias`` reaches ``depth[i, j]``. ``depth`` is not updated,
    so strokes never hide one another. A segment of zero length is a disc.
    """
    height, width = depth.shape
    reach = half_width * half_width
    for s in range(ends_a.shape[0]):
        ax, ay, az = ends_a[s, 0], ends_a[s, 1], ends_a[s, 2]
        bx, by, bz = ends_b[s, 0], ends_b[s, 1], ends_b[s, 2]
        dx, dy = bx - ax, by - ay
        length2 = dx * dx + dy * dy
        j0 = max(math.ceil(min(ax, bx) - half_width - 0.5), 0)
        j1 = min(math.floor(max(ax, bx) + half_width - 0.5), width - 1)
        i0 = max(math.ceil(min(ay, by) - half_width - 0.5), 0)
        i1 = min(math.floor(max(ay, by) + half_width - 0.5), height - 1)
        for i in range(i0, i1 + 1):
            py = i + 0.5
            for j in range(j0, j1 + 1):
                px = j + 0.5
                # parameter of the closest point of the segment, in [0, 1]
                t = 0.0
                if length2 > 0.0:
                    t = min(max(((px - ax) * dx + (py - ay) * dy) / length2, 0.0), 1.0)
                ex, ey = px - (ax + t * dx), py - (ay + t * dy)
                if ex * ex + ey * ey > reach:
                    continue
                if az + t * (bz - az) + bias >= depth[i, j]:
                    image[i, j, 0] = rgb[0]
                    image[i, j, 1] = rgb[1]
                    image[i, j, 2] = rgb[2]
