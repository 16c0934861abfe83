"""Built scenes in memory, the bounded build queue and the plan workers.

The store (:mod:`service.store`) holds what a scene *is*; this module holds what
it costs to plan on one — the :class:`rfvol.Planner` with its fields — and runs
every numeric step off the event loop:

* builds run on ``max_builds`` worker threads behind a queue of at most
  ``max_queued_builds`` waiting builds (over that, :class:`~service.problems.Busy`);
  each reports progress and can be cancelled (deleting or changing the scene);
* plans, roadmaps, slices and scene validation run on ``plan_workers`` threads;
* at most ``loaded_scenes`` planners stay in memory; an evicted or restarted
  scene is rebuilt from its stored spec when a request needs it.
"""

from __future__ import annotations

import logging
import threading
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import trimesh

from rfvol import Planner, Scene, scene_from_dict
from rfvol.errors import RfvolError, SceneFileError
from rfvol.scene import MESH_FORMATS, load_mesh
from service.config import Settings
from service.problems import Busy, LimitExceeded, SceneNotReady
from service.store import SceneRecord, Store

__all__ = ["Registry", "BuildState", "BuildCancelled"]

T = TypeVar("T")
_log = logging.getLogger("rfvol.service")


class BuildCancelled(Exception):
    """Raised inside a build whose scene was deleted or changed again."""


@dataclass
class BuildState:
    """One version of one scene on its way to (or in) memory."""

    scene_id: str
    version: int
    scene: Scene
    status: str = "building"
    progress: float = 0.0
    stage: str = "queued"
    error: str | None = None
    planner: Planner | None = None
    cancel: threading.Event = field(default_factory=threading.Event)
    future: Future[None] | None = None
    cache: dict[Any, Any] = field(default_factory=dict)

    def report(self, fraction: float, label: str) -> None:
        """Progress callback of the build; stops it when cancelled."""
        if self.cancel.is_set():
            raise BuildCancelled(self.scene_id)
        self.progress = min(max(float(fraction), 0.0), 1.0) * 0.99
        self.stage = label


