"""Scenes: obstacles from mesh files or primitives, bounds, resolution, weights.

This is the only module that reads mesh files (through trimesh). It turns a
scene description — a JSON file or the same structure as a dict — into a
:class:`Scene` of validated :class:`Obstacle` objects. The format::

    {"bounds": [[0, 0, 0], [10, 6, 4]], "resolution": 96, "alpha": 0.9,
     "boundary_weight": 1.0,
     "obstacles": [
       {"id": "walls", "mesh": "room.ply", "weight": 1.0, "split": false},
       {"id": "pillar", "primitive": {"type": "box", "extents": [1, 1, 3]},
        "transform": [[1, 0, 0, 5], [0, 1, 0, 3], [0, 0, 1, 1.5], [0, 0, 0, 1]]},
       {"id": "ball", "primitive": {"type": "sphere", "radius": 0.8}, "angle": 60}]}

``resolution`` (voxels along the longest side) or ``pitch``; ``weight`` is λ or
``angle`` is θ in degrees with λ = tan θ; a ``mesh`` path is relative to the
scene file. ``query`` (a sample query) and ``trajectories`` (obstacle motions,
see :mod:`rfvol.simulation`) are kept for the tools that use them.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse
import trimesh
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components

from rfvol.errors import InvalidParameterError, LimitExceededError, MeshError, SceneFileError
from rfvol.grid import BOUNDS_RANGE, DEFAULT_MAX_VOXELS, Grid, check_bounds
from rfvol.rfunctions import check_alpha
from rfvol.tolerance import TOL

__all__ = [
    "Obstacle",
    "Scene",
    "MESH_FORMATS",
    "DEFAULT_ALPHA",
    "DEFAULT_TAU",
    "load_mesh",
    "clean_mesh",
    "primitive_mesh",
    "check_transform",
    "check_weight",
    "count_parts",
    "COORDINATE_LIMIT",
    "load_scene",
    "scene_from_dict",
]

COORDINATE_LIMIT = BOUNDS_RANGE[1]
"""Largest magnitude of a mesh coordinate, a translation or a primitive's size: the bounds' own
limit, so that nothing that enters the geometry can overflow what a scene with valid bounds computes."""

MESH_FORMATS = ("stl", "obj", "ply", "off", "glb", "gltf", "dae")
"""File types :func:`load_mesh` accepts (``dae`` is COLLADA, through pycollada)."""

DEFAULT_ALPHA = 0.9
"""Default R-function parameter for the medial zone (DESIGN §1.6)."""

DEFAULT_TAU = 0.5
"""Default zone threshold on ``−ΔF·F`` (DESIGN §1.6)."""

_SCENE_KEYS = {"bounds", "resolution", "pitch", "alpha", "tau", "boundary_weight", "obstacles", "name", "query", "trajectories"}
_OBSTACLE_KEYS = {"id", "mesh", "primitive", "transform", "weight", "angle", "split"}

MeshResolver = Callable[[str], "trimesh.Trimesh | str | Path"]


@dataclass(frozen=True, eq=False)
class Obstacle:
    """One obstacle: a triangle mesh in its own frame, placed by a rigid transform.

    Attributes
    ----------
    id : str
        Unique within a scene; obstacles are folded in order of id.
    vertices : (v, 3) float64 ndarray
        Vertices in the obstacle's own frame.
    faces : (f, 3) int64 ndarray
        Triangles, all of non-zero area.
    transform : (4, 4) float64 ndarray
        Rigid map from the obstacle's frame to the world.
    weight : float
        λ > 0; above 1 attracts the skeleton, below 1 repels it.
    watertight : bool
        Closed and consistently oriented: signed distance (negative inside).
    source : str
        Where the geometry came from (file name or primitive type).
    """

    id: str
    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    transform: NDArray[np.float64] = dataclasses.field(default_factory=lambda: np.eye(4))
    weight: float = 1.0
    watertight: bool = False
    source: str = ""

    def world_vertices(self) -> NDArray[np.float64]:
        """(v, 3) vertices placed in the world by ``transform``."""
        return self.vertices @ self.transform[:3, :3].T + self.transform[:3, 3]

    def to_local(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Map world ``points`` (n, 3) into the obstacle's frame (inverse rigid transform)."""
        rotation = self.transform[:3, :3]
        return (points - self.transform[:3, 3]) @ rotation

    def world_bounds(self) -> NDArray[np.float64]:
        """(2, 3) axis-aligned bounds of the placed mesh."""
        verts = self.world_vertices()
        return np.stack([verts.min(axis=0), verts.max(axis=0)])

    def moved(self, transform: ArrayLike) -> Obstacle:
        """A copy placed by another rigid ``transform`` (4, 4)."""
        return dataclasses.replace(self, transform=check_transform(transform, parameter="transform"))

    def reweighted(self, weight: float) -> Obstacle:
        """A copy with another weight λ."""
        return dataclasses.replace(self, weight=check_weight(weight))


