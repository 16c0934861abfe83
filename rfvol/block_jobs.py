"""A scene build's exact blocks as jobs that run anywhere: on local threads, or on a Dask cluster.

The exact values of a block depend on the mesh, the grid's frame in the mesh's
coordinates and the block's indices alone (:mod:`rfvol.lattice`), so the blocks can
be computed in any grouping, in any process, and come out the same bit for bit. A
job carries its mesh by value (:class:`MeshPayload`, hashed once on the client), the
frame and up to ``CHUNK`` blocks; a worker builds the mesh's acceleration structures
the first time it sees the mesh and keeps them for its next jobs.

:func:`run_jobs` sends them to an executor: a :class:`concurrent.futures.Executor`, or
a ``distributed.Client`` (anything with ``submit``; with ``scatter`` too, each mesh
is sent to the workers once). Where the executor fails — a lost scheduler, a worker
that died, a refused connection, or no answer for :data:`STALL_SECONDS` (every worker
gone: distributed then waits for new ones) — the jobs not yet answered are computed here
instead when ``fallback`` is on, with a warning that names the failure, and the
error is raised otherwise.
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
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rfvol.distance import Backend, MeshDistance
from rfvol.errors import InvalidParameterError
from rfvol.lattice import THREADS, block_distance

__all__ = [
    "CHUNK",
    "CONNECT_SECONDS",
    "STALL_SECONDS",
    "BlockJob",
    "ExecutorStalled",
    "MeshPayload",
    "block_values",
    "dask_client",
    "run_jobs",
]

CHUNK = 2048
"""Blocks a job holds (2048 × 64 voxels: the kernel's float64 temporaries stay near 1 MB)."""
_KEPT = 16
"""Meshes a worker keeps built (least recently used first out)."""
CONNECT_SECONDS = 10.0
"""How long :func:`dask_client` waits for a scheduler to answer."""
STALL_SECONDS = 120.0
"""How long :func:`run_jobs` waits without any answer before it counts the executor as failed.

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


def run_jobs(
    executor: Any,
    payloads: Sequence[MeshPayload],
    jobs: Sequence[tuple[int, BlockJob]],
    *,
    fallback: bool = True,
    progress: Callable[[int], None] | None = None,
    meanwhile: Callable[[], None] | None = None,
    stall: float | None = None,
) -> list[NDArray[np.float32]]:
    """Each job's values, computed on ``executor``; ``jobs`` pair a payload's index with a job.

    Parameters
    ----------
    executor : concurrent.futures.Executor or distributed.Client
    payloads : sequence of MeshPayload
    jobs : sequence of (int, BlockJob)
    fallback : bool
        Compute here what the executor failed to answer (with a warning) instead of raising.
    progress : callable, optional
        Called with the number of blocks each answered job held.
    meanwhile : callable, optional
        Work of the caller's to do here once the jobs are sent, before waiting for them
        (called once, whether or not the executor fails).
    stall : float, optional
        Seconds without an answer after which the executor counts as failed
        (:class:`ExecutorStalled`); :data:`STALL_SECONDS` when not given.

    Returns
    -------
    list of float32 ndarray
        In the order of ``jobs``.
    """
    results: list[NDArray[np.float32] | None] = [None] * len(jobs)
    failure: Exception | None = None
    futures: list[Any] = []
    limit = STALL_SECONDS if stall is None else stall
    try:
        scatter = getattr(executor, "scatter", None)  # a Dask client: it waits this long for a worker at most
        sent = [scatter(p, broadcast=True, timeout=limit) for p in payloads] if callable(scatter) else list(payloads)
        futures = [executor.submit(block_values, sent[m], job) for m, job in jobs]
    except Exception as error:  # any failure of the executor: a lost scheduler, a refused connection
        failure = error
    if meanwhile is not None:
        meanwhile()
    if failure is None:
        try:
            position = {id(future): k for k, future in enumerate(futures)}
            pending = list(futures)
            while pending:  # answers as they come; `limit` seconds without any is a stall
                done = _first_done(pending, limit)
                for future in done:
                    k = position[id(future)]
                    results[k] = future.result()
                    if progress is not None:
                        progress(len(jobs[k][1].blocks))
                finished = {id(f) for f in done}
                pending = [f for f in pending if id(f) not in finished]
        except Exception as error:  # a worker that died, a scheduler lost mid-build, silence
            failure = error
            for future in futures:  # the cluster need not finish what is computed here now
                future.cancel()
    if failure is not None:
        if not fallback:
            raise failure
        left = sum(r is None for r in results)
        warnings.warn(
            f"the executor failed ({type(failure).__name__}: {failure}); computing its {left} remaining jobs here",
            RuntimeWarning,
            stacklevel=2,
        )
        for k, (m, job) in enumerate(jobs):
            if results[k] is None:
                results[k] = block_values(payloads[m], job, threads=THREADS)
                if progress is not None:
                    progress(len(job.blocks))
    return [r for r in results if r is not None]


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
