"""Move one obstacle and replan, against a full rebuild and plan, on a 10-obstacle scene.

Run from the repository root: ``.venv/bin/python bench/scene_changes.py [RESOLUTION] [--moves N] [--room N]
[--start X Y Z --goal X Y Z] [--warm-up]``.
The scene is a 20 × 20 × 10 box with ten obstacles (icospheres, tori, boxes, cylinders of
about 1k triangles each); RESOLUTION voxels along x (160 gives 160 × 160 × 80 ≈ 2M voxels).
With ``--room N`` it is instead ``bench/scale_up.py``'s 20 × 20 × 6 room of N boxes and spheres
(200 along x gives its 2.4M voxels), planned corner to corner.
Each move translates one obstacle; the update builds ``Planner(scene, previous=...)`` on the same
``--band``, which re-queries the moved obstacle's exact blocks and the blocks others gain, then
plans. Prints medians and the ratio to a full build.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from rfvol.mesh_io import load_mesh, primitive_mesh
from rfvol.planner import Planner
from rfvol.scene import Obstacle, Scene
from rfvol.scene_file import scene_from_dict

ROOT = Path(__file__).resolve().parent.parent
START, GOAL = [1.0, 1.0, 5.0], [19.0, 19.0, 5.0]
PLACES = [
    (4, 4, 5),
    (10, 4, 3),
    (16, 4, 5),
    (4, 10, 5),
    (10, 10, 7),
    (16, 10, 5),
    (4, 16, 5),
    (10, 16, 3),
    (16, 16, 5),
    (13, 7, 5),
]
"""Centres of the ten obstacles."""


def translate(x: float, y: float, z: float) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, 3] = (x, y, z)
    return matrix


def obstacles() -> list[Obstacle]:
    torus = load_mesh(ROOT / "meshes" / "torus.obj")
    shapes = [
        primitive_mesh({"type": "sphere", "radius": 1.5}),
        torus,
        primitive_mesh({"type": "box", "extents": [2.0, 4.0, 6.0]}),
        primitive_mesh({"type": "cylinder", "radius": 1.0, "height": 8.0}),
    ]
    result = []
    for k, place in enumerate(PLACES):
        mesh = shapes[k % len(shapes)]
        result.append(
            Obstacle(
                id=f"o{k}",
                vertices=np.asarray(mesh.vertices),
                faces=np.asarray(mesh.faces),
                transform=translate(*place),
                watertight=bool(mesh.is_watertight),
                source="bench",
            )
        )
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("resolution", nargs="?", type=int, default=160)
    parser.add_argument("--moves", type=int, default=5)
    parser.add_argument("--room", type=int, help="plan in scale_up.py's room of this many obstacles instead")
    parser.add_argument(
        "--band", type=float, default=4.0, help="obstacles exact within this band of where they decide (0: everywhere)"
    )
    parser.add_argument(
        "--warm-up",
        action="store_true",
        help="load every kernel and open3d first, as the service does at start (else the build pays for it)",
    )
    parser.add_argument("--start", nargs=3, type=float, help="plan from here instead")
    parser.add_argument("--goal", nargs=3, type=float, help="and to here")
    args = parser.parse_args()
    start, goal = START, GOAL
    if args.room is not None:
        from scale_up import ROOM, scene_spec  # bench/ is this script's folder, first on the path

        shape = (args.resolution, args.resolution, round(args.resolution * ROOM[2] / ROOM[0]))
        scene = scene_from_dict(scene_spec(str(args.room), shape))
        start, goal = [0.5, 0.5, 0.5], [ROOM[0] - 0.5, ROOM[1] - 0.5, ROOM[2] - 0.5]
    else:
        scene = Scene(
            bounds=np.array([[0, 0, 0], [20, 20, 10]], dtype=float),
            resolution=args.resolution,
            obstacles=tuple(obstacles()),
        )

    start, goal = args.start or start, args.goal or goal
    if args.warm_up:
        from rfvol.kernels import warm_up

        warm_up()
    started = time.perf_counter()
    planner = Planner(scene, band=args.band or None)
    build = time.perf_counter() - started
    started = time.perf_counter()
    planner.plan(start, goal)
    plan = time.perf_counter() - started
    full = build + plan

    updates, replans, stages = [], [], []
    rng = np.random.default_rng(3)
    for move in range(args.moves):
        moving = scene.obstacles[move % len(scene.obstacles)]
        shift = translate(*rng.uniform(-0.5, 0.5, size=3)) @ moving.transform
        scene = scene.with_obstacles([o if o.id != moving.id else o.moved(shift) for o in scene.obstacles])
        started = time.perf_counter()
        planner = Planner(scene, previous=planner, band=args.band or None)
        updates.append(time.perf_counter() - started)
        started = time.perf_counter()
        result = planner.plan(start, goal)
        replans.append(time.perf_counter() - started)
        stages.append(result.timings)
    update, replan = statistics.median(updates), statistics.median(replans)
    faces = sum(len(o.faces) for o in scene.obstacles)
    print(
        f"{len(scene.obstacles)} obstacles, {faces} triangles, {'×'.join(map(str, planner.grid.shape))} = {planner.grid.size} voxels"
    )
    print(f"band {args.band:g}" if args.band else "no band: moved obstacles queried at every voxel")
    print("| step | seconds (median) |")
    print("|---|---|")
    print(f"| full build | {build:.2f} |")
    print(f"| plan on it | {plan:.2f} |")
    print(f"| move one obstacle (Planner(previous=…)) | {update:.2f} |")
    print(f"| replan after the move | {replan:.2f} |")
    print(f"| (move + replan) ÷ (full build + plan) | {(update + replan) / full:.3f} |")
    print(
        "moves (s): "
        + ", ".join(f"{u:.2f}" for u in updates)
        + "; replans (s): "
        + ", ".join(f"{r:.2f}" for r in replans)
    )
    names = [k for k in stages[0] if k != "total"]
    print(
        "replan stages (median s): "
        + ", ".join(f"{k} {statistics.median(t.get(k, 0.0) for t in stages):.3f}" for k in names)
    )


if __name__ == "__main__":
    main()