@dataclass(frozen=True, eq=False)
class Scene:
    """A planning scene: bounds, resolution and obstacles.

    Attributes
    ----------
    bounds : (2, 3) float64 ndarray
    resolution : int or None
        Voxels along the longest side (exactly one of resolution and pitch is set).
    pitch : float or None
    obstacles : tuple of Obstacle
        Sorted by id (the canonical fold order).
    alpha : float
        Default R-function parameter for the zone.
    tau : float
        Default zone threshold on ``−ΔF·F``.
    boundary_weight : float
        λ of the domain boundary.
    name : str
    """

    bounds: NDArray[np.float64]
    resolution: int | None = 64
    pitch: float | None = None
    obstacles: tuple[Obstacle, ...] = ()
    alpha: float = DEFAULT_ALPHA
    tau: float = DEFAULT_TAU
    boundary_weight: float = 1.0
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "bounds", check_bounds(self.bounds))
        ids = [o.id for o in self.obstacles]
        duplicates = sorted({i for i in ids if ids.count(i) > 1})
        if duplicates:
            raise SceneFileError(
                f"obstacle ids must be unique, repeated: {duplicates}", parameter="id", value=duplicates
            )
        object.__setattr__(self, "obstacles", tuple(sorted(self.obstacles, key=lambda o: o.id)))
        check_alpha(self.alpha)
        check_tau(self.tau)
        object.__setattr__(self, "boundary_weight", check_weight(self.boundary_weight, parameter="boundary_weight"))

    def grid(self, *, max_voxels: int = DEFAULT_MAX_VOXELS) -> Grid:
        """The voxel grid of this scene (checked against ``max_voxels`` before allocation)."""
        return Grid.from_bounds(
            self.bounds, resolution=self.resolution, pitch=self.pitch, max_voxels=max_voxels
        )

    def obstacle(self, obstacle_id: str) -> Obstacle:
        """The obstacle with this id."""
        for obstacle in self.obstacles:
            if obstacle.id == obstacle_id:
                return obstacle
        raise InvalidParameterError(
            f"no obstacle with id {obstacle_id!r}; ids are {[o.id for o in self.obstacles]}",
            parameter="obstacle",
            value=obstacle_id,
        )

    def with_obstacles(self, obstacles: Sequence[Obstacle]) -> Scene:
        """A copy with another list of obstacles."""
        return dataclasses.replace(self, obstacles=tuple(obstacles))


def check_tau(tau: float) -> float:
    """Check the zone threshold τ is a finite number ≥ 0."""
    try:
        value = float(tau)
    except (TypeError, ValueError):
        value = math.nan
    if not math.isfinite(value) or value < 0:
        raise InvalidParameterError(f"tau must be a number >= 0, got {tau!r}", parameter="tau", value=tau)
    return value


WEIGHT_RANGE = (1e-6, 1e6)
"""Weights λ allowed: wide enough for any tilt of the field, narrow enough that λ·d stays a float32."""


def check_weight(weight: Any, *, parameter: str = "weight") -> float:
    """Check a weight λ is a number in :data:`WEIGHT_RANGE`."""
    try:
        value = float(weight)
    except (TypeError, ValueError):
        value = math.nan
    low, high = WEIGHT_RANGE
    if isinstance(weight, bool) or not low <= value <= high:
        raise InvalidParameterError(
            f"{parameter} must be a number > 0 (from {low:g} to {high:g}), got {weight!r}", parameter=parameter, value=weight
        )
    return value


