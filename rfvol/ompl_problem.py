"""OMPL.app problems: their cfg files, their COLLADA meshes in OMPL.app's frame, and a scene made of them.

An OMPL.app problem is an INI ``.cfg`` whose ``[problem]`` names the environment mesh
(``world``), the robot mesh (``robot``), the start and goal poses (``start.*``,
``goal.*``: a translation and an axis–angle rotation) and the volume the robot's
centre must stay in (``volume.min.*``, ``volume.max.*``). OMPL.app loads its meshes
through Assimp, which turns a Z-up COLLADA file by ``(x, y, z) → (x, z, −y)``;
trimesh does not, so :func:`read_world` turns it, and the cfg's poses are in that
frame. :func:`import_problem` makes an rfvol scene of it: the world as one obstacle,
the volume as bounds that confine the centre only (``bounds_mode: "centre"``), and
the start and goal as the scene's query, for a ball of the radius asked for.
"""

from __future__ import annotations

import configparser
import io
import json
import math
import xml.etree.ElementTree as ElementTree
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from rfvol.errors import SceneFileError

__all__ = [
    "CfgProblem",
    "assimp_frame",
    "ball_radius",
    "import_problem",
    "parse_cfg",
    "read_world",
    "robot_radius",
    "scene_spec",
]


@dataclass(frozen=True, eq=False)
class CfgProblem:
    """The ``[problem]`` of one OMPL.app cfg: what a point or ball planner needs.

    Attributes
    ----------
    name : str
    world : str
        The environment mesh's file name, relative to the cfg.
    start, goal : (3,) float64 ndarray
        Translations (the cfg's rotations are dropped).
    bounds : (2, 3) float64 ndarray
        ``[volume.min, volume.max]``.
    """

    name: str
    world: str
    start: NDArray[np.float64]
    goal: NDArray[np.float64]
    bounds: NDArray[np.float64]
    robot: str = ""
    """The robot mesh's file name (empty when the cfg names none)."""
    start_rotation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    """The start's rotation as a unit quaternion ``(qx, qy, qz, qw)``, from ``start.theta`` about ``start.axis``."""
    goal_rotation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


PROBLEM_KEYS = frozenset(
    {"name", "robot", "world", "objective", "objective.threshold"}
    | {f"{end}.{axis}" for end in ("start", "goal") for axis in ("x", "y", "z", "theta", "axis.x", "axis.y", "axis.z")}
    | {f"volume.{side}.{axis}" for side in ("min", "max") for axis in "xyz"}
)
"""The ``[problem]`` keys OMPL.app's rigid-body problems use (``strict`` refuses others)."""


