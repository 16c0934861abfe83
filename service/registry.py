"""Built scenes in memory, the bounded build queue and the worker pools.

The store (:mod:`service.store`) holds what a scene *is* and the catalogue
(:mod:`service.catalogue`) the meshes it names; this module holds what it costs
to plan on one — the :class:`rfvol.Planner` with its fields — and runs every
numeric step off the event loop:

* builds run on ``max_builds`` worker threads behind a queue of at most
  ``max_queued_builds`` waiting builds; scenes up to ``sync_build_voxels`` build
  on ``small_build_workers`` threads of their own, so they never wait behind a
  large build. A request reserves its place in the
  queue *before* it writes a new scene or version, so a refusal
  (:class:`~service.problems.Busy`) leaves nothing half-done. Each build reports
  progress and stops at its next progress report once cancelled (the scene was
  deleted or changed again);
* plans, roadmaps and slices run on ``plan_workers`` threads (mesh parsing and
  scene validation on the catalogue's own); drawings on ``render_workers``
  threads behind at most ``max_queued_renders`` waiting ones
  (:class:`~service.problems.Busy` beyond);
* at most ``loaded_scenes`` planners, and ``loaded_bytes`` of them, stay in
  memory; an evicted or restarted scene is rebuilt from its stored spec when a
  request needs it. Validated scenes are cached within ``scene_cache_bytes``
  (:class:`service.caches.ByteCache`);
* a new version of a loaded scene is built from the previous planner: only the
  obstacles that changed geometry or place are queried again (see
  :class:`rfvol.Planner`'s ``previous``);
* a version's first build is held under a lease in the store (``build_lease``
  seconds, renewed every third of that while it runs), so of several processes on
  one database one builds it; the others answer that it is building, and build
  their own copy of its fields once it is ready. A lease whose process died
  expires, and the next process to look (every third of the lease) takes the
  build over.
"""

from __future__ import annotations

import logging
import threading
from collections import OrderedDict
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, TypeVar

from rfvol import Planner, Roadmap, Scene, scene_from_dict
from rfvol.errors import RfvolError
from service.caches import ByteCache, array_bytes
from service.catalogue import MeshCatalogue
from service.config import Settings
from service.problems import Busy, NotFound, SceneNotReady, ServiceError
from service.records import BuildStatus, SceneRecord, StoreUnavailable, new_id
from service.store import Store

__all__ = ["BuildCancelled", "BuildState", "Registry", "Slot"]

T = TypeVar("T")
_log = logging.getLogger("rfvol.service")


def _scene_bytes(scene: Scene) -> int:
    return sum(int(o.vertices.nbytes + o.faces.nbytes) for o in scene.obstacles)


class BuildCancelled(Exception):
    """Raised inside a build whose scene was deleted or changed again."""


@dataclass
class BuildState:
    """One version of one scene on its way to (or in) memory."""

    scene_id: str
    version: int
    scene: Scene
    status: BuildStatus = BuildStatus.BUILDING
    progress: float = 0.0
    stage: str = "queued"
    """What the build does now, in words."""
    error: str | None = None
    planner: Planner | None = None
    cancel: threading.Event = field(default_factory=threading.Event)
    """Set when the scene was deleted or changed again: the build stops at its next progress report."""
    future: Future[Planner | None] | None = None
    roadmap: Roadmap | None = None
    """The skeleton graph at the scene's own threshold, once asked for (freed with the planner)."""
    previous: Planner | None = None
    """The planner of an earlier version: its unchanged fields are reused (dropped once built)."""
    nbytes: int = 0
    """The planner's bytes as last measured (:func:`service.caches.array_bytes`)."""
    leased: bool = False
    """Whether this process holds the store's lease of this version's first build."""
    unsaved: BuildStatus | None = None
    """A build outcome the store could not take yet (the database was away): the keeper writes it."""

    @property
    def cancelled(self) -> bool:
        """Whether this version's build was called off (its planner, if any, is never used)."""
        return self.cancel.is_set()

    def report(self, fraction: float, label: str) -> None:
        """Progress callback of the build; stops it when cancelled."""
        if self.cancelled:
            raise BuildCancelled(self.scene_id)
        self.progress = min(max(float(fraction), 0.0), 1.0) * 0.99
        self.stage = label


