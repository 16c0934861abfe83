"""Request and response bodies, and the one place numpy values become JSON.

The scene body is the library's scene file (see :mod:`rfvol.scene_file`); these
models give it a documented schema and reject unknown keys, and the library
then checks every value (ranges, shapes, meshes) and names what is wrong.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from rfvol.scene import WEIGHT_RANGE

__all__ = [
    "json_safe",
    "Point",
    "ObstacleId",
    "ObstacleSpec",
    "ObstacleOut",
    "SceneSpec",
    "ObstaclePatch",
    "PlanRequest",
    "MeshOut",
    "SceneOut",
    "PlanOut",
    "CacheStats",
    "Health",
]


def json_safe(value: Any, *, depth: int = 0) -> Any:
    """``value`` as plain JSON: numpy to lists and numbers, non-finite floats to strings.

    JSON has no NaN or infinity; a problem body that echoes a client's ``NaN``
    says ``"nan"``. Anything else unknown becomes its (truncated) ``repr``.
    """
    if depth > 256:  # bodies are refused past max_json_depth (at most 200) levels at input; this guards the rest
        return "..."
    if value is None or isinstance(value, bool | str | int):
        return value
    if isinstance(value, float | np.floating):
        number = float(value)
        return number if math.isfinite(number) else str(number)
    if isinstance(value, np.integer | np.bool_):
        return value.item()
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist(), depth=depth + 1)
    if isinstance(value, Mapping):
        return {str(k): json_safe(v, depth=depth + 1) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [json_safe(v, depth=depth + 1) for v in value]
    text = repr(value)
    return text if len(text) <= 200 else text[:197] + "..."


Point = Annotated[list[float], Field(min_length=3, max_length=3, description="[x, y, z]")]
Matrix = Annotated[
    list[Annotated[list[float], Field(min_length=4, max_length=4)]],
    Field(min_length=4, max_length=4, description="4×4 rigid transform, row-major"),
]


_WEIGHT_RANGE: dict[str, Any] = {"minimum": WEIGHT_RANGE[0], "maximum": WEIGHT_RANGE[1]}
_ANGLE_RANGE: dict[str, Any] = {"exclusiveMinimum": 0, "exclusiveMaximum": 90}
# The library checks these values and names them in its problems; the schema states the same rules.


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


ObstacleId = Annotated[
    str,
    Field(
        pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.:-]{0,99}$", description="Letters, digits and _ . : - (it appears in URLs)"
    ),
]


class ObstacleSpec(_Strict):
    """One obstacle of a scene: a mesh (uploaded id or bundled file name) or a primitive."""

    id: ObstacleId | None = None
    mesh: (
        Annotated[str, Field(min_length=1, max_length=200, description="Uploaded mesh id or bundled mesh name")] | None
    ) = None
    primitive: dict[str, Any] | None = Field(
        None, description='{"type": "box", "extents": [...]} | sphere radius | cylinder radius, height'
    )
    transform: Matrix | None = None
    weight: float | None = Field(
        None, description="λ > 0: above 1 attracts the skeleton, below 1 repels it", json_schema_extra=_WEIGHT_RANGE
    )
    angle: float | None = Field(
        None, description="θ in degrees, λ = tan θ (instead of weight)", json_schema_extra=_ANGLE_RANGE
    )
    split: bool | None = Field(None, description="Make each connected part its own obstacle (ids id.0, id.1, ...)")


class SceneSpec(_Strict):
    """The scene file of the library: bounds, grid, defaults and obstacles."""

    bounds: Annotated[
        list[Point], Field(min_length=2, max_length=2, description="[[xmin, ymin, zmin], [xmax, ymax, zmax]]")
    ]
    resolution: int | None = Field(
        None,
        description="Voxels along the longest side (default 64)",
        json_schema_extra={"minimum": 2, "maximum": 100_000},
    )
    pitch: float | None = Field(
        None, description="Voxel size (instead of resolution)", json_schema_extra={"exclusiveMinimum": 0}
    )
    alpha: float | None = Field(
        None,
        description="R-function parameter of the medial zone, 0 ≤ α ≤ 1 (default 0.9)",
        json_schema_extra={"minimum": 0, "maximum": 1},
    )
    tau: float | None = Field(
        None, description="Zone threshold on −ΔF·F (default 0.5)", json_schema_extra={"minimum": 0}
    )
    boundary_weight: float | None = Field(None, description="λ of the domain boundary", json_schema_extra=_WEIGHT_RANGE)
    name: Annotated[str, Field(max_length=200)] | None = None
    obstacles: Annotated[list[ObstacleSpec], Field(max_length=10_000)] = []
    query: dict[str, Any] | None = Field(
        None, description="A sample query kept with the scene (start, goal, via, radius)"
    )
    trajectories: Annotated[list[dict[str, Any]], Field(max_length=1000)] | None = Field(
        None, description="Obstacle motions for `rfvol simulate`, kept with the scene"
    )

    def to_library(self) -> dict[str, Any]:
        """The scene-file dict, without the keys the client left out."""
        return self.model_dump(exclude_none=True)


class ObstaclePatch(_Strict):
    """A change to one obstacle: move it, re-weight it, or both."""

    model_config = ConfigDict(
        extra="forbid", json_schema_extra={"minProperties": 1, "not": {"required": ["weight", "angle"]}}
    )

    transform: Matrix | None = None
    weight: float | None = Field(None, json_schema_extra=_WEIGHT_RANGE)
    angle: float | None = Field(None, json_schema_extra=_ANGLE_RANGE)

    @model_validator(mode="after")
    def _one_change(self) -> ObstaclePatch:
        if self.transform is None and self.weight is None and self.angle is None:
            raise ValueError("give transform, weight or angle")
        if self.weight is not None and self.angle is not None:
            raise ValueError("give weight or angle, not both")
        return self


class PlanRequest(_Strict):
    """A path query on a scene."""

    start: Point
    goal: Point
    via: Annotated[list[Point], Field(max_length=256)] = []
    radius: float = Field(0.0, description="Ball radius r ≥ 0 (0: a point robot)", json_schema_extra={"minimum": 0})
    mode: Literal["zone", "skeleton", "shortest"] = "zone"
    alpha: float | None = Field(
        None,
        description="Default: the scene's α (skeleton mode uses 1)",
        json_schema_extra={"minimum": 0, "maximum": 1},
    )
    tau: float | None = Field(None, json_schema_extra={"minimum": 0})
    weights: dict[str, float] = Field(default_factory=dict, description="Per-obstacle λ overrides by obstacle id")
    outside_penalty: float = Field(30.0, json_schema_extra={"minimum": 1})
    clearance_weight: float = Field(1.0, json_schema_extra={"minimum": 0})
    bottleneck_fraction: float = Field(
        0.8,
        description="Keep this share (0–1) of the widest clearance a path can keep; 0: no floor",
        json_schema_extra={"minimum": 0, "maximum": 1},
    )
    suboptimality: float = Field(
        0.0,
        description="≥ 0: each leg's voxel path may cost up to 1 + this times the least cost, for a faster search",
        json_schema_extra={"minimum": 0},
    )
    clearance_cap: float = Field(
        1.25,
        description="≥ 1 (zone, skeleton): keep the voxel path's clearance up to this many times the leg's bottleneck; wider, cut corners",
        json_schema_extra={"minimum": 1},
    )
    smooth: bool = True


class MeshOut(BaseModel):
    """A mesh the scenes may name: bundled (id = file name) or uploaded."""

    id: str
    kind: Literal["bundled", "uploaded"]
    name: str
    file_type: str
    triangles: int | None = Field(None, description="null when the file does not load")
    bounds: list[list[float]] | None = Field(None, description="null when the file does not load")
    watertight: bool | None = Field(None, description="null when the file does not load")
    readable: bool = Field(True, description="false for a bundled file that does not load (error says why)")
    error: str | None = None


class ObstacleOut(BaseModel):
    """One obstacle as the planner sees it (a split obstacle shows one entry per part)."""

    id: str
    spec_id: str
    source: str
    weight: float
    watertight: bool
    triangles: int
    transform: list[list[float]]
    bounds: list[list[float]]


class SceneOut(BaseModel):
    """A scene at its current version, with its build state."""

    id: str
    name: str
    version: int
    status: Literal["building", "ready", "failed"]
    progress: float = Field(description="0 to 1 while building; 1 when ready")
    stage: str = ""
    error: str | None = None
    loaded: bool = Field(description="Fields in memory (false: rebuilt on the next request that needs them)")
    shape: list[int] | None = Field(description="Grid shape (null when the stored scene no longer loads)")
    pitch: float | None
    voxels: int | None
    created: float
    updated: float
    spec: dict[str, Any]
    obstacles: list[ObstacleOut] = []
    build: dict[str, Any] | None = Field(
        None,
        description="When loaded: seconds the build took and, per obstacle, how its distances were had "
        "(computed, moved: re-queried through the cached acceleration structure, reused)",
    )


class PlanOut(BaseModel):
    """A planned path and how it was found."""

    id: str
    scene_id: str
    version: int
    created: float
    path: list[list[float]]
    voxel_path: list[list[float]]
    length: float
    min_clearance: float
    zone_fraction: float
    legs: list[dict[str, Any]]
    timings: dict[str, float]
    mode: str
    alpha: float
    tau: float
    radius: float
    pitch: float
    shape: list[int]
    settings: dict[str, Any]


class CacheStats(BaseModel):
    """One in-memory cache: its entries, their bytes and its budget."""

    entries: int
    bytes: int
    max_bytes: int


class Health(BaseModel):
    """Liveness and load."""

    status: Literal["ok"]
    version: str
    scenes_loaded: int
    builds_running: int
    builds_queued: int
    drawings: int = Field(description="Snapshots being drawn or waiting for a render thread")
    caches: dict[str, CacheStats] = Field(
        description="What each in-memory cache holds: planners (built scenes), meshes (parsed), scenes (validated), facts"
    )
