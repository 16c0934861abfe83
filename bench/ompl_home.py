"""Plan on OMPL.app's Home scene (bundled in meshes/) and print a table of figures.

Run from the repository root: ``.venv/bin/python bench/ompl_home.py [RESOLUTION ...]``.
Each row: mode, robot radius, length, minimum exact clearance, clearance ÷ r*, length ÷
OMPL's best 5 s ball median, build and plan seconds (median of --repeat plans).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time
from pathlib import Path

from rfvol.planner import Planner
from rfvol.scene import load_scene

ROOT = Path(__file__).resolve().parent.parent
R_STAR = 21.728  # bottleneck radius estimate of the shared OMPL scenes table
BALL = 10.864
OMPL_BALL_LENGTH = 1088.7332  # BIT*, 5 s, median of 5 seeds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("resolution", nargs="*", type=int, default=[128])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    spec = json.loads((ROOT / "meshes" / "ompl_home.json").read_text())
    scene = load_scene(ROOT / "meshes" / "ompl_home.json")
    query = spec["query"]
    print("| voxels | mode | radius | length | clearance | ÷ r* | length ÷ OMPL ball | build s | plan s (median) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for resolution in args.resolution:
        started = time.perf_counter()
        planner = Planner(dataclasses.replace(scene, resolution=resolution))
        build = time.perf_counter() - started
        shape = "×".join(map(str, planner.grid.shape))
        for mode in ("zone", "skeleton", "shortest"):
            for radius in (0.0, BALL):
                times = []
                for _ in range(args.repeat):
                    started = time.perf_counter()
                    result = planner.plan(query["start"], query["goal"], mode=mode, radius=radius)
                    times.append(time.perf_counter() - started)
                print(
                    f"| {shape} | {mode} | {radius:g} | {result.length:.0f} | {result.min_clearance:.2f} | "
                    f"{result.min_clearance / R_STAR:.2f} | {result.length / OMPL_BALL_LENGTH:.2f} | {build:.2f} | "
                    f"{statistics.median(times):.2f} |"
                )


if __name__ == "__main__":
    main()
