"""What a hostile or careless request costs a live service, and how long cheap requests wait behind big ones.

Run from the repository root: ``.venv/bin/python bench/hardening.py [--repeat 5]``.

It starts ``rfvol-service`` (uvicorn, a throw-away database) as a child process and reads the
child's CPU seconds and resident memory from ``/proc`` around each request:

* refused requests: a scene splitting a mesh of 20,000 loose triangles past the obstacle limit,
  a 62 MB OBJ of 7.8M faces past the triangle limit, and 57 MB of JSON without the API key
  (a second child with ``RFVOL_API_KEY`` set), each with the ``/health`` latency measured
  while it is answered;
* small work behind big: a plan on a 15k-voxel scene that is not loaded yet, alone and while a
  1M-voxel scene builds; ``GET /versions`` alone and while 48 snapshots are asked for. The
  alone and loaded runs alternate, ``--repeat`` times each, and the medians are printed with
  their ratio;
* a restart with eight scenes on a 1M-triangle upload: the first ``GET /scenes``'s time and the
  memory it adds.
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
_TICK = os.sysconf("SC_CLK_TCK")


class Child:
    """``rfvol-service`` in a child process on a free port, with its database in ``folder``."""

    def __init__(self, folder: Path, **settings: str) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        self.port = 18000 + os.getpid() % 1000 + len(list(folder.glob("*.log")))
        env = {**os.environ, "RFVOL_DATABASE": str(folder / "rfvol.sqlite3"), "RFVOL_PORT": str(self.port), **settings}
        self.log = open(folder / f"service{self.port}.log", "w")
        self.process = subprocess.Popen(
            [str(ROOT / ".venv/bin/rfvol-service")], env=env, stdout=self.log, stderr=subprocess.STDOUT
        )
        self.key = settings.get("RFVOL_API_KEY")
        deadline = time.monotonic() + 120
        while True:
            try:
                if self.call("GET", "/health")[0] == 200:
                    break
            except OSError:
                pass
            if time.monotonic() > deadline or self.process.poll() is not None:
                raise SystemExit(f"the service did not start; see {self.log.name}")
            time.sleep(0.2)

    def call(
        self, method: str, path: str, body: bytes | None = None, headers: dict[str, str] | None = None
    ) -> tuple[int, bytes]:
        connection = http.client.HTTPConnection("127.0.0.1", self.port, timeout=600)
        sent = {"X-API-Key": self.key} if self.key else {}
        connection.request(method, path, body=body, headers={**sent, **(headers or {})})
        response = connection.getresponse()
        data = response.read()
        connection.close()
        return response.status, data

    def headers_only(self, method: str, path: str, length: int) -> int:
        """Send a request's headers (a body of ``length`` bytes announced, none sent yet) and read the answer's status."""
        connection = http.client.HTTPConnection("127.0.0.1", self.port, timeout=600)
        connection.putrequest(method, path)
        connection.putheader("Content-Type", "application/json")
        connection.putheader("Content-Length", str(length))
        connection.endheaders()
        status = connection.getresponse().status
        connection.close()
        return status

    def json(self, method: str, path: str, value: Any = None) -> tuple[int, Any]:
        body = None if value is None else json.dumps(value).encode()
        status, data = self.call(method, path, body, {"Content-Type": "application/json"} if body is not None else None)
        return status, json.loads(data) if data else None

    def upload(self, name: str, data: bytes) -> tuple[int, Any]:
        boundary = uuid.uuid4().hex
        body = (
            f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="{name}"\r\n\r\n'.encode()
            + data
            + f"\r\n--{boundary}--\r\n".encode()
        )
        status, answer = self.call(
            "POST", "/meshes", body, {"Content-Type": f"multipart/form-data; boundary={boundary}"}
        )
        return status, json.loads(answer)

    def cpu_seconds(self) -> float:
        fields = Path(f"/proc/{self.process.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / _TICK

    def memory_mib(self, key: str = "VmRSS") -> float:
        for line in Path(f"/proc/{self.process.pid}/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024
        return float("nan")

    def stop(self) -> None:
        self.process.send_signal(signal.SIGINT)
        try:
            self.process.wait(30)
        except subprocess.TimeoutExpired:
            self.process.kill()
        self.log.close()


def binary_stl(triangles: np.ndarray) -> bytes:
    tri = np.asarray(triangles, dtype="<f4").reshape(-1, 9)
    records = np.zeros(len(tri), dtype=[("normal", "<f4", 3), ("vertices", "<f4", 9), ("attr", "<u2")])
    records["vertices"] = tri
    return b"\0" * 80 + struct.pack("<I", len(tri)) + records.tobytes()


def loose_triangles(count: int, seed: int = 1) -> bytes:
    corners = np.random.default_rng(seed).uniform(0, 10, size=(count, 1, 3))
    return binary_stl(corners + np.array([[0, 0, 0], [1e-3, 0, 0], [0, 1e-3, 0]]))


def while_health(child: Child, work: Callable[[], Any]) -> tuple[Any, float, float, float]:
    """Run ``work`` while ``/health`` is polled: its result, its seconds, the child's CPU seconds, the worst ``/health``."""
    worst, done = 0.0, threading.Event()

    def poll() -> None:
        nonlocal worst
        while not done.is_set():
            started = time.perf_counter()
            child.call("GET", "/health")
            worst = max(worst, time.perf_counter() - started)
            time.sleep(0.05)

    poller = threading.Thread(target=poll)
    cpu, started = child.cpu_seconds(), time.perf_counter()
    poller.start()
    try:
        result = work()
    finally:
        seconds = time.perf_counter() - started
        done.set()
        poller.join()
    return result, seconds, child.cpu_seconds() - cpu, worst


