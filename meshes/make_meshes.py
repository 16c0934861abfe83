"""Regenerate the synthetic sample meshes and scenes in this folder (deterministic).

Run from the repository root: ``python meshes/make_meshes.py [OUT_DIR]`` (default: this folder).

Besides the demo's wall, torus and canopy, it writes four small scenes with the traits that make
OMPL.app's benchmark scenes hard (the project may not ship those; ``README.md`` here says why),
each a PLY and a scene file with bounds and a ``query``:

- ``rooms``: two rooms joined by a doorway narrower than the widest way round, through the
  rooms' outer doors and the yard (as in OMPL.app's Home);
- ``bug_trap``: a closed box whose one exit is a narrow tube pointing inwards (bugtrap);
- ``twisty_passage``: a wall across the volume that only a narrow channel with three bends
  goes through (Twistycooler);
- ``office``: an open-plan floor cut by a partition with a narrow gap, and a basement
  reached through two wide stairwells (cubicles).

The constants below are their dimensions; ``tests/rfvol/test_generated_scenes.py`` checks the
plans against them.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray

HERE = Path(__file__).resolve().parent

Corners = tuple[Sequence[float], Sequence[float]]

ROOMS_BOUNDS = ((0.0, 0.0, 0.0), (16.0, 12.0, 3.0))
"""A yard around a 10 × 6 house (x 3–13, y 4–10) of full height: walls 0.2 thick, rooms split at x = 8."""
ROOMS_DOOR_HALF_WIDTH = 0.5
"""The doorway between the rooms (y 7.5–8.5 at x = 8): the short way's bottleneck."""
ROOMS_OUTER_HALF_WIDTH = 1.0
"""Each room's door to the yard (x 4.5–6.5 and 9.5–11.5 in the south wall y 4–4.2): the widest way's
bottleneck r* (the yard and the rooms are wider; floor and ceiling are 1.5 from mid-height)."""
ROOMS_START, ROOMS_GOAL = (5.5, 8.0, 1.5), (10.5, 8.0, 1.5)
"""The middle of each room, level with the doorway: the straight line between them goes through it."""
ROOMS_OUTER_DOORS = ((5.5, 4.1, 1.5), (10.5, 4.1, 1.5))
"""The middles of the outer doors."""

TRAP_BOUNDS = ((-4.0, -4.0, -4.0), (6.0, 4.0, 4.0))
"""Around the trap: a box shell, inside −2–2 on every axis, walls 0.2 thick."""
TRAP_EXIT_HALF_WIDTH = 0.4
"""The exit: a square hole |y|, |z| < 0.4 in the wall x = 2–2.2, continued inwards by a tube (walls
0.1 thick) to x = 0.8. It is the only way out, so it is r*."""
TRAP_EXIT_X = (0.8, 2.2)
"""Where the exit tube runs along x."""
TRAP_START, TRAP_GOAL = (-1.0, 1.0, -1.0), (-3.1, 0.0, 0.0)
"""Inside the trap, and outside behind it (the exit faces the other way)."""

TWISTY_BOUNDS = ((0.0, 0.0, 0.0), (12.0, 6.0, 6.0))
"""Two halls either side of a solid wall x 4–8 that fills the volume's cross-section."""
TWISTY_ORIGIN, TWISTY_CELL = (4.0, 0.0, 0.0), 1.0
"""The wall is made of 4 × 6 × 6 unit cells from this corner."""
TWISTY_CHANNEL = (
    (0, 1, 1),
    (1, 1, 1),
    (1, 2, 1),
    (1, 3, 1),
    (1, 4, 1),
    (2, 4, 1),
    (2, 4, 2),
    (2, 4, 3),
    (2, 4, 4),
    (3, 4, 4),
)
"""The empty cells of the channel, in order: in along x, along y, along x, up z, out along x."""
TWISTY_HALF_WIDTH = 0.5
"""Half the channel's square cross-section: r*."""
TWISTY_START, TWISTY_GOAL = (2.0, 1.5, 1.5), (10.0, 4.5, 4.5)
"""In line with the channel's mouths, one in each hall."""

