"""Scene builds on other executors (:mod:`rfvol.block_jobs`), each against the build here, bit for bit.

A real Dask ``LocalCluster`` of two worker processes, a thread pool, and an executor that fails.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from distributed import Client, LocalCluster

from rfvol import block_jobs
from rfvol.block_jobs import CHUNK, dask_client
from rfvol.cli import main
from rfvol.errors import InvalidParameterError
from rfvol.field import SceneFields
from rfvol.grid import Grid
from rfvol.planner import Planner
from rfvol.scene_file import scene_from_dict

MESHES = Path(__file__).resolve().parents[2] / "meshes"

ROOM: dict[str, Any] = {
    "bounds": [[0, 0, 0], [12, 12, 4]],
    "pitch": 0.1,
    "obstacles": [
        {
            "id": f"o{k}",
            "primitive": {"type": "sphere", "radius": 0.6} if k % 2 else {"type": "box", "extents": [1.0, 0.8, 2.0]},
            "transform": [[1, 0, 0, 2 + 2.5 * k], [0, 1, 0, 3 + 1.7 * k], [0, 0, 1, 2], [0, 0, 0, 1]],
        }
        for k in range(4)
    ],
}


@pytest.fixture(scope="module")
def scene_and_local() -> tuple[Grid, SceneFields]:
    scene = scene_from_dict(ROOM)
    grid = Grid.from_bounds(np.array(ROOM["bounds"], dtype=float), pitch=0.1)
    return grid, SceneFields(grid, scene.obstacles)


def _same(a: SceneFields, b: SceneFields) -> None:
    assert a.ids == b.ids
    for oid in a.ids:
        assert np.array_equal(a.fields[oid].blocks, b.fields[oid].blocks), oid
        assert np.array_equal(a.fields[oid].values, b.fields[oid].values), oid
    assert np.array_equal(a.clearance, b.clearance)
    assert np.array_equal(a.combined(alpha=0.9), b.combined(alpha=0.9))


class _CountingScatters:
    """A real Dask client that notes the key of every mesh it scatters."""

    def __init__(self, client: Client) -> None:
        self.client = client
        self.scattered: list[str] = []

    def scatter(self, data: list[Any], **options: Any) -> Any:
        self.scattered += [payload.key for payload in data]
        return self.client.scatter(data, **options)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.client, name)


def test_a_dask_cluster_of_two_processes_builds_the_same_fields(scene_and_local: tuple[Grid, SceneFields]) -> None:
    grid, local = scene_and_local
    assert sum(len(f.blocks) for f in local.fields.values()) > CHUNK  # more than one job
    obstacles = scene_from_dict(ROOM).obstacles
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        with Client(cluster) as real:
            client = _CountingScatters(real)
            seen: list[float] = []
            remote = SceneFields(grid, obstacles, executor=client, progress=lambda f, _: seen.append(f))
            _same(local, remote)
            meshes = {(o.vertices.tobytes(), o.faces.tobytes()) for o in obstacles}  # the room repeats two shapes
            assert len(client.scattered) == len(set(client.scattered)) == len(meshes)  # each once, over four rounds
            ran = client.run_on_scheduler(lambda dask_scheduler: sorted(dask_scheduler.task_prefixes))
            assert {"block_values", "centre_values"} <= set(ran), ran  # the blocks' centres ran there too
            assert seen[-1] == 1.0 and seen == sorted(seen)
            # an update on the cluster equals a fresh build here too
            shifted = {
                **ROOM["obstacles"][3],
                "transform": [[1, 0, 0, 8.0], [0, 1, 0, 9.0], [0, 0, 1, 2], [0, 0, 0, 1]],
            }
            moved = scene_from_dict({**ROOM, "obstacles": [*ROOM["obstacles"][:3], shifted]})
            _same(SceneFields(grid, moved.obstacles), remote.updated(grid, moved.obstacles, executor=client))


def test_a_thread_pool_and_the_planner_take_an_executor(scene_and_local: tuple[Grid, SceneFields]) -> None:
    _, local = scene_and_local
    with ThreadPoolExecutor(2) as pool:
        planner = Planner(scene_from_dict(ROOM), executor=pool)
        _same(local, planner.fields)


def test_an_executor_that_fails_is_replaced_here_or_raises(scene_and_local: tuple[Grid, SceneFields]) -> None:
    grid, local = scene_and_local
    obstacles = scene_from_dict(ROOM).obstacles
    closed = ThreadPoolExecutor(1)
    closed.shutdown()
    with pytest.warns(
        RuntimeWarning,
        match=r"the executor failed \(RuntimeError: .*shutdown.*\); computing its \d+ remaining jobs here",
    ):
        _same(local, SceneFields(grid, obstacles, executor=closed))
    with pytest.raises(RuntimeError, match="shutdown"):
        SceneFields(grid, obstacles, executor=closed, fallback=False)
    with pytest.raises(RuntimeError, match="shutdown"):  # the planner (and the service's setting) pass it on
        Planner(scene_from_dict(ROOM), executor=closed, fallback=False)


class _FailingAfter(ThreadPoolExecutor):
    """A thread pool that refuses every job from its ``after``-th on, as a cluster lost mid-build does."""

    def __init__(self, after: int) -> None:
        super().__init__(2)
        self.after = after
        self.asked = 0

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Any:
        self.asked += 1
        if self.asked > self.after:
            raise RuntimeError("the pool is lost")
        return super().submit(fn, *args, **kwargs)


def test_an_executor_lost_between_rounds_warns_once_and_is_not_asked_again(
    scene_and_local: tuple[Grid, SceneFields],
) -> None:
    """Lost after its first round of centre queries: one warning, every later round here, the same fields."""
    grid, local = scene_and_local
    obstacles = scene_from_dict(ROOM).obstacles
    rounds: list[int] = []
    run = block_jobs.JobRunner.run

    def counted(self: block_jobs.JobRunner, jobs: Any, progress: Any = None) -> Any:
        rounds.append(len(jobs))
        return run(self, jobs, progress)

    with pytest.MonkeyPatch.context() as patch, ThreadPoolExecutor(2) as healthy:
        patch.setattr(block_jobs.JobRunner, "run", counted)
        _same(local, SceneFields(grid, obstacles, executor=healthy))
    assert len(rounds) == 4 and rounds[-1] > CHUNK // 1000  # three rounds of centres, then blocks and nodes
    first_round = rounds[0]
    with _FailingAfter(first_round) as pool:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            built = SceneFields(grid, obstacles, executor=pool)
        _same(local, built)
        messages = [str(w.message) for w in caught]
        assert len(messages) == 1, messages
        assert re.fullmatch(
            r"the executor failed \(RuntimeError: the pool is lost\); computing its \d+ remaining jobs here",
            messages[0],
        )
        assert pool.asked == first_round + 1  # the refused job, and nothing after it
        with pytest.raises(RuntimeError, match="the pool is lost"):
            SceneFields(grid, obstacles, executor=pool, fallback=False)


class _Stop(Exception):
    """What a caller's progress callback raises to stop a build (the service's cancellation)."""


def test_a_build_stopped_by_its_progress_callback_stops_without_blaming_the_executor(
    scene_and_local: tuple[Grid, SceneFields],
) -> None:
    grid, _ = scene_and_local
    obstacles = scene_from_dict(ROOM).obstacles

    def stop(fraction: float, label: str) -> None:
        if label == "distances on the executor":
            raise _Stop

    with ThreadPoolExecutor(2) as pool, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(_Stop):
            SceneFields(grid, obstacles, executor=pool, progress=stop)
    assert [str(w.message) for w in caught] == []  # no "the executor failed", no job computed here


def test_an_unreachable_scheduler_is_a_clear_error_naming_the_setting() -> None:
    with pytest.raises(
        InvalidParameterError, match=r"--dask 'tcp://127\.0\.0\.1:9': no Dask scheduler answered there"
    ) as caught:
        with dask_client("tcp://127.0.0.1:9", parameter="--dask", timeout=1.0):
            pass
    assert caught.value.parameter == "--dask"


def test_the_command_line_names_its_dask_flag_when_no_scheduler_answers(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code = main(
        [
            *["plan", str(MESHES / "demo.json"), "--start", "1", "1", "1", "--goal", "9", "5", "3", "--quiet"],
            *["--dask", "tcp://127.0.0.1:9"],
        ]
    )
    data = json.loads(capsys.readouterr().out)
    assert code == 1 and data["error"] == "invalid_parameter"
    assert data["detail"].startswith("--dask 'tcp://127.0.0.1:9': no Dask scheduler answered there within 10 s")


class _Cluster:
    """A Dask scheduler and workers as processes of their own (``dask scheduler``, ``dask worker``), to kill."""

    def __init__(self) -> None:
        bindir = Path(sys.executable).parent
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        self.address = f"tcp://127.0.0.1:{port}"
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "start_new_session": True}
        self.scheduler = subprocess.Popen(
            [bindir / "dask", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--dashboard-address", ":0"],
            **quiet,  # type: ignore[call-overload]
        )
        self.workers = subprocess.Popen(
            [
                bindir / "dask",
                "worker",
                self.address,
                "--nworkers",
                "2",
                "--nthreads",
                "1",
                "--dashboard-address",
                ":0",
            ],
            **quiet,  # type: ignore[call-overload]
        )

    def wait_for_scheduler(self, seconds: float) -> None:
        host, port = self.address.removeprefix("tcp://").split(":")
        deadline = time.monotonic() + seconds
        while True:
            try:
                socket.create_connection((host, int(port)), timeout=1).close()
                return
            except OSError:
                assert time.monotonic() < deadline, "the scheduler did not start"
                time.sleep(0.1)

    @staticmethod
    def kill(process: subprocess.Popen[bytes]) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)  # the worker command's nannies and workers too
        process.wait(timeout=30)

    def close(self) -> None:
        for process in (self.workers, self.scheduler):
            self.kill(process)


def _bounded(work: Any, seconds: float) -> Any:
    """``work()``, failing the test instead of hanging when it takes longer than ``seconds``."""
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                box["value"] = work()
            box["warnings"] = [str(w.message) for w in caught]
        except Exception as error:
            box["error"] = error

    thread = threading.Thread(target=run, daemon=True)
    started = time.monotonic()
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"still waiting after {seconds} s: a hang"
    box["seconds"] = time.monotonic() - started
    return box


def test_a_cluster_lost_mid_use_never_hangs_a_build(
    scene_and_local: tuple[Grid, SceneFields], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Workers all killed mid-build (the scheduler then waits for new ones, silently), then the scheduler.

    Each time the build finishes here (fallback) with the same fields, or fails with the reason,
    within the stall bound: never a hang.
    """
    grid, local = scene_and_local
    obstacles = scene_from_dict(ROOM).obstacles
    cluster = _Cluster()
    try:
        cluster.wait_for_scheduler(60)
        opened = dask_client(cluster.address, parameter="--dask")  # as the CLI and the service connect
        client = opened.__enter__()
        client.wait_for_workers(2, timeout=60)
        monkeypatch.setattr(block_jobs, "STALL_SECONDS", 2.0)

        def kill_the_workers(fraction: float, label: str) -> None:
            if label == "distances on the executor" and cluster.workers.poll() is None:
                cluster.kill(cluster.workers)  # after the first answer: the rest (and their results) are lost

        kept = _bounded(lambda: SceneFields(grid, obstacles, executor=client, progress=kill_the_workers), 120)
        assert "error" not in kept, kept
        _same(local, kept["value"])
        (warned,) = kept["warnings"]
        # Either the stall bound ran out first, or the scheduler noticed first that the scattered
        # mesh died with the workers and cancelled the jobs that needed it (its reason varies with
        # the moment: "already forgotten", "unknown"): both are the executor failing.
        assert re.fullmatch(
            r"the executor failed \((ExecutorStalled: the executor answered no job for 2 s"
            r"|FutureCancelledError: (block|centre)_values-[\w-]+ cancelled for reason: [\w ]+\.)\); "
            r"computing its \d+ remaining jobs here",
            warned,
        ), warned
        assert kept["seconds"] < 60, kept["seconds"]  # the stall bound, not the 120 s guard
        while client.scheduler_info()["workers"]:  # the scheduler sees their connections close
            time.sleep(0.05)
        failed = _bounded(lambda: SceneFields(grid, obstacles, executor=client, fallback=False), 60)
        assert isinstance(failed.get("error"), TimeoutError) and failed["seconds"] < 15, failed  # no workers

        cluster.kill(cluster.scheduler)  # now the scheduler: distributed cancels what it had at once
        lost = _bounded(lambda: SceneFields(grid, obstacles, executor=client), 120)
        assert "error" not in lost, lost
        _same(local, lost["value"])
        assert len(lost["warnings"]) == 1 and lost["warnings"][0].startswith("the executor failed ("), lost
        refused = _bounded(lambda: SceneFields(grid, obstacles, executor=client, fallback=False), 60)
        assert isinstance(refused.get("error"), Exception) and refused["seconds"] < 15, refused
        # the first build after the loss waits for the client's reconnection (CONNECT_SECONDS), then falls back
        assert lost["seconds"] < block_jobs.CONNECT_SECONDS + 20, lost["seconds"]
        opened.__exit__(None, None, None)
    finally:
        cluster.close()