def parse_cfg(text: str, *, source: str = "cfg", strict: bool = False) -> CfgProblem:
    """Read the ``[problem]`` section of an OMPL.app cfg.

    Parameters
    ----------
    text : str
        The cfg file's text (INI; repeated keys in other sections, as ``[planner]`` has, are allowed).
    source : str
        Names the cfg in error messages; also the name when ``[problem]`` has no ``name``.
    strict : bool
        Also refuse ``[problem]`` keys outside :data:`PROBLEM_KEYS`, and a start or
        goal outside the volume.

    Raises
    ------
    SceneFileError
        No ``[problem]`` section, a missing world, start, goal or volume coordinate, a value
        that is not a number, or a volume whose min is not below its max.
    """
    parser = configparser.ConfigParser(strict=False, interpolation=None)
    try:
        parser.read_string(text, source=source)
    except configparser.Error as exc:
        raise SceneFileError(f"{source}: not a cfg file: {exc}") from exc
    if not parser.has_section("problem"):
        raise SceneFileError(f"{source}: no [problem] section")
    problem = parser["problem"]
    unknown = sorted(set(problem) - PROBLEM_KEYS)
    if strict and unknown:
        raise SceneFileError(
            f"{source}: [problem] has unknown keys {unknown}; known: {sorted(PROBLEM_KEYS)}",
            parameter=unknown[0],
            value=unknown,
        )

    def vector(prefix: str) -> NDArray[np.float64]:
        keys = [f"{prefix}.{axis}" for axis in "xyz"]
        missing = [k for k in keys if k not in problem]
        if missing:
            raise SceneFileError(f"{source}: [problem] has no {', '.join(missing)}", parameter=missing[0], value=None)
        try:
            return np.array([float(problem[k]) for k in keys])
        except ValueError as exc:
            raise SceneFileError(
                f"{source}: [problem] {prefix} is not three numbers: {exc}", parameter=prefix, value=None
            ) from exc

    world = problem.get("world", "").strip()
    if not world:
        raise SceneFileError(f"{source}: [problem] has no world", parameter="world", value=None)
    bounds = np.stack([vector("volume.min"), vector("volume.max")])
    if not np.all(bounds[0] < bounds[1]):
        raise SceneFileError(f"{source}: volume.min {bounds[0].tolist()} must be below volume.max {bounds[1].tolist()}")
    name = problem.get("name", "").strip() or Path(source).stem
    robot = problem.get("robot", "").strip()

    def rotation(end: str) -> tuple[float, float, float, float]:
        """``end.theta`` (radians, 0 when absent) about ``end.axis`` (x when absent) as a quaternion."""
        try:
            theta = float(problem.get(f"{end}.theta", "0"))
            axis = np.array([float(problem.get(f"{end}.axis.{a}", "1" if a == "x" else "0")) for a in "xyz"])
        except ValueError as exc:
            raise SceneFileError(
                f"{source}: [problem] {end}'s rotation is not numbers: {exc}", parameter=f"{end}.theta", value=None
            ) from exc
        norm = float(np.linalg.norm(axis))
        if not (math.isfinite(theta) and math.isfinite(norm)) or (norm == 0 and theta != 0):
            raise SceneFileError(
                f"{source}: [problem] {end}.axis must be a nonzero finite vector", parameter=f"{end}.axis", value=None
            )
        half = theta / 2
        x, y, z = (axis / norm * math.sin(half)) if norm else (0.0, 0.0, 0.0)
        return float(x), float(y), float(z), float(math.cos(half))

    for end in ("start", "goal"):
        at = vector(end)
        if strict and not (np.all(at >= bounds[0]) and np.all(at <= bounds[1])):
            raise SceneFileError(
                f"{source}: [problem] {end} {at.tolist()} lies outside the volume {bounds.tolist()}",
                parameter=end,
                value=at.tolist(),
            )
    return CfgProblem(
        name=name,
        world=world,
        start=vector("start"),
        goal=vector("goal"),
        bounds=bounds,
        robot=robot,
        start_rotation=rotation("start"),
        goal_rotation=rotation("goal"),
    )


def assimp_frame(vertices: ArrayLike, up_axis: str) -> NDArray[np.float64]:
    """Vertices of a COLLADA file in the frame Assimp (and so OMPL.app) loads them in.

    Parameters
    ----------
    vertices : (n, 3) array_like
        As trimesh reads the file (its own axes).
    up_axis : {'Z_UP', 'Y_UP'}
        The file's ``<asset><up_axis>``.

    Returns
    -------
    (n, 3) float64 ndarray
        ``(x, z, −y)`` for Z_UP, unchanged for Y_UP (Assimp's own axes).

    Raises
    ------
    SceneFileError
        For another up axis (X_UP: none of OMPL.app's files use it).
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise SceneFileError(f"vertices must be (n, 3), got {v.shape}")
    if up_axis == "Y_UP":
        return v.copy()
    if up_axis == "Z_UP":
        return np.column_stack([v[:, 0], v[:, 2], -v[:, 1]])
    raise SceneFileError(f"up_axis must be 'Z_UP' or 'Y_UP', got {up_axis!r}")


def _up_axis(data: bytes, name: str) -> str:
    """The COLLADA file's ``<asset><up_axis>``; Y_UP (COLLADA's default) when it has none."""
    try:
        found = ElementTree.fromstring(data).find("{*}asset/{*}up_axis")
    except ElementTree.ParseError as exc:
        raise SceneFileError(f"{name}: not a COLLADA file: {exc}", parameter="world", value=name) from exc
    return found.text.strip() if found is not None and found.text else "Y_UP"


def read_world(path: Path | str, data: bytes | None = None) -> trimesh.Trimesh:
    """An OMPL.app mesh (COLLADA) in OMPL.app's frame, its vertices and faces in the file's order.

    ``data`` gives the file's bytes (an upload); without it the file at ``path`` is read.
    """
    name = Path(path).name
    raw = Path(path).read_bytes() if data is None else data
    up_axis = _up_axis(raw, name)
    try:
        loaded = trimesh.load(io.BytesIO(raw), file_type="dae", force="mesh", process=False)
    except Exception as exc:  # trimesh's COLLADA reader raises whatever its parser raises
        raise SceneFileError(f"{name}: cannot read it as COLLADA: {exc}", parameter="world", value=name) from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise SceneFileError(f"{name}: no triangles", parameter="world", value=name)
    vertices = assimp_frame(loaded.vertices, up_axis)
    return trimesh.Trimesh(vertices=vertices, faces=np.asarray(loaded.faces), process=False)


def robot_radius(robot: trimesh.Trimesh) -> float:
    """The radius of the robot mesh's bounding sphere about its origin (any rotation of it stays inside)."""
    return float(np.linalg.norm(np.asarray(robot.vertices), axis=1).max())


