"""Scenes the tests and the benchmarks share: small rooms whose homotopy and gaps are known.

Kept apart from ``conftest.py`` (which sets the hypothesis profiles when imported) so that
``bench/`` scripts can build the same scenes: they put ``tests/`` on the import path.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from rfvol.mesh_io import primitive_mesh
from rfvol.scene import Obstacle, Scene
from rfvol.scene_file import scene_from_dict


def translate(x: float, y: float, z: float) -> list[list[float]]:
    """4×4 translation matrix as nested lists."""
    return np.array([[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]], dtype=float).tolist()


def pillar(oid: str, x: float, y: float) -> dict[str, object]:
    """A 0.6 × 0.6 pillar at (x, y), floor to ceiling of a room 3 high (z from 0 to 3)."""
    return {"id": oid, "primitive": {"type": "box", "extents": [0.6, 0.6, 3.0]}, "transform": translate(x, y, 1.5)}


PILLARS = {"a": (2.5, 2.0), "b": (5.0, 4.0), "c": (5.5, 1.8)}
"""Three pillars' ids and floor positions in an 8 × 6 × 3 room: its free space has a loop round each."""


def pillars_spec(*extra: dict[str, object]) -> dict[str, object]:
    """The room of :data:`PILLARS` at h = 0.2 as a scene dict, with ``extra`` obstacles."""
    obstacles = [pillar(oid, x, y) for oid, (x, y) in PILLARS.items()]
    return {"bounds": [[0, 0, 0], [8, 6, 3]], "pitch": 0.2, "obstacles": [*obstacles, *extra]}


def pillar_windings(path: ArrayLike) -> tuple[float, ...]:
    """How many times ``path`` (n, 3) winds round each pillar's axis, from its start's bearing to its end's (turns, to 0.01).

    No deformation of a path in the room's free space changes them: they tell its homotopy class.
    """
    points = np.asarray(path, dtype=float)
    turns = []
    for x, y in PILLARS.values():
        angle = np.unwrap(np.arctan2(points[:, 1] - y, points[:, 0] - x))
        turns.append(round(float(angle[-1] - angle[0]) / (2 * np.pi), 2))
    return tuple(turns)


NARROW_SLOT = 0.8
"""The width of :func:`narrow_slot_scene`'s slot: a ball of up to half of it passes."""


def box_obstacle(oid: str, low: list[float], high: list[float]) -> dict[str, object]:
    """A box obstacle spanning ``low`` to ``high`` (3 floats each), for a scene file."""
    lo, hi = np.array(low), np.array(high)
    centre = (lo + hi) / 2
    return {"id": oid, "primitive": {"type": "box", "extents": (hi - lo).tolist()}, "transform": translate(*centre)}


def primitive_obstacle(k: int, kind: str, place: list[float], size: float, weight: float = 1.0) -> Obstacle:
    """Obstacle ``o{k:02d}``: a sphere of radius ``size`` or a ``size × size × 2·size`` box, centred at ``place``."""
    shape = (
        {"type": "sphere", "radius": size} if kind == "sphere" else {"type": "box", "extents": [size, size, 2 * size]}
    )
    mesh = primitive_mesh(shape, name=f"o{k}")
    return Obstacle(
        id=f"o{k:02d}",
        vertices=np.asarray(mesh.vertices),
        faces=np.asarray(mesh.faces),
        transform=np.asarray(translate(*place)),
        watertight=True,
        weight=weight,
    )


def narrow_slot_scene(middle: float) -> Scene:
    """A 10 × 6 × 2 room (h = 0.2) cut at x = 5 by a wall 0.4 thick with a slot 0.8 wide centred at y = ``middle``.

    Voxel centres lie at y = 0.1 + 0.2k; the way round, against the bounds at y > 4.8, is 1.2 wide and 2 longer.
    """
    half = NARROW_SLOT / 2
    return scene_from_dict(
        {
            "bounds": [[0, 0, 0], [10, 6, 2]],
            "pitch": 0.2,
            "obstacles": [
                box_obstacle("low", [4.8, -0.5, -0.5], [5.2, middle - half, 2.5]),
                box_obstacle("high", [4.8, middle + half, -0.5], [5.2, 4.8, 2.5]),
            ],
        }
    )