class Registry:
    """Planners by scene, with the build queue and the plan pool.

    Parameters
    ----------
    settings : Settings
    store : Store
    """

    def __init__(self, settings: Settings, store: Store) -> None:
        self.settings = settings
        self.store = store
        self._lock = threading.RLock()
        self._states: OrderedDict[str, BuildState] = OrderedDict()
        self._pending = 0
        self._running = 0
        self._meshes: OrderedDict[str, trimesh.Trimesh] = OrderedDict()
        self._scenes: OrderedDict[tuple[str, int], Scene] = OrderedDict()
        self.info_cache: dict[Any, Any] = {}
        """Small facts derived from immutable inputs (bundled mesh statistics)."""
        self._builds = ThreadPoolExecutor(max_workers=settings.max_builds, thread_name_prefix="rfvol-build")
        self._plans = ThreadPoolExecutor(max_workers=settings.plan_workers, thread_name_prefix="rfvol-plan")

    # ------------------------------------------------------------- lifecycle
    def resume(self) -> None:
        """Queue again the builds a previous run left unfinished (as far as the queue allows)."""
        for record in self.store.scenes():
            if record.status == "building":
                try:
                    self.rebuild(record)
                except (Busy, RfvolError) as exc:
                    _log.warning("scene %s not resumed now: %s", record.id, exc)

    def close(self) -> None:
        """Cancel every build and wait for the workers to stop."""
        with self._lock:
            for state in self._states.values():
                state.cancel.set()
        self._builds.shutdown(wait=True, cancel_futures=True)
        self._plans.shutdown(wait=True, cancel_futures=True)

    def load(self) -> dict[str, int]:
        """Loaded scenes and builds running / waiting."""
        with self._lock:
            loaded = sum(1 for s in self._states.values() if s.planner is not None)
            return {"loaded": loaded, "running": self._running, "queued": self._pending - self._running}

    # ------------------------------------------------------------------ work
    def run(self, work: Callable[[], T]) -> T:
        """Run numeric ``work`` on the plan pool and wait for its result (call from a worker thread)."""
        return self._plans.submit(work).result()

    # ---------------------------------------------------------------- meshes
    def bundled_meshes(self) -> list[Path]:
        """Mesh files in the bundled directory, by name."""
        folder = self.settings.meshes_dir
        if not folder.is_dir():
            return []
        return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower().lstrip(".") in MESH_FORMATS)

    def resolve_mesh(self, ref: str) -> trimesh.Trimesh | Path:
        """A scene's ``mesh`` reference: an uploaded mesh id, else a bundled file name."""
        with self._lock:
            cached = self._meshes.get(ref)
            if cached is not None:
                self._meshes.move_to_end(ref)
                return cached.copy()
        stored = self.store.mesh_data(ref)
        if stored is not None:
            data, file_type = stored
            mesh = load_mesh(data, file_type=file_type, name=ref)
            with self._lock:
                self._meshes[ref] = mesh
                while len(self._meshes) > 16:
                    self._meshes.popitem(last=False)
            return mesh.copy()
        for path in self.bundled_meshes():
            if path.name == ref:
                return path
        raise SceneFileError(
            f"mesh {ref!r} is neither an uploaded mesh id nor a bundled mesh; GET /meshes lists them",
            parameter="mesh",
            value=ref,
        )

    # ---------------------------------------------------------------- scenes
    def scene_from_spec(self, spec: dict[str, Any]) -> Scene:
        """Validate a scene spec into a Scene, with the service's limits.

        Raises
        ------
        RfvolError
            What the library finds wrong (names the key and the value).
        LimitExceeded
            More obstacles than ``max_obstacles``.
        """
        obstacles = spec.get("obstacles", [])
        if isinstance(obstacles, list) and len(obstacles) > self.settings.max_obstacles:
            raise LimitExceeded(
                f"a scene may have at most {self.settings.max_obstacles} obstacles, got {len(obstacles)}",
                extra={"parameter": "obstacles", "limit": self.settings.max_obstacles},
            )
        scene = scene_from_dict(spec, resolve_mesh=self.resolve_mesh)
        if len(scene.obstacles) > self.settings.max_obstacles:
            raise LimitExceeded(
                f"a scene may have at most {self.settings.max_obstacles} obstacles; split gives {len(scene.obstacles)}",
                extra={"parameter": "obstacles", "limit": self.settings.max_obstacles},
            )
        scene.grid(max_voxels=self.settings.max_voxels)  # GridTooLargeError before any allocation
        return scene

    def scene_of(self, record: SceneRecord) -> Scene:
        """The validated Scene of ``record``'s current version (kept while it is current)."""
        state = self.state(record.id)
        if state is not None and state.version == record.version:
            return state.scene
        key = (record.id, record.version)
        with self._lock:
            if key in self._scenes:
                return self._scenes[key]
        scene = self.scene_from_spec(record.spec)
        with self._lock:
            self._scenes[key] = scene
            while len(self._scenes) > 64:
                self._scenes.popitem(last=False)
        return scene

    def is_small(self, scene: Scene) -> bool:
        """Whether a build of ``scene`` is awaited before the response (201) or not (202)."""
        return scene.grid(max_voxels=self.settings.max_voxels).size <= self.settings.sync_build_voxels

    def state(self, scene_id: str) -> BuildState | None:
        """The in-memory state of a scene, if any."""
        with self._lock:
            return self._states.get(scene_id)

    def check_capacity(self) -> None:
        """Raise :class:`Busy` when no further build can be queued now."""
        limit = self.settings.max_builds + self.settings.max_queued_builds
        with self._lock:
            if self._pending >= limit:
                raise Busy(f"{self._pending} builds are pending (limit {limit}); retry later", headers={"Retry-After": "5"})

    def submit(self, record: SceneRecord, scene: Scene) -> BuildState:
        """Queue the build of ``record``'s version, cancelling any older build of the scene.

        Raises
        ------
        Busy
            When ``max_builds + max_queued_builds`` builds are already pending.
        """
        with self._lock:
            self.check_capacity()
            old = self._states.pop(record.id, None)
            if old is not None:
                old.cancel.set()
            state = BuildState(scene_id=record.id, version=record.version, scene=scene)
            self._states[record.id] = state
            self._pending += 1
            state.future = self._builds.submit(self._build, state)
        return state

    def rebuild(self, record: SceneRecord) -> BuildState:
        """Queue a build of a stored scene that is not in memory."""
        return self.submit(record, self.scene_of(record))

    def forget(self, scene_id: str) -> None:
        """Drop a deleted scene: cancel its build and free its fields."""
        with self._lock:
            state = self._states.pop(scene_id, None)
        if state is not None:
            state.cancel.set()

    def _build(self, state: BuildState) -> None:
        with self._lock:
            self._running += 1
        try:
            if state.cancel.is_set():
                raise BuildCancelled(state.scene_id)
            state.stage = "distance fields"
            planner = Planner(
                state.scene, backend=self.settings.backend, max_voxels=self.settings.max_voxels, progress=state.report
            )
            if state.cancel.is_set():
                raise BuildCancelled(state.scene_id)
            self.store.set_status(state.scene_id, state.version, "ready")
            state.planner, state.progress, state.stage, state.status = planner, 1.0, "ready", "ready"
            self._evict(keep=state.scene_id)
        except BuildCancelled:
            state.stage = "cancelled"
        except Exception as exc:  # the worker's boundary: any failure is the build's outcome
            message = f"build failed: {type(exc).__name__}: {exc}"
            _log.warning("scene %s version %d: %s", state.scene_id, state.version, message)
            state.status, state.error, state.stage = "failed", message, "failed"
            if not state.cancel.is_set():
                self.store.set_status(state.scene_id, state.version, "failed", message)
        finally:
            with self._lock:
                self._running -= 1
                self._pending -= 1

    def _evict(self, *, keep: str) -> None:
        """Free the least recently used planners beyond ``loaded_scenes``."""
        with self._lock:
            if keep in self._states:
                self._states.move_to_end(keep)
            loaded = [s for s in self._states.values() if s.planner is not None]
            for state in loaded[: max(0, len(loaded) - self.settings.loaded_scenes)]:
                state.planner = None
                state.cache.clear()

    def wait(self, state: BuildState) -> None:
        """Block until ``state``'s build has finished (call from a worker thread)."""
        if state.future is not None:
            state.future.result()

    def planner(self, record: SceneRecord) -> tuple[Planner, BuildState]:
        """The planner of ``record``'s current version, building it if needed.

        A small scene that is not in memory is built now; a large one is queued
        and :class:`SceneNotReady` says so.

        Raises
        ------
        SceneNotReady
            Building (with its progress) or failed (with the reason).
        """
        with self._lock:
            state = self._states.get(record.id)
            if state is not None and state.version == record.version:
                self._states.move_to_end(record.id)
            else:
                state = None
        if state is None or (state.status == "ready" and state.planner is None):
            if record.status == "failed":
                raise _not_ready(record.id, "failed", 0.0, record.error)
            state = self.rebuild(record)
            if self.is_small(state.scene):
                self.wait(state)
        if state.status == "failed":
            raise _not_ready(record.id, "failed", 0.0, state.error)
        planner = state.planner
        if planner is None:
            raise _not_ready(record.id, "building", state.progress, None)
        return planner, state


def _not_ready(scene_id: str, status: str, progress: float, error: str | None) -> SceneNotReady:
    if status == "failed":
        return SceneNotReady(
            f"scene {scene_id!r} failed to build: {error}; change or re-create it",
            extra={"scene_id": scene_id, "scene_status": status, "error": error},
        )
    return SceneNotReady(
        f"scene {scene_id!r} is building ({progress:.0%}); retry when GET /scenes/{scene_id} says ready",
        extra={"scene_id": scene_id, "scene_status": status, "progress": progress},
        headers={"Retry-After": "2"},
    )
