"""A scene build's distance queries as jobs that run anywhere: on local threads, or on a Dask cluster.

The exact values of a block depend on the mesh, the grid's frame in the mesh's
coordinates and the block's indices alone (:mod:`rfvol.lattice`), and a mesh's
distance at a point depends on the mesh and the point alone, so both kinds of job — a
:class:`BlockJob` of up to ``CHUNK`` blocks, a :class:`CentreJob` of up to ``POINTS``
block centres — can be computed in any grouping, in any process, and come out the
same bit for bit. A job's mesh travels by value (:class:`MeshPayload`, hashed once on
the client); a worker builds the mesh's acceleration structures the first time it
sees the mesh and keeps them for its next jobs, and computes on one thread.

A :class:`JobRunner` sends one build's jobs, round after round, to an executor: a
:class:`concurrent.futures.Executor`, or a ``distributed.Client`` (anything with
``submit``; with ``scatter`` too, each mesh is sent to the workers once per build).
Where the executor fails — a lost scheduler, a worker that died, a refused
connection, or no answer for :data:`STALL_SECONDS` (every worker gone: distributed
then waits for new ones) — the jobs not yet answered, and every later round, are
computed here instead when ``fallback`` is on, with one warning that names the
failure, and the error is raised otherwise.
"""

from __future__ import annotations

import hashlib
import threading
import time
import warnings
from collections import OrderedDict
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future
from concurrent.futures import wait as futures_wait
from contextlib import AbstractContextManager, contextmanager, nullcontext, suppress
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rfvol.distance import Backend, MeshDistance
from rfvol.errors import InvalidParameterError
from rfvol.lattice import THREADS, block_distance, tree_distance

__all__ = [
    "CHUNK",
    "CONNECT_SECONDS",
    "POINTS",
    "STALL_SECONDS",
    "BlockJob",
    "CentreJob",
    "ExecutorStalled",
    "Job",
    "JobRunner",
    "MeshPayload",
    "block_values",
    "centre_values",
    "dask_client",
    "job_values",
]

CHUNK = 2048
"""Blocks a job holds (2048 × 64 voxels: the kernel's float64 temporaries stay near 1 MB)."""
POINTS = 8192
"""Block centres a job asks at most (a few tens of milliseconds of queries: the workers share a round evenly)."""
_KEPT = 16
"""Meshes a worker keeps built (least recently used first out)."""
CONNECT_SECONDS = 10.0
"""How long :func:`dask_client` waits for a scheduler to answer."""
STALL_SECONDS = 120.0
"""How long a :class:`JobRunner` waits without any answer before it counts the executor as failed.

A lost scheduler makes distributed cancel every future at once; a cluster whose workers all
died, or one cut off without a closed connection, answers nothing and says nothing, and this
bound turns that silence into a failure (then the fallback, or the error)."""


class ExecutorStalled(TimeoutError):
    """The executor answered no job for :data:`STALL_SECONDS`."""


@dataclass(frozen=True, eq=False)
class MeshPayload:
    """One obstacle's mesh in its own frame, as a job carries it.

    Attributes
    ----------
    vertices : (v, 3) float64 ndarray
    faces : (f, 3) int64 ndarray
    watertight : bool
    backend : str
    key : str
        A hash of all of the above: the worker's cache key.
    """

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    watertight: bool
    backend: Backend
    key: str = field(default="")

    @classmethod
    def of(cls, mesh: MeshDistance, backend: Backend) -> MeshPayload:
        """The payload of a built mesh (its arrays, not its structures)."""
        digest = hashlib.sha1(usedforsecurity=False)
        for array in (mesh.vertices, mesh.faces):
            digest.update(np.ascontiguousarray(array).tobytes())
        digest.update(f"{mesh.watertight}/{backend}".encode())
        return cls(mesh.vertices, mesh.faces, mesh.watertight, backend, digest.hexdigest())


@dataclass(frozen=True)
class BlockJob:
    """Blocks of one obstacle to compute: its frame on the grid and the blocks' indices."""

    origin: NDArray[np.float64]
    steps: NDArray[np.float64]
    blocks: NDArray[np.int64]
    scale: float


@dataclass(frozen=True)
class CentreJob:
    """Points at which to know one obstacle's distance, (n, 3) float64 in its mesh's frame."""

    points: NDArray[np.float64]


_built: OrderedDict[str, MeshDistance] = OrderedDict()
_built_lock = threading.Lock()


def _mesh(payload: MeshPayload) -> MeshDistance:
    """The payload's mesh, built once per process and kept for the next jobs."""
    with _built_lock:
        mesh = _built.get(payload.key)
        if mesh is not None:
            _built.move_to_end(payload.key)
            return mesh
    mesh = MeshDistance(payload.vertices, payload.faces, watertight=payload.watertight, backend=payload.backend)
    with _built_lock:
        _built[payload.key] = mesh
        while len(_built) > _KEPT:
            _built.popitem(last=False)
    return mesh


