"""What a scene's build costs as its obstacles and its empty space grow: seconds and peak bytes per voxel.

Run from the repository root: ``.venv/bin/python bench/scale_up.py [--shape 200 200 60] [--repeat 2] [--obstacles 1 40 64]
[--resolution 128] [--plan]``.

On one grid over a 20 × 20 × 6 room (200 × 200 × 60 = 2.4M voxels by default) it builds, each in a
child process of its own so that its peak resident memory is its own: a tiny scene (the baseline
of the memory figure), one small sphere in the middle of the room, and rooms of N boxes and
spheres (1,280-triangle icospheres of radius 0.5 and 1 × 1 × 2 boxes on a jittered lattice, seed
0). The configurations take turns, ``--repeat`` rounds, and each row prints the median build
seconds, the ratio to the single sphere, and the peak memory above the tiny run per voxel. With
the OMPL.app scenes folder (``tests/ompl_scenes.py``) it also builds Abstract at 128 voxels along
its longest side (``--resolution``), the one-mesh-filling-its-bounds reference, and prints seconds
per million voxels. With ``--plan`` each child then plans a point robot twice, corner to corner of
the room (Abstract: OMPL.app's start to its goal), and the table adds the first plan's seconds and
the median of three warm ones (the same query again: the fields and caches reused).
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
ROOM = (20.0, 20.0, 6.0)


def _obstacles(count: int) -> list[dict[str, Any]]:
    """``count`` boxes and spheres on a jittered lattice over the room's floor (seed 0)."""
    if count == 0:
        return []
    rng = np.random.default_rng(0)
    side = int(np.ceil(np.sqrt(count)))
    cell = np.array(ROOM[:2]) / side
    spec = []
    for k in range(count):
        i, j = divmod(k, side)
        x, y = (np.array([i, j]) + 0.5 + rng.uniform(-0.2, 0.2, 2)) * cell
        z = float(rng.uniform(1.2, 4.8))
        place = [[1, 0, 0, float(x)], [0, 1, 0, float(y)], [0, 0, 1, z], [0, 0, 0, 1]]
        shape = {"type": "sphere", "radius": 0.5} if k % 2 == 0 else {"type": "box", "extents": [1.0, 1.0, 2.0]}
        spec.append({"id": f"o{k:02d}", "primitive": shape, "transform": place})
    return spec


def scene_spec(name: str, shape: tuple[int, int, int]) -> dict[str, Any]:
    """The scene file of one configuration: ``tiny``, ``sphere`` or ``N`` obstacles."""
    if name == "tiny":
        return {"bounds": [[0, 0, 0], [1, 1, 1]], "resolution": 8, "obstacles": []}
    pitch = ROOM[0] / shape[0]
    if name == "sphere":
        obstacles = [
            {
                "id": "ball",
                "primitive": {"type": "sphere", "radius": 0.5},
                "transform": [[1, 0, 0, 10], [0, 1, 0, 10], [0, 0, 1, 3], [0, 0, 0, 1]],
            }
        ]
    else:
        obstacles = _obstacles(int(name))
    return {"bounds": [[0, 0, 0], list(ROOM)], "pitch": pitch, "obstacles": obstacles}


def _child(spec_json: str) -> None:
    """Build one scene (and plan on it) and print its seconds, voxels and peak resident bytes as JSON."""
    sys.path.insert(0, str(ROOT / "tests"))
    spec = json.loads(spec_json)
    if "ompl" in spec:
        from ompl_scenes import env_scene, load_scenes

        entry = load_scenes()[spec["ompl"]]
        scene = env_scene(entry, spec["resolution"])
        ends = (entry["start"], entry["goal"])
    else:
        from rfvol.scene_file import scene_from_dict

        scene = scene_from_dict({k: v for k, v in spec.items() if k != "plan"})
        ends = ([0.5, 0.5, 0.5], [ROOM[0] - 0.5, ROOM[1] - 0.5, ROOM[2] - 0.5])
    from rfvol.kernels import warm_up
    from rfvol.planner import Planner

    warm_up()
    planner = Planner(scene, max_voxels=64_000_000)
    row: dict[str, float] = {"seconds": planner.build_seconds, "voxels": planner.grid.size}
    if spec.get("plan"):
        plans = []
        for _ in range(4):  # the first plan folds F and builds the caches; the others reuse them
            started = time.perf_counter()
            planner.plan(*ends)  # raises when there is no path
            plans.append(time.perf_counter() - started)
        row["first_plan"], row["warm_plan"] = plans[0], statistics.median(plans[1:])
    row["peak"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(json.dumps(row))


def _run(spec: dict[str, Any]) -> dict[str, float]:
    out = subprocess.run(
        [sys.executable, __file__, "--child", json.dumps(spec)], capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shape", nargs=3, type=int, default=[200, 200, 60], metavar=("NX", "NY", "NZ"))
    parser.add_argument("--obstacles", nargs="+", type=int, default=[40])
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--resolution", type=int, default=128, help="Abstract's voxels along its longest side")
    parser.add_argument("--plan", action="store_true", help="also time a first and a warm plan on each scene")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        _child(args.child)
        return
    shape = tuple(args.shape)
    names = ["tiny", "sphere", *[str(n) for n in args.obstacles]]
    specs: dict[str, dict[str, Any]] = {name: scene_spec(name, shape) for name in names}
    specs["tiny"]["plan"] = False
    for name in names[1:]:
        specs[name]["plan"] = args.plan
    sys.path.insert(0, str(ROOT / "tests"))
    from ompl_scenes import missing_reason, scenes_dir

    if missing_reason(scenes_dir(), ("Abstract",)) is None:
        specs[f"Abstract at {args.resolution}"] = {"ompl": "Abstract", "resolution": args.resolution, "plan": args.plan}
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in specs}
    for _ in range(args.repeat):  # the configurations take turns
        for name, spec in specs.items():
            runs[name].append(_run(spec))
    tiny = statistics.median(r["peak"] for r in runs["tiny"])
    single = statistics.median(r["seconds"] for r in runs["sphere"])
    print(
        f"grid {shape[0]} × {shape[1]} × {shape[2]} over a {ROOM[0]:g} × {ROOM[1]:g} × {ROOM[2]:g} room; medians of {args.repeat}\n"
    )
    plans = " first plan s | warm plan s |" if args.plan else ""
    print(
        f"| scene | voxels | build s | ÷ single sphere | s per M voxels | peak above the tiny run, B/voxel |{plans}\n"
        f"|---|---|---|---|---|---|{'---|---|' if args.plan else ''}"
    )
    for name, found in runs.items():
        if name == "tiny":
            continue
        seconds = statistics.median(r["seconds"] for r in found)
        voxels = found[0]["voxels"]
        above = (statistics.median(r["peak"] for r in found) - tiny) / voxels
        label = {"sphere": "1 sphere"}.get(name, f"{name} boxes and spheres" if name.isdigit() else name)
        timed = (
            f" {statistics.median(r['first_plan'] for r in found):.2f} | {statistics.median(r['warm_plan'] for r in found):.3f} |"
            if args.plan
            else ""
        )
        print(
            f"| {label} | {voxels / 1e6:.2f}M | {seconds:.2f} | {seconds / single:.2f} | {seconds / voxels * 1e6:.2f} | {above:.0f} |{timed}"
        )


if __name__ == "__main__":
    main()
