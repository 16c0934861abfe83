"""Alternatives in distinct homotopy classes: how many, how long, and what they cost against one plan.

Run from the repository root: ``.venv/bin/python bench/alternatives.py [--count 4] [--resolution 64]
[--repeat 3]``.

Scenes: the three pillars of ``tests/scenes.py`` (h = 0.2), the demo, and, with the
OMPL.app scenes folder (``tests/ompl_scenes.py``), each OMPL.app scene at ``--resolution`` voxels
along its longest side (OMPL.app's start and goal, OMPL's ball). For each it prints the free space's
independent loops (β1) and the roadmap's, the alternatives found, their lengths over the single
plan's, and the median time of ``alternatives`` and of ``plan`` over ``--repeat`` runs, taking turns
(warm: both after a first call). Every path is certified by the independent checker.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import networkx as nx

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from checker import check_path, world_meshes  # noqa: E402
from ompl_scenes import env_scene, load_results, load_scenes, missing_reason, scenes_dir  # noqa: E402
from scenes import pillars_spec  # noqa: E402

from rfvol.errors import NoPathError  # noqa: E402
from rfvol.kernels import warm_up  # noqa: E402
from rfvol.planner import Planner  # noqa: E402
from rfvol.scene_file import load_scene, scene_from_dict  # noqa: E402
from rfvol.topology import betti  # noqa: E402


def _scenes(resolution: int) -> list[tuple[str, Any, Any, Any, float]]:
    scenes = [
        ("three pillars", scene_from_dict(pillars_spec()), [0.5, 0.5, 1.5], [7.5, 5.5, 1.5], 0.1),
        ("demo", load_scene(ROOT / "meshes" / "demo.json"), [1, 1, 1], [9, 5, 3], 0.1),
    ]
    reason = missing_reason(scenes_dir())
    if reason is not None:
        print(f"# OMPL.app scenes skipped: {reason}")
        return scenes
    results = load_results()
    for name, entry in load_scenes().items():
        radius = float(results[name]["ball_radius"])
        scenes.append((f"{name} at {resolution}", env_scene(entry, resolution), entry["start"], entry["goal"], radius))
    return scenes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=4)
    parser.add_argument("--resolution", type=int, default=64)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    warm_up()
    print("| scene | voxels | β1 free / roadmap | found | lengths ÷ the plan's | alternatives s | plan s | ratio |")
    print("|---|---|---|---|---|---|---|---|")
    for name, scene, start, goal, radius in _scenes(args.resolution):
        planner = Planner(scene)
        graph = planner.roadmap().graph
        loops = graph.number_of_edges() - graph.number_of_nodes() + nx.number_connected_components(graph)
        free_loops = betti(planner.region(0.0))[1]
        try:
            found = planner.alternatives(start, goal, args.count, radius=radius)
            single = planner.plan(start, goal, radius=radius)
        except NoPathError as exc:
            print(f"| {name} | {planner.grid.size / 1e6:.2f}M | {free_loops} / {loops} | no path: {exc} |", flush=True)
            continue
        meshes = world_meshes(planner)
        for alternative in found:
            check_path(alternative.result.path, meshes, planner.grid.bounds, radius)
        times: dict[str, list[float]] = {"alternatives": [], "plan": []}
        for turn in range(args.repeat):
            for kind in ("alternatives", "plan") if turn % 2 == 0 else ("plan", "alternatives"):
                started = time.perf_counter()
                if kind == "plan":
                    planner.plan(start, goal, radius=radius)
                else:
                    planner.alternatives(start, goal, args.count, radius=radius)
                times[kind].append(time.perf_counter() - started)
        a, p = statistics.median(times["alternatives"]), statistics.median(times["plan"])
        ratios = ", ".join(f"{x.result.length / single.length:.3f}" for x in found)
        print(
            f"| {name} | {planner.grid.size / 1e6:.2f}M | {free_loops} / {loops} | {len(found)} | {ratios} |"
            f" {a:.3f} | {p:.3f} | {a / p:.1f}× |",
            flush=True,
        )


if __name__ == "__main__":
    main()