def block_values(payload: MeshPayload, job: BlockJob, threads: int = 1) -> NDArray[np.float32]:
    """The job's exact values, (n, BLOCK, BLOCK, BLOCK) float32 (what :class:`rfvol.sparse.BlockField` keeps)."""
    values = block_distance(_mesh(payload), job.origin, job.steps, job.blocks, scale=job.scale, threads=threads)
    return values.astype(np.float32)


def centre_values(payload: MeshPayload, job: CentreJob, threads: int = 1) -> NDArray[np.float32]:
    """The mesh's exact signed distance at the job's points (:func:`rfvol.lattice.tree_distance`), (n,) float32, as the build keeps its block centres'."""
    return tree_distance(_mesh(payload), job.points, signed=True, threads=threads).astype(np.float32)


Job = BlockJob | CentreJob
_KINDS: tuple[tuple[Callable[..., NDArray[np.float32]], type], ...] = (
    (block_values, BlockJob),
    (centre_values, CentreJob),
)
"""Each kind of job with the function that answers it (a Dask task is named after it)."""


def job_values(payload: MeshPayload, job: Job, threads: int = 1) -> NDArray[np.float32]:
    """A job's values, whichever its kind (:func:`block_values`, :func:`centre_values`)."""
    function = next(f for f, kind in _KINDS if isinstance(job, kind))
    return function(payload, job, threads)


class JobRunner:
    """The jobs of one scene build on one executor: each mesh sent once, a failure met once.

    Parameters
    ----------
    executor : concurrent.futures.Executor or distributed.Client
    fallback : bool
        Compute here what the executor failed to answer (with one warning, at the
        first failure; every later run is computed here) instead of raising.
    stall : float, optional
        Seconds without an answer after which the executor counts as failed
        (:class:`ExecutorStalled`); :data:`STALL_SECONDS` when not given.
    """

    def __init__(self, executor: Any, *, fallback: bool = True, stall: float | None = None) -> None:
        self.executor = executor
        self.fallback = fallback
        self.limit = STALL_SECONDS if stall is None else stall
        self.failure: Exception | None = None
        """The executor's first failure, once it failed (with ``fallback``)."""
        self._sent: dict[str, Any] = {}
        self._scatter = getattr(executor, "scatter", None)  # a Dask client: each mesh to every worker, once

    def run(
        self, jobs: Sequence[tuple[MeshPayload, Job]], progress: Callable[[int], None] | None = None
    ) -> list[NDArray[np.float32]]:
        """Each job's values, computed on the executor (here, once it has failed).

        Parameters
        ----------
        jobs : sequence of (MeshPayload, BlockJob or CentreJob)
        progress : callable, optional
            Called with each answered job's index into ``jobs``. What it raises (a
            cancelled build, say) cancels the executor's futures and propagates; it is
            not the executor's failure.

        Returns
        -------
        list of float32 ndarray
            In the order of ``jobs``: (n, BLOCK, BLOCK, BLOCK) for a block job, (n,) for a centre job.

        Any exception of the executor's — its own, or one a job raised there (a job that
        fails there fails here too, and then raises from here) — counts as its failure.
        """
        results: list[NDArray[np.float32] | None] = [None] * len(jobs)
        futures: list[Any] = []
        failure: Exception | None = None
        try:
            if self.failure is None and jobs:
                try:
                    self._submit(jobs, futures)
                except Exception as error:  # a lost scheduler, a refused connection, a closed pool
                    failure = error
                position = {id(future): k for k, future in enumerate(futures)}
                pending = list(futures)
                while pending and failure is None:  # answers as they come; `limit` seconds without any is a stall
                    try:
                        done = _first_done(pending, self.limit)
                    except Exception as error:  # silence, a scheduler lost mid-build
                        failure, done = error, []
                    answers = []
                    for future in done:
                        try:
                            answers.append((position[id(future)], future.result()))
                        except Exception as error:  # a worker that died: the answers before it are kept
                            failure = error
                            break
                    for k, values in answers:
                        results[k] = values
                        if progress is not None:
                            progress(k)
                    finished = {id(f) for f in done}
                    pending = [f for f in pending if id(f) not in finished]
        except BaseException:  # the caller's own (a cancelled build): the cluster need not go on
            self._cancel(futures)
            raise
        if failure is not None:
            self._cancel(futures)  # the cluster need not finish what is computed here now
            if not self.fallback:
                raise failure
            self.failure = failure
            left = sum(r is None for r in results)
            warnings.warn(
                f"the executor failed ({type(failure).__name__}: {failure}); computing its {left} remaining jobs here",
                RuntimeWarning,
                stacklevel=2,
            )
        for k, (payload, job) in enumerate(jobs):
            if results[k] is None:
                results[k] = job_values(payload, job, threads=THREADS)
                if progress is not None:
                    progress(k)
        return [r for r in results if r is not None]

    def _cancel(self, futures: list[Any]) -> None:
        """Ask the executor to drop ``futures`` — one message to a Dask scheduler — at best effort.

        A closed client or pool has nothing left to drop and may raise saying so; that must
        neither hide the failure being handled nor replace the caller's own exception. A
        thread or process pool cannot stop a job already running: it finishes unread.
        """
        if not futures:
            return
        with suppress(Exception):
            if callable(self._scatter) and callable(getattr(self.executor, "cancel", None)):
                self.executor.cancel(futures)
            else:
                for future in futures:
                    future.cancel()

    def _submit(self, jobs: Sequence[tuple[MeshPayload, Job]], futures: list[Any]) -> None:
        """Append the jobs' futures to ``futures``, in order (those made before a failure stay there to cancel).

        The meshes this runner has not yet sent go first, in one message.
        """
        if not callable(self._scatter):  # an executor of this process: the payloads as they are
            for payload, job in jobs:
                futures.append(self.executor.submit(job_values, payload, job))
            return
        new = list({p.key: p for p, _ in jobs if p.key not in self._sent}.values())
        if new:
            sent = self._scatter(new, broadcast=True, timeout=self.limit)
            self._sent.update({p.key: future for p, future in zip(new, sent, strict=True)})
        ordered: list[Any] = [None] * len(jobs)
        # one task per job, named by its function; the jobs' indices and points travel in the
        # graph (tens of MB for a big build). Scattering them first was slower where measured
        # (bench/dask_build.py's 16.8M-voxel room on two workers: 16.7 s against 16.0 s, medians
        # of 3 taking turns), so distributed's warning about a large graph is not wanted here
        try:
            with _large_graphs_expected():
                for function, kind in _KINDS:
                    rows = [k for k, (_, job) in enumerate(jobs) if isinstance(job, kind)]
                    if rows:
                        meshes = [self._sent[jobs[k][0].key] for k in rows]
                        mapped = self.executor.map(function, meshes, [jobs[k][1] for k in rows], pure=False)
                        for k, future in zip(rows, mapped, strict=True):
                            ordered[k] = future
            if any(f is None for f in ordered):  # the results would shift against the jobs
                raise TypeError("every job must be a BlockJob or a CentreJob")
        finally:
            futures.extend(f for f in ordered if f is not None)  # complete, or what to cancel


