"""Where the OMPL.app benchmark scenes are, for the benchmarks and the OMPL end-to-end tests.

OMPL.app's geometry is under the Rice University Software Distribution License (no
redistribution), so the project ships none of it. The scenes live in a folder outside the
repository: ``RFVOL_OMPL_SCENES`` if set, else ``../shared/scenes/ompl`` beside the
repository's root. That folder holds ``scenes.json`` (one entry per scene: ``name``, ``mesh``,
``triangles``, ``watertight``, ``bounds``, ``start``, ``goal``, ``bottleneck_radius_estimate``,
``ball_radius``, ...) and the PLYs it names, in OMPL.app's frame; ``bench/convert_ompl.py``
makes one from an OMPL.app checkout.

OMPL 2.0.1's results on those scenes, which the project measured itself, are in
``bench/ompl_results.json``, keyed by scene name: the ball radius they were measured at
(``ball_radius``) and ``ompl_5s_point`` / ``ompl_5s_ball``, per planner the successes and the
medians of path length, minimum clearance and solve time (5 s budget, 5 seeds, path
simplification on).

Tests skip with :func:`missing_reason`; the benchmarks stop with it.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from rfvol.mesh_io import load_mesh
from rfvol.scene import Obstacle, Scene

ENV_VAR = "RFVOL_OMPL_SCENES"
ROOT = Path(__file__).resolve().parent.parent
DEFAULT_DIR = ROOT.parent / "shared" / "scenes" / "ompl"
RESULTS = ROOT / "bench" / "ompl_results.json"

TINY_PROBLEM = """[problem]
name = tiny
world = world.dae
robot = robot.dae
start.x = 1
start.y = 1
start.z = 1
goal.x = 9
goal.y = 9
goal.z = 9
volume.min.x = 0
volume.min.y = 0
volume.min.z = 0
volume.max.x = 10
volume.max.y = 10
volume.max.z = 10
"""
"""A small OMPL.app cfg (its meshes need not exist) that tests of bad cfgs change one key of."""


def scenes_dir(environ: Mapping[str, str] | None = None) -> Path:
    """The scenes folder: ``RFVOL_OMPL_SCENES`` if set and not empty, else ``<repository>/../shared/scenes/ompl``."""
    value = (os.environ if environ is None else environ).get(ENV_VAR, "")
    return Path(value).expanduser() if value else DEFAULT_DIR


def missing_reason(directory: Path, names: tuple[str, ...] = ()) -> str | None:
    """Why ``directory`` cannot serve the OMPL scenes ``names`` (no ``scenes.json``, a scene not in it), or None if it can."""
    if not (directory / "scenes.json").is_file():
        return (
            f"no OMPL.app scenes at {directory} (no scenes.json): OMPL.app's licence forbids shipping them; "
            f"set {ENV_VAR} to a folder made by bench/convert_ompl.py from an OMPL.app checkout"
        )
    found = {e["name"] for e in json.loads((directory / "scenes.json").read_text())}
    absent = [n for n in names if n not in found]
    if absent:
        return f"the OMPL.app scenes at {directory} have no {absent} (set {ENV_VAR} to a folder that has them)"
    return None


def load_scenes(directory: Path | None = None) -> dict[str, dict[str, Any]]:
    """Scene name → its ``scenes.json`` entry, with ``mesh_path`` (the PLY's absolute path, a str) added.

    Raises
    ------
    FileNotFoundError
        With :func:`missing_reason`'s words, when the folder has no ``scenes.json``.
    """
    folder = scenes_dir() if directory is None else directory
    reason = missing_reason(folder)
    if reason is not None:
        raise FileNotFoundError(reason)
    entries = json.loads((folder / "scenes.json").read_text())
    return {e["name"]: {**e, "mesh_path": str((folder / e["mesh"]).resolve())} for e in entries}


def load_results() -> dict[str, dict[str, Any]]:
    """Scene name → OMPL 2.0.1's stored results (``ball_radius``, ``ompl_5s_point``, ``ompl_5s_ball``)."""
    return json.loads(RESULTS.read_text())


def best_ball_length(results: Mapping[str, Any]) -> float:
    """The shortest of OMPL's median ball-path lengths in one scene's results."""
    return min(
        r["median_length_simplified"]
        for r in results["ompl_5s_ball"].values()
        if r.get("median_length_simplified") is not None
    )


def env_scene(entry: Mapping[str, Any], resolution: int) -> Scene:
    """The rfvol scene of one entry: its bounds and its mesh as the single obstacle ``env``, at ``resolution``."""
    mesh = load_mesh(entry["mesh_path"])
    obstacle = Obstacle(
        id="env",
        vertices=np.asarray(mesh.vertices),
        faces=np.asarray(mesh.faces),
        transform=np.eye(4),
        watertight=bool(mesh.is_watertight),
        source=entry["mesh"],
    )
    return Scene(
        bounds=np.asarray(entry["bounds"], dtype=float),
        resolution=resolution,
        obstacles=(obstacle,),
        name=entry["name"],
    )