def weight_from_angle(angle: Any) -> float:
    """λ = tan θ for θ in degrees, 0 < θ < 90 (paper §2.4)."""
    try:
        theta = float(angle)
    except (TypeError, ValueError):
        theta = math.nan
    if isinstance(angle, bool) or not 0.0 < theta < 90.0:
        raise InvalidParameterError(
            f"angle must be in degrees, 0 < angle < 90, got {angle!r}", parameter="angle", value=angle
        )
    return check_weight(math.tan(math.radians(theta)), parameter=f"tan(angle) for angle {angle!r}")


def check_transform(transform: ArrayLike, *, parameter: str = "transform") -> NDArray[np.float64]:
    """Check a 4×4 rigid transform (rotation and translation, last row 0 0 0 1).

    Returns
    -------
    (4, 4) float64 ndarray
    """
    try:
        arr = np.asarray(transform, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"{parameter} must be a 4×4 matrix of numbers, got {transform!r}",
            parameter=parameter,
            value=transform,
        ) from None
    if arr.shape != (4, 4):
        raise InvalidParameterError(
            f"{parameter} must have shape (4, 4), got shape {arr.shape}", parameter=parameter, value=transform
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidParameterError(
            f"{parameter} must be finite, got {arr.tolist()}", parameter=parameter, value=transform
        )
    translation = arr[:3, 3]
    if np.abs(translation).max() > COORDINATE_LIMIT:
        raise InvalidParameterError(
            f"{parameter} translation must lie within ±{COORDINATE_LIMIT:g}, as the bounds do, got {translation.tolist()}",
            parameter=parameter,
            value=transform,
        )
    rotation = arr[:3, :3]
    rigid = (
        np.allclose(arr[3], [0, 0, 0, 1], atol=TOL.rigid)
        and np.abs(rotation.T @ rotation - np.eye(3)).max() <= TOL.rigid
        and np.linalg.det(rotation) > 0
    )
    if not rigid:
        raise InvalidParameterError(
            f"{parameter} must be rigid (an orthonormal rotation with det +1 and last row "
            f"[0, 0, 0, 1]); scale the mesh itself instead. Got {arr.tolist()}",
            parameter=parameter,
            value=transform,
        )
    return arr


def clean_mesh(mesh: trimesh.Trimesh, *, name: str) -> trimesh.Trimesh:
    """Validate a mesh and drop the triangles that have no area.

    Raises
    ------
    MeshError
        Empty, non-finite coordinates, or nothing left after dropping degenerate faces.
    """
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if len(vertices) == 0 or len(faces) == 0:
        raise MeshError(f"mesh {name!r} has no triangles", parameter="mesh", value=name)
    if not np.all(np.isfinite(vertices)):
        bad = int((~np.isfinite(vertices)).any(axis=1).sum())
        raise MeshError(
            f"mesh {name!r} has {bad} vertices with NaN or infinite coordinates",
            parameter="mesh",
            value=name,
        )
    if np.abs(vertices).max() > COORDINATE_LIMIT:
        raise MeshError(
            f"mesh {name!r} has coordinates beyond ±{COORDINATE_LIMIT:g} (the bounds' limit): largest {np.abs(vertices).max():g}",
            parameter="mesh",
            value=name,
        )
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise MeshError(f"mesh {name!r} has faces that index missing vertices", parameter="mesh", value=name)
    scale = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    keep = area > TOL.face_area * max(scale, 1e-300) ** 2
    if not keep.any():
        raise MeshError(
            f"mesh {name!r} has no triangle of non-zero area ({len(faces)} degenerate faces)",
            parameter="mesh",
            value=name,
        )
    cleaned = trimesh.Trimesh(vertices=vertices, faces=faces[keep], process=True)
    cleaned.remove_unreferenced_vertices()
    return cleaned


def load_mesh(source: str | Path | bytes, *, file_type: str | None = None, name: str | None = None) -> trimesh.Trimesh:
    """Read one triangle mesh (a multi-part file is concatenated) and validate it.

    Parameters
    ----------
    source : str, Path or bytes
        A file path, or the file's bytes (then ``file_type`` is required).
    file_type : str, optional
        One of :data:`MESH_FORMATS`; taken from the file suffix by default.
    name : str, optional
        Used in error messages.

    Raises
    ------
    MeshError
        Unreadable, unsupported, empty or non-finite.
    """
    label = name or (str(source) if not isinstance(source, bytes) else "upload")
    if isinstance(source, bytes):
        if file_type is None:
            raise MeshError("file_type is required to read a mesh from bytes", parameter="file_type", value=None)
        kind = file_type.lower().lstrip(".")
        handle: Any = io.BytesIO(source)
    else:
        path = Path(source)
        kind = (file_type or path.suffix).lower().lstrip(".")
        if not path.is_file():
            raise MeshError(f"mesh file {label!r} does not exist", parameter="mesh", value=str(source))
        handle = str(path)
    if kind not in MESH_FORMATS:
        raise MeshError(
            f"mesh {label!r}: file type {kind!r} is not one of {list(MESH_FORMATS)}",
            parameter="file_type",
            value=kind,
        )
    try:
        loaded = trimesh.load(handle, file_type=kind, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds on bad input; keep the reason
        raise MeshError(
            f"mesh {label!r} could not be read as {kind}: {type(exc).__name__}: {exc}",
            parameter="mesh",
            value=label,
        ) from exc
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshError(f"mesh {label!r} holds no triangles", parameter="mesh", value=label)
    return clean_mesh(loaded, name=label)


def primitive_mesh(spec: Mapping[str, Any], *, name: str = "primitive") -> trimesh.Trimesh:
    """Build a box, sphere or cylinder centred on the origin.

    Parameters
    ----------
    spec : mapping
        ``{"type": "box", "extents": [x, y, z]}``, ``{"type": "sphere", "radius": r}``
        or ``{"type": "cylinder", "radius": r, "height": h}`` (axis z).
    """
    if not isinstance(spec, Mapping):
        raise SceneFileError(f"primitive of {name!r} must be an object, got {spec!r}", parameter="primitive", value=spec)
    kind = spec.get("type")

    def positive(key: str) -> float:
        value = spec.get(key)
        try:
            number = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            number = math.nan
        if isinstance(value, bool) or not math.isfinite(number) or not 0 < number <= COORDINATE_LIMIT:
            raise SceneFileError(
                f"primitive {kind!r} of {name!r} needs 0 < {key} <= {COORDINATE_LIMIT:g}, got {value!r}", parameter=key, value=value
            )
        return number

    allowed = {"box": {"type", "extents"}, "sphere": {"type", "radius"}, "cylinder": {"type", "radius", "height"}}
    if kind not in allowed:
        raise SceneFileError(
            f"primitive type of {name!r} must be 'box', 'sphere' or 'cylinder', got {kind!r}",
            parameter="primitive.type",
            value=kind,
        )
    unknown = sorted(set(spec) - allowed[kind])
    if unknown:
        raise SceneFileError(f"primitive {kind!r} of {name!r} has unknown keys {unknown}", parameter="primitive", value=unknown)
    if kind == "box":
        extents = spec.get("extents")
        try:
            ext = np.asarray(extents, dtype=np.float64)
        except (TypeError, ValueError):
            ext = np.full(1, np.nan)
        if ext.shape != (3,) or not np.all(np.isfinite(ext)) or not np.all((ext > 0) & (ext <= COORDINATE_LIMIT)):
            raise SceneFileError(
                f"box of {name!r} needs extents [x, y, z] with 0 < each <= {COORDINATE_LIMIT:g}, got {extents!r}",
                parameter="extents",
                value=extents,
            )
        mesh = trimesh.creation.box(extents=ext)
    elif kind == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=3, radius=positive("radius"))
    else:
        mesh = trimesh.creation.cylinder(radius=positive("radius"), height=positive("height"), sections=48)
    return clean_mesh(mesh, name=name)


def count_parts(mesh: trimesh.Trimesh) -> int:
    """How many obstacles ``"split": true`` makes of ``mesh``, without splitting it.

    The parts are the connected components of the faces joined by a shared edge,
    as :meth:`trimesh.Trimesh.split` finds them, so the count equals
    ``len(mesh.split(only_watertight=False))``; it costs one sparse graph
    search over the face adjacency, not a mesh per part.
    """
    faces = len(mesh.faces)
    if faces == 0:
        return 0
    # Strategy: faces are nodes, trimesh's face adjacency (pairs of faces sharing an edge)
    # the edges; scipy labels the components in one pass.
    pairs = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    graph = scipy.sparse.coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(faces, faces))
    count, _ = connected_components(graph, directed=False)
    return int(count)


