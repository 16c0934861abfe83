"""Request and response bodies, and the one place numpy values become JSON.

The scene body is the library's scene file (see :mod:`rfvol.scene_file`); these
models give it a documented schema and reject unknown keys, and the library
then checks every value (ranges, shapes, meshes) and names what is wrong. The
plan body is made from the library's one definition of the plan options
(:data:`rfvol.options.OPTION_FIELDS`). Response models take plain lists and
numbers: :func:`json_safe` is how numpy values get there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Annotated, Any, Literal, get_type_hints

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, create_model, model_validator
from pydantic.json_schema import JsonDict

from rfvol.options import OPTION_FIELDS, OptionField, PlanOptions, Weights
from rfvol.planner import MAX_ALTERNATIVES
from rfvol.scene import WEIGHT_RANGE
from service.records import BuildStatus

__all__ = [
    "BuildOut",
    "CacheStats",
    "GeometryOut",
    "GridOut",
    "Health",
    "MeshOut",
    "ObstacleGeometry",
    "ObstacleId",
    "ObstacleOut",
    "ObstaclePatch",
    "ObstacleSpec",
    "PlanOut",
    "PlanRequest",
    "PlanSummary",
    "Point",
    "RoadmapLink",
    "RoadmapNode",
    "RoadmapOut",
    "SceneOut",
    "SceneSpec",
    "SceneSummary",
    "SliceOut",
    "VersionOut",
    "ZoneOut",
    "json_safe",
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
        if value.dtype.kind in "biu" or (value.dtype.kind == "f" and np.isfinite(value).all()):
            return value.tolist()  # plain numbers already: no walk over each one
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
BoundsMode = Literal["walls", "centre"]
"""rfvol.scene.BOUNDS_MODES as a type."""
PRINTABLE = r"^[^\x00-\x1f\x7f]*$"
"""Text without control characters (PostgreSQL stores no NUL; none belongs in a name or an id)."""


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
    bounds_mode: BoundsMode | None = Field(
        None,
        description="walls (default): the whole ball stays inside the bounds; centre: they confine the robot's centre only, as OMPL's do",
    )
    name: Annotated[str, Field(max_length=200, pattern=PRINTABLE)] | None = None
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


class _PlanSites(_Strict):
    """The sites of a path query; :data:`PlanRequest` adds every plan option."""

    start: Point
    goal: Point
    via: Annotated[list[Point], Field(max_length=256)] = []
    alternatives: int = Field(
        default=1,
        description=(
            "Up to this many certified paths in distinct homotopy classes, shortest first (1–8; more than 1 "
            "takes no via sites)"
        ),
        json_schema_extra={"minimum": 1, "maximum": MAX_ALTERNATIVES},
    )

    def to_options(self) -> PlanOptions:
        """The library's options of this query (checked: a value out of range raises, naming it)."""
        return PlanOptions(**self.model_dump(exclude=set(_PlanSites.model_fields)))


def _option_field(option: OptionField, hint: Any) -> tuple[Any, Any]:
    """One plan option as a request field: its type, default, description and range as :data:`OPTION_FIELDS` has them.

    The range is stated in the schema, not checked by it: the library checks it
    and its problem names the option and the value.
    """
    extra: JsonDict = {
        key: value for key, value in (("minimum", option.minimum), ("maximum", option.maximum)) if value is not None
    }
    schema_extra = extra or None
    if option.choices is not None:
        return Literal[option.choices], Field(
            option.default, description=option.description, json_schema_extra=schema_extra
        )
    if hint == Weights:  # JSON has no pairs: an object of obstacle id → λ
        pairs = dict(option.default)
        return dict[str, float], Field(default_factory=lambda: dict(pairs), description=option.description)
    return hint, Field(option.default, description=option.description, json_schema_extra=schema_extra)


_HINTS = get_type_hints(PlanOptions)

if TYPE_CHECKING:  # the option fields are made at run time; type checkers see the sites
    PlanRequest = _PlanSites
else:
    PlanRequest = create_model(
        "PlanRequest",
        __base__=_PlanSites,
        __doc__="A path query on a scene: its sites, then every option of :class:`rfvol.options.PlanOptions`.",
        __module__=__name__,
        **{option.name: _option_field(option, _HINTS[option.name]) for option in OPTION_FIELDS},
    )


class MeshOut(BaseModel):
    """A mesh the scenes may name: bundled (id = file name) or uploaded."""

    id: str
    kind: Literal["bundled", "uploaded"]
    name: str
    file_type: str
    triangles: int | None = Field(default=None, description="null when the file does not load")
    bounds: list[list[float]] | None = Field(default=None, description="null when the file does not load")
    watertight: bool | None = Field(default=None, description="null when the file does not load")
    readable: bool = Field(default=True, description="false for a bundled file that does not load (error says why)")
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


