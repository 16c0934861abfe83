"""Every path a fixed set of plans returns, to the last digit: run it before and after a change that must not move a path.

Run from the repository root: ``.venv/bin/python bench/path_digest.py [--out FILE] [--resolution 64]``, then compare
two outputs with ``diff``. For each scene — OMPL.app's six at 64 voxels (or ``--resolution``) (when the scenes folder is
there, see ``tests/ompl_scenes.py``), the four generated scenes and the demo — and each plan
(zone, skeleton and shortest modes, for a point and for a ball), it prints the length and the
minimum clearance with ``repr`` (every digit of the float) and a SHA-256 of the path's
vertices, the voxel path's and the zone fraction. Timings are left out: only what a plan returns.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from ompl_scenes import env_scene, load_scenes, missing_reason, scenes_dir  # noqa: E402 - tests/ is put on the path above

from rfvol.errors import RfvolError  # noqa: E402
from rfvol.planner import Planner  # noqa: E402
from rfvol.scene_file import load_scene  # noqa: E402

GENERATED = ("rooms", "bug_trap", "twisty_passage", "office", "demo")


def _digest(values: Any) -> str:
    return hashlib.sha256(np.ascontiguousarray(np.asarray(values, dtype=np.float64)).tobytes()).hexdigest()[:16]


def _plans(name: str, planner: Planner, start: Any, goal: Any, ball: float) -> list[str]:
    lines = []
    for mode in ("zone", "skeleton", "shortest"):
        for radius in (0.0, ball):
            label = f"{name} {mode} r={radius!r}"
            try:
                result = planner.plan(start, goal, radius=radius, mode=mode)
            except RfvolError as exc:
                lines.append(f"{label}: {type(exc).__name__}: {exc.message}")
                continue
            lines.append(
                f"{label}: length {result.length!r} clearance {result.min_clearance!r} zone {result.zone_fraction!r} "
                f"path {_digest(result.path)} voxels {_digest(result.voxel_path)}"
            )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="write the lines here as well")
    parser.add_argument("--resolution", type=int, default=64, help="voxels along the OMPL.app scenes' longest side")
    args = parser.parse_args()
    lines: list[str] = []
    folder = scenes_dir()
    if missing_reason(folder) is None:
        for name, entry in sorted(load_scenes(folder).items()):
            planner = Planner(env_scene(entry, args.resolution))
            lines += _plans(name, planner, entry["start"], entry["goal"], float(entry["ball_radius"]))
    else:
        lines.append(f"# OMPL.app scenes skipped: {missing_reason(folder)}")
    for name in GENERATED:
        path = ROOT / "meshes" / f"{name}.json"
        query = json.loads(path.read_text())["query"]
        planner = Planner(load_scene(path))
        lines += _plans(name, planner, query["start"], query["goal"], float(query.get("radius", 0.0)) or 0.1)
    text = "\n".join(lines) + "\n"
    sys.stdout.write(text)
    if args.out is not None:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
