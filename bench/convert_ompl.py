"""Convert OMPL.app's 3-D benchmark scenes into the scenes folder the benchmarks and OMPL tests read.

Run from the repository root, on a checkout of OMPL.app (github.com/ompl/omplapp)::

    .venv/bin/python bench/convert_ompl.py OMPLAPP_CHECKOUT OUT_DIR [--scenes Home cubicles ...]
                                           [--resolution 128] [--no-estimate]

then point ``RFVOL_OMPL_SCENES`` at ``OUT_DIR`` (``tests/ompl_scenes.py`` explains the lookup).
OMPL.app, its ``resources/`` included, is under the Rice University Software Distribution
License (personal and non-profit non-commercial use, no redistribution), so the project ships
none of its geometry: this script makes the folder from a checkout the user has.

For each ``resources/3D/*.cfg`` (or ``*.cfg`` of the folder given, if it holds them) whose
``[problem]`` names a world mesh, a start, a goal and a volume:

- the world ``.dae`` is read with trimesh and turned into OMPL.app's frame: OMPL.app loads it
  through Assimp, which turns a Z-up COLLADA file by (x, y, z) → (x, z, −y) and trimesh does
  not; the cfg's start, goal and volume are in that frame. It is written as a binary PLY
  (vertices and faces in the file's order, units the file's own);
- ``scenes.json`` gets one entry per scene: ``name`` (the cfg's), ``mesh``, ``triangles``,
  ``watertight``, ``bounds`` (the cfg's volume), ``start`` and ``goal`` (its translations; the
  orientation is dropped: rfvol plans for a point or a ball), and unless ``--no-estimate``,
  ``start_clearance`` and ``goal_clearance`` (exact distances to the mesh),
  ``bottleneck_radius_estimate`` ``r*`` (the widest clearance to the mesh any 26-connected
  voxel path from start to goal keeps, at ``--resolution`` voxels along the longest side: good
  to about a voxel; the bounds confine the centre only, as in OMPL) and ``ball_radius`` = r*/2.
  ``bench/compare.py`` needs the last two, the OMPL tests ``bottleneck_radius_estimate``.

Cfgs without a volume (OMPL.app then takes the bounds from the meshes) are skipped and named.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from rfvol.ompl_problem import CfgProblem, assimp_frame, parse_cfg, read_world

__all__ = ["CfgProblem", "assimp_frame", "convert", "parse_cfg", "read_world"]


def _estimates(mesh: trimesh.Trimesh, problem: CfgProblem, resolution: int) -> dict[str, float]:
    """Exact start and goal clearance, and the grid estimate of the bottleneck radius r* (mesh only)."""
    from rfvol.bottleneck import widest_path_value
    from rfvol.distance import MeshDistance
    from rfvol.grid import Grid

    distance = MeshDistance(np.asarray(mesh.vertices), np.asarray(mesh.faces), watertight=False)
    grid = Grid.from_bounds(problem.bounds, resolution=resolution)
    # Strategy: the exact distance to the mesh at every voxel centre, slab by slab; r* is the
    # largest t for which the start's and the goal's voxels are 26-connected through voxels
    # with distance ≥ t (the bounds hold the centre only, so they take no part).
    values = np.empty(grid.size, dtype=np.float64)
    per_slab = grid.shape[1] * grid.shape[2]
    for start, stop in grid.slabs():
        values[start * per_slab : stop * per_slab] = distance.distance(grid.slab_points(start, stop))
    values = values.reshape(grid.shape)
    ends = grid.index_of(np.stack([problem.start, problem.goal]))
    r_star = widest_path_value(values, np.ones(grid.shape, dtype=bool), tuple(ends[0]), tuple(ends[1]))
    start_clearance, goal_clearance = distance.distance(np.stack([problem.start, problem.goal]))
    return {
        "start_clearance": round(float(start_clearance), 4),
        "goal_clearance": round(float(goal_clearance), 4),
        "bottleneck_radius_estimate": round(r_star, 4),
        "ball_radius": round(r_star / 2, 4),
    }


def convert(
    resources: Path,
    out: Path,
    *,
    names: list[str] | None = None,
    resolution: int = 128,
    estimate: bool = True,
) -> tuple[list[dict[str, Any]], list[str]]:
    """Convert the scenes of a folder of OMPL.app cfgs; write their PLYs and ``scenes.json`` into ``out``.

    Parameters
    ----------
    resources : Path
        The folder holding the ``*.cfg`` files and the meshes they name (``resources/3D``).
    out : Path
        Created if missing; its ``scenes.json`` is replaced.
    names : list of str, optional
        Only these scenes (cfg ``name``); each must be found and usable.
    resolution : int
        Voxels along the longest side for the bottleneck estimate.
    estimate : bool
        Compute the clearances and the bottleneck estimate (seconds per scene).

    Returns
    -------
    entries : list of dict
        What ``scenes.json`` now holds, in cfg file order.
    skipped : list of str
        One line per cfg left out, saying why.

    Raises
    ------
    ValueError
        A scene named in ``names`` that no usable cfg defines.
    """
    out.mkdir(parents=True, exist_ok=True)
    entries: list[dict[str, Any]] = []
    skipped: list[str] = []
    written: dict[str, trimesh.Trimesh] = {}
    for cfg in sorted(resources.glob("*.cfg")):
        try:
            problem = parse_cfg(cfg.read_text(), source=cfg.name)
        except ValueError as exc:
            skipped.append(str(exc))
            continue
        if names is not None and problem.name not in names:
            continue
        world = resources / problem.world
        if not world.is_file():
            skipped.append(f"{cfg.name}: world {problem.world} not found")
            continue
        ply = f"{world.stem}.ply"
        if ply not in written:
            mesh = read_world(world)
            mesh.export(out / ply, file_type="ply", encoding="binary")
            written[ply] = mesh
        mesh = written[ply]
        entry: dict[str, Any] = {
            "name": problem.name,
            "mesh": ply,
            "triangles": len(mesh.faces),
            "watertight": bool(trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.faces, process=True).is_watertight),
            "bounds": problem.bounds.tolist(),
            "start": problem.start.tolist(),
            "goal": problem.goal.tolist(),
        }
        if estimate:
            entry.update(_estimates(mesh, problem, resolution))
        entries.append(entry)
    if names is not None:
        missing = sorted(set(names) - {e["name"] for e in entries})
        if missing:
            raise ValueError(f"no usable cfg in {resources} defines {missing}; skipped: {skipped}")
    (out / "scenes.json").write_text(json.dumps(entries, indent=1) + "\n")
    return entries, skipped


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkout", type=Path, help="an OMPL.app checkout (or its resources/3D folder)")
    parser.add_argument("out", type=Path, help="the scenes folder to write (scenes.json and PLYs)")
    parser.add_argument("--scenes", nargs="+", default=None, help="scene names (cfg 'name'; default: every usable cfg)")
    parser.add_argument("--resolution", type=int, default=128, help="voxels along the longest side for r*")
    parser.add_argument(
        "--no-estimate", action="store_true", help="leave out the clearances and r* (bench/compare.py needs r*)"
    )
    args = parser.parse_args()
    resources = args.checkout / "resources" / "3D"
    if not resources.is_dir():
        resources = args.checkout
    if not any(resources.glob("*.cfg")):
        parser.error(f"no *.cfg in {resources}: give an OMPL.app checkout or its resources/3D folder")
    try:
        entries, skipped = convert(
            resources, args.out, names=args.scenes, resolution=args.resolution, estimate=not args.no_estimate
        )
    except ValueError as exc:
        parser.error(str(exc))
    for line in skipped:
        print(f"skipped {line}", file=sys.stderr)
    for entry in entries:
        estimate = f", r* ≈ {entry['bottleneck_radius_estimate']:g}" if "bottleneck_radius_estimate" in entry else ""
        print(f"{entry['name']}: {entry['mesh']}, {entry['triangles']} triangles{estimate}")
    print(f"wrote {args.out / 'scenes.json'}; set RFVOL_OMPL_SCENES={args.out} for the benchmarks and tests")


if __name__ == "__main__":
    main()
