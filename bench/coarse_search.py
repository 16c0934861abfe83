"""Warm plans on 16.8M-voxel grids, searched coarse to fine against the search of the whole grid.

Run from the repository root: ``.venv/bin/python bench/coarse_search.py [--repeat 5] [--resolution 256]
[--radius 0] [--rows]``.

Scenes: the 40-obstacle room of ``bench/scale_up.py`` at 382 × 382 × 115 (corner to corner), and,
with the OMPL.app scenes folder (``tests/ompl_scenes.py``), each OMPL.app scene at 256 voxels along
its longest side (OMPL.app's start to its goal). Each scene is built once and planned once (the
first plan folds F and makes the zone, the costs and the bottleneck tree); then the same query is
planned ``--repeat`` times each way, taking turns: coarse to fine (forced here; the planner's default
on grids of 8M voxels and more, ``Planner.coarse_from``, and the table says which grids that is) and
over the whole grid. Each row prints the median warm plan of each, their ratio, and the returned
path's length and minimum clearance both ways.

``--rows`` instead plans, once each way, every row that ``bench/compare.py`` plans against OMPL on
each OMPL.app scene (its settings, for a point and for OMPL's ball), and prints each row whose
returned path differs between the two searches, with the largest relative differences of length
and minimum clearance over all rows.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests"))

from ompl_scenes import env_scene, load_scenes, missing_reason, scenes_dir  # noqa: E402
from scale_up import ROOM, scene_spec  # noqa: E402

from rfvol.errors import NoPathError  # noqa: E402
from rfvol.kernels import warm_up  # noqa: E402
from rfvol.planner import Planner, PlanResult  # noqa: E402
from rfvol.scene import Scene  # noqa: E402
from rfvol.scene_file import scene_from_dict  # noqa: E402
from rfvol.search import COARSE_VOXELS  # noqa: E402

WHOLE = 10**12
"""``coarse_from`` that no grid reaches: the whole grid searched."""


def _scenes(resolution: int) -> list[tuple[str, Scene, Any, Any]]:
    room = scene_from_dict(scene_spec("40", (382, 382, 115)))
    corner = (0.5, 0.5, 0.5), (ROOM[0] - 0.5, ROOM[1] - 0.5, ROOM[2] - 0.5)
    scenes = [("40 boxes and spheres, 382 × 382 × 115", room, *corner)]
    reason = missing_reason(scenes_dir())
    if reason is not None:
        print(f"# OMPL.app scenes skipped: {reason}")
        return scenes
    for name, entry in load_scenes().items():
        scenes.append((f"{name} at {resolution}", env_scene(entry, resolution), entry["start"], entry["goal"]))
    return scenes


def _plan(planner: Planner, coarse_from: int, start: Any, goal: Any, radius: float) -> tuple[float, PlanResult]:
    planner.coarse_from = coarse_from
    started = time.perf_counter()
    result = planner.plan(start, goal, radius=radius)
    return time.perf_counter() - started, result


def _rows(resolution: int) -> None:
    """Every row of bench/compare.py planned both ways: the rows that differ, and the largest differences."""
    from compare import SETTINGS
    from ompl_scenes import load_results

    results = load_results()
    worst = {"length": 0.0, "clearance": 0.0}
    planned = differ = 0
    for name, entry in load_scenes().items():
        planner = Planner(env_scene(entry, resolution), max_voxels=64_000_000)
        for robot, radius in (("point", 0.0), ("ball", float(results[name]["ball_radius"]))):
            for setting, options in SETTINGS.items():
                answers = []
                for coarse_from in (1, WHOLE):
                    planner.coarse_from = coarse_from
                    try:
                        answers.append(planner.plan(entry["start"], entry["goal"], radius=radius, **options))
                    except NoPathError:
                        answers.append(None)
                a, b = answers
                planned += 1
                if a is None or b is None:
                    if (a is None) != (b is None):
                        differ += 1
                        print(f"| {name} | {robot} | {setting} | one way found no path |")
                    continue
                length = abs(a.length - b.length) / b.length
                clearance = abs(a.min_clearance - b.min_clearance) / max(abs(b.min_clearance), 1e-12)
                worst["length"], worst["clearance"] = max(worst["length"], length), max(worst["clearance"], clearance)
                if not np.array_equal(a.path, b.path):
                    differ += 1
                    print(
                        f"| {name} at {resolution} ({planner.grid.size / 1e6:.2f}M) | {robot} | {setting} |"
                        f" {a.length:.6g} / {b.length:.6g} | {a.min_clearance:.6g} / {b.min_clearance:.6g} |",
                        flush=True,
                    )
    print(
        f"{planned} rows, {differ} with another path; largest relative difference: length {worst['length']:.2e},"
        f" minimum clearance {worst['clearance']:.2e}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--resolution", type=int, default=256)
    parser.add_argument("--radius", type=float, default=0.0)
    parser.add_argument("--rows", action="store_true", help="compare every row of bench/compare.py, once each way")
    args = parser.parse_args()
    warm_up()
    if args.rows:
        print("| scene | robot | setting | length, coarse to fine / whole grid | min clearance |")
        print("|---|---|---|---|---|")
        _rows(args.resolution)
        return
    print(
        "| scene | voxels | default | warm plan s, coarse to fine | whole grid | ratio | length, coarse to fine |"
        " whole grid | min clearance, coarse to fine | whole grid |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, scene, start, goal in _scenes(args.resolution):
        planner = Planner(scene, max_voxels=64_000_000)
        try:
            planner.plan(start, goal, radius=args.radius)  # the caches of the query, made once
        except NoPathError as error:
            print(f"| {name} | {planner.grid.size / 1e6:.2f}M | no path: {error} |")
            continue
        seconds: dict[str, list[float]] = {"coarse": [], "whole": []}
        results: dict[str, PlanResult] = {}
        for _ in range(args.repeat):
            for way, coarse_from in (("coarse", 1), ("whole", WHOLE)):
                elapsed, results[way] = _plan(planner, coarse_from, start, goal, args.radius)
                seconds[way].append(elapsed)
        coarse, whole = statistics.median(seconds["coarse"]), statistics.median(seconds["whole"])
        a, b = results["coarse"], results["whole"]
        default = "coarse to fine" if planner.grid.size >= COARSE_VOXELS else "whole grid"
        print(
            f"| {name} | {planner.grid.size / 1e6:.2f}M | {default} | {coarse:.3f} | {whole:.3f} | {whole / coarse:.1f}× |"
            f" {a.length:.4g} | {b.length:.4g} | {a.min_clearance:.4g} | {b.min_clearance:.4g} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
