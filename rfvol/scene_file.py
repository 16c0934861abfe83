"""The scene file: a JSON file, or the same structure as a dict, made into a :class:`~rfvol.scene.Scene`.

The format::

    {"bounds": [[0, 0, 0], [10, 6, 4]], "resolution": 96, "alpha": 0.9,
     "boundary_weight": 1.0,
     "obstacles": [
       {"id": "walls", "mesh": "room.ply", "weight": 1.0, "split": false},
       {"id": "pillar", "primitive": {"type": "box", "extents": [1, 1, 3]},
        "transform": [[1, 0, 0, 5], [0, 1, 0, 3], [0, 0, 1, 1.5], [0, 0, 0, 1]]},
       {"id": "ball", "primitive": {"type": "sphere", "radius": 0.8}, "angle": 60}]}

``resolution`` (voxels along the longest side) or ``pitch``; ``weight`` is λ or
``angle`` is θ in degrees with λ = tan θ; a ``mesh`` path is relative to the
scene file (or looked up by a :data:`MeshResolver`), read by :mod:`rfvol.mesh_io`.
``query`` (a sample query) and ``trajectories`` (obstacle motions, see
:mod:`rfvol.simulation`) are kept for the tools that use them.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from rfvol.errors import LimitExceededError, SceneFileError
from rfvol.grid import Grid, check_bounds
from rfvol.mesh_io import clean_mesh, count_parts, load_mesh, primitive_mesh
from rfvol.rfunctions import check_alpha
from rfvol.scene import (
    DEFAULT_ALPHA,
    DEFAULT_TAU,
    Obstacle,
    Scene,
    check_bounds_mode,
    check_tau,
    check_transform,
    check_weight,
    weight_from_angle,
)

__all__ = ["MeshResolver", "load_scene", "scene_from_dict"]

_SCENE_KEYS = {
    "bounds",
    "resolution",
    "pitch",
    "alpha",
    "tau",
    "boundary_weight",
    "bounds_mode",
    "obstacles",
    "name",
    "query",
    "trajectories",
}
_OBSTACLE_KEYS = {"id", "mesh", "primitive", "transform", "weight", "angle", "split"}

MeshResolver = Callable[[str], "trimesh.Trimesh | str | Path"]
"""Maps a ``mesh`` reference of a scene file to a mesh or a file path."""


def _is_closed(mesh: trimesh.Trimesh) -> bool:
    return bool(mesh.is_watertight and mesh.is_winding_consistent)


def _obstacles_from_spec(
    spec: Mapping[str, Any],
    index: int,
    *,
    base_dir: Path | None,
    resolve_mesh: MeshResolver | None,
    max_parts: int | None = None,
) -> list[Obstacle]:
    if not isinstance(spec, Mapping):
        raise SceneFileError(
            f"obstacles[{index}] must be an object, got {spec!r}", parameter=f"obstacles[{index}]", value=spec
        )
    unknown = sorted(set(spec) - _OBSTACLE_KEYS)
    if unknown:
        raise SceneFileError(
            f"obstacles[{index}] has unknown keys {unknown}; allowed: {sorted(_OBSTACLE_KEYS)}",
            parameter=f"obstacles[{index}]",
            value=unknown,
        )
    oid = spec.get("id", f"obstacle{index}")
    if not isinstance(oid, str) or not oid or len(oid) > 200:
        raise SceneFileError(
            f"obstacles[{index}].id must be a non-empty string, got {oid!r}", parameter="id", value=oid
        )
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
        raise SceneFileError(
            f"obstacle {oid!r}: split must be true or false, got {split!r}", parameter="split", value=split
        )
    if has_primitive:
        mesh = primitive_mesh(spec["primitive"], name=oid)
        source = str(spec["primitive"].get("type"))
    else:
        ref = spec["mesh"]
        if not isinstance(ref, str) or not ref:
            raise SceneFileError(
                f"obstacle {oid!r}: mesh must be a file name, got {ref!r}", parameter="mesh", value=ref
            )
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
        raise SceneFileError(
            "scene needs 'bounds': [[xmin, ymin, zmin], [xmax, ymax, zmax]]", parameter="bounds", value=None
        )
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
        bounds_mode=check_bounds_mode(data.get("bounds_mode", "walls")),
    )
    scene.grid(max_voxels=2**62)  # checks resolution / pitch now, allocates nothing
    return scene


def load_scene(path: str | Path, *, resolve_mesh: MeshResolver | None = None) -> Scene:
    """Read a scene JSON file; mesh paths are relative to the file."""
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise SceneFileError(
            f"scene file {str(path)!r} cannot be read: {exc.strerror}", parameter="scene", value=str(path)
        ) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SceneFileError(
            f"scene file {str(path)!r} is not valid JSON: {exc.msg} at line {exc.lineno}",
            parameter="scene",
            value=str(path),
        ) from None
    return scene_from_dict(data, base_dir=file.parent, resolve_mesh=resolve_mesh)