def _is_closed(mesh: trimesh.Trimesh) -> bool:
    return bool(mesh.is_watertight and mesh.is_winding_consistent)


def _obstacles_from_spec(
    spec: Mapping[str, Any], index: int, *, base_dir: Path | None, resolve_mesh: MeshResolver | None, max_parts: int | None = None
) -> list[Obstacle]:
    if not isinstance(spec, Mapping):
        raise SceneFileError(f"obstacles[{index}] must be an object, got {spec!r}", parameter=f"obstacles[{index}]", value=spec)
    unknown = sorted(set(spec) - _OBSTACLE_KEYS)
    if unknown:
        raise SceneFileError(
            f"obstacles[{index}] has unknown keys {unknown}; allowed: {sorted(_OBSTACLE_KEYS)}",
            parameter=f"obstacles[{index}]",
            value=unknown,
        )
    oid = spec.get("id", f"obstacle{index}")
    if not isinstance(oid, str) or not oid or len(oid) > 200:
        raise SceneFileError(f"obstacles[{index}].id must be a non-empty string, got {oid!r}", parameter="id", value=oid)
    has_mesh, has_primitive = "mesh" in spec, "primitive" in spec
    if has_mesh == has_primitive:
        raise SceneFileError(
            f"obstacle {oid!r} needs exactly one of 'mesh' and 'primitive'", parameter="obstacles", value=oid
        )
    if "weight" in spec and "angle" in spec:
        raise SceneFileError(f"obstacle {oid!r}: give weight or angle, not both", parameter="weight", value=oid)
    weight = weight_from_angle(spec["angle"]) if "angle" in spec else check_weight(spec.get("weight", 1.0))
    transform = check_transform(spec.get("transform", np.eye(4)), parameter=f"obstacle {oid!r} transform")
    split = spec.get("split", False)
    if not isinstance(split, bool):
        raise SceneFileError(f"obstacle {oid!r}: split must be true or false, got {split!r}", parameter="split", value=split)
    if has_primitive:
        mesh = primitive_mesh(spec["primitive"], name=oid)
        source = str(spec["primitive"].get("type"))
    else:
        ref = spec["mesh"]
        if not isinstance(ref, str) or not ref:
            raise SceneFileError(f"obstacle {oid!r}: mesh must be a file name, got {ref!r}", parameter="mesh", value=ref)
        mesh = _resolve(ref, base_dir=base_dir, resolve_mesh=resolve_mesh)
        source = ref
    parts = [mesh]
    if split:
        count = count_parts(mesh)  # before any part is made: a refusal costs one graph search
        if max_parts is not None and count > max_parts:
            raise LimitExceededError(
                f"obstacle {oid!r} splits into {count} parts, more than the {max_parts} obstacles the scene may still have",
                parameter="split",
                value=oid,
                limit=max_parts,
            )
        parts = [clean_mesh(p, name=oid) for p in mesh.split(only_watertight=False)] or [mesh]
    obstacles = []
    for k, part in enumerate(parts):
        obstacles.append(
            Obstacle(
                id=oid if len(parts) == 1 else f"{oid}.{k}",
                vertices=np.asarray(part.vertices, dtype=np.float64),
                faces=np.asarray(part.faces, dtype=np.int64),
                transform=transform,
                weight=weight,
                watertight=_is_closed(part),
                source=source,
            )
        )
    return obstacles