OFFICE_BOUNDS = ((0.0, 0.0, 0.0), (14.0, 8.0, 5.4))
"""A basement (z 0–2.4) under a floor slab (z 2.4–2.7) and an open-plan storey (z 2.7–5.4)."""
OFFICE_FLOOR = (2.4, 2.7)
"""The floor slab's bottom and top."""
OFFICE_GAP_HALF_WIDTH = 0.3
"""The gap (y 3.7–4.3, full storey height) in the partition across the storey at x = 6.9–7.1: the
short way's bottleneck."""
OFFICE_STAIRWELL_HALF_WIDTH = 1.0
"""The two 2 × 2 holes in the floor (x 1–3 and 11–13, y 3–5): the basement way's bottleneck r*
(the basement is 1.2 from its middle height to floor and ceiling)."""
OFFICE_STAIRWELL_X = ((1.0, 3.0), (11.0, 13.0))
OFFICE_START, OFFICE_GOAL = (4.5, 4.0, 4.05), (9.5, 4.0, 4.05)
"""At mid-height of the storey, either side of the partition, level with its gap."""


def _joined(parts: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """The parts in one mesh, each part's vertices and faces in order."""
    mesh = trimesh.util.concatenate(parts)
    assert isinstance(mesh, trimesh.Trimesh)
    return mesh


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
    return _joined(parts)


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


def boxes(corners: Sequence[Corners]) -> trimesh.Trimesh:
    """Axis-aligned boxes, each given by its (min, max) corners, in one mesh (12 triangles a box)."""
    unit = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    parts = []
    for low, high in corners:
        # each corner of the unit box picks min or max per axis: the corners exactly, no rounding
        vertices = np.where(unit.vertices > 0, np.asarray(high, dtype=np.float64), np.asarray(low, dtype=np.float64))
        parts.append(trimesh.Trimesh(vertices=vertices, faces=unit.faces, process=False))
    return _joined(parts)


def cells_surface(solid: NDArray[np.bool_], *, origin: Sequence[float], size: float) -> trimesh.Trimesh:
    """The closed surface of a union of cubic cells, facing out of them.

    Parameters
    ----------
    solid : (nx, ny, nz) bool ndarray
        Which cells are filled.
    origin : (3,) sequence of float
        The corner of cell (0, 0, 0).
    size : float
        The cells' edge length.

    Returns
    -------
    trimesh.Trimesh
        Two triangles for every face between a filled cell and an empty one (or the outside);
        faces share their corners, so the surface is watertight where no two filled cells meet
        at an edge alone.
    """
    filled = np.asarray(solid, dtype=bool)
    if filled.ndim != 3:
        raise ValueError(f"solid must be (nx, ny, nz), got shape {filled.shape}")
    padded = np.pad(filled, 1)
    lattice = np.asarray(filled.shape) + 1  # corners per axis
    # Strategy: along each axis a, a face lies between cells c and c + e_a wherever exactly one
    # of them is filled; its corners are the lattice points base, base + e_b, base + e_b + e_c,
    # base + e_c for the cyclic (a, b, c), an order whose normal e_b × e_c is +e_a. Faces of
    # filled cells below an empty one keep that order, the others reverse it.
    quads = []
    for a in range(3):
        b, c = (a + 1) % 3, (a + 2) % 3
        below = [slice(1, -1)] * 3
        above = [slice(1, -1)] * 3
        below[a], above[a] = slice(0, -1), slice(1, None)
        low, high = padded[tuple(below)], padded[tuple(above)]
        # base corner of every face, lattice coordinates: the plane's index along a, the cell's along b and c
        for outward, facing in ((low & ~high, 1), (high & ~low, -1)):
            base = np.argwhere(outward)
            step_b, step_c = np.eye(3, dtype=np.intp)[b], np.eye(3, dtype=np.intp)[c]
            corners = np.stack([base, base + step_b, base + step_b + step_c, base + step_c], axis=1)
            quads.append(corners if facing > 0 else corners[:, ::-1])
    corners = np.concatenate(quads)  # (q, 4, 3) lattice points of each face, counter-clockwise seen from outside
    index = np.ravel_multi_index(corners.reshape(-1, 3).T, lattice).reshape(-1, 4)
    used, faces = np.unique(index, return_inverse=True)
    faces = faces.reshape(-1, 4)
    points = np.stack(np.unravel_index(used, lattice), axis=1)
    vertices = np.asarray(origin, dtype=np.float64) + size * points
    triangles = np.concatenate([faces[:, [0, 1, 2]], faces[:, [0, 2, 3]]])
    return trimesh.Trimesh(vertices=vertices, faces=triangles, process=False)


def _scene(name: str, title: str, bounds: Any, resolution: int, start: Any, goal: Any) -> dict[str, Any]:
    """The scene file of one generated scene: its bounds, its mesh as the one obstacle, and its query."""
    return {
        "name": title,
        "bounds": [list(bounds[0]), list(bounds[1])],
        "resolution": resolution,
        "obstacles": [{"id": name, "mesh": f"{name}.ply"}],
        "query": {"start": list(start), "goal": list(goal), "radius": 0.0},
    }


def rooms() -> tuple[trimesh.Trimesh, dict[str, Any]]:
    """Two rooms joined by a 1-wide doorway, each with a 2-wide door to the yard around the house."""
    h = ROOMS_BOUNDS[1][2]
    mesh = boxes(
        [
            ((3.0, 4.0, 0.0), (4.5, 4.2, h)),  # south wall, west of room A's outer door
            ((6.5, 4.0, 0.0), (9.5, 4.2, h)),  # south wall between the outer doors
            ((11.5, 4.0, 0.0), (13.0, 4.2, h)),  # south wall, east of room B's outer door
            ((3.0, 9.8, 0.0), (13.0, 10.0, h)),  # north wall
            ((3.0, 4.2, 0.0), (3.2, 9.8, h)),  # west wall
            ((12.8, 4.2, 0.0), (13.0, 9.8, h)),  # east wall
            ((7.9, 4.2, 0.0), (8.1, 7.5, h)),  # between the rooms, south of the doorway
            ((7.9, 8.5, 0.0), (8.1, 9.8, h)),  # between the rooms, north of the doorway
        ]
    )
    title = "rooms: a narrow doorway between two rooms, or the wide way round through the yard (Home-like)"
    return mesh, _scene("rooms", title, ROOMS_BOUNDS, 80, ROOMS_START, ROOMS_GOAL)


def bug_trap() -> tuple[trimesh.Trimesh, dict[str, Any]]:
    """A closed box shell whose only exit is a square tube pointing inwards from the +x wall."""
    e, t, hole, tube = 2.0, 0.2, TRAP_EXIT_HALF_WIDTH, 0.1
    s = e + t
    mesh = boxes(
        [
            ((-s, -s, -s), (-e, s, s)),  # −x wall
            ((-e, e, -s), (e, s, s)),  # +y wall
            ((-e, -s, -s), (e, -e, s)),  # −y wall
            ((-e, -e, e), (e, e, s)),  # +z wall
            ((-e, -e, -s), (e, e, -e)),  # −z wall
            ((e, hole, -s), (s, s, s)),  # +x wall around the hole |y|, |z| < hole
            ((e, -s, -s), (s, -hole, s)),
            ((e, -hole, hole), (s, hole, s)),
            ((e, -hole, -s), (s, hole, -hole)),
            ((TRAP_EXIT_X[0], hole, -hole - tube), (e, hole + tube, hole + tube)),  # the tube, inwards to x = 0.8
            ((TRAP_EXIT_X[0], -hole - tube, -hole - tube), (e, -hole, hole + tube)),
            ((TRAP_EXIT_X[0], -hole, hole), (e, hole, hole + tube)),
            ((TRAP_EXIT_X[0], -hole, -hole - tube), (e, hole, -hole)),
        ]
    )
    title = "bug trap: a closed box left only through a narrow tube pointing inwards (bugtrap-like)"
    return mesh, _scene("bug_trap", title, TRAP_BOUNDS, 80, TRAP_START, TRAP_GOAL)


def twisty_passage() -> tuple[trimesh.Trimesh, dict[str, Any]]:
    """A solid wall filling the cross-section, bored by a 1 × 1 channel with three bends."""
    solid = np.ones((4, 6, 6), dtype=bool)
    solid[tuple(np.array(TWISTY_CHANNEL).T)] = False
    mesh = cells_surface(solid, origin=TWISTY_ORIGIN, size=TWISTY_CELL)
    title = "twisty passage: a wall that only a narrow channel with three bends goes through (Twistycooler-like)"
    return mesh, _scene("twisty_passage", title, TWISTY_BOUNDS, 96, TWISTY_START, TWISTY_GOAL)


def office() -> tuple[trimesh.Trimesh, dict[str, Any]]:
    """A floor slab with two stairwells, a full-height partition with a narrow gap, and four low cubicle screens."""
    bottom, top = OFFICE_FLOOR
    (w0, w1), (e0, e1) = OFFICE_STAIRWELL_X
    ceiling, gap = OFFICE_BOUNDS[1][2], OFFICE_GAP_HALF_WIDTH
    screen = top + 1.3  # the cubicles' screens: 1.3 high, 0.1 thick
    mesh = boxes(
        [
            ((0.0, 0.0, bottom), (14.0, 3.0, top)),  # floor south of the stairwells
            ((0.0, 5.0, bottom), (14.0, 8.0, top)),  # floor north of them
            ((0.0, 3.0, bottom), (w0, 5.0, top)),  # floor between and beside them
            ((w1, 3.0, bottom), (e0, 5.0, top)),
            ((e1, 3.0, bottom), (14.0, 5.0, top)),
            ((6.9, 0.0, top), (7.1, 4.0 - gap, ceiling)),  # the partition, south of its gap
            ((6.9, 4.0 + gap, top), (7.1, 8.0, ceiling)),  # and north of it
            ((4.0, 1.95, top), (6.0, 2.05, screen)),  # cubicle screens
            ((4.0, 5.95, top), (6.0, 6.05, screen)),
            ((8.0, 1.95, top), (10.0, 2.05, screen)),
            ((8.0, 5.95, top), (10.0, 6.05, screen)),
        ]
    )
    title = "office: an open-plan storey cut by a partition with a narrow gap, and a basement way round (cubicles-like)"
    return mesh, _scene("office", title, OFFICE_BOUNDS, 84, OFFICE_START, OFFICE_GOAL)


SCENES: dict[str, Callable[[], tuple[trimesh.Trimesh, dict[str, Any]]]] = {
    "rooms": rooms,
    "bug_trap": bug_trap,
    "twisty_passage": twisty_passage,
    "office": office,
}
"""The generated scenes: name → (mesh, scene file); written as ``<name>.ply`` and ``<name>.json``."""


def main(out: Path = HERE) -> None:
    out.mkdir(parents=True, exist_ok=True)
    wall_with_door().export(out / "wall.stl")
    trimesh.creation.torus(major_radius=0.8, minor_radius=0.25, major_sections=32, minor_sections=16).export(
        out / "torus.obj"
    )
    canopy().export(out / "canopy.ply")
    for name, make in SCENES.items():
        mesh, spec = make()
        mesh.export(out / f"{name}.ply", file_type="ply", encoding="binary")
        # one line per key, as the hand-written scene files are
        (out / f"{name}.json").write_text(
            "{\n" + ",\n".join(f" {json.dumps(k)}: {json.dumps(v)}" for k, v in spec.items()) + "\n}\n"
        )


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE)
