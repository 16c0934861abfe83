"""The command line: JSON out, JSON errors, the demo."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from checker import check_path
from conftest import MESHES, View

from rfvol import cli
from rfvol.cli import main
from rfvol.scene_file import load_scene


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, dict]:
    code = main(list(argv))
    return code, json.loads(capsys.readouterr().out)


def test_plan_prints_the_result_as_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, data = _run(
        capsys,
        "plan",
        str(MESHES / "demo.json"),
        "--start",
        "1",
        "1",
        "1",
        "--goal",
        "9",
        "5",
        "3",
        "--via",
        "2.5",
        "5",
        "2",
        "--radius",
        "0.1",
        "--quiet",
    )
    assert code == 0
    assert set(data) >= {"path", "length", "min_clearance", "zone_fraction", "timings", "voxel_path"}
    assert data["path"][0] == [1, 1, 1] and data["path"][-1] == [9, 5, 3]
    assert "build" in data["timings"]
    scene = load_scene(MESHES / "demo.json")
    import trimesh

    meshes = [trimesh.Trimesh(vertices=o.world_vertices(), faces=o.faces, process=False) for o in scene.obstacles]
    check_path(data["path"], meshes, scene.bounds, 0.1)


def test_plan_passes_the_search_options_to_the_planner(capsys: pytest.CaptureFixture[str]) -> None:
    code, data = _run(
        capsys,
        "plan",
        str(MESHES / "demo.json"),
        "--start",
        "1",
        "1",
        "1",
        "--goal",
        "9",
        "5",
        "3",
        "--quiet",
        "--outside-penalty",
        "10",
        "--clearance-weight",
        "0.5",
        "--bottleneck-fraction",
        "0.6",
        "--suboptimality",
        "0.3",
        "--clearance-cap",
        "2",
        "--no-smooth",
    )
    assert code == 0
    assert {
        k: data["settings"][k]
        for k in (
            "outside_penalty",
            "clearance_weight",
            "bottleneck_fraction",
            "suboptimality",
            "clearance_cap",
            "smooth",
        )
    } == {
        "outside_penalty": 10.0,
        "clearance_weight": 0.5,
        "bottleneck_fraction": 0.6,
        "suboptimality": 0.3,
        "clearance_cap": 2.0,
        "smooth": False,
    }
    code, data = _run(
        capsys,
        "plan",
        str(MESHES / "demo.json"),
        "--start",
        "1",
        "1",
        "1",
        "--goal",
        "9",
        "5",
        "3",
        "--quiet",
        "--clearance-cap",
        "0.5",
    )
    assert code == 1
    assert (
        data["error"] == "invalid_parameter" and data["detail"] == "clearance_cap must be a finite number >= 1, got 0.5"
    )


def test_plan_failure_prints_an_error_object(capsys: pytest.CaptureFixture[str]) -> None:
    code, data = _run(
        capsys, "plan", str(MESHES / "demo.json"), "--start", "-1", "1", "1", "--goal", "9", "5", "3", "--quiet"
    )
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
    done = subprocess.run(
        [sys.executable, "-m", "rfvol.cli", "demo"], capture_output=True, text=True, timeout=300, check=False
    )
    assert done.returncode == 0, done.stderr
    assert "clearance" in done.stdout and "length" in done.stdout
    assert "distance to" in done.stderr


def test_rfvol_imports_no_http_module() -> None:
    code = "import sys, rfvol, rfvol.cli; bad = [m for m in ('fastapi', 'starlette', 'pydantic', 'uvicorn') if m in sys.modules]; print(bad)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert done.stdout.strip() == "[]"


# --- the PNG snapshot ---------------------------------------------------------------------------


def _tiny_scene(tmp_path: Path) -> Path:
    """A 4 × 2 × 2 box with a full-height block in the middle that the path must go around."""
    spec = {
        "bounds": [[0, 0, 0], [4, 2, 2]],
        "resolution": 24,
        "obstacles": [
            {
                "id": "block",
                "primitive": {"type": "box", "extents": [0.6, 1.0, 2.4]},
                "transform": [[1, 0, 0, 2], [0, 1, 0, 1], [0, 0, 1, 1], [0, 0, 0, 1]],
            },
        ],
    }
    path = tmp_path / "tiny.json"
    path.write_text(json.dumps(spec), encoding="utf-8")
    return path


_QUERY = ("--start", "0.5", "1", "1", "--goal", "3.5", "1", "1", "--quiet")


@pytest.mark.parametrize(
    ("options", "size", "view"),
    [
        ((), (960, 720), (-60.0, 30.0)),
        (("--png-size", "200", "150", "--view", "-100", "20"), (200, 150), (-100.0, 20.0)),
    ],
)
def test_plan_writes_the_snapshot_as_png(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    options: tuple[str, ...],
    size: tuple[int, int],
    view: tuple[float, float],
) -> None:
    from PIL import Image

    from rfvol.render import PATH_COLOUR, START_COLOUR, project, render_scene

    scene_file = _tiny_scene(tmp_path)
    out = tmp_path / "snapshot.png"
    code, data = _run(capsys, "plan", str(scene_file), *_QUERY, "--png", str(out), *options)
    assert code == 0
    assert data["png"] == str(out)
    with Image.open(out) as png:
        assert png.format == "PNG" and png.mode == "RGB" and png.size == size
        picture = np.asarray(png)
    # the file holds exactly the renderer's picture of the scene, both paths and the sites
    scene = load_scene(scene_file)
    camera: View = {"width": size[0], "height": size[1], "azimuth": view[0], "elevation": view[1]}
    expected = render_scene(
        scene, path=data["path"], voxel_path=data["voxel_path"], start=[0.5, 1, 1], goal=[3.5, 1, 1], **camera
    )
    assert np.array_equal(picture, expected)
    red = np.all(picture == [int(PATH_COLOUR[k : k + 2], 16) for k in (1, 3, 5)], axis=-1)
    assert red.sum() > 3 * 0.1 * size[0]  # a stroke, not just the goal's disc
    col, row = np.floor(project([0.5, 1, 1], scene.bounds, **camera)[0]).astype(int)
    assert picture[row, col].tolist() == [int(START_COLOUR[k : k + 2], 16) for k in (1, 3, 5)]


def test_plan_png_to_an_unwritable_path_is_an_error_object(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "missing" / "snapshot.png"
    code, data = _run(capsys, "plan", str(_tiny_scene(tmp_path)), *_QUERY, "--png", str(out))
    assert code == 1
    assert data == {
        "error": "invalid_parameter",
        "detail": f"cannot write the PNG snapshot to {str(out)!r}: No such file or directory",
        "parameter": "png",
    }
    assert not out.exists()


def test_plan_png_size_out_of_range_is_an_error_object(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "snapshot.png"

    def no_build(*args: object, **kwargs: object) -> None:
        raise AssertionError("the snapshot size is checked before the scene is built")

    monkeypatch.setattr(cli, "Planner", no_build)
    code, data = _run(capsys, "plan", str(_tiny_scene(tmp_path)), *_QUERY, "--png", str(out), "--png-size", "8", "720")
    assert code == 1
    assert data == {
        "error": "invalid_parameter",
        "detail": "width must be an integer in [16, 4096], got 8",
        "parameter": "width",
    }
    assert not out.exists()


def test_plan_alternatives_prints_each_certified_path_with_its_route(capsys: pytest.CaptureFixture[str]) -> None:
    query = ["--start", "1", "1", "1", "--goal", "9", "5", "3", "--radius", "0.1", "--quiet"]
    code, data = _run(capsys, "plan", str(MESHES / "demo.json"), *query, "--alternatives", "3")
    assert code == 0 and len(data["alternatives"]) == 3
    scene = load_scene(MESHES / "demo.json")
    import trimesh

    meshes = [trimesh.Trimesh(vertices=o.world_vertices(), faces=o.faces, process=False) for o in scene.obstacles]
    assert data["path"] == data["alternatives"][0]["path"]  # the first is the plan's own
    for alternative in data["alternatives"]:
        check_path(alternative["path"], meshes, scene.bounds, 0.1)
        assert alternative["passes"] and all(len(pair) == 2 for pair in alternative["passes"])
    assert len({tuple(a["route"]) for a in data["alternatives"]}) == 3
    lengths = [a["length"] for a in data["alternatives"]]
    assert lengths == sorted(lengths)


@pytest.mark.parametrize(
    ("extra", "detail"),
    [
        (["--alternatives", "0"], "alternatives must be an integer from 1 to 8, got 0"),
        (["--alternatives", "2", "--via", "2.5", "5", "2"], "--alternatives 2 takes a start and a goal only, got 1"),
    ],
)
def test_plan_alternatives_out_of_range_or_with_via_sites_is_an_error_object(
    capsys: pytest.CaptureFixture[str], extra: list[str], detail: str
) -> None:
    query = ["--start", "1", "1", "1", "--goal", "9", "5", "3", "--quiet"]
    code, data = _run(capsys, "plan", str(MESHES / "demo.json"), *query, *extra)
    assert code == 1 and data["error"] == "invalid_parameter" and data["parameter"] == "alternatives"
    assert data["detail"].startswith(detail)
