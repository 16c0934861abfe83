"""A scene build on Dask with one and two single-threaded worker processes, against the threaded build here.

Run from the repository root: ``.venv/bin/python bench/dask_build.py [--shape 382 382 115] [--obstacles 40]
[--repeat 2]``.

The scene is scale_up's room of N boxes and spheres (``bench/scale_up.py``; 16.8M voxels by default).
Each round builds it three ways, taking turns: here (``SceneFields`` on the kernels' two threads),
and on a ``distributed.LocalCluster`` of one and of two worker processes with one thread each,
started before the round (the clusters' start and a warm-up build on a small grid, which loads the
kernels in each worker, are not timed). Every remote build is checked equal, block for block and
bit for bit, to the one here. It prints the median seconds of each and the ratios the issue asks
about: two workers against one, and two workers against the build here.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from distributed import Client, LocalCluster

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

from scale_up import scene_spec  # noqa: E402

from rfvol.field import SceneFields  # noqa: E402
from rfvol.grid import Grid  # noqa: E402
from rfvol.kernels import warm_up  # noqa: E402
from rfvol.scene_file import scene_from_dict  # noqa: E402


def _build(grid: Grid, obstacles: tuple, client: Client | None) -> tuple[float, SceneFields]:
    started = time.perf_counter()
    fields = SceneFields(grid, obstacles, executor=client)
    return time.perf_counter() - started, fields


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shape", nargs=3, type=int, default=[382, 382, 115], metavar=("NX", "NY", "NZ"))
    parser.add_argument("--obstacles", type=int, default=40)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    spec = scene_spec(str(args.obstacles), tuple(args.shape))
    obstacles = scene_from_dict(spec).obstacles
    grid = Grid.from_bounds(np.array(spec["bounds"], dtype=float), pitch=spec["pitch"])
    small = Grid.from_bounds(np.array(spec["bounds"], dtype=float), pitch=spec["pitch"] * 4)
    warm_up()
    seconds: dict[str, list[float]] = {"here, 2 threads": [], "Dask, 1 worker": [], "Dask, 2 workers": []}
    for _ in range(args.repeat):
        elapsed, here = _build(grid, obstacles, None)
        seconds["here, 2 threads"].append(elapsed)
        for workers in (1, 2):
            with (
                LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0"
                ) as cluster,
                Client(cluster) as client,
            ):
                _build(small, obstacles, client)  # each worker loads the kernels and open3d
                elapsed, remote = _build(grid, obstacles, client)
            seconds[f"Dask, {workers} worker{'s' if workers > 1 else ''}"].append(elapsed)
            for oid in here.ids:
                if not np.array_equal(here.fields[oid].values, remote.fields[oid].values):
                    raise SystemExit(f"the build on {workers} worker(s) differs from the one here at {oid}")
    median = {name: statistics.median(values) for name, values in seconds.items()}
    print(
        f"{args.obstacles} obstacles on {' x '.join(map(str, grid.shape))} = {grid.size / 1e6:.2f}M voxels, "
        f"medians of {args.repeat}; every remote build equal to the one here bit for bit"
    )
    print("| build | seconds |")
    print("|---|---|")
    for name, value in median.items():
        print(f"| {name} | {value:.2f} |")
    one, two, here_s = median["Dask, 1 worker"], median["Dask, 2 workers"], median["here, 2 threads"]
    print(f"2 workers vs 1: {one / two:.2f}x faster; 2 workers vs here: {two / here_s:.2f} of the time")


if __name__ == "__main__":
    main()
