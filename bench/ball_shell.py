"""The ball at the geometric limit: plans with the certified shell against plans without it.

Run from the repository root: ``.venv/bin/python bench/ball_shell.py [--rows] [--resolution 128]``.

Without ``--rows``: the slot scene of ``tests/scenes.py`` (``narrow_slot_scene``: a wall across a 10 × 6 × 2
room with a slot 0.8 wide, so a ball of up to 0.4 fits, and a way round 2 longer; h = 0.2), with
the slot's middle on a row of voxel centres, h/4 off it and h/2 off it. For each radius it plans
from one side to the other in ``shortest`` mode and in ``skeleton`` mode without and with the
clearance term, with the shell and without, and prints the route taken (``slot``, ``round`` or
``none``), each path certified by the independent checker.

``--rows``: every row that ``bench/compare.py`` plans against OMPL on each OMPL.app scene (its
settings, for a point and for OMPL's ball), once with the shell and once without, taking turns
which goes first; it prints each row's length and minimum clearance both ways and the time of the
plan, then the medians and extremes of the ratios (with / without).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests"))

from checker import check_path, world_meshes  # noqa: E402
from ompl_scenes import env_scene, load_scenes, missing_reason, scenes_dir  # noqa: E402
from scenes import narrow_slot_scene  # noqa: E402

from rfvol.errors import NoPathError  # noqa: E402
from rfvol.kernels import warm_up  # noqa: E402
from rfvol.planner import Planner  # noqa: E402

RADII = (0.1, 0.2, 0.25, 0.3, 0.33, 0.35, 0.37, 0.38, 0.39)
MODES: dict[str, dict[str, Any]] = {
    "shortest": {"mode": "shortest"},
    "skeleton, no clearance term": {"mode": "skeleton", "clearance_weight": 0.0},
    "skeleton": {"mode": "skeleton"},
}


def _slot(middle: float) -> Planner:
    return Planner(narrow_slot_scene(middle))


def _sweep() -> None:
    print("| slot's middle | mode | shell | " + " | ".join(f"r = {r}" for r in RADII) + " |")
    print("|---|---|---|" + "---|" * len(RADII))
    for offset, label in ((0.0, "on a row of centres"), (0.05, "h/4 off"), (0.1, "h/2 off")):
        middle = 2.5 + offset
        planner = _slot(middle)
        meshes = world_meshes(planner)
        for mode, options in MODES.items():
            for shell in (True, False):
                cells = []
                for radius in RADII:
                    try:
                        result = planner.plan(
                            [1, middle, 1], [9, middle, 1], radius=radius, certified_shell=shell, **options
                        )
                    except NoPathError:
                        cells.append("none")
                        continue
                    check_path(result.path, meshes, planner.scene.bounds, radius)
                    cells.append("slot" if result.length < 8.5 else "round")
                print(
                    f"| {label} | {mode} | {'with' if shell else 'without'} | " + " | ".join(cells) + " |", flush=True
                )


def _rows(resolution: int) -> None:
    from compare import SETTINGS
    from ompl_scenes import load_results

    results = load_results()
    ratios: dict[str, list[float]] = {"length": [], "clearance": [], "time": []}
    print("| scene | robot | setting | length with / without | min clearance with / without | plan s with / without |")
    print("|---|---|---|---|---|---|")
    turn = 0
    for name, entry in load_scenes().items():
        planner = Planner(env_scene(entry, resolution))
        for robot, radius in (("point", 0.0), ("ball", float(results[name]["ball_radius"]))):
            for setting, options in SETTINGS.items():
                answers: dict[bool, Any] = {}
                order = (True, False) if turn % 2 == 0 else (False, True)
                turn += 1
                for shell in order:
                    started = time.perf_counter()
                    try:
                        result = planner.plan(
                            entry["start"], entry["goal"], radius=radius, certified_shell=shell, **options
                        )
                        answers[shell] = (result, time.perf_counter() - started)
                    except NoPathError:
                        answers[shell] = None
                cells = []
                for shell in (True, False):
                    found = answers[shell]
                    cells.append("none" if found is None else f"{found[0].length:.5g}")
                clear = ["none" if answers[s] is None else f"{answers[s][0].min_clearance:.4g}" for s in (True, False)]
                times = ["—" if answers[s] is None else f"{answers[s][1]:.3f}" for s in (True, False)]
                if answers[True] is not None and answers[False] is not None:
                    (a, ta), (b, tb) = answers[True], answers[False]
                    ratios["length"].append(a.length / b.length)
                    if b.min_clearance > 0:
                        ratios["clearance"].append(a.min_clearance / b.min_clearance)
                    ratios["time"].append(ta / tb)
                print(
                    f"| {name} ({planner.grid.size / 1e6:.2f}M) | {robot} | {setting} | {' / '.join(cells)} |"
                    f" {' / '.join(clear)} | {' / '.join(times)} |",
                    flush=True,
                )
    for what, values in ratios.items():
        print(
            f"{what}, with / without: median {statistics.median(values):.4f}, "
            f"min {min(values):.4f}, max {max(values):.4f} over {len(values)} rows"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", action="store_true", help="every row of bench/compare.py, with and without")
    parser.add_argument("--resolution", type=int, default=128)
    args = parser.parse_args()
    warm_up()
    if not args.rows:
        _sweep()
        return
    reason = missing_reason(scenes_dir())
    if reason is not None:
        sys.exit(reason)
    _rows(args.resolution)


if __name__ == "__main__":
    main()