@dataclass
class Slot:
    """A place in the build queue, held from before a write until its build is queued."""

    used: bool = False


class Registry:
    """Planners by scene, with the build queue and the worker pools.

    Parameters
    ----------
    settings : Settings
    store : Store
    catalogue : MeshCatalogue
        Resolves the meshes of stored scenes.
    """

    def __init__(self, settings: Settings, store: Store, catalogue: MeshCatalogue, *, executor: Any = None) -> None:
        self.settings = settings
        self.store = store
        self.catalogue = catalogue
        self.executor = executor
        """Where builds compute their exact blocks (a ``distributed.Client``; None: the build's own threads)."""
        self._lock = threading.RLock()
        self._states: OrderedDict[str, BuildState] = OrderedDict()
        self._pending = 0
        self._running = 0
        self.scenes: ByteCache[tuple[str, int], Scene] = ByteCache(settings.scene_cache_bytes, _scene_bytes)
        """Validated scenes of stored versions, by scene id and version."""
        self._deleted: OrderedDict[str, None] = OrderedDict()
        self._builds = ThreadPoolExecutor(max_workers=settings.max_builds, thread_name_prefix="rfvol-build")
        self._small_builds = ThreadPoolExecutor(
            max_workers=settings.small_build_workers, thread_name_prefix="rfvol-small-build"
        )
        self._plans = ThreadPoolExecutor(max_workers=settings.plan_workers, thread_name_prefix="rfvol-plan")
        self._renders = ThreadPoolExecutor(max_workers=settings.render_workers, thread_name_prefix="rfvol-render")
        self._rendering = 0
        self.owner = new_id("process")
        """This process's name on the build leases it holds."""
        self._stop = threading.Event()
        self._keeper = threading.Thread(target=self._keep_leases, name="rfvol-leases", daemon=True)
        self._keeper.start()

    def lease(self) -> tuple[str, float]:
        """``(owner, seconds)`` of a lease taken by this process (for the store's writes)."""
        return self.owner, self.settings.build_lease

    def _keep_leases(self) -> None:
        """Every third of a lease: renew this process's leases, write what could not be written, take over orphans."""
        while not self._stop.wait(self.settings.build_lease / 3):
            for step in (self._renew, self._save, self._take_over):
                try:
                    step()
                except Exception as exc:  # the keeper's boundary: the next round tries again
                    _log.warning("build leases: %s failed this round: %s", step.__name__, exc, exc_info=True)

    def _renew(self) -> None:
        with self._lock:
            held = {
                (s.scene_id, s.version): s
                for s in self._states.values()
                if s.leased and (s.status == BuildStatus.BUILDING or s.unsaved is not None) and not s.cancelled
            }
        if not held:
            return
        progress = {key: state.progress for key, state in held.items()}
        kept = self.store.renew_builds(self.owner, self.settings.build_lease, progress)
        for key in held.keys() - kept:
            with self._lock:
                state = held[key]
                if not state.leased or state.cancelled or state.status != BuildStatus.BUILDING:
                    continue  # finished (and given back) meanwhile
                _log.warning("scene %s version %d: build taken over by another process; stopping it here", *key)
                state.leased = False
                self._cancel(state)

    def _save(self) -> None:
        """Write the build outcomes the database missed (their leases are kept until then)."""
        with self._lock:
            unsaved = [s for s in self._states.values() if s.unsaved is not None and s.leased]
        for state in unsaved:
            status = state.unsaved
            assert status is not None
            self.store.set_status(state.scene_id, state.version, status, state.error, owner=self.owner)
            state.unsaved, state.leased = None, False

    def _take_over(self) -> None:
        for scene_id, version in self.store.orphaned_builds():
            with self._lock:
                state = self._states.get(scene_id)
                if state is not None and state.version >= version and not state.cancelled:
                    continue  # building (or built) here
            # claimed before anything is parsed: of the processes that look, one goes on
            if not self._claim(scene_id, version):
                continue
            record = self.store.scene(scene_id)
            if record is None or record.version != version or record.status != BuildStatus.BUILDING:
                self.store.release_build(scene_id, version, self.owner)
                continue
            self._plans.submit(self._adopt, record)  # its meshes are parsed off the keeper's thread

    def _adopt(self, record: SceneRecord) -> None:
        """Queue the build of a version this process claimed from a stopped one."""
        try:
            scene = self.scene_of(record)
            with self.reserved() as slot:
                self.submit(record, scene, slot, leased=True)
            _log.info("scene %s version %d: took over a build whose process stopped", record.id, record.version)
        except (RfvolError, ServiceError, StoreUnavailable) as exc:  # queue full: it expires, a later round
            _log.info("scene %s version %d: not taken over now: %s", record.id, record.version, exc)

    # ------------------------------------------------------------- lifecycle
    def resume(self) -> None:
        """Queue again the builds a previous run left unfinished (as far as the queue allows)."""
        if not self.store.shared:  # one process per SQLite file: its leases are a stopped run's
            self.store.release_all_builds()
        for record in self.store.scenes():
            if record.status == BuildStatus.BUILDING:
                try:
                    self.rebuild(record)
                except (RfvolError, ServiceError) as exc:
                    _log.warning("scene %s not resumed now (built when a request needs it): %s", record.id, exc)

    def close(self) -> None:
        """Cancel every build, wait for the workers to stop and give back the leases (another process may go on)."""
        self._stop.set()
        with self._lock:
            for state in self._states.values():
                self._cancel(state)
        for pool in (self._builds, self._small_builds, self._plans, self._renders):
            pool.shutdown(wait=True, cancel_futures=True)
        self._keeper.join(timeout=30)
        for state in list(self._states.values()):
            self._release(state)

    def _release(self, state: BuildState) -> None:
        """Give back ``state``'s lease, if this process holds it (a lost database only logs)."""
        if not state.leased:
            return
        state.leased = False
        try:
            self.store.release_build(state.scene_id, state.version, self.owner)
        except StoreUnavailable as exc:  # it expires by itself
            _log.warning("scene %s version %d: lease not given back: %s", state.scene_id, state.version, exc)

    def load(self) -> dict[str, int]:
        """Loaded scenes, builds running / waiting, drawings under way."""
        with self._lock:
            loaded = sum(1 for s in self._states.values() if s.planner is not None)
            return {
                "loaded": loaded,
                "running": self._running,
                "queued": self._pending - self._running,
                "rendering": self._rendering,
            }

    def planner_stats(self) -> dict[str, int]:
        """What the planners in memory hold: ``entries``, ``bytes`` and ``max_bytes`` (as :meth:`ByteCache.stats`)."""
        with self._lock:
            loaded = [s for s in self._states.values() if s.planner is not None]
            return {
                "entries": len(loaded),
                "bytes": sum(s.nbytes for s in loaded),
                "max_bytes": self.settings.loaded_bytes,
            }

    # ------------------------------------------------------------------ work
    def run(self, work: Callable[[], T]) -> T:
        """Run numeric ``work`` on the plan pool and wait for it (call from a worker thread)."""
        return self._plans.submit(work).result()

    def render(self, work: Callable[[], T]) -> Future[T]:
        """Queue drawing ``work`` on the render pool; the caller awaits the future.

        Raises
        ------
        Busy
            When ``render_workers + max_queued_renders`` drawings are under way.
        """
        limit = self.settings.render_workers + self.settings.max_queued_renders
        with self._lock:
            if self._rendering >= limit:
                raise Busy(
                    f"{self._rendering} drawings are under way (limit {limit}); retry later",
                    headers={"Retry-After": "2"},
                )
            self._rendering += 1
        try:
            future = self._renders.submit(work)
        except RuntimeError:
            with self._lock:
                self._rendering -= 1
            raise Busy("the service is shutting down; retry on the next start", headers={"Retry-After": "10"}) from None

        def done(_: Future[T]) -> None:
            with self._lock:
                self._rendering -= 1

        future.add_done_callback(done)
        return future

    # ---------------------------------------------------------------- scenes
    def scene_of(self, record: SceneRecord) -> Scene:
        """The Scene of a stored version (cached). Limits are not applied again: they guard new input.

        Raises
        ------
        RfvolError
            When the stored spec no longer loads (a bundled mesh was removed).
        """
        state = self.state(record.id)
        if state is not None and state.version == record.version:
            return state.scene
        key = (record.id, record.version)
        cached = self.scenes.get(key)
        if cached is not None:
            return cached
        scene = scene_from_dict(record.spec, resolve_mesh=self.catalogue.resolve_mesh)
        self.scenes.put(key, scene)
        return scene

    def is_small(self, scene: Scene) -> bool:
        """Whether a build of ``scene`` is awaited before answering (201/200) rather than 202."""
        return scene.grid(max_voxels=2**62).size <= self.settings.sync_build_voxels

    def state(self, scene_id: str) -> BuildState | None:
        """The in-memory state of a scene, if any."""
        with self._lock:
            return self._states.get(scene_id)

    # ----------------------------------------------------------------- queue
    @contextmanager
    def reserved(self) -> Iterator[Slot]:
        """Hold a place in the build queue for a write that will queue a build.

        Raises
        ------
        Busy
            When ``max_builds + max_queued_builds`` builds are already pending.
        """
        limit = self.settings.max_builds + self.settings.max_queued_builds
        with self._lock:
            if self._pending >= limit:
                raise Busy(
                    f"{self._pending} builds are pending (limit {limit}); retry later", headers={"Retry-After": "5"}
                )
            self._pending += 1
        slot = Slot()
        try:
            yield slot
        finally:
            if not slot.used:
                with self._lock:
                    self._pending -= 1

    def submit(self, record: SceneRecord, scene: Scene, slot: Slot, *, leased: bool = False) -> BuildState:
        """Queue the build of ``record``'s version in a reserved ``slot``; cancels older builds of the scene.

        A version older than the one in memory is not built (its state is returned,
        and the slot goes back to the queue). A version still building in the store is built
        under this process's lease: ``leased`` when the caller holds it already (it wrote the
        version with it, or claimed it), else it is claimed here, before the registry's lock.

        Raises
        ------
        SceneNotReady
            When another live process holds the version's build.
        NotFound
            When the scene was deleted meanwhile.
        Busy
            When the service is shutting down.
        """
        leased = leased or self._hold(record)
        with self._lock:
            old = self._states.get(record.id)
            if old is not None and old.version > record.version:
                return old
            if record.id in self._deleted:
                raise NotFound(f"scene {record.id!r} was deleted meanwhile", extra={"scene_id": record.id})
            state = BuildState(scene_id=record.id, version=record.version, scene=scene)
            state.leased = leased
            if old is not None:
                state.previous = old.planner if old.planner is not None else old.previous
            pool = self._small_builds if self.is_small(scene) else self._builds
            try:
                state.future = pool.submit(self._build, state)
            except RuntimeError:  # the pool is shut down
                raise Busy(
                    "the service is shutting down; retry on the next start", headers={"Retry-After": "10"}
                ) from None
            slot.used = True
            if old is not None:
                self._cancel(old)
            self._states[record.id] = state
            self._states.move_to_end(record.id)
        return state

    def _claim(self, scene_id: str, version: int) -> bool:
        """Claim the lease of a version's first build for this process (a database call: never under the lock)."""
        return self.store.claim_build(scene_id, version, self.owner, self.settings.build_lease)

    def _hold(self, record: SceneRecord) -> bool:
        """Whether ``record``'s build is a first build, now under this process's lease.

        Raises
        ------
        SceneNotReady
            When another live process holds it.
        """
        if record.status != BuildStatus.BUILDING:
            return False  # ready (or failed) already: building it here only fills this process's cache
        if not self._claim(record.id, record.version):
            raise self._elsewhere(record)
        return True

    def _elsewhere(self, record: SceneRecord) -> SceneNotReady:
        """The answer for a version another live process is building (its progress from the lease)."""
        lease = self.store.build_lease(record.id, record.version)
        progress = lease.progress if lease is not None else 0.0
        return SceneNotReady(
            f"scene {record.id!r} is building on another process ({progress:.0%}); "
            f"retry when GET /scenes/{record.id} says ready",
            extra={"scene_id": record.id, "scene_status": BuildStatus.BUILDING, "progress": progress},
            headers={"Retry-After": "2"},
        )

    def rebuild(self, record: SceneRecord) -> BuildState:
        """Queue a build of a stored version that is not in memory."""
        scene = self.scene_of(record)
        with self.reserved() as slot:
            return self.submit(record, scene, slot)

    def forget(self, scene_id: str) -> None:
        """Drop a deleted scene: cancel its build, free its fields, queue nothing for it again."""
        with self._lock:
            self._deleted[scene_id] = None
            while len(self._deleted) > 10_000:
                self._deleted.popitem(last=False)
            state = self._states.pop(scene_id, None)
            if state is not None:
                self._cancel(state)

    def _cancel(self, state: BuildState) -> None:
        """Stop a build (call with the lock held); a build that never started frees its place at once."""
        state.cancel.set()
        future = state.future
        if future is not None and not future.cancelled() and future.cancel():
            self._pending -= 1
            state.stage = "cancelled"

    def _build(self, state: BuildState) -> Planner | None:
        """Build ``state``'s planner; returns it (None when cancelled or failed)."""
        planner = None
        with self._lock:
            self._running += 1
        try:
            if state.cancelled:
                raise BuildCancelled(state.scene_id)
            state.stage = "distance fields"
            planner = Planner(
                state.scene,
                backend=self.settings.backend,
                max_voxels=self.settings.max_voxels,
                progress=state.report,
                previous=state.previous,
                band=self.settings.field_band or None,
                executor=self.executor,
                fallback=self.settings.dask_fallback,
            )
            if state.cancelled:
                raise BuildCancelled(state.scene_id)
            if state.leased:  # a cache fill of a version already ready writes nothing
                self._record(state, BuildStatus.READY)
            nbytes = array_bytes(planner)
            with self._lock:
                state.nbytes = nbytes
                state.planner, state.progress, state.stage, state.status = planner, 1.0, "ready", BuildStatus.READY
            self._evict()
        except BuildCancelled:
            state.stage = "cancelled"
            planner = None
        except Exception as exc:  # the worker's boundary: any failure is the build's outcome
            message = f"build failed: {type(exc).__name__}: {exc}"
            _log.warning("scene %s version %d: %s", state.scene_id, state.version, message)
            state.status, state.error, state.stage = BuildStatus.FAILED, message, "failed"
            if not state.cancelled and state.leased:
                self._record(state, BuildStatus.FAILED)
            planner = None
        finally:
            state.previous = None
            if state.unsaved is None:  # an outcome the database missed keeps its lease until written
                self._release(state)
            with self._lock:
                self._running -= 1
                self._pending -= 1
        return planner

    def _record(self, state: BuildState, status: BuildStatus) -> None:
        """Write a leased build's outcome and give back its lease; if the database is away, the keeper retries."""
        try:
            self.store.set_status(state.scene_id, state.version, status, state.error, owner=self.owner)
            state.leased = False
        except StoreUnavailable as exc:
            _log.warning("scene %s version %d: %s not stored yet: %s", state.scene_id, state.version, status, exc)
            state.unsaved = status

    def settle(self, state: BuildState) -> None:
        """Measure ``state``'s planner again (its caches grow with plans) and evict beyond the budgets."""
        planner = state.planner
        if planner is None:
            return
        nbytes = array_bytes(planner)
        with self._lock:
            if state.planner is planner:
                state.nbytes = nbytes
        self._evict()

    def _evict(self) -> None:
        """Free the least recently used planners beyond ``loaded_scenes`` or ``loaded_bytes``; forget idle states beyond 4×.

        The most recently used planner stays even when it alone is over ``loaded_bytes``
        (its grid passed ``max_voxels``): a budget below one scene would rebuild it on every request.
        """
        with self._lock:
            loaded = [s for s in self._states.values() if s.planner is not None]
            total = sum(s.nbytes for s in loaded)
            for index, state in enumerate(loaded[:-1]):
                over_count = len(loaded) - index > self.settings.loaded_scenes
                if not over_count and total <= self.settings.loaded_bytes:
                    break
                total -= state.nbytes
                state.planner, state.nbytes, state.roadmap = None, 0, None
            idle = [k for k, s in self._states.items() if s.planner is None and s.status != BuildStatus.BUILDING]
            for key in idle[: max(0, len(self._states) - 4 * self.settings.loaded_scenes)]:
                del self._states[key]

    def wait(self, state: BuildState) -> Planner | None:
        """Block until ``state``'s build has finished; its planner, even if evicted since (None if cancelled or failed)."""
        if state.future is None or state.future.cancelled():
            return None
        try:
            return state.future.result()
        except Exception:  # cancelled while waiting: the state says what happened
            return None

    # --------------------------------------------------------------- planner
    def planner(self, record: SceneRecord) -> tuple[Planner, BuildState]:
        """The planner of ``record``'s current version, building it if needed.

        A small scene that is not in memory is built now (every concurrent caller
        waits for the same build); a large one is queued and
        :class:`SceneNotReady` says so.

        Raises
        ------
        SceneNotReady
            Building (with its progress) or failed (with the reason).
        """
        progress = 0.0
        for _ in range(3):  # a planner evicted between lookup and use is rebuilt
            state = self._current(record)
            if state is None:
                if record.status == BuildStatus.FAILED:
                    raise _not_ready(record.id, BuildStatus.FAILED, 0.0, record.error)
                scene = self.scene_of(record)
                leased = self._hold(record)  # before the lock: a database call
                with self._lock:
                    state = self._current(record)
                    if state is None:
                        with self.reserved() as slot:
                            state = self.submit(record, scene, slot, leased=leased)
            planner = state.planner
            if planner is None and state.status == BuildStatus.BUILDING and self.is_small(state.scene):
                planner = self.wait(state)
            if state.status == BuildStatus.FAILED:
                raise _not_ready(record.id, BuildStatus.FAILED, 0.0, state.error)
            if planner is not None:
                with self._lock:
                    if record.id in self._states:
                        self._states.move_to_end(record.id)
                return planner, state
            progress = state.progress
            if state.status != BuildStatus.READY:
                break
        raise _not_ready(record.id, BuildStatus.BUILDING, progress, None)

    def _current(self, record: SceneRecord) -> BuildState | None:
        """The state of exactly this version that is built, building or failed (not evicted)."""
        with self._lock:
            state = self._states.get(record.id)
            if state is None or state.version != record.version or state.cancelled:
                return None
            if state.status == BuildStatus.READY and state.planner is None:
                return None
            return state


def _not_ready(scene_id: str, status: BuildStatus, progress: float, error: str | None) -> SceneNotReady:
    if status == BuildStatus.FAILED:
        return SceneNotReady(
            f"scene {scene_id!r} failed to build: {error}; change or re-create it",
            extra={"scene_id": scene_id, "scene_status": status, "error": error},
        )
    return SceneNotReady(
        f"scene {scene_id!r} is building ({progress:.0%}); retry when GET /scenes/{scene_id} says ready",
        extra={"scene_id": scene_id, "scene_status": status, "progress": progress},
        headers={"Retry-After": "2"},
    )
