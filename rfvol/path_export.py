"""A returned path in the formats other tools load: JSON, CSV, PLY, glTF binary and OMPL's path text.

* ``json`` — ``{"path": [[x, y, z], …]}``.
* ``csv`` — a header ``x,y,z``, then one vertex per line.
* ``ply`` — ASCII PLY with the vertices and the polyline's edges (MeshLab, Blender,
  trimesh read it).
* ``glb`` — glTF 2.0 binary with the path as one line primitive (Blender, three.js),
  written by trimesh.
* ``ompl`` — OMPL.app's ``.path`` text: one SE(3) state per line, ``x y z qx qy qz qw``.
  rfvol plans a ball, so the rotation is the identity ``0 0 0 1``, unless the start's and
  the goal's are given (an imported OMPL.app problem's): then the states turn from one to
  the other along the path (spherical interpolation by the share of its length).

Numbers are written with ``repr`` of the float64 values, so a path read back is the
same path. :func:`resample` spaces the vertices evenly along the path first (many
controllers want that).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from rfvol.errors import InvalidParameterError
from rfvol.grid import check_points

__all__ = ["FORMATS", "PathFile", "export_path", "format_from_suffix", "query_orientation", "resample"]


@dataclass(frozen=True)
class PathFile:
    """One exported path: its bytes, their media type and the file extension."""

    data: bytes
    media_type: str
    extension: str


FORMATS = {
    "json": ("application/json", "json"),
    "csv": ("text/csv", "csv"),
    "ply": ("application/x-ply", "ply"),
    "glb": ("model/gltf-binary", "glb"),
    "ompl": ("text/plain", "path"),
}
"""Format name to (media type, file extension)."""

MAX_SAMPLES = 1_000_000
"""Most vertices :func:`resample` makes (a spacing too fine for the path's length is refused)."""


def format_from_suffix(suffix: str) -> str:
    """The format of a file extension (``.json``, ``.csv``, ``.ply``, ``.glb``, ``.path``)."""
    wanted = suffix.lower().lstrip(".")
    for name, (_, extension) in FORMATS.items():
        if wanted == extension:
            return name
    known = sorted(f".{extension}" for _, extension in FORMATS.values())
    raise InvalidParameterError(
        f"cannot tell the path format from {suffix!r}: use one of {known}", parameter="out", value=suffix
    )


def resample(path: ArrayLike, spacing: float) -> NDArray[np.float64]:
    """Vertices at even arc length ``spacing`` along ``path`` (n, 3), its two ends kept.

    The last step is the remainder (shorter than ``spacing`` unless the length divides).

    Raises
    ------
    InvalidParameterError
        ``spacing`` not a positive finite number, or so small that more than
        ``MAX_SAMPLES`` vertices would be made.
    """
    points = check_points(path, parameter="path")
    if isinstance(spacing, bool) or not (isinstance(spacing, int | float) and np.isfinite(spacing) and spacing > 0):
        raise InvalidParameterError(
            f"spacing must be a positive finite number, got {spacing!r}", parameter="spacing", value=spacing
        )
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    length = float(arc[-1])
    count = int(np.floor(length / spacing)) + 1  # checked before anything of that size is made
    if count > MAX_SAMPLES:
        raise InvalidParameterError(
            f"spacing {spacing!r} would make {count} vertices along a path of length {length:.6g}; "
            f"at most {MAX_SAMPLES}",
            parameter="spacing",
            value=spacing,
        )
    if len(points) < 2 or length == 0:
        return points.copy()
    at = np.arange(count) * float(spacing)
    if length - at[-1] > 1e-12 * max(1.0, length):
        at = np.append(at, length)
    else:
        at[-1] = length
    # Strategy: each station's segment by binary search on the cumulative length, then the
    # station linearly between that segment's ends (zero-length segments are never chosen).
    segment = np.clip(np.searchsorted(arc, at, side="right") - 1, 0, len(steps) - 1)
    share = np.where(steps[segment] > 0, (at - arc[segment]) / np.where(steps[segment] > 0, steps[segment], 1.0), 0.0)
    out = points[segment] + share[:, None] * (points[segment + 1] - points[segment])
    out[0], out[-1] = points[0], points[-1]
    return out


def export_path(
    path: ArrayLike,
    fmt: str,
    *,
    spacing: float | None = None,
    orientation: tuple[ArrayLike, ArrayLike] | None = None,
) -> PathFile:
    """The path (n, 3) in format ``fmt`` (one of :data:`FORMATS`), resampled at ``spacing`` first if given.

    ``orientation``: the start's and the goal's rotations (quaternions ``qx, qy, qz,
    qw``) for the ``ompl`` states; the identity when not given.

    Raises
    ------
    InvalidParameterError
        An unknown format, or a bad ``spacing`` (:func:`resample`).
    """
    if fmt not in FORMATS:
        raise InvalidParameterError(
            f"format must be one of {sorted(FORMATS)}, got {fmt!r}", parameter="format", value=fmt
        )
    points = check_points(path, parameter="path") if spacing is None else resample(path, spacing)
    media_type, extension = FORMATS[fmt]
    if fmt == "ompl":
        return PathFile(_ompl(points, _rotations(points, orientation)), media_type, extension)
    writers = {"json": _json, "csv": _csv, "ply": _ply, "glb": _glb}
    return PathFile(writers[fmt](points), media_type, extension)


def _rotations(points: NDArray[np.float64], orientation: tuple[ArrayLike, ArrayLike] | None) -> NDArray[np.float64]:
    """(n, 4) unit quaternions along the path: slerp from the start's to the goal's by the share of arc length."""
    if orientation is None:
        return np.tile([0.0, 0.0, 0.0, 1.0], (len(points), 1))
    ends = []
    for name, q in zip(("start", "goal"), orientation, strict=True):
        quaternion = np.asarray(q, dtype=np.float64).reshape(-1)
        norm = float(np.linalg.norm(quaternion)) if quaternion.shape == (4,) else 0.0
        if not (np.isfinite(norm) and norm > 0):
            raise InvalidParameterError(
                f"the {name} orientation must be a quaternion [qx, qy, qz, qw], got {np.asarray(q).tolist()!r}",
                parameter="orientation",
                value=np.asarray(q).tolist(),
            )
        ends.append(quaternion / norm)
    q0, q1 = ends
    if np.dot(q0, q1) < 0:  # the shorter way round
        q1 = -q1
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    share = arc / arc[-1] if len(points) > 1 and arc[-1] > 0 else np.zeros(len(points))
    angle = math.acos(min(1.0, float(np.dot(q0, q1))))
    if angle < 1e-12:
        out = np.tile(q0, (len(points), 1))
    else:
        # Strategy: slerp, sin((1 − t)Ω)/sin Ω · q0 + sin(tΩ)/sin Ω · q1, for every share t at once.
        weights = np.stack([np.sin((1 - share) * angle), np.sin(share * angle)], axis=1) / math.sin(angle)
        out = weights @ np.stack([q0, q1])
    out[0], out[-1] = ends  # the given rotations themselves at the two ends
    return np.asarray(out)


def _number(value: float) -> str:
    return repr(float(value))


def _json(points: NDArray[np.float64]) -> bytes:
    return json.dumps({"path": points.tolist()}).encode()


def _csv(points: NDArray[np.float64]) -> bytes:
    rows = ["x,y,z", *(",".join(_number(v) for v in p) for p in points)]
    return ("\n".join(rows) + "\n").encode()


def _ply(points: NDArray[np.float64]) -> bytes:
    header = [
        "ply",
        "format ascii 1.0",
        "comment a path planned by rfvol",
        f"element vertex {len(points)}",
        "property double x",
        "property double y",
        "property double z",
        f"element edge {max(0, len(points) - 1)}",
        "property int vertex1",
        "property int vertex2",
        "end_header",
    ]
    vertices = [" ".join(_number(v) for v in p) for p in points]
    edges = [f"{k} {k + 1}" for k in range(len(points) - 1)]
    return ("\n".join(header + vertices + edges) + "\n").encode()


def _glb(points: NDArray[np.float64]) -> bytes:
    line = trimesh.load_path(points) if len(points) >= 2 else trimesh.load_path(np.vstack([points, points]))
    return bytes(trimesh.Scene({"path": line}).export(file_type="glb"))


def _ompl(points: NDArray[np.float64], rotations: NDArray[np.float64]) -> bytes:
    lines = (" ".join(_number(v) for v in (*p, *q)) for p, q in zip(points, rotations, strict=True))
    return ("\n".join(lines) + "\n").encode()


def query_orientation(query: object, start: ArrayLike, goal: ArrayLike) -> tuple[list[float], list[float]] | None:
    """The start's and goal's rotations a scene's ``query`` keeps (an imported OMPL.app problem), if the plan is its.

    Only a plan between the query's own start and goal takes them: another plan's
    ends have no pose of their own.
    """
    if not isinstance(query, dict) or not isinstance(query.get("orientation"), dict):
        return None
    orientation = query["orientation"]
    try:
        same = np.array_equal(np.asarray(query["start"], float), np.asarray(start, float)) and np.array_equal(
            np.asarray(query["goal"], float), np.asarray(goal, float)
        )
    except (KeyError, TypeError, ValueError):
        return None
    if not same or "start" not in orientation or "goal" not in orientation:
        return None
    return orientation["start"], orientation["goal"]