def slot(name: str, resolution: int, **extra: Any) -> dict[str, Any]:
    boxes = [
        {"id": "left", "primitive": {"type": "box", "extents": [0.4, 1.5, 2.2]}, "transform": _at(5, 0.75, 1)},
        {"id": "right", "primitive": {"type": "box", "extents": [0.4, 1.5, 2.2]}, "transform": _at(5, 3.25, 1)},
    ]
    return {"name": name, "bounds": [[0, 0, 0], [10, 4, 2]], "resolution": resolution, "obstacles": boxes, **extra}


def _at(x: float, y: float, z: float) -> list[list[float]]:
    return [[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]]


def refused(folder: Path) -> None:
    child = Child(folder)
    try:
        idle = child.memory_mib()
        status, mesh = child.upload("dust.stl", loose_triangles(20_000))
        assert status == 201, mesh
        spec = slot("split", 40, obstacles=[{"id": "dust", "mesh": mesh["id"], "split": True}])
        (status, body), seconds, cpu, worst = while_health(child, lambda: child.json("POST", "/scenes", spec))
        print(
            f"| split of 20,000 loose triangles, limit 64 obstacles | {status} `{body['kind']}` | {seconds:.3f} | {cpu:.2f} | {worst:.3f} |"
        )
        obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\n" + b"f 1 2 3\n" * 7_800_000
        before_peak = child.memory_mib("VmHWM")
        (status, body), seconds, cpu, worst = while_health(child, lambda: child.upload("huge.obj", obj))
        peak = child.memory_mib("VmHWM")
        print(
            f"| OBJ of 7.8M faces ({len(obj) / 2**20:.0f} MiB), limit 2M triangles | {status} `{body['kind']}` | {seconds:.3f} | {cpu:.2f} | {worst:.3f} |"
        )
        memory = f"service memory: idle {idle:.0f} MiB; peak before the OBJ {before_peak:.0f} MiB, after it {peak:.0f} MiB (+{peak - before_peak:.0f})"
    finally:
        child.stop()
    keyed = Child(folder, RFVOL_API_KEY="sesame")
    try:
        keyed.key = None  # the client forgets the key; the answer comes before the body is sent
        status, seconds, cpu, worst = while_health(keyed, lambda: keyed.headers_only("POST", "/scenes", 57 * 2**20))
        print(f"| 57 MiB of JSON without the API key | {status} | {seconds:.3f} | {cpu:.2f} | {worst:.3f} |")
        print(f"\n{memory}")
    finally:
        keyed.stop()


