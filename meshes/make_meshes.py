"""Regenerate the synthetic sample meshes in this folder (deterministic).

Run from the repository root: ``python meshes/make_meshes.py``.
"""

from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent


def wall_with_door() -> trimesh.Trimesh:
    """A 0.2-thick wall across y (6 long, 4 high) at x = 0 with a 1.2 × 2.4 door: three boxes."""
    parts = []
    for extents, centre in (
        ((0.2, 2.4, 4.0), (0.0, 1.2, 2.0)),  # left of the door, y in [0, 2.4]
        ((0.2, 2.4, 4.0), (0.0, 4.8, 2.0)),  # right of the door, y in [3.6, 6]
        ((0.2, 1.2, 1.6), (0.0, 3.0, 3.2)),  # lintel above the door, z in [2.4, 4]
    ):
        box = trimesh.creation.box(extents=extents)
        box.apply_translation(centre)
        parts.append(box)
    return trimesh.util.concatenate(parts)


def canopy() -> trimesh.Trimesh:
    """An open surface: half a cylinder shell (radius 1, length 2, axis x), not watertight."""
    angles = np.linspace(0.0, np.pi, 17)
    xs = np.array([-1.0, 1.0])
    vertices = np.array([[x, np.cos(a), np.sin(a)] for x in xs for a in angles])
    n = len(angles)
    faces = []
    for k in range(n - 1):
        faces.append([k, k + 1, n + k])
        faces.append([k + 1, n + k + 1, n + k])
    return trimesh.Trimesh(vertices=vertices, faces=np.array(faces), process=False)


def main() -> None:
    wall_with_door().export(HERE / "wall.stl")
    trimesh.creation.torus(major_radius=0.8, minor_radius=0.25, major_sections=32, minor_sections=16).export(
        HERE / "torus.obj"
    )
    canopy().export(HERE / "canopy.ply")


if __name__ == "__main__":
    main()
