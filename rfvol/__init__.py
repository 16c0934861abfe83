"""rfvol: 3-D path planning on R-function fields and their medial zones.

Conventions, stated once for the whole package:

* Coordinates are world units; a grid is C-ordered with x the slowest axis,
  and voxel ``(i, j, k)`` is centred at ``origin + (i, j, k) · pitch``.
* Distances are positive in free space; a watertight obstacle is negative
  inside, an open surface gets the unsigned distance.
* ``r_and`` (min-like) combines the boundary and the obstacles, folded at each
  voxel from the smallest term up: symmetric, whatever the ids or their order.
* Weights λ > 1 attract the skeleton to an obstacle, λ < 1 repel it
  (λ = tan θ, θ in degrees).
"""

from rfvol.errors import (
    GridTooLargeError,
    InvalidParameterError,
    MeshError,
    NoPathError,
    PointBlockedError,
    PointOutsideBoundsError,
    RfvolError,
    SceneFileError,
)
from rfvol.field import SceneFields
from rfvol.grid import Grid
from rfvol.mesh_io import load_mesh
from rfvol.planner import MODES, Leg, Planner, PlanResult
from rfvol.render import render_scene
from rfvol.rfunctions import fold_and, r_and, r_not, r_or, r_sub, sorted_and
from rfvol.roadmap import Roadmap, build_roadmap
from rfvol.scene import Obstacle, Scene
from rfvol.scene_file import load_scene, scene_from_dict
from rfvol.zones import laplacian, medial_zone

__version__ = "0.1.0"

__all__ = [
    "MODES",
    "Grid",
    "GridTooLargeError",
    "InvalidParameterError",
    "Leg",
    "MeshError",
    "NoPathError",
    "Obstacle",
    "PlanResult",
    "Planner",
    "PointBlockedError",
    "PointOutsideBoundsError",
    "RfvolError",
    "Roadmap",
    "Scene",
    "SceneFields",
    "SceneFileError",
    "build_roadmap",
    "fold_and",
    "laplacian",
    "load_mesh",
    "load_scene",
    "medial_zone",
    "r_and",
    "r_not",
    "r_or",
    "r_sub",
    "render_scene",
    "scene_from_dict",
    "sorted_and",
]