def behind(folder: Path, repeat: int) -> None:
    child = Child(folder, RFVOL_SYNC_BUILD_VOXELS="300000", RFVOL_MAX_VOXELS="4000000")
    query = {"start": [1, 1, 1], "goal": [9, 3, 1]}
    try:
        status, scene = child.json("POST", "/scenes", slot("snap", 40))
        assert status == 201, scene
        plan_times: dict[str, list[float]] = {"alone": [], "behind a 1M-voxel build": []}
        version_times: dict[str, list[float]] = {"alone": [], "behind 48 snapshots": []}
        for run in range(repeat):
            for label in plan_times:
                if label != "alone":
                    status, big = child.json("POST", "/scenes", slot(f"big{run}", 250))  # 250 × 100 × 50 voxels
                    assert status == 202, big
                started = time.perf_counter()
                status, small = child.json(
                    "POST", "/scenes", slot(f"small{run}{label}", 62)
                )  # 62 × 25 × 12 = 18,600 voxels
                status, plan = child.json("POST", f"/scenes/{small['id']}/plans", query)
                assert status == 201, plan
                plan_times[label].append(time.perf_counter() - started)
                _wait_idle(child)
            for label in version_times:
                threads = []
                if label != "alone":
                    threads = [
                        threading.Thread(
                            target=child.call, args=("GET", f"/scenes/{scene['id']}/snapshot.png?width=1024&height=768")
                        )
                        for _ in range(48)
                    ]
                    for thread in threads:
                        thread.start()
                    time.sleep(0.2)
                started = time.perf_counter()
                status, _ = child.call("GET", f"/scenes/{scene['id']}/versions")
                version_times[label].append(time.perf_counter() - started)
                for thread in threads:
                    thread.join()
        for name, times in (("create + plan, 18,600 voxels", plan_times), ("GET /versions", version_times)):
            (_, alone), (b, loaded) = times.items()
            print(
                f"| {name} | {statistics.median(alone):.3f} | {b}: {statistics.median(loaded):.3f} | {statistics.median(loaded) / statistics.median(alone):.1f} |"
            )
    finally:
        child.stop()


def _wait_idle(child: Child) -> None:
    while True:
        health = child.json("GET", "/health")[1]
        if health["builds_running"] == 0 and health["builds_queued"] == 0:
            return
        time.sleep(0.1)


def restart(folder: Path) -> None:
    settings = {"RFVOL_SYNC_BUILD_VOXELS": "0"}
    child = Child(folder, **settings)
    try:
        status, mesh = child.upload("dust.stl", loose_triangles(1_000_000, seed=2))
        assert status == 201, mesh
        for k in range(8):
            spec = {
                "name": f"dust{k}",
                "bounds": [[-1, -1, -1], [11, 11, 11]],
                "resolution": 8,
                "obstacles": [{"id": "dust", "mesh": mesh["id"]}],
            }
            status, body = child.json("POST", "/scenes", spec)
            assert status == 202, body
        _wait_idle(child)
    finally:
        child.stop()
    child = Child(folder, **settings)
    try:
        idle = child.memory_mib()
        started = time.perf_counter()
        status, scenes = child.json("GET", "/scenes")
        seconds = time.perf_counter() - started
        print(
            f"| first GET /scenes after a restart, 8 scenes on a 1M-triangle upload | {status} ({len(scenes)} scenes) | {seconds:.3f} | memory {idle:.0f} → {child.memory_mib():.0f} MiB |"
        )
    finally:
        child.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="alternating runs of each latency comparison")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        print(
            "| refused request | answer | seconds | service CPU s | worst /health s meanwhile |\n|---|---|---|---|---|"
        )
        refused(Path(folder) / "refused")
        print(
            f"\n| small request | alone s | loaded s | ratio |  (medians of {args.repeat}, alternating)\n|---|---|---|---|"
        )
        behind(Path(folder) / "behind", args.repeat)
        print("\n| restart | answer | seconds | memory |\n|---|---|---|---|")
        restart(Path(folder) / "restart")


if __name__ == "__main__":
    sys.exit(main())