def ball_radius(radius: float | str, robot: Callable[[], trimesh.Trimesh], *, text: bool = False) -> float:
    """The ball's radius: ``radius`` itself if a number >= 0, or with ``'bounding'`` the robot's bounding sphere.

    ``robot`` reads the robot mesh, only when it is needed. With ``text`` a number
    may also come as its text (a form field).

    Raises
    ------
    SceneFileError
        Anything else, naming ``radius``.
    """
    if radius == "bounding":
        return robot_radius(robot())
    value = math.nan
    if not isinstance(radius, bool) and (not isinstance(radius, str) or text):
        try:
            value = float(radius)
        except (TypeError, ValueError):
            value = math.nan
    if not (math.isfinite(value) and value >= 0):
        raise SceneFileError(
            f"radius must be a number >= 0 or 'bounding', got {radius!r}", parameter="radius", value=radius
        )
    return value


def scene_spec(problem: CfgProblem, *, mesh: str, radius: float, resolution: int = 128) -> dict[str, Any]:
    """The rfvol scene of a problem: its world (the mesh file ``mesh``), its volume confining the centre, its query."""
    return {
        "name": problem.name,
        "bounds": problem.bounds.tolist(),
        "bounds_mode": "centre",
        "resolution": resolution,
        "obstacles": [{"id": "world", "mesh": mesh}],
        "query": {
            "start": problem.start.tolist(),
            "goal": problem.goal.tolist(),
            "radius": radius,
            # the poses' rotations (qx, qy, qz, qw), which OMPL's path text carries (rfvol plans a ball)
            "orientation": {"start": list(problem.start_rotation), "goal": list(problem.goal_rotation)},
        },
    }


def import_problem(
    cfg: Path, out: Path, *, radius: float | str = 0.0, resolution: int = 128
) -> tuple[dict[str, Any], Path]:
    """Write the scene of the OMPL.app problem ``cfg`` to ``out`` (JSON), its world beside it (binary PLY).

    Parameters
    ----------
    cfg : Path
        The problem; the meshes it names are read from its folder.
    out : Path
        The scene file to write; the world goes to ``<out stem>_world.ply`` beside it.
    radius : float or 'bounding'
        The ball's radius, or the robot mesh's bounding sphere about its origin
        (conservative for a robot that may rotate).
    resolution : int
        Voxels along the bounds' longest side.

    Returns
    -------
    spec : dict
        The scene written.
    world : Path
        The PLY written.

    Raises
    ------
    SceneFileError
        A cfg that cannot be read, a mesh it names that is missing or unreadable, a
        bad radius, or ``radius='bounding'`` for a cfg that names no robot.
    """
    try:
        text = cfg.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneFileError(f"cannot read the cfg {str(cfg)!r}: {exc}", parameter="cfg", value=str(cfg)) from exc
    problem = parse_cfg(text, source=cfg.name, strict=True)
    ball = ball_radius(radius, lambda: read_world(_beside(cfg, problem.robot, "robot")))
    world = read_world(_beside(cfg, problem.world, "world"))
    ply = out.with_name(f"{out.stem}_world.ply")
    spec = scene_spec(problem, mesh=ply.name, radius=ball, resolution=resolution)
    try:
        ply.parent.mkdir(parents=True, exist_ok=True)
        world.export(ply, file_type="ply", encoding="binary")
        out.write_text(json.dumps(spec, indent=1) + "\n", encoding="utf-8")
    except OSError as exc:
        raise SceneFileError(f"cannot write the scene to {str(out)!r}: {exc}", parameter="out", value=str(out)) from exc
    return spec, ply


def _beside(cfg: Path, name: str, key: str) -> Path:
    """The mesh ``name`` the cfg's ``key`` names, in the cfg's folder."""
    if not name:
        raise SceneFileError(f"{cfg.name}: [problem] has no {key}", parameter=key, value=None)
    path = cfg.parent / name
    if not path.is_file():
        raise SceneFileError(f"{cfg.name}: [problem] {key} {name} not found beside it", parameter=key, value=name)
    return path
