"""A scene (and optionally a planned path) as one glTF binary: what was planned on, for any 3-D tool.

Each obstacle is a mesh in world coordinates named by its id (its node and its
geometry), the bounds are the twelve edges of their box (``bounds``), and a path is
one line (``path``). trimesh writes the file; Blender, three.js and trimesh load it.
glTF keeps float32 positions.
"""

from __future__ import annotations

import itertools

import numpy as np
import trimesh
from numpy.typing import ArrayLike

from rfvol.grid import check_points
from rfvol.scene import Scene

__all__ = ["scene_glb"]


def _box_edges(bounds: np.ndarray) -> trimesh.path.Path3D:
    """The twelve edges of the box ``bounds`` (2, 3) as line segments."""
    corners = np.array(list(itertools.product(*bounds.T)))  # index bits: x, y, z (x slowest)
    edges = [(a, b) for a, b in itertools.combinations(range(8), 2) if bin(a ^ b).count("1") == 1]
    return trimesh.load_path(corners[np.array(edges)])


def scene_glb(scene: Scene, *, path: ArrayLike | None = None) -> bytes:
    """The scene's obstacles, its bounds and, if given, the path (n, 3) as glTF binary bytes."""
    parts = trimesh.Scene()
    for obstacle in scene.obstacles:
        mesh = trimesh.Trimesh(vertices=obstacle.world_vertices(), faces=obstacle.faces, process=False)
        parts.add_geometry(mesh, node_name=obstacle.id, geom_name=obstacle.id)
    parts.add_geometry(_box_edges(np.asarray(scene.bounds, dtype=np.float64)), node_name="bounds", geom_name="bounds")
    if path is not None:
        points = check_points(path, parameter="path")
        if len(points) >= 2:
            parts.add_geometry(trimesh.load_path(points), node_name="path", geom_name="path")
    return bytes(parts.export(file_type="glb"))
