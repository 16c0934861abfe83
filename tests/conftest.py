"""Shared fixtures: small scenes and planners built once per session."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType
from typing import TypedDict

import numpy as np
import pytest
from hypothesis import settings
from numpy.typing import ArrayLike

from rfvol.planner import Planner
from rfvol.scene import Scene
from rfvol.scene_file import scene_from_dict

# Every property test is derandomised by default, so a run is repeatable (HYPOTHESIS_PROFILE=explore searches afresh).
settings.register_profile("repeatable", derandomize=True, database=None, deadline=None, print_blob=True)
settings.register_profile("explore", derandomize=False, deadline=None, max_examples=500)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))

ROOT = Path(__file__).resolve().parent.parent
MESHES = ROOT / "meshes"


class Size(TypedDict):
    """A picture's size in pixels: keywords of ``render_scene`` and ``project``."""

    width: int
    height: int


class View(Size):
    """A picture's size and view angles (degrees): keywords of ``render_scene`` and ``project``."""

    azimuth: float
    elevation: float


def import_script(path: Path) -> ModuleType:
    """Import a script that is not on the import path (``bench/``, ``meshes/``) as a module named after its file."""
    if path.stem in sys.modules:
        return sys.modules[path.stem]
    spec = importlib.util.spec_from_file_location(path.stem, path)
    assert spec is not None and spec.loader is not None, f"cannot import {path}"
    module = importlib.util.module_from_spec(spec)
    sys.modules[path.stem] = module  # dataclasses look their module up while the script runs
    spec.loader.exec_module(module)
    return module


BOUNDS = [[-5.0, -5.0, -5.0], [5.0, 5.0, 5.0]]
"""The ±5 cube the scene-file tests place their obstacles in."""


def one_obstacle(**obstacle: object) -> dict[str, object]:
    """A scene dict holding one obstacle (a unit box unless the caller says otherwise)."""
    spec: dict[str, object] = {"id": "thing", "primitive": {"type": "box", "extents": [1, 1, 1]}}
    spec.update(obstacle)
    return {"bounds": BOUNDS, "resolution": 16, "obstacles": [spec]}


def write(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` (UTF-8) and return the path."""
    path.write_text(text, encoding="utf-8")
    return path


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


def slot_scene(resolution: int = 48, **extra: object) -> Scene:
    """A 10 × 4 × 2 box cut across at x = 5 by a wall with a slot at 1.5 < y < 2.5 (full height)."""
    return scene_from_dict(
        {
            "bounds": [[0, 0, 0], [10, 4, 2]],
            "resolution": resolution,
            "obstacles": [
                {
                    "id": "left",
                    "primitive": {"type": "box", "extents": [0.4, 1.5, 2.2]},
                    "transform": translate(5, 0.75, 1),
                },
                {
                    "id": "right",
                    "primitive": {"type": "box", "extents": [0.4, 1.5, 2.2]},
                    "transform": translate(5, 3.25, 1),
                },
            ],
            **extra,
        }
    )


NARROW_SLOT = 0.8
"""The width of :func:`narrow_slot_scene`'s slot: a ball of up to half of it passes."""


def box_obstacle(oid: str, low: list[float], high: list[float]) -> dict[str, object]:
    """A box obstacle spanning ``low`` to ``high`` (3 floats each), for a scene file."""
    lo, hi = np.array(low), np.array(high)
    centre = (lo + hi) / 2
    return {"id": oid, "primitive": {"type": "box", "extents": (hi - lo).tolist()}, "transform": translate(*centre)}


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


@pytest.fixture(scope="session")
def slot_planner() -> Planner:
    return Planner(slot_scene())


@pytest.fixture(scope="session")
def demo_planner() -> Planner:
    from rfvol.scene_file import load_scene

    return Planner(load_scene(MESHES / "demo.json"))
