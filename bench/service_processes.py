"""Plans per second through one and two API processes on PostgreSQL, and through one on SQLite.

Run from the repository root: ``.venv/bin/python bench/service_processes.py [--seconds 8] [--rounds 3]
[--clients 8] [--database postgresql://…]``.

Each API process is a real ``rfvol-service`` (uvicorn) started here on a port of its own. Without
``--database`` a throw-away PostgreSQL server is started (Debian's ``postgresql`` binaries, as the
tests start one: ``tests/postgres_server.py``). One scene (ten boxes in a 10 × 10 × 4 room, 128 ×
128 × 51 voxels) is created once per database, and every process plans on it once before timing,
so each has its own fields in memory. Then ``--clients`` threads here post plans, each to its
process in turn (client k to process k mod n), for ``--seconds``; every answer must be 201. The
three arrangements take turns for ``--rounds`` rounds, so that a slow minute slows all of them.
It prints the median plans per second of each and the ratios. The clients run on this machine's
cores too.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "bench"))

from hardening import Child  # noqa: E402

SCENE: dict[str, Any] = {
    "name": "ten boxes",
    "bounds": [[0, 0, 0], [10, 10, 4]],
    "resolution": 128,
    "obstacles": [
        {
            "id": f"box{k}",
            "primitive": {"type": "box", "extents": [1.0, 1.0, 3.0]},
            "transform": [
                [1, 0, 0, 1.5 + 2.3 * (k % 4)],
                [0, 1, 0, 2.0 + 2.5 * (k // 4)],
                [0, 0, 1, 1.5],
                [0, 0, 0, 1],
            ],
        }
        for k in range(10)
    ],
}
STARTS = [[0.5, 0.5 + 0.9 * k, 1.0] for k in range(10)]
GOAL = [9.5, 9.5, 2.0]


def start_service(folder: Path, database: str, **settings: str) -> Child:
    """A real ``rfvol-service`` on ``database``: ``bench/hardening.py``'s child process.

    Unless ``settings`` say otherwise, scenes are built before POST /scenes answers 201.
    """
    return Child(folder, **{"RFVOL_DATABASE": database, "RFVOL_SYNC_BUILD_VOXELS": "10000000", **settings})


def throwaway_server(database: str | None) -> Any:
    """A PostgreSQL server of its own (``tests/postgres_server.py``) unless ``database`` names one; None then."""
    if database is not None:
        return None
    from postgres_server import PostgresServer, postgres_binaries

    binaries = postgres_binaries()
    if binaries is None:
        raise SystemExit("no PostgreSQL binaries: apt-get install postgresql, or pass --database")
    return PostgresServer(binaries)


def _plans_per_second(services: list[Child], scene_id: str, clients: int, seconds: float) -> float:
    counts = [0] * clients
    stop = time.monotonic() + seconds
    failures: list[str] = []

    def client(k: int) -> None:
        child = services[k % len(services)]
        i = k
        while time.monotonic() < stop:
            status, body = child.json(
                "POST", f"/scenes/{scene_id}/plans", {"start": STARTS[i % len(STARTS)], "goal": GOAL}
            )
            if status != 201:
                failures.append(f"{status}: {body}")
                return
            counts[k] += 1
            i += 1

    threads = [threading.Thread(target=client, args=(k,)) for k in range(clients)]
    started = time.monotonic()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    if failures:
        raise RuntimeError(f"a plan failed: {failures[0]}")
    return sum(counts) / (time.monotonic() - started)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--clients", type=int, default=8)
    parser.add_argument("--database", help="a PostgreSQL URL to use instead of a throw-away server")
    args = parser.parse_args()
    temporary = Path(tempfile.mkdtemp(prefix="rfvol-bench-"))
    server = throwaway_server(args.database)
    url = args.database if server is None else server.database()
    services: dict[str, Child] = {}
    try:
        services["sqlite"] = start_service(temporary, str(temporary / "bench.sqlite3"))
        services["pg1"] = start_service(temporary, url)
        services["pg2"] = start_service(temporary, url)
        scenes = {}
        for name in ("sqlite", "pg1"):
            status, body = services[name].json("POST", "/scenes", SCENE)
            assert status == 201, body
            scenes[name] = body["id"]
        arrangements = {
            "SQLite, 1 process": ([services["sqlite"]], scenes["sqlite"]),
            "PostgreSQL, 1 process": ([services["pg1"]], scenes["pg1"]),
            "PostgreSQL, 2 processes": ([services["pg1"], services["pg2"]], scenes["pg1"]),
        }
        for name, child in services.items():  # each process builds its own fields before timing
            scene_id = scenes["sqlite" if name == "sqlite" else "pg1"]
            status, body = child.json("POST", f"/scenes/{scene_id}/plans", {"start": STARTS[0], "goal": GOAL})
            assert status == 201, body
        rates: dict[str, list[float]] = {name: [] for name in arrangements}
        for round_ in range(args.rounds):
            for name, (chosen, scene_id) in arrangements.items():
                rates[name].append(_plans_per_second(chosen, scene_id, args.clients, args.seconds))
                print(f"round {round_ + 1}: {name}: {rates[name][-1]:.1f} plans/s", flush=True)
        median = {name: statistics.median(values) for name, values in rates.items()}
        print(f"\n{args.clients} clients, {args.seconds:g} s per run, medians of {args.rounds} rounds:")
        for name, value in median.items():
            print(f"  {name:<26} {value:7.1f} plans/s")
        print(f"  PostgreSQL 2 ÷ 1 process  {median['PostgreSQL, 2 processes'] / median['PostgreSQL, 1 process']:.2f}×")
        print(f"  PostgreSQL ÷ SQLite, 1    {median['PostgreSQL, 1 process'] / median['SQLite, 1 process']:.2f}×")
    finally:
        for service in services.values():
            service.stop()
        if server is not None:
            server.close()


if __name__ == "__main__":
    main()