def _resolve(ref: str, *, base_dir: Path | None, resolve_mesh: MeshResolver | None) -> trimesh.Trimesh:
    if resolve_mesh is not None:
        found = resolve_mesh(ref)
        if isinstance(found, trimesh.Trimesh):
            return clean_mesh(found, name=ref)
        return load_mesh(found, name=ref)
    path = Path(ref)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    return load_mesh(path, name=ref)


def scene_from_dict(
    data: Mapping[str, Any],
    *,
    base_dir: str | Path | None = None,
    resolve_mesh: MeshResolver | None = None,
    max_voxels: int | None = None,
    max_obstacles: int | None = None,
) -> Scene:
    """Build a :class:`Scene` from the scene-file structure.

    The limits are checked from the cheapest facts first: the grid's size from the
    bounds and resolution before any mesh is read, the number of obstacle entries
    before any is resolved, and a split mesh's part count before it is split.

    Parameters
    ----------
    data : mapping
        The parsed scene file (see the module docstring).
    base_dir : path, optional
        Directory that relative ``mesh`` paths are taken from.
    resolve_mesh : callable, optional
        Maps a ``mesh`` reference to a trimesh mesh or a file path (the service
        uses it for uploaded and bundled meshes); replaces path lookup.
    max_voxels : int, optional
        Largest grid allowed (:class:`~rfvol.errors.GridTooLargeError` beyond); no limit by default.
    max_obstacles : int, optional
        Most obstacles after splitting (:class:`~rfvol.errors.LimitExceededError` beyond); no limit by default.

    Raises
    ------
    SceneFileError, InvalidParameterError, MeshError, GridTooLargeError, LimitExceededError
    """
    if not isinstance(data, Mapping):
        raise SceneFileError(f"a scene must be a JSON object, got {type(data).__name__}", parameter="scene", value=None)
    unknown = sorted(set(data) - _SCENE_KEYS)
    if unknown:
        raise SceneFileError(
            f"scene has unknown keys {unknown}; allowed: {sorted(_SCENE_KEYS)}", parameter="scene", value=unknown
        )
    if "bounds" not in data:
        raise SceneFileError("scene needs 'bounds': [[xmin, ymin, zmin], [xmax, ymax, zmax]]", parameter="bounds", value=None)
    resolution = data.get("resolution")
    pitch = data.get("pitch")
    if resolution is None and pitch is None:
        resolution = 64
    bounds = check_bounds(data["bounds"])
    Grid.from_bounds(bounds, resolution=resolution, pitch=pitch, max_voxels=2**62 if max_voxels is None else max_voxels)
    obstacles_spec = data.get("obstacles", [])
    if not isinstance(obstacles_spec, list):
        raise SceneFileError(f"obstacles must be a list, got {obstacles_spec!r}", parameter="obstacles", value=None)
    if max_obstacles is not None and len(obstacles_spec) > max_obstacles:
        raise LimitExceededError(
            f"a scene may have at most {max_obstacles} obstacles, got {len(obstacles_spec)}",
            parameter="obstacles",
            value=len(obstacles_spec),
            limit=max_obstacles,
        )
    base = Path(base_dir) if base_dir is not None else None
    obstacles: list[Obstacle] = []
    for index, spec in enumerate(obstacles_spec):
        left = None if max_obstacles is None else max_obstacles - len(obstacles) - (len(obstacles_spec) - index - 1)
        obstacles.extend(_obstacles_from_spec(spec, index, base_dir=base, resolve_mesh=resolve_mesh, max_parts=left))
    name = data.get("name", "")
    scene = Scene(
        bounds=bounds,
        resolution=resolution,
        pitch=pitch,
        obstacles=tuple(obstacles),
        alpha=check_alpha(data.get("alpha", DEFAULT_ALPHA)),
        tau=check_tau(data.get("tau", DEFAULT_TAU)),
        boundary_weight=check_weight(data.get("boundary_weight", 1.0), parameter="boundary_weight"),
        name=str(name),
    )
    scene.grid(max_voxels=2**62)  # checks resolution / pitch now, allocates nothing
    return scene


def load_scene(path: str | Path, *, resolve_mesh: MeshResolver | None = None) -> Scene:
    """Read a scene JSON file; mesh paths are relative to the file."""
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise SceneFileError(f"scene file {str(path)!r} cannot be read: {exc.strerror}", parameter="scene", value=str(path)) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SceneFileError(
            f"scene file {str(path)!r} is not valid JSON: {exc.msg} at line {exc.lineno}",
            parameter="scene",
            value=str(path),
        ) from None
    return scene_from_dict(data, base_dir=file.parent, resolve_mesh=resolve_mesh)
