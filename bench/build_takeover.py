"""How long a second API process takes to finish a build whose process was killed mid-build.

Run from the repository root: ``.venv/bin/python bench/build_takeover.py [--lease 3 10] [--rounds 2]
[--database postgresql://…]``.

Two real ``rfvol-service`` processes share one PostgreSQL database (a throw-away server unless
``--database``; see ``bench/service_processes.py``), each with ``RFVOL_BUILD_LEASE`` set to the
lease under test and every build queued (202). Process A is given the 40-obstacle room of
``bench/scale_up.py`` at 2.4M voxels; once A reports the build under way it is killed (SIGKILL,
no shutdown). The clock runs from the kill until B answers ``GET /scenes/{id}`` with ``ready``.
B's own build time is read from its answer (``build.seconds``), so the wait before B began is
the rest. Lease lengths take turns for ``--rounds`` rounds; medians per lease are printed with
the bound the design states (4/3 of the lease, plus the build).
"""

from __future__ import annotations

import argparse
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "bench"))

from scale_up import scene_spec  # noqa: E402
from service_processes import start_service, throwaway_server  # noqa: E402


def _takeover(url: str, lease: float, folder: Path) -> tuple[float, float]:
    extra = {"RFVOL_BUILD_LEASE": str(lease), "RFVOL_SYNC_BUILD_VOXELS": "0"}
    a = start_service(folder, url, **extra)
    b = start_service(folder, url, **extra)
    try:
        status, body = a.json("POST", "/scenes", scene_spec("40", (200, 200, 60)))
        assert status == 202, body
        scene_id = body["id"]
        while a.json("GET", f"/scenes/{scene_id}")[1]["progress"] <= 0.0:
            time.sleep(0.02)  # A has started building
        a.process.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        while True:
            scene = b.json("GET", f"/scenes/{scene_id}")[1]
            if scene["status"] == "ready":
                break
            assert scene["status"] == "building" and time.monotonic() - killed < 10 * lease + 300, scene
            time.sleep(0.05)
        total = time.monotonic() - killed
        return total, float(scene["build"]["seconds"])
    finally:
        a.stop()
        b.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lease", nargs="+", type=float, default=[3.0, 10.0])
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--database", help="a PostgreSQL URL to use instead of a throw-away server")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="rfvol-bench-"))
    server = throwaway_server(args.database)
    try:
        results: dict[float, list[tuple[float, float]]] = {lease: [] for lease in args.lease}
        for round_ in range(args.rounds):
            for lease in args.lease:
                url = args.database if server is None else server.database()
                total, build = _takeover(url, lease, folder)
                results[lease].append((total, build))
                print(
                    f"round {round_ + 1}, lease {lease:g} s: ready {total:.2f} s after the kill ({build:.2f} s of it B's build)",
                    flush=True,
                )
        print(f"\nmedians of {args.rounds} rounds (seconds):")
        print("  lease   kill → ready   B's build   wait before B began   bound 4/3·lease")
        for lease, runs in results.items():
            total = statistics.median(t for t, _ in runs)
            build = statistics.median(b for _, b in runs)
            wait = statistics.median(t - b for t, b in runs)
            print(f"  {lease:5g}   {total:12.2f}   {build:9.2f}   {wait:19.2f}   {4 * lease / 3:15.2f}")
    finally:
        if server is not None:
            server.close()


if __name__ == "__main__":
    main()
