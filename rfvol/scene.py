"""Scenes: the planning bounds and resolution, obstacles placed by rigid transforms, weights.

:class:`Obstacle` and :class:`Scene` are the model every other module reads, and
the checks here (:func:`check_transform`, :func:`check_weight`,
:func:`weight_from_angle`, :func:`check_tau`) are the ones every way of making
them goes through. Reading meshes lives in :mod:`rfvol.mesh_io`, and the scene
file (JSON, or the same structure as a dict) in :mod:`rfvol.scene_file`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rfvol.errors import InvalidParameterError, SceneFileError
from rfvol.grid import BOUNDS_RANGE, DEFAULT_MAX_VOXELS, Grid, check_bounds
from rfvol.rfunctions import check_alpha
from rfvol.tolerance import TOL

__all__ = [
    "BOUNDS_MODES",
    "COORDINATE_LIMIT",
    "DEFAULT_ALPHA",
    "DEFAULT_TAU",
    "WEIGHT_RANGE",
    "Obstacle",
    "Scene",
    "check_bounds_mode",
    "check_tau",
    "check_transform",
    "check_weight",
    "weight_from_angle",
]

COORDINATE_LIMIT = BOUNDS_RANGE[1]
"""Largest magnitude of a mesh coordinate, a translation or a primitive's size: the bounds' own
limit, so that nothing that enters the geometry can overflow what a scene with valid bounds computes."""

DEFAULT_ALPHA = 0.9
"""Default R-function parameter for the medial zone (docs/design.md §1.6)."""

DEFAULT_TAU = 0.5
"""Default zone threshold on ``−ΔF·F`` (docs/design.md §1.6)."""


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
    bounds_mode : {'walls', 'centre'}
        ``'walls'``: the bounds are walls the whole ball stays inside (an obstacle
        of the field and of the clearance). ``'centre'``: they only confine the
        robot's centre, as OMPL's do — no obstacle, sites on them are valid, and the
        clearance and the zone come from the obstacles alone.
    """

    bounds: NDArray[np.float64]
    resolution: int | None = 64
    pitch: float | None = None
    obstacles: tuple[Obstacle, ...] = ()
    alpha: float = DEFAULT_ALPHA
    tau: float = DEFAULT_TAU
    boundary_weight: float = 1.0
    name: str = ""
    bounds_mode: str = "walls"

    def __post_init__(self) -> None:
        """Check the bounds, the ids, α, τ and the boundary weight; sort the obstacles by id."""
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
        check_bounds_mode(self.bounds_mode)

    def grid(self, *, max_voxels: int = DEFAULT_MAX_VOXELS) -> Grid:
        """The voxel grid of this scene (checked against ``max_voxels`` before allocation)."""
        return Grid.from_bounds(self.bounds, resolution=self.resolution, pitch=self.pitch, max_voxels=max_voxels)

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


BOUNDS_MODES = ("walls", "centre")
"""What the bounds are: walls the ball stays inside, or a box that confines only its centre."""


def check_bounds_mode(mode: object) -> str:
    """Check ``mode`` is one of :data:`BOUNDS_MODES`."""
    if not isinstance(mode, str) or mode not in BOUNDS_MODES:
        raise InvalidParameterError(
            f"bounds_mode must be one of {list(BOUNDS_MODES)}, got {mode!r}", parameter="bounds_mode", value=mode
        )
    return mode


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
            f"{parameter} must be a number > 0 (from {low:g} to {high:g}), got {weight!r}",
            parameter=parameter,
            value=weight,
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