class SceneSummary(BaseModel):
    """What a scene's view shows of its grid and obstacles, stored with each version so that listing reads no mesh."""

    shape: list[int]
    pitch: float
    voxels: int
    obstacles: list[ObstacleOut]


class BuildOut(BaseModel):
    """How a loaded scene was built."""

    seconds: float
    distances: dict[str, str] = Field(description="Per obstacle: computed, moved or reused")


class SceneOut(BaseModel):
    """A scene at its current version, with its build state."""

    id: str
    name: str
    version: int
    status: BuildStatus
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
    build: BuildOut | None = Field(
        default=None,
        description="When loaded: seconds the build took and, per obstacle, how its distances were had "
        "(computed, moved: re-queried through the cached acceleration structure, reused)",
    )


class VersionOut(BaseModel):
    """One change in a scene's history."""

    version: int
    change: dict[str, Any] = Field(
        description="What made this version: op (create, add, patch, remove) and its arguments"
    )
    created: float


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
    alternatives: list[dict[str, Any]] = Field(
        default_factory=list,
        description=(
            "With alternatives > 1: each path planned (the first is the one above), with its own figures, "
            "its roadmap route and the pairs of obstacles it passes between (passes)"
        ),
    )


class PlanSummary(BaseModel):
    """A stored plan in a listing: its request and figures, without its path."""

    id: str
    version: int
    created: float
    request: dict[str, Any]
    length: float | None
    min_clearance: float | None
    zone_fraction: float | None
    mode: str | None
    radius: float | None


class GridOut(BaseModel):
    """What a client needs of the grid to place voxels: ``origin + (i, j, k) · pitch``, C order over ``shape``."""

    origin: list[float]
    pitch: float
    shape: list[int]


class ObstacleGeometry(BaseModel):
    """One obstacle's triangles in world coordinates, flat."""

    id: str
    weight: float
    colour: str = Field(description="The colour snapshots draw it in")
    triangles: int
    vertices: list[float] = Field(description="x, y, z of each vertex, one after another")
    faces: list[int] = Field(description="Three vertex indices per triangle, one after another")


class GeometryOut(BaseModel):
    """What the viewer draws of a scene: its bounds, grid, sample query and obstacles."""

    scene_id: str
    version: int
    name: str
    bounds: list[list[float]]
    bounds_mode: BoundsMode = Field(
        description="walls: the whole ball stays inside the bounds; centre: they confine the robot's centre only"
    )
    alpha: float
    tau: float
    grid: GridOut
    query: dict[str, Any] | None
    obstacles: list[ObstacleGeometry]


class ZoneOut(BaseModel):
    """The medial zone's free voxels, every ``stride``-th of them."""

    scene_id: str
    version: int
    alpha: float
    tau: float
    grid: GridOut
    voxels: int = Field(description="Voxels in the zone")
    stride: int = Field(description="One voxel in this many is sent")
    indices: list[int] = Field(description="Flat indices into the grid (C order)")


class SliceOut(BaseModel):
    """One layer of the field, clearance or zone as numbers."""

    scene_id: str
    version: int
    quantity: str = Field(description="field, clearance or zone")
    axis: str = Field(description="The axis held fixed: x, y or z")
    index: int
    coordinate: float = Field(description="World coordinate of the layer along its axis")
    axes: list[str] = Field(description="The two in-plane axes, in the order of values' dimensions")
    lower: list[float] = Field(description="World coordinates of the first voxel centre in the plane")
    upper: list[float] = Field(description="World coordinates of the last voxel centre in the plane")
    shape: list[int]
    min: float
    max: float
    values: list[list[float]] = Field(description="The quantity on the layer (the zone as 0 / 1)")


class RoadmapNode(BaseModel):
    """A junction or an end of the skeleton graph (further attributes the library gives pass through)."""

    model_config = ConfigDict(extra="allow")

    position: list[float]
    kind: str = Field(description="junction or end")
    clearance: float
    id: int


class RoadmapLink(BaseModel):
    """A branch of the skeleton graph between two nodes (further attributes the library gives pass through)."""

    model_config = ConfigDict(extra="allow")

    length: float
    clearance: float = Field(description="The least clearance along the branch")
    voxels: int
    obstacles: list[str] = Field(description="The obstacles (and bounds) the branch runs between, sorted")
    source: int
    target: int


class RoadmapOut(BaseModel):
    """The skeleton graph as networkx node-link JSON."""

    scene_id: str
    version: int
    directed: bool
    multigraph: bool
    graph: dict[str, Any]
    nodes: list[RoadmapNode]
    links: list[RoadmapLink]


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
