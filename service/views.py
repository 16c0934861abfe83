"""The public form of every resource: builders from records and library objects to response models.

Routes fetch and compute; these functions say what a client sees. Numpy
arrays become JSON here, through :func:`service.schemas.json_safe` only;
:func:`json_response` writes a model on the calling worker thread, for answers
that are large or carry their own status and headers.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
from fastapi.responses import Response
from pydantic import BaseModel

import rfvol
from rfvol import Planner, Roadmap, Scene
from rfvol.errors import RfvolError
from rfvol.grid import Grid
from rfvol.render import obstacle_colour
from rfvol.slices import Slice
from service.catalogue import MeshCatalogue, MeshFacts, unknown_mesh
from service.records import BuildStatus, MeshRecord, PlanRecord, SceneRecord
from service.registry import BuildState, Registry
from service.schemas import (
    BoundsMode,
    BuildOut,
    CacheStats,
    GeometryOut,
    GridOut,
    Health,
    MeshOut,
    ObstacleGeometry,
    ObstacleOut,
    PlanOut,
    PlanSummary,
    RoadmapOut,
    SceneOut,
    SceneSummary,
    SliceOut,
    VersionOut,
    ZoneOut,
    json_safe,
)
from service.store import Store

__all__ = [
    "bundled_mesh",
    "geometry_view",
    "grid_view",
    "health_view",
    "json_response",
    "mesh_list",
    "obstacle_list",
    "plan_list",
    "plan_view",
    "roadmap_view",
    "scene_summary",
    "scene_view",
    "slice_view",
    "uploaded_mesh",
    "version_list",
    "zone_view",
]


def json_response(model: BaseModel, *, status_code: int = 200, headers: Mapping[str, str] | None = None) -> Response:
    """``model`` as a JSON response, written now (on the route's worker thread, not the event loop)."""
    return Response(model.model_dump_json(), status_code=status_code, media_type="application/json", headers=headers)


# ------------------------------------------------------------------ service
def health_view(registry: Registry, catalogue: MeshCatalogue) -> Health:
    """Liveness and load: planners, builds, drawings, and what each in-memory cache holds."""
    load = registry.load()
    caches = {
        "planners": registry.planner_stats(),
        "meshes": catalogue.meshes.stats(),
        "scenes": registry.scenes.stats(),
        "facts": catalogue.facts.stats(),
    }
    return Health(
        status="ok",
        version=rfvol.__version__,
        scenes_loaded=load["loaded"],
        builds_running=load["running"],
        builds_queued=load["queued"],
        drawings=load["rendering"],
        caches={name: CacheStats(**stats) for name, stats in caches.items()},
    )


# ------------------------------------------------------------------- meshes
def uploaded_mesh(record: MeshRecord) -> MeshOut:
    """An uploaded mesh as listed."""
    return MeshOut(
        id=record.id,
        kind="uploaded",
        name=record.name,
        file_type=record.file_type,
        triangles=record.triangles,
        bounds=record.bounds,
        watertight=record.watertight,
    )


def bundled_mesh(path: Path, facts: MeshFacts | str) -> MeshOut:
    """A bundled file as listed: its facts, or (unreadable) why it does not load."""
    file_type = path.suffix.lower().lstrip(".")
    if isinstance(facts, str):
        return MeshOut(id=path.name, kind="bundled", name=path.name, file_type=file_type, readable=False, error=facts)
    return MeshOut(
        id=path.name,
        kind="bundled",
        name=path.name,
        file_type=file_type,
        triangles=facts.triangles,
        bounds=facts.bounds,
        watertight=facts.watertight,
    )


def mesh_list(catalogue: MeshCatalogue, store: Store) -> list[MeshOut]:
    """Bundled meshes by name, then uploads oldest first."""
    bundled = [bundled_mesh(path, catalogue.bundled_facts(path)) for path in catalogue.bundled_meshes()]
    return bundled + [uploaded_mesh(record) for record in store.meshes()]


# ------------------------------------------------------------------- scenes
def scene_summary(scene: Scene, spec: Mapping[str, Any]) -> SceneSummary:
    """What a scene's view shows of its grid and obstacles (stored with its version: listing reads no mesh)."""
    grid = scene.grid(max_voxels=2**62)  # no allocation: shape only
    spec_ids = {o.get("id") for o in spec.get("obstacles", [])}
    obstacles = [
        ObstacleOut(
            id=o.id,
            spec_id=o.id if o.id in spec_ids else o.id.rsplit(".", 1)[0],  # a part of a split obstacle: id.0, id.1, ...
            source=o.source,
            weight=o.weight,
            watertight=o.watertight,
            triangles=len(o.faces),
            transform=json_safe(o.transform),
            bounds=json_safe(o.world_bounds()),
        )
        for o in scene.obstacles
    ]
    return SceneSummary(shape=list(grid.shape), pitch=grid.pitch, voxels=grid.size, obstacles=obstacles)


@dataclass(frozen=True)
class _Build:
    """Where a scene's current version stands, as its view says it."""

    status: BuildStatus
    progress: float
    stage: str
    error: str | None = None
    loaded: bool = False
    build: BuildOut | None = None


_STORED_STAGES = {
    BuildStatus.READY: "stored; fields rebuilt on the next request that needs them",
    BuildStatus.BUILDING: "not queued; built on the next request that needs it",
    BuildStatus.FAILED: "failed",
}
"""The stage a version not in memory shows, by its stored status."""


def _build_of(record: SceneRecord, state: BuildState | None) -> _Build:
    """The build of ``record``'s version: from memory when this version is there, else from the store."""
    if state is None or state.version != record.version or state.cancelled:
        progress = 1.0 if record.status == BuildStatus.READY else 0.0
        return _Build(record.status, progress, _STORED_STAGES[record.status], record.error)
    planner = state.planner
    stage = state.stage
    if state.status == BuildStatus.READY and planner is None:
        stage = "fields freed; rebuilt on the next request that needs them"
    build = (
        None if planner is None else BuildOut(seconds=planner.build_seconds, distances=dict(planner.fields.provenance))
    )
    return _Build(state.status, state.progress, stage, state.error, planner is not None, build)


def _summary_of(
    record: SceneRecord, registry: Registry, catalogue: MeshCatalogue, scene: Scene | None
) -> tuple[SceneSummary | None, str | None]:
    """A version's summary (from ``scene``, else as stored), or why the stored scene no longer loads."""
    if scene is not None:
        summary = scene_summary(scene, record.spec)
    elif record.summary is not None:
        summary = SceneSummary.model_validate(record.summary)
    else:  # a version stored before summaries: load it once, keep its summary
        try:
            summary = scene_summary(registry.scene_of(record), record.spec)
        except RfvolError as exc:  # e.g. a bundled mesh it names was removed
            return None, f"the stored scene no longer loads: {exc}"
        registry.store.set_summary(record.id, record.version, summary.model_dump())
        return summary, None
    missing = catalogue.missing_meshes(record.spec)  # reads no mesh
    if missing:
        return None, f"the stored scene no longer loads: {unknown_mesh(missing[0])}"
    return summary, None


def scene_view(
    record: SceneRecord, registry: Registry, catalogue: MeshCatalogue, scene: Scene | None = None
) -> SceneOut:
    """A scene at its current version with its build state (from its stored summary unless ``scene`` is given)."""
    summary, broken = _summary_of(record, registry, catalogue, scene)
    build = _build_of(record, registry.state(record.id))
    if broken is not None:
        build = _Build(BuildStatus.FAILED, build.progress, "failed", broken, build.loaded, build.build)
    return SceneOut(
        id=record.id,
        name=record.name,
        version=record.version,
        status=build.status,
        progress=build.progress,
        stage=build.stage,
        error=build.error,
        loaded=build.loaded,
        shape=summary.shape if summary is not None else None,
        pitch=summary.pitch if summary is not None else None,
        voxels=summary.voxels if summary is not None else None,
        created=record.created,
        updated=record.updated,
        spec=json_safe(record.spec),
        obstacles=summary.obstacles if summary is not None else [],
        build=build.build,
    )


def obstacle_list(record: SceneRecord, registry: Registry, catalogue: MeshCatalogue) -> list[ObstacleOut]:
    """The obstacles of a scene's current version, as its view lists them."""
    return scene_view(record, registry, catalogue).obstacles


def version_list(versions: list[dict[str, Any]]) -> list[VersionOut]:
    """A scene's history (:meth:`Store.versions`), oldest first."""
    return [VersionOut(version=v["version"], change=json_safe(v["change"]), created=v["created"]) for v in versions]


# -------------------------------------------------------------------- plans
def plan_view(plan: PlanRecord) -> PlanOut:
    """A stored plan whole: its path and how it was found."""
    return PlanOut(id=plan.id, scene_id=plan.scene_id, version=plan.version, created=plan.created, **plan.result)


_LISTED = ("length", "min_clearance", "zone_fraction", "mode", "radius")
"""The figures of a plan's result a listing shows."""


def plan_list(plans: list[PlanRecord]) -> list[PlanSummary]:
    """Stored plans with their requests and figures, without their paths."""
    return [
        PlanSummary(
            id=p.id, version=p.version, created=p.created, request=p.request, **{k: p.result.get(k) for k in _LISTED}
        )
        for p in plans
    ]


# --------------------------------------------------------------- inspection
def grid_view(grid: Grid) -> GridOut:
    """What a client needs of the grid to place voxels."""
    return GridOut(origin=json_safe(grid.origin), pitch=grid.pitch, shape=list(grid.shape))


def geometry_view(record: SceneRecord, scene: Scene) -> GeometryOut:
    """The obstacles' triangles in world coordinates, the bounds and the grid, for drawing."""
    obstacles = [
        ObstacleGeometry(
            id=o.id,
            weight=o.weight,
            colour=obstacle_colour(i),
            triangles=len(o.faces),
            vertices=json_safe(o.world_vertices().ravel()),
            faces=json_safe(np.asarray(o.faces).ravel()),
        )
        for i, o in enumerate(scene.obstacles)
    ]
    return GeometryOut(
        scene_id=record.id,
        version=record.version,
        name=record.name,
        bounds=json_safe(scene.bounds),
        bounds_mode=cast(BoundsMode, scene.bounds_mode),
        alpha=scene.alpha,
        tau=scene.tau,
        grid=grid_view(scene.grid(max_voxels=2**62)),  # shape and origin only: nothing is allocated
        query=json_safe(record.spec.get("query")),
        obstacles=obstacles,
    )


def zone_view(
    record: SceneRecord, state: BuildState, planner: Planner, *, alpha: float, tau: float, max_points: int
) -> ZoneOut:
    """The zone's free voxels (as the zone slice shows them), every stride-th so that at most ``max_points`` are sent."""
    indices = np.flatnonzero(planner.zone(alpha=alpha, tau=tau) & planner.region(0.0))
    stride = max(1, -(-len(indices) // max_points))  # ceil
    return ZoneOut(
        scene_id=record.id,
        version=state.version,
        alpha=alpha,
        tau=tau,
        grid=grid_view(planner.grid),
        voxels=len(indices),
        stride=stride,
        indices=json_safe(indices[::stride]),
    )


def slice_view(record: SceneRecord, layer: Slice) -> SliceOut:
    """One layer as numbers, with where it lies."""
    return SliceOut(
        scene_id=record.id,
        version=record.version,
        quantity=layer.quantity,
        axis=layer.axis,
        index=layer.index,
        coordinate=layer.coordinate,
        axes=list(layer.axes),
        lower=json_safe(layer.lower),
        upper=json_safe(layer.upper),
        shape=list(layer.values.shape),
        min=float(layer.values.min()),
        max=float(layer.values.max()),
        values=json_safe(layer.values),
    )


def roadmap_view(record: SceneRecord, roadmap: Roadmap) -> RoadmapOut:
    """The skeleton graph as node-link JSON."""
    return RoadmapOut(scene_id=record.id, version=record.version, **roadmap.to_node_link())
