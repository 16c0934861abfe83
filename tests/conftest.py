"""Shared fixtures: small scenes and planners built once per session."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType
from typing import TypedDict

import pytest
from hypothesis import settings
from scenes import translate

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


@pytest.fixture(scope="session")
def slot_planner() -> Planner:
    return Planner(slot_scene())


@pytest.fixture(scope="session")
def demo_planner() -> Planner:
    from rfvol.scene_file import load_scene

    return Planner(load_scene(MESHES / "demo.json"))
