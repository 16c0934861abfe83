"""How build and plan time grow with voxels, triangles and obstacles, to size a grid.

Run from the repository root (needs the ``bench`` extra for the figure)::

    .venv/bin/python bench/scaling.py [--voxels 32 64 128 192 256] [--triangles 1280 5120 20480 81920]
                                      [--obstacles 1 5 10 25 50] [--repeat 3]

Three sweeps over a cube of side 10, start and goal at opposite corners:

- voxels: one icosphere of 1280 triangles in the middle, N³ voxels;
- triangles: the same sphere subdivided further, at 64³;
- obstacles: that many small icospheres (320 triangles each) on a jittered lattice, at 64³.

Each row: build seconds (distance fields), the first plan (which also computes the field and the
zone), and the warm plan (median of ``--repeat`` on the built scene). Writes
``docs/benchmarks/scaling.md`` and ``scaling.png``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from rfvol.planner import Planner
from rfvol.scene import Obstacle, Scene

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "benchmarks"
SIDE = 10.0
START, GOAL = [0.5, 0.5, 0.5], [9.5, 9.5, 9.5]
SUBDIVISIONS = {80 * 4**k: k for k in range(1, 8)}
"""Triangles of an icosphere → its subdivision level (1280 → 3)."""


def _sphere(triangles: int, radius: float, centre: Any, oid: str) -> Obstacle:
    mesh = trimesh.creation.icosphere(subdivisions=SUBDIVISIONS[triangles], radius=radius)
    transform = np.eye(4)
    transform[:3, 3] = centre
    return Obstacle(
        id=oid,
        vertices=np.asarray(mesh.vertices),
        faces=np.asarray(mesh.faces),
        transform=transform,
        watertight=True,
        source="icosphere",
    )


def _measure(obstacles: list[Obstacle], resolution: int, repeat: int) -> dict[str, float]:
    scene = Scene(bounds=np.array([[0.0] * 3, [SIDE] * 3]), resolution=resolution, obstacles=tuple(obstacles))
    started = time.perf_counter()
    planner = Planner(scene, max_voxels=300**3)
    build = time.perf_counter() - started
    started = time.perf_counter()
    planner.plan(START, GOAL)
    first = time.perf_counter() - started
    warm = []
    for _ in range(repeat):
        started = time.perf_counter()
        planner.plan(START, GOAL)
        warm.append(time.perf_counter() - started)
    return {"voxels": planner.grid.size, "build": build, "first": first, "warm": statistics.median(warm)}


def _lattice(count: int) -> list[Obstacle]:
    rng = np.random.default_rng(0)
    side = int(np.ceil(count ** (1 / 3)))
    spots = [(i, j, k) for i in range(side) for j in range(side) for k in range(side)][:count]
    spacing = SIDE / (side + 1)
    radius = min(0.8, spacing / 3)
    return [
        _sphere(320, radius, (np.array(spot) + 1) * spacing + rng.uniform(-0.1, 0.1, size=3) * spacing, f"s{n}")
        for n, spot in enumerate(spots)
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--voxels", nargs="*", type=int, default=[32, 64, 128, 192, 256])
    parser.add_argument("--triangles", nargs="*", type=int, default=[1280, 5120, 20480, 81920])
    parser.add_argument("--obstacles", nargs="*", type=int, default=[1, 5, 10, 25, 50])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    unknown = sorted(set(args.triangles) - set(SUBDIVISIONS))
    if unknown:
        parser.error(f"icosphere triangle counts are {sorted(SUBDIVISIONS)}, got {unknown}")
    sweeps: dict[str, list[tuple[int, dict[str, float]]]] = {"voxels": [], "triangles": [], "obstacles": []}
    middle = [SIDE / 2] * 3
    _measure([_sphere(1280, 2.5, middle, "sphere")], 16, 1)  # warm-up: loads open3d and the compiled search
    for n in args.voxels:
        sweeps["voxels"].append((n, _measure([_sphere(1280, 2.5, middle, "sphere")], n, args.repeat)))
        print(f"voxels {n}³ done", file=sys.stderr)
    for n in args.triangles:
        sweeps["triangles"].append((n, _measure([_sphere(n, 2.5, middle, "sphere")], 64, args.repeat)))
        print(f"triangles {n} done", file=sys.stderr)
    for n in args.obstacles:
        sweeps["obstacles"].append((n, _measure(_lattice(n), 64, args.repeat)))
        print(f"obstacles {n} done", file=sys.stderr)

    lines = ["| sweep | value | voxels | build s | first plan s | warm plan s |", "|---|---|---|---|---|---|"]
    for sweep, rows in sweeps.items():
        for value, row in rows:
            shown = f"{value}³" if sweep == "voxels" else str(value)
            lines.append(
                f"| {sweep} | {shown} | {row['voxels']} | {row['build']:.2f} | {row['first']:.2f} | {row['warm']:.3f} |"
            )
    table = "\n".join(lines)
    print(table)
    OUT.mkdir(parents=True, exist_ok=True)
    _figure(sweeps)
    command = " ".join(["python bench/scaling.py", *sys.argv[1:]])
    (OUT / "scaling.md").write_text(
        f"# Build and plan time against voxels, triangles and obstacles\n\nMade by `{command}`.\n\n{table}\n\n![scaling](scaling.png)\n"
    )


def _figure(sweeps: dict[str, list[tuple[int, dict[str, float]]]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 3, figsize=(15, 4))
    labels = {
        "voxels": "voxels",
        "triangles": "triangles (one sphere, 64³)",
        "obstacles": "obstacles (320 triangles each, 64³)",
    }
    for ax, (sweep, rows) in zip(axes, sweeps.items(), strict=True):
        if not rows:
            ax.axis("off")
            continue
        xs = [row["voxels"] if sweep == "voxels" else value for value, row in rows]
        for key in ("build", "first", "warm"):
            ax.plot(
                xs,
                [row[key] for _, row in rows],
                marker="o",
                label={"first": "first plan", "warm": "warm plan"}.get(key, key),
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(labels[sweep])
        ax.set_ylabel("seconds")
        ax.legend()
    figure.tight_layout()
    figure.savefig(OUT / "scaling.png", dpi=110)
    plt.close(figure)


if __name__ == "__main__":
    main()
