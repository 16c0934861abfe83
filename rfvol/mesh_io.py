"""Triangle meshes from files or primitives, checked: the only module that reads mesh files (through trimesh).

:func:`load_mesh` reads one of :data:`MESH_FORMATS` from a path or bytes,
:func:`primitive_mesh` builds a box, sphere or cylinder, and both hand back the
mesh through :func:`clean_mesh` (finite coordinates within
:data:`~rfvol.scene.COORDINATE_LIMIT`, no triangle without area).
:func:`count_parts` counts what a split would make of a mesh without splitting it.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse
import trimesh
from scipy.sparse.csgraph import connected_components

from rfvol.errors import MeshError, SceneFileError
from rfvol.scene import COORDINATE_LIMIT
from rfvol.tolerance import TOL

__all__ = ["MESH_FORMATS", "clean_mesh", "count_parts", "load_mesh", "primitive_mesh"]

MESH_FORMATS = ("stl", "obj", "ply", "off", "glb", "gltf", "dae")
"""File types :func:`load_mesh` accepts (``dae`` is COLLADA, through pycollada)."""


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
        raise SceneFileError(
            f"primitive of {name!r} must be an object, got {spec!r}", parameter="primitive", value=spec
        )
    kind = spec.get("type")

    def positive(key: str) -> float:
        value = spec.get(key)
        try:
            number = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            number = math.nan
        if isinstance(value, bool) or not math.isfinite(number) or not 0 < number <= COORDINATE_LIMIT:
            raise SceneFileError(
                f"primitive {kind!r} of {name!r} needs 0 < {key} <= {COORDINATE_LIMIT:g}, got {value!r}",
                parameter=key,
                value=value,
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
        raise SceneFileError(
            f"primitive {kind!r} of {name!r} has unknown keys {unknown}", parameter="primitive", value=unknown
        )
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
    graph = scipy.sparse.coo_matrix(
        (np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(faces, faces)
    )
    count, _ = connected_components(graph, directed=False)
    return int(count)
