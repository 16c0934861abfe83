"""rfvol against OMPL and a grid A* on OMPL.app's six 3-D scenes: length, clearance, time, memory.

Run from the repository root (needs the ``bench`` extra for the figures)::

    .venv/bin/python bench/compare.py [--resolutions 64 128] [--scenes Home ...] [--repeat 3] [--ompl 5]

The scenes are not part of the project (OMPL.app's licence forbids redistributing them): they
are read from the folder ``RFVOL_OMPL_SCENES`` names, else ``../shared/scenes/ompl`` beside the
repository (``tests/ompl_scenes.py``); ``bench/convert_ompl.py`` makes one from an OMPL.app
checkout. For each scene there (bounds, start, goal, the bottleneck radius estimate ``r*``)
that ``bench/ompl_results.json`` has OMPL 2.0.1's stored 5 s medians for (with the ball radius
they were measured at, ``ball_radius``, about r*/2), and each resolution (voxels along the
longest side), in a fresh process:

- rfvol in modes ``zone`` (default α; also with ``bottleneck_fraction`` 0.9, and with
  ``suboptimality`` 0.5), ``skeleton`` and ``shortest``, for a point and for a ball of ``ball_radius``;
- ``shortest`` with the radius set to OMPL's largest median clearance for that robot: the
  shortest path that keeps every OMPL result's clearance (the dominance setting);
- the grid A* peer: the 26-connected least-length path over the voxels a ball fits in
  (``d ≥ r + h·√3/2`` from the same distance grid), without shortcuts — what a hand-rolled grid
  planner returns;
- OMPL: its stored medians (RRTConnect, RRT*, BIT*, PRM* with path simplification), or with
  ``--ompl SECONDS`` (needs ``pip install ompl``) RRTConnect, RRT* and BIT* run live in the same
  command, their simplified paths certified and measured by the same checker.

Every returned path is certified free for its radius (mesh and bounds) by the independent checker
(trimesh distances, ``tests/checker.py``), which also measures its minimum clearance to the mesh —
the measure of ``r*`` and of OMPL's figures, whose bounds confine the robot's centre only; rfvol
keeps the whole ball inside the bounds, which on cubicles caps its clearance below ``r*``.
Cold = scene build + first plan (after the kernels are compiled and open3d is imported, as the service does at
start-up); warm = median of ``--repeat`` plans on the built scene; memory =
the process's peak resident set above what it held before the build, per voxel. Writes
``docs/benchmarks/compare.md`` and two figures there, and prints the summary table.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import resource
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "benchmarks"
SETTINGS: dict[str, dict[str, Any]] = {
    "zone": {"mode": "zone"},
    "zone f=0.9": {"mode": "zone", "bottleneck_fraction": 0.9},
    "zone ε=0.5": {"mode": "zone", "suboptimality": 0.5},
    "skeleton": {"mode": "skeleton"},
    "shortest": {"mode": "shortest"},
    "grid A*": {"mode": "shortest", "smooth": False},
}
"""Rows per robot: rfvol's modes (``f``: ``bottleneck_fraction``, ``ε``: ``suboptimality``) and the grid A* peer."""
UNBOUNDED = np.array([[-np.inf] * 3, [np.inf] * 3])
COMMAND = "python bench/compare.py"


def _peak_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux reports KiB