def _large_graphs_expected() -> AbstractContextManager[Any]:
    """Dask's configuration with no warning for a graph under 1 GiB (a no-op without dask)."""
    try:
        import dask
    except ImportError:  # an executor with ``scatter`` that is not Dask's
        return nullcontext()
    return dask.config.set({"distributed.admin.large-graph-warning-threshold": "1GiB"})


def _first_done(pending: list[Any], limit: float) -> list[Any]:
    """The futures of ``pending`` done within ``limit`` seconds (at least one), else :class:`ExecutorStalled`."""
    if isinstance(pending[0], Future):
        done = futures_wait(pending, timeout=limit, return_when=FIRST_COMPLETED).done
        if done:
            return [f for f in pending if f in done]
    else:  # a Dask client's futures: asked whether done (distributed's wait needs a default client)
        deadline = time.monotonic() + limit
        pause = 0.002
        while True:
            done_now = [f for f in pending if f.done()]
            if done_now:
                return done_now
            if time.monotonic() >= deadline:
                break
            time.sleep(min(pause, max(0.0, deadline - time.monotonic())))
            pause = min(pause * 2, 0.05)
    raise ExecutorStalled(f"the executor answered no job for {limit:g} s")


@contextmanager
def dask_client(address: str, *, parameter: str, timeout: float = CONNECT_SECONDS) -> Iterator[Any]:
    """A ``distributed.Client`` of the scheduler at ``address``, closed when the block ends.

    Raises
    ------
    InvalidParameterError
        Dask is not installed, or no scheduler answered at ``address`` within
        ``timeout`` seconds; the message names ``parameter`` (the setting that gave it).
    """
    try:
        from distributed import Client
    except ImportError as error:
        raise InvalidParameterError(
            f"{parameter} needs Dask distributed: pip install 'rfvol[dask]'", parameter=parameter, value=address
        ) from error
    try:
        client = Client(address, timeout=f"{timeout}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as error:
        raise InvalidParameterError(
            f"{parameter} {address!r}: no Dask scheduler answered there within {timeout:g} s ({error})",
            parameter=parameter,
            value=address,
        ) from error
    try:
        yield client
    finally:
        client.close()
