"""Per-step latency of a simulated run: obstacles on trajectories, replanning every step.

Run from the repository root: ``.venv/bin/python bench/simulation.py [RESOLUTION] [--steps N]``
(scene ``meshes/moving.json``). Prints, per step, the time to derive the step's planner from the
previous one, a full build of the same step for comparison, and the plan; then medians.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time
from pathlib import Path

from rfvol.planner import Planner
from rfvol.scene_file import load_scene
from rfvol.simulation import simulate, trajectories_from_spec

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("resolution", nargs="?", type=int, default=96)
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument(
        "--band", type=float, default=4.0, help="obstacles exact within this band of where they decide (0: everywhere)"
    )
    args = parser.parse_args()
    path = ROOT / "meshes" / "moving.json"
    spec = json.loads(path.read_text())
    planner = Planner(dataclasses.replace(load_scene(path), resolution=args.resolution), band=args.band or None)
    trajectories = trajectories_from_spec(spec["trajectories"], planner.scene)
    query = spec["query"]
    first = planner.plan(query["start"], query["goal"], radius=query["radius"])
    speed = first.length / args.steps
    print(f"{'×'.join(map(str, planner.grid.shape))} voxels, {args.steps} steps, speed {speed:.3g}, band {args.band:g}")
    print("| step | update s | full build s | plan s | length | clearance |")
    print("|---|---|---|---|---|---|")
    updates, builds, plans = [], [], []
    for step in simulate(
        planner,
        trajectories,
        start=query["start"],
        goal=query["goal"],
        steps=args.steps,
        speed=speed,
        radius=query["radius"],
    ):
        began = time.perf_counter()
        Planner(step.planner.scene, band=args.band or None)
        build = time.perf_counter() - began
        result = step.result
        figures = (
            f"{result.length:.2f} | {result.min_clearance:.3f}" if result is not None else f"{step.error.kind} | –"
        )  # type: ignore[union-attr]
        print(f"| {step.index} | {step.update_seconds:.3f} | {build:.3f} | {step.plan_seconds:.3f} | {figures} |")
        if step.index > 0:
            updates.append(step.update_seconds)
            builds.append(build)
        plans.append(step.plan_seconds)
    if updates:
        print(
            f"medians: update {statistics.median(updates):.3f} s, full build {statistics.median(builds):.3f} s "
            f"(update ÷ build {statistics.median(updates) / statistics.median(builds):.2f}), plan {statistics.median(plans):.3f} s"
        )


if __name__ == "__main__":
    main()