def _run_scene(entry: dict[str, Any], resolution: int, repeat: int) -> dict[str, Any]:
    """One scene at one resolution, in a fresh process: every rfvol row and the grid A* rows."""
    sys.path.insert(0, str(ROOT / "tests"))
    from checker import check_path, sampled_min_clearance

    from rfvol.errors import NoPathError, PointBlockedError
    from rfvol.mesh_io import load_mesh
    from rfvol.planner import Planner
    from rfvol.scene import Obstacle, Scene

    mesh = load_mesh(entry["mesh_path"])
    import trimesh

    world = [trimesh.Trimesh(vertices=np.asarray(mesh.vertices), faces=np.asarray(mesh.faces), process=False)]
    obstacle = Obstacle(
        id="env",
        vertices=np.asarray(mesh.vertices),
        faces=np.asarray(mesh.faces),
        transform=np.eye(4),
        watertight=bool(mesh.is_watertight),
        source=entry["mesh"],
    )
    bounds = np.asarray(entry["bounds"], dtype=float)
    scene = Scene(bounds=bounds, resolution=resolution, obstacles=(obstacle,))
    from rfvol.kernels import warm_up

    warm_up()  # the compiled code and open3d's import are not the scene's memory or time (the service warms up alike)
    check_path(np.array([entry["start"], entry["start"]]), world, bounds, 0.0)  # nor the checker's tree
    before = _peak_bytes()
    started = time.perf_counter()
    planner = Planner(scene)
    build = time.perf_counter() - started
    start, goal = entry["start"], entry["goal"]
    rows = []
    cold = None
    for robot, radius in (("point", 0.0), ("ball", float(entry["ball_radius"]))):
        found = [
            r["median_min_clearance_simplified"]
            for r in entry[f"ompl_5s_{robot}"].values()
            if r.get("median_min_clearance_simplified")
        ]
        rows_settings = dict(SETTINGS)
        if found:  # the dominance setting: the shortest path that keeps OMPL's largest clearance
            rows_settings["shortest at OMPL's clearance"] = {"mode": "shortest", "radius": max(radius, *found)}
        for mode, options in rows_settings.items():
            settings = {"radius": radius, **options}
            row: dict[str, Any] = {
                "scene": entry["name"],
                "robot": robot,
                "radius": radius,
                "mode": mode,
                "resolution": resolution,
            }
            try:
                started = time.perf_counter()
                result = planner.plan(start, goal, **settings)
                first = time.perf_counter() - started
            except (NoPathError, PointBlockedError) as error:
                row.update(found=False, reason=str(error).split(":")[0])
                rows.append(row)
                continue
            if cold is None:
                cold = build + first
            warm = []
            for _ in range(repeat):
                started = time.perf_counter()
                planner.plan(start, goal, **settings)
                warm.append(time.perf_counter() - started)
            spacing = planner.grid.pitch / 8
            check_path(result.path, world, bounds, radius)  # raises if any segment collides
            clearance = sampled_min_clearance(result.path, world, UNBOUNDED, spacing)
            row.update(
                found=True,
                length=result.length,
                clearance=clearance,
                clearance_ratio=clearance / entry["bottleneck_radius_estimate"],
                warm=statistics.median(warm),
                first=first,
                waypoints=len(result.path),
            )
            rows.append(row)
    peak = _peak_bytes() - before
    return {
        "scene": entry["name"],
        "resolution": resolution,
        "shape": list(planner.grid.shape),
        "voxels": planner.grid.size,
        "triangles": len(mesh.faces),
        "build": build,
        "cold": cold if cold is not None else math.nan,
        "bytes_per_voxel": peak / planner.grid.size,
        "rows": rows,
    }


def _in_child(work: Any, *args: Any) -> Any:
    context = multiprocessing.get_context("spawn")  # a fresh process: its own peak memory
    with context.Pool(1) as pool:
        return pool.apply(work, args)


OMPL_PLANNERS = ("RRTConnect", "RRTstar", "BITstar")
"""PRM* is left out: its Python termination conditions deadlock in OMPL 2.0.1's bindings."""


