"""``bounds_mode``: walls the ball stays inside (the default), or a box that confines only its centre (OMPL's)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from checker import check_path, world_meshes

from rfvol.cli import main
from rfvol.errors import InvalidParameterError, PointBlockedError, SceneFileError
from rfvol.planner import Planner
from rfvol.scene_file import scene_from_dict

SPEC = {
    "bounds": [[0, 0, 0], [10, 4, 3]],
    "resolution": 50,
    "obstacles": [
        {
            "id": "block",
            "primitive": {"type": "box", "extents": [2.0, 2.0, 3.4]},
            "transform": [[1, 0, 0, 5], [0, 1, 0, 2], [0, 0, 1, 1.5], [0, 0, 0, 1]],
        }
    ],
}
START, GOAL = [0.0, 0.0, 1.5], [10.0, 4.0, 1.5]  # corners of the box's faces, as OMPL.app's volumes are often drawn


def _planner(mode: str) -> Planner:
    return Planner(scene_from_dict({**SPEC, "bounds_mode": mode}))


def test_walls_refuse_a_site_on_the_bounds() -> None:
    with pytest.raises(
        PointBlockedError, match=r"start \[0\.0, 0\.0, 1\.5\] is blocked: its clearance 0 to the bounds"
    ):
        _planner("walls").plan(START, GOAL, radius=0.2)


def test_centre_plans_from_the_faces_and_keeps_the_centre_inside() -> None:
    planner = _planner("centre")
    assert planner.scene.bounds_mode == "centre"
    result = planner.plan(START, GOAL, radius=0.2)
    box = planner.scene.bounds
    assert np.all(result.path >= box[0]) and np.all(result.path <= box[1])  # the centre never leaves the box
    far = np.array([box[0] - 1e6, box[1] + 1e6])  # the bounds are no obstacle: only the block is checked
    check_path(result.path, world_meshes(planner), far, 0.2)
    # the clearance the planner reports and keeps comes from the block alone, up to a voxel
    assert result.min_clearance >= 0.2
    assert planner.fields.exact_clearance(np.array([START]))[0][0] == pytest.approx(
        np.linalg.norm(np.array(START) - [4.0, 1.0, 1.5]), abs=1e-6
    )


def test_the_zone_and_the_clearance_ignore_the_bounds_in_centre_mode() -> None:
    walls, centre = _planner("walls"), _planner("centre")
    # near a face and far from the block, the walls bound the clearance; in centre mode the block does
    corner = np.array([[0.1, 0.1, 0.1]])
    assert walls.fields.exact_clearance(corner)[0][0] == pytest.approx(0.1)
    assert centre.fields.exact_clearance(corner)[0][0] == pytest.approx(np.linalg.norm([3.9, 0.9, 0.0]), abs=1e-6)
    h = walls.grid.pitch
    assert walls.fields.clearance[0, 0, 0] == pytest.approx(h / 2)  # the corner voxel's centre, half a voxel in
    assert centre.fields.clearance[0, 0, 0] > 3.0  # there only the block counts
    assert (centre.zone(alpha=0.9, tau=0.5) != walls.zone(alpha=0.9, tau=0.5)).any()


def test_a_bad_bounds_mode_is_refused_naming_the_key() -> None:
    with pytest.raises(
        InvalidParameterError, match=r"bounds_mode must be one of \['walls', 'centre'\], got 'center'"
    ) as caught:
        scene_from_dict({**SPEC, "bounds_mode": "center"})
    assert caught.value.parameter == "bounds_mode"
    with pytest.raises(SceneFileError, match="unknown keys"):
        scene_from_dict({**SPEC, "bounds_modes": "centre"})


def test_the_command_lines_bounds_mode_overrides_the_scene_files(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    scene = tmp_path / "block.json"
    scene.write_text(json.dumps(SPEC))  # walls, the default
    ends = ["--start", *map(str, START), "--goal", *map(str, GOAL), "--radius", "0.2", "--quiet"]
    assert main(["plan", str(scene), *ends]) == 1
    refused = json.loads(capsys.readouterr().out)
    assert refused["error"] == "point_blocked" and "its clearance 0 to the bounds" in refused["detail"]
    assert main(["plan", str(scene), *ends, "--bounds-mode", "centre"]) == 0
    path = np.array(json.loads(capsys.readouterr().out)["path"])
    assert path[0].tolist() == START and path[-1].tolist() == GOAL
    box = np.array(SPEC["bounds"], dtype=float)
    assert np.all(path >= box[0]) and np.all(path <= box[1])
    with pytest.raises(SystemExit):
        main(["plan", str(scene), *ends, "--bounds-mode", "center"])
    assert "invalid choice: 'center'" in capsys.readouterr().err
