"""A new scene spec admitted within the service's limits, each checked before the work it guards.

Free-form values are measured before anything is parsed, the stored triangle
counts of uploads before any mesh is read, the grid's size (by the library)
before any mesh, and the triangles of each mesh as it is read. Limits guard
new input only: a stored version is loaded again as it was admitted
(:meth:`service.registry.Registry.scene_of`).
"""

from __future__ import annotations

import json
from typing import Any

import trimesh

from rfvol import Scene, scene_from_dict
from service.catalogue import MeshCatalogue, mesh_refs
from service.config import Settings
from service.problems import LimitExceeded

__all__ = ["admit_scene"]


def admit_scene(spec: dict[str, Any], *, catalogue: MeshCatalogue, limits: Settings) -> Scene:
    """Validate a new scene spec into a Scene, within the service's limits.

    Raises
    ------
    RfvolError
        What the library finds wrong (names the key and the value).
    LimitExceeded
        More obstacles than ``max_obstacles``, more triangles than ``max_triangles``,
        or a ``query`` or ``trajectories`` over ``max_text_bytes``.
    """
    for key in ("query", "trajectories"):  # free-form values are kept and echoed: cap their size
        if spec.get(key) is not None:
            size = len(json.dumps(spec[key]))
            if size > limits.max_text_bytes:
                raise LimitExceeded(
                    f"the scene's {key} is {size} bytes of JSON, over the limit of {limits.max_text_bytes}",
                    extra={"parameter": key, "limit": limits.max_text_bytes},
                )
    obstacles = spec.get("obstacles", [])
    if isinstance(obstacles, list) and len(obstacles) > limits.max_obstacles:
        raise LimitExceeded(
            f"a scene may have at most {limits.max_obstacles} obstacles, got {len(obstacles)}",
            extra={"parameter": "obstacles", "limit": limits.max_obstacles},
        )
    known = sum(catalogue.known_triangles(ref) for ref in mesh_refs(spec))  # uploads' stored counts: no mesh read
    if known > limits.max_triangles:
        raise LimitExceeded(
            f"the scene's meshes have {known} triangles in all, over the limit of {limits.max_triangles}",
            extra={"parameter": "obstacles", "limit": limits.max_triangles},
        )
    triangles = 0

    def counted(ref: str) -> trimesh.Trimesh:
        nonlocal triangles
        mesh = catalogue.resolve_mesh(ref)
        triangles += len(mesh.faces)
        if triangles > limits.max_triangles:
            raise LimitExceeded(
                f"the scene's meshes have more than {limits.max_triangles} triangles in all",
                extra={"parameter": "obstacles", "limit": limits.max_triangles},
            )
        return mesh

    # the grid's size before any mesh, the parts of a split mesh before it is split
    return scene_from_dict(spec, resolve_mesh=counted, max_voxels=limits.max_voxels, max_obstacles=limits.max_obstacles)
