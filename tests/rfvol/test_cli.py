"""The command line: JSON out, JSON errors, the demo."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from checker import check_path
from conftest import MESHES

from rfvol.cli import main
from rfvol.scene import load_scene


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, dict]:
    code = main(list(argv))
    return code, json.loads(capsys.readouterr().out)


def test_plan_prints_the_result_as_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, data = _run(capsys, "plan", str(MESHES / "demo.json"), "--start", "1", "1", "1", "--goal", "9", "5", "3",
                      "--via", "2.5", "5", "2", "--radius", "0.1", "--quiet")
    assert code == 0
    assert set(data) >= {"path", "length", "min_clearance", "zone_fraction", "timings", "voxel_path"}
    assert data["path"][0] == [1, 1, 1] and data["path"][-1] == [9, 5, 3]
    assert "build" in data["timings"]
    scene = load_scene(MESHES / "demo.json")
    import trimesh

    meshes = [trimesh.Trimesh(vertices=o.world_vertices(), faces=o.faces, process=False) for o in scene.obstacles]
    check_path(data["path"], meshes, scene.bounds, 0.1)


def test_plan_failure_prints_an_error_object(capsys: pytest.CaptureFixture[str]) -> None:
    code, data = _run(capsys, "plan", str(MESHES / "demo.json"), "--start", "-1", "1", "1", "--goal", "9", "5", "3", "--quiet")
    assert code == 1
    assert data["error"] == "point_outside_bounds"
    assert "start [-1.0, 1.0, 1.0] lies outside the bounds" in data["detail"]


def test_missing_scene_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, data = _run(capsys, "plan", str(tmp_path / "none.json"), "--start", "0", "0", "0", "--goal", "1", "1", "1")
    assert code == 1
    assert data["error"] == "bad_scene"
    assert "cannot be read" in data["detail"]


def test_roadmap_command(capsys: pytest.CaptureFixture[str]) -> None:
    code, data = _run(capsys, "roadmap", str(MESHES / "demo.json"), "--quiet")
    assert code == 0
    assert data["nodes"] and data["links"]


def test_demo_prints_a_summary_and_progress_goes_to_stderr() -> None:
    done = subprocess.run([sys.executable, "-m", "rfvol.cli", "demo"], capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    assert "clearance" in done.stdout and "length" in done.stdout
    assert "distance to" in done.stderr


def test_rfvol_imports_no_http_module() -> None:
    code = "import sys, rfvol, rfvol.cli; bad = [m for m in ('fastapi', 'starlette', 'pydantic', 'uvicorn') if m in sys.modules]; print(bad)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert done.stdout.strip() == "[]"
