"""The HTTP service's overhead: create + plan on one of OMPL.app's scenes through the API vs the library.

Run from the repository root: ``.venv/bin/python bench/service_http.py [RESOLUTION] [--scene NAME] [--changes RESOLUTION]``
(``--scene``: Home, the default, or another scene of the OMPL scenes folder, ``RFVOL_OMPL_SCENES`` or
``../shared/scenes/ompl`` beside the repository, as ``tests/ompl_scenes.py`` finds it; Abstract at 128
is 2.1M voxels).
In one process it times, on the same scene and query: the library (``Planner`` build, warm
``plan``, build + first plan), and the service through FastAPI's TestClient on a throw-away database (``POST /scenes``
until ready, warm ``POST /scenes/{id}/plans``, a plan right after ``PATCH`` of the obstacle).
The warm plans of the two take turns, so that a slow minute of the machine slows both.
Prints medians of --repeat runs, the ratio HTTP ÷ library, and what HTTP adds to a plan
(the request's time less the plan's own ``timings.total``).

Then, on the ten-obstacle scene of ``bench/scene_changes.py`` (at ``--changes`` voxels along x),
it times through HTTP what a client does when one obstacle moves: ``PATCH`` it and plan, against
``POST`` the moved scene anew and plan, and prints the ratio.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from fastapi.testclient import TestClient
from scene_changes import GOAL, PLACES, START  # the ten-obstacle scene (bench/ is the script's folder)

from rfvol.planner import Planner
from rfvol.scene_file import scene_from_dict
from service.app import create_app
from service.config import Settings

ROOT = Path(__file__).resolve().parent.parent


def median_seconds(work, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        work()
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("resolution", nargs="?", type=int, default=128)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--changes", type=int, default=96, help="voxels along x of the ten-obstacle scene")
    parser.add_argument("--scene", default="Home", help="a scene of the OMPL scenes folder (RFVOL_OMPL_SCENES)")
    args = parser.parse_args()
    spec, obstacle, folder = _scene_file(args.scene, args.resolution)
    query = {k: spec["query"][k] for k in ("start", "goal")}
    scene = scene_from_dict(spec, base_dir=folder)

    planner = Planner(scene)
    library_build = median_seconds(lambda: Planner(scene), args.repeat)
    planner.plan(query["start"], query["goal"])
    library_cold = median_seconds(lambda: Planner(scene).plan(query["start"], query["goal"]), args.repeat)

    with tempfile.TemporaryDirectory() as temporary:
        # the service serves the scene's mesh from the scenes folder, as it serves meshes/ by default
        settings = Settings(database=Path(temporary) / "bench.sqlite3", sync_build_voxels=10**9, meshes_dir=folder)
        with TestClient(create_app(settings)) as client:
            sid = ""

            def create() -> None:
                nonlocal sid
                response = client.post("/scenes", json=spec)
                assert response.status_code == 201, response.text
                sid = response.json()["id"]

            http_build = median_seconds(create, args.repeat)
            client.post(f"/scenes/{sid}/plans", json=query).raise_for_status()
            # warm plans in turns, library then HTTP, so that both see the machine as it is at the time
            library_plans, http_plans, overheads = [], [], []
            for _ in range(args.repeat):
                library_plans.append(median_seconds(lambda: planner.plan(query["start"], query["goal"]), 1))
                started = time.perf_counter()
                response = client.post(f"/scenes/{sid}/plans", json=query)
                http_plans.append(time.perf_counter() - started)
                response.raise_for_status()
                overheads.append(http_plans[-1] - response.json()["timings"]["total"])  # all but the plan itself
            library_plan, http_plan = statistics.median(library_plans), statistics.median(http_plans)
            moves = iter(range(1, 10**6))

            def move_and_plan() -> None:
                dz = next(moves) * 1e-3
                transform = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, dz], [0, 0, 0, 1]]
                client.patch(f"/scenes/{sid}/obstacles/{obstacle}", json={"transform": transform}).raise_for_status()
                client.post(f"/scenes/{sid}/plans", json=query).raise_for_status()

            http_change = median_seconds(move_and_plan, args.repeat)

        settings = Settings(database=Path(temporary) / "changes.sqlite3", sync_build_voxels=10**9)
        with TestClient(create_app(settings)) as client:
            changes = _ten_obstacles(args.changes)
            plan = {"start": START, "goal": GOAL}
            created, patched = [], []
            for move in range(args.repeat):
                started = time.perf_counter()
                response = client.post("/scenes", json=changes)
                assert response.status_code == 201, response.text
                sid = response.json()["id"]
                client.post(f"/scenes/{sid}/plans", json=plan).raise_for_status()
                created.append(time.perf_counter() - started)
                moved = [row[:] for row in changes["obstacles"][move]["transform"]]
                moved[0][3] += 0.3
                started = time.perf_counter()
                client.patch(f"/scenes/{sid}/obstacles/o{move}", json={"transform": moved}).raise_for_status()
                client.post(f"/scenes/{sid}/plans", json=plan).raise_for_status()
                patched.append(time.perf_counter() - started)
                client.delete(f"/scenes/{sid}").raise_for_status()

    shape = "×".join(map(str, planner.grid.shape))
    print(f"OMPL {args.scene} at {shape} voxels, medians of {args.repeat}:")
    print("| step | library s | HTTP s | HTTP ÷ library |")
    print("|---|---|---|---|")
    print(f"| build (POST /scenes, 201) | {library_build:.2f} | {http_build:.2f} | {http_build / library_build:.2f} |")
    print(f"| warm plan (POST /plans) | {library_plan:.3f} | {http_plan:.3f} | {http_plan / library_plan:.2f} |")
    print(
        f"| HTTP's own share of a warm plan (request time − the plan's own `timings.total`) | | {statistics.median(overheads):.3f} | |"
    )
    print(
        f"| move obstacle + plan (PATCH, POST /plans) vs new Planner + first plan | {library_cold:.2f} | {http_change:.2f} | {http_change / library_cold:.2f} |"
    )
    anew, patch_and_plan = statistics.median(created), statistics.median(patched)
    print()
    print(f"Ten obstacles at {args.changes} voxels along x, medians of {args.repeat} moves, through HTTP:")
    print("| step | s |")
    print("|---|---|")
    print(f"| POST /scenes (moved scene anew) + POST /plans | {anew:.2f} |")
    print(f"| PATCH one obstacle + POST /plans | {patch_and_plan:.2f} |")
    print(f"| PATCH ÷ POST | {patch_and_plan / anew:.2f} |")


def _scene_file(name: str, resolution: int) -> tuple[dict, str, Path]:
    """The scene file of an OMPL.app scene, its obstacle's id, and the folder its mesh is in."""
    sys.path.insert(0, str(ROOT / "tests"))
    from ompl_scenes import load_scenes, scenes_dir

    try:
        entries = load_scenes()
    except FileNotFoundError as error:
        raise SystemExit(str(error)) from error
    if name not in entries:
        raise SystemExit(f"--scene must be one of {sorted(entries)}, got {name!r}")
    entry = entries[name]
    spec = {
        "name": f"OMPL.app {name}",
        "bounds": entry["bounds"],
        "resolution": resolution,
        "obstacles": [{"id": "env", "mesh": entry["mesh"]}],
        "query": {"start": entry["start"], "goal": entry["goal"], "radius": 0.0},
    }
    return spec, "env", scenes_dir()


def _ten_obstacles(resolution: int) -> dict:
    """The scene of bench/scene_changes.py as a scene file: primitives and the bundled torus."""
    shapes: list[dict[str, Any]] = [
        {"primitive": {"type": "sphere", "radius": 1.5}},
        {"mesh": "torus.obj"},
        {"primitive": {"type": "box", "extents": [2.0, 4.0, 6.0]}},
        {"primitive": {"type": "cylinder", "radius": 1.0, "height": 8.0}},
    ]
    obstacles = [
        {
            "id": f"o{k}",
            **shapes[k % len(shapes)],
            "transform": [[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]],
        }
        for k, (x, y, z) in enumerate(PLACES)
    ]
    return {
        "name": "ten obstacles",
        "bounds": [[0, 0, 0], [20, 20, 10]],
        "resolution": resolution,
        "obstacles": obstacles,
    }


if __name__ == "__main__":
    main()