def _run_ompl(entry: dict[str, Any], seconds: float, seeds: int) -> dict[str, dict[str, Any]]:
    """OMPL 2.0.1 on one scene, in a fresh process: {'point'|'ball': {planner: medians}}.

    Motions are checked at states ``s`` = 0.2% of the space's extent apart, and a state is valid
    when its exact distance to the mesh (open3d) exceeds the robot's radius plus ``s/2``: the
    balls of consecutive checked states then cover the motion, so no motion passes through the
    open surfaces between checks (with ``d > r`` alone a point robot crosses any wall). Paths
    are simplified, then certified and measured by the independent checker like rfvol's.
    """
    sys.path.insert(0, str(ROOT / "tests"))
    import trimesh
    from checker import check_path, sampled_min_clearance
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    from rfvol.distance import MeshDistance
    from rfvol.mesh_io import load_mesh

    ou.setLogLevel(ou.LOG_ERROR)
    ou.RNG.setSeed(1)  # once, before any sampling (OMPL refuses later seeds); the trials then follow on
    mesh = load_mesh(entry["mesh_path"])
    distance = MeshDistance(np.asarray(mesh.vertices), np.asarray(mesh.faces), watertight=False)
    world = [trimesh.Trimesh(vertices=np.asarray(mesh.vertices), faces=np.asarray(mesh.faces), process=False)]
    bounds = np.asarray(entry["bounds"], dtype=float)
    spacing = float(np.linalg.norm(bounds[1] - bounds[0])) / 4000
    out: dict[str, dict[str, Any]] = {}
    for robot, radius in (("point", 0.0), ("ball", float(entry["ball_radius"]))):
        out[robot] = {}
        for name in OMPL_PLANNERS:
            lengths, clearances, times, collided = [], [], [], 0
            for _ in range(seeds):
                space = ob.RealVectorStateSpace(3)
                box = ob.RealVectorBounds(3)
                for k in range(3):
                    box.setLow(k, float(bounds[0, k]))
                    box.setHigh(k, float(bounds[1, k]))
                space.setBounds(box)
                setup = og.SimpleSetup(space)

                margin = radius + 0.001 * space.getMaximumExtent()

                def valid(state: Any, margin: float = margin) -> bool:
                    point = np.array([[state[0], state[1], state[2]]])
                    return bool(distance.distance(point)[0] > margin)  # a plain bool: a numpy bool crashes OMPL

                setup.setStateValidityChecker(valid)
                info = setup.getSpaceInformation()
                info.setStateValidityCheckingResolution(0.002)
                start, goal = space.allocState(), space.allocState()
                for k in range(3):
                    start[k], goal[k] = entry["start"][k], entry["goal"][k]
                setup.setStartAndGoalStates(start, goal)
                setup.setPlanner(getattr(og, name)(info))
                started = time.perf_counter()
                solved = setup.solve(seconds)
                elapsed = time.perf_counter() - started
                if not solved or not setup.haveExactSolutionPath():
                    continue
                setup.simplifySolution()
                path = setup.getSolutionPath()
                points = np.array([[path.getState(i)[k] for k in range(3)] for i in range(path.getStateCount())])
                try:
                    check_path(points, world, bounds, radius)
                except AssertionError:
                    collided += 1
                lengths.append(float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum()))
                clearances.append(sampled_min_clearance(points, world, UNBOUNDED, spacing))
                times.append(elapsed)
            success = f"{len(lengths)}/{seeds}" + (f", {collided} fail the checker" if collided else "")
            out[robot][name] = {
                "median_length_simplified": statistics.median(lengths) if lengths else None,
                "median_min_clearance_simplified": statistics.median(clearances) if clearances else None,
                "median_solve_s": statistics.median(times) if times else None,
                "success": success,
            }
    return out


def _best_ball(entry: dict[str, Any]) -> tuple[str, float, float] | None:
    """OMPL's shortest 5 s ball median: (planner, length, clearance), or None if none succeeded."""
    found = [
        (name, r["median_length_simplified"], r["median_min_clearance_simplified"])
        for name, r in entry["ompl_5s_ball"].items()
        if r.get("median_length_simplified") is not None
    ]
    return min(found, key=lambda item: item[1]) if found else None


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def _tables(entries: dict[str, dict[str, Any]], runs: list[dict[str, Any]]) -> tuple[str, str]:
    """The full table (every row) and the summary (the targets of the comparison)."""
    full = [
        "| scene | voxels | robot | planner | length | clearance | ÷ r* | length ÷ OMPL ball | cold s | warm s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for run in runs:
        entry = entries[run["scene"]]
        best = _best_ball(entry)
        shape = "×".join(map(str, run["shape"]))
        for row in run["rows"]:
            name = f"rfvol {row['mode']}" if row["mode"] != "grid A*" else "grid A*"
            if not row["found"]:
                full.append(
                    f"| {run['scene']} | {shape} | {row['robot']} | {name} | no path ({row['reason']}) | | | | | |"
                )
                continue
            ratio = row["length"] / best[1] if best else None
            cold = run["build"] + row["first"]
            full.append(
                f"| {run['scene']} | {shape} | {row['robot']} | {name} | {row['length']:.1f} | {row['clearance']:.3g} | "
                f"{row['clearance_ratio']:.2f} | {_fmt(ratio)} | {cold:.2f} | {row['warm']:.3f} |"
            )
    for name, entry in entries.items():
        for robot in ("point", "ball"):
            for planner, result in entry[f"ompl_5s_{robot}"].items():
                length = result.get("median_length_simplified")
                if length is None:
                    full.append(
                        f"| {name} | — | {robot} | OMPL {planner} | none in the budget ({result['success']}) | | | | | |"
                    )
                    continue
                clearance = result["median_min_clearance_simplified"]
                best = _best_ball(entry)
                full.append(
                    f"| {name} | — | {robot} | OMPL {planner} ({result['success']}) | {length:.1f} | {clearance:.3g} | "
                    f"{clearance / entry['bottleneck_radius_estimate']:.2f} | {_fmt(length / best[1] if best else None)} | "
                    f"{result['median_solve_s']:.2f} | |"
                )
    summary = [
        "| scene | voxels | zone point: clr ÷ r* | zone ball: clr ÷ r* | zone ball: len ÷ OMPL | zone f=0.9 point: clr ÷ r* | "
        "zone f=0.9 ball: len ÷ OMPL | shortest ball: len ÷ OMPL | cold s | warm s (zone point) | warm s (zone ε=0.5) | bytes / voxel |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for run in runs:
        entry = entries[run["scene"]]
        best = _best_ball(entry)
        rows = {(r["robot"], r["mode"]): r for r in run["rows"]}

        def value(robot: str, mode: str, key: str, rows: dict[Any, dict[str, Any]] = rows) -> float | None:
            row = rows.get((robot, mode))
            return row[key] if row is not None and row["found"] else None

        def vs_ompl(robot: str, mode: str, best: tuple[str, float, float] | None = best) -> float | None:
            length = value(robot, mode, "length")
            return length / best[1] if length is not None and best else None

        summary.append(
            f"| {run['scene']} | {'×'.join(map(str, run['shape']))} | {_fmt(value('point', 'zone', 'clearance_ratio'))} | "
            f"{_fmt(value('ball', 'zone', 'clearance_ratio'))} | {_fmt(vs_ompl('ball', 'zone'))} | "
            f"{_fmt(value('point', 'zone f=0.9', 'clearance_ratio'))} | {_fmt(vs_ompl('ball', 'zone f=0.9'))} | "
            f"{_fmt(vs_ompl('ball', 'shortest'))} | {_fmt(run['cold'])} | {_fmt(value('point', 'zone', 'warm'), 3)} | "
            f"{_fmt(value('point', 'zone ε=0.5', 'warm'), 3)} | {run['bytes_per_voxel']:.0f} |"
        )
    summary += _dominance(entries, runs)
    return "\n".join(full), "\n".join(summary)


def _dominance(entries: dict[str, dict[str, Any]], runs: list[dict[str, Any]]) -> list[str]:
    """The summary's closing table: for each OMPL result, the rfvol path that dominates it, if any."""
    summary = [
        "",
        "Dominance: for each OMPL result, an rfvol path (same robot) no longer and with no less clearance:",
        "",
    ]
    summary += [
        "| scene | robot | OMPL planner | OMPL length, clearance | rfvol path that dominates it |",
        "|---|---|---|---|---|",
    ]
    for name, entry in entries.items():
        for robot in ("point", "ball"):
            for planner, result in entry[f"ompl_5s_{robot}"].items():
                length = result.get("median_length_simplified")
                if length is None:
                    continue
                clearance = result["median_min_clearance_simplified"]
                beating = [
                    (row["length"], run, row)
                    for run in runs
                    if run["scene"] == name
                    for row in run["rows"]
                    if row["robot"] == robot
                    and row["found"]
                    and row["mode"] != "grid A*"
                    and row["length"] <= length
                    and row["clearance"] >= clearance
                ]
                if beating:
                    _, run, row = min(beating, key=lambda item: item[0])
                    found = f"{row['mode']} at {'×'.join(map(str, run['shape']))}: {row['length']:.1f}, {row['clearance']:.3g}"
                else:
                    found = "none"
                summary.append(f"| {name} | {robot} | {planner} | {length:.1f}, {clearance:.3g} | {found} |")
    return summary


def _figures(entries: dict[str, dict[str, Any]], runs: list[dict[str, Any]], out: Path) -> list[str]:
    """Length against clearance per scene, and time against voxels; returns the file names written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(run["scene"] for run in runs))
    columns = min(3, len(names))
    rows = math.ceil(len(names) / columns)
    figure, axes = plt.subplots(rows, columns, figsize=(5 * columns, 4 * rows), squeeze=False)
    for ax, name in zip(axes.flat, names, strict=False):
        entry = entries[name]
        for robot, marker in (("point", "o"), ("ball", "s")):
            for planner, result in entry[f"ompl_5s_{robot}"].items():
                if result.get("median_length_simplified") is not None:
                    ax.scatter(
                        result["median_min_clearance_simplified"],
                        result["median_length_simplified"],
                        marker=marker,
                        color="grey",
                    )
                    ax.annotate(
                        planner,
                        (result["median_min_clearance_simplified"], result["median_length_simplified"]),
                        fontsize=6,
                        color="grey",
                    )
            for run in runs:
                if run["scene"] != name:
                    continue
                for row in run["rows"]:
                    if row["robot"] == robot and row["found"]:
                        ax.scatter(
                            row["clearance"],
                            row["length"],
                            marker=marker,
                            color="C0" if row["mode"] != "grid A*" else "C3",
                        )
                        ax.annotate(f"{row['mode']} {run['resolution']}", (row["clearance"], row["length"]), fontsize=6)
        ax.axvline(entry["bottleneck_radius_estimate"], color="green", linestyle=":", linewidth=1)
        ax.set_title(f"{name} (r* = {entry['bottleneck_radius_estimate']:g}; ○ point, □ ball)")
        ax.set_xlabel("minimum clearance")
        ax.set_ylabel("path length")
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    figure.suptitle("rfvol (blue), grid A* (red), OMPL 5 s medians (grey)")
    figure.tight_layout()
    figure.savefig(out / "length_vs_clearance.png", dpi=110)
    plt.close(figure)

    figure, ax = plt.subplots(figsize=(6, 4))
    voxels = [run["voxels"] for run in runs]
    ax.scatter(voxels, [run["build"] for run in runs], label="build")
    warm = [
        statistics.median([r["warm"] for r in run["rows"] if r["found"] and r["mode"] == "zone"] or [math.nan])
        for run in runs
    ]
    ax.scatter(voxels, warm, label="warm plan (zone)")
    for run in runs:
        ax.annotate(run["scene"], (run["voxels"], run["build"]), fontsize=6)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("voxels")
    ax.set_ylabel("seconds")
    ax.legend()
    figure.tight_layout()
    figure.savefig(out / "time_vs_voxels.png", dpi=110)
    plt.close(figure)
    return ["length_vs_clearance.png", "time_vs_voxels.png"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolutions", nargs="+", type=int, default=[64, 128])
    parser.add_argument(
        "--scenes", nargs="+", default=None, help="scene names (default: those with stored OMPL results)"
    )
    parser.add_argument(
        "--refine",
        nargs="*",
        default=["bugtrap:192", "Home:192", "Abstract:192"],
        help="extra SCENE:RESOLUTION runs (narrow gaps)",
    )
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument(
        "--ompl", type=float, default=0.0, help="run OMPL live with this budget in seconds (0: its stored figures)"
    )
    parser.add_argument("--ompl-seeds", type=int, default=1)
    parser.add_argument("--no-figures", action="store_true")
    parser.add_argument("--out", type=Path, default=OUT, help="folder for the tables and figures")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT / "tests"))
    from ompl_scenes import load_results, load_scenes

    try:
        scenes = load_scenes()
    except FileNotFoundError as error:
        parser.error(str(error))
    results = load_results()
    # a scene's stored OMPL results, and the ball radius they were measured at, over its folder's entry
    entries = {name: {**scene, **results.get(name, {})} for name, scene in scenes.items()}
    names = args.scenes or [name for name in scenes if name in results]
    unknown = sorted(set(names) - set(entries))
    if unknown:
        parser.error(f"unknown scenes {unknown}; known: {sorted(entries)}")
    unmeasured = [name for name in names if name not in results]
    if unmeasured and args.ompl <= 0:
        parser.error(f"bench/ompl_results.json has no OMPL results for {unmeasured}: run OMPL live with --ompl SECONDS")
    jobs = [(name, resolution) for name in names for resolution in args.resolutions]
    for item in args.refine:
        name, _, resolution = item.partition(":")
        if name in names:
            jobs.append((name, int(resolution)))
    source = "stored 5 s medians of `bench/ompl_results.json` (OMPL 2.0.1, 5 seeds, path simplification), not rerun"
    if args.ompl > 0:
        for name in names:
            started = time.perf_counter()
            live = _in_child(_run_ompl, entries[name], args.ompl, args.ompl_seeds)
            entries[name] = {**entries[name], "ompl_5s_point": live["point"], "ompl_5s_ball": live["ball"]}
            print(f"OMPL on {name}: {time.perf_counter() - started:.1f} s", file=sys.stderr)
        source = (
            f"run live here: OMPL 2.0.1, {args.ompl:g} s budget, {args.ompl_seeds} seed(s), path simplification, "
            "validity from open3d distances; medians, their paths measured by the same checker"
        )
    runs = []
    for name, resolution in jobs:
        started = time.perf_counter()
        run = _in_child(_run_scene, entries[name], resolution, args.repeat)
        runs.append(run)
        print(f"{name} at {'×'.join(map(str, run['shape']))}: {time.perf_counter() - started:.1f} s", file=sys.stderr)
    full, summary = _tables({n: entries[n] for n in names}, runs)
    args.out.mkdir(parents=True, exist_ok=True)
    command = " ".join([COMMAND, *sys.argv[1:]])
    figures = [] if args.no_figures else _figures({n: entries[n] for n in names}, runs, args.out)
    text = [
        "# rfvol against OMPL and a grid A* on OMPL.app's scenes",
        "",
        f"Made by `{command}` on {multiprocessing.cpu_count()} cores. OMPL figures: {source}.",
        "Clearances are measured by the independent checker along every returned path.",
        "",
        "## Summary",
        "",
        summary,
        "",
        "## Every row",
        "",
        full,
        "",
        *[f"![{name}]({name})" for name in figures],
        "",
    ]
    (args.out / "compare.md").write_text("\n".join(text))
    (args.out / "compare.json").write_text(json.dumps(runs, indent=1))
    print(summary)


if __name__ == "__main__":
    main()
