"""``bench/convert_ompl.py``: OMPL.app cfgs and COLLADA worlds into the scenes folder the OMPL tests read."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from conftest import ROOT, import_script
from ompl_scenes import DEFAULT_DIR, ENV_VAR, load_results, load_scenes, missing_reason, scenes_dir

convert_ompl = import_script(ROOT / "bench" / "convert_ompl.py")

CFG = """[problem]
name=Slot
robot = Slot_robot.dae
world = Slot_env.dae
# a comment line, as OMPL.app's cfgs have
objective = length
start.x = -3.0
start.y = 0.5
start.z = 0
start.theta = 1.5
start.axis.x = 0
start.axis.y = 0
start.axis.z = 1
goal.x = 3.0
goal.y = 0.5
goal.z = 0.0
goal.theta = 0
goal.axis.x = 1
goal.axis.y = 0
goal.axis.z = 0
volume.min.x = -4
volume.min.y = -3
volume.min.z = -2
volume.max.x = 4
volume.max.y = 3
volume.max.z = 2

[planner]
rrtstar=
rrtstar.name=RRT*
rrtstar=
rrtstar.name=RRT*prune
"""


def test_cfg_problem_is_read_and_the_planner_section_may_repeat_keys() -> None:
    problem = convert_ompl.parse_cfg(CFG, source="Slot.cfg")
    assert problem.name == "Slot" and problem.world == "Slot_env.dae"
    np.testing.assert_array_equal(problem.start, [-3.0, 0.5, 0.0])
    np.testing.assert_array_equal(problem.goal, [3.0, 0.5, 0.0])
    np.testing.assert_array_equal(problem.bounds, [[-4, -3, -2], [4, 3, 2]])


def test_cfg_without_a_name_takes_the_file_name() -> None:
    assert convert_ompl.parse_cfg(CFG.replace("name=Slot\n", ""), source="Other.cfg").name == "Other"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[planner]\nrrt=\n", r"Bad\.cfg: no \[problem\] section"),
        (CFG.replace("volume.min.y = -3\n", ""), r"Bad\.cfg: \[problem\] has no volume\.min\.y"),
        (CFG.replace("world = Slot_env.dae\n", ""), r"Bad\.cfg: \[problem\] has no world"),
        (CFG.replace("goal.z = 0.0", "goal.z = up"), r"Bad\.cfg: \[problem\] goal is not three numbers"),
        (CFG.replace("volume.max.z = 2", "volume.max.z = -2"), r"Bad\.cfg: volume\.min .* must be below volume\.max"),
        ("no section header\n", r"Bad\.cfg: not a cfg file"),
    ],
)
def test_cfg_errors_name_the_file_and_the_key(text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        convert_ompl.parse_cfg(text, source="Bad.cfg")


def test_assimp_turns_z_up_into_y_up_by_a_rotation() -> None:
    points = np.array([[1.0, 2.0, 3.0], [-4.0, 5.0, -6.0]])
    np.testing.assert_array_equal(convert_ompl.assimp_frame(points, "Z_UP"), [[1.0, 3.0, -2.0], [-4.0, -6.0, -5.0]])
    np.testing.assert_array_equal(convert_ompl.assimp_frame(points, "Y_UP"), points)
    turned = convert_ompl.assimp_frame(np.eye(3), "Z_UP")
    assert np.linalg.det(turned) == pytest.approx(1.0)  # a rotation, not a mirror
    with pytest.raises(ValueError, match="up_axis must be 'Z_UP' or 'Y_UP', got 'X_UP'"):
        convert_ompl.assimp_frame(points, "X_UP")


def _slot_world() -> trimesh.Trimesh:
    """In OMPL.app's frame: a wall across x = 0 (0.2 thick) leaving a slot 1 < y < 3 of full height (-2 < z < 2)."""
    parts = []
    for y0, y1 in ((-3.0, 1.0), (3.0, 3.5)):
        box = trimesh.creation.box(extents=[0.2, y1 - y0, 4.0])
        box.apply_translation([0.0, 0.5 * (y0 + y1), 0.0])
        parts.append(box)
    joined = trimesh.util.concatenate(parts)
    assert isinstance(joined, trimesh.Trimesh)
    return joined


def _load(path: Path) -> trimesh.Trimesh:
    """A PLY's vertices and faces as stored."""
    mesh = trimesh.load(path, force="mesh", process=False)
    assert isinstance(mesh, trimesh.Trimesh)
    return mesh


def _triangles(mesh: trimesh.Trimesh) -> np.ndarray:
    """(f, 3, 3) corners of every face, each face's corners and then the faces in lexicographic order."""
    corners = np.round(np.asarray(mesh.vertices)[mesh.faces], 6)
    corners = np.stack([c[np.lexsort(c.T[::-1])] for c in corners])
    flat = corners.reshape(len(corners), -1)
    return corners[np.lexsort(flat.T[::-1])]


def test_a_checkout_becomes_a_scenes_folder(tmp_path: Path) -> None:
    """A Z-up COLLADA world comes back in OMPL.app's frame; the estimates are the slot's half-width and exact distances."""
    resources = tmp_path / "resources" / "3D"
    resources.mkdir(parents=True)
    world = _slot_world()
    raw = world.copy()
    raw.vertices = np.column_stack(
        [world.vertices[:, 0], -world.vertices[:, 2], world.vertices[:, 1]]
    )  # Assimp's turn, undone
    dae = (
        trimesh.exchange.dae.export_collada(raw).decode().replace("<up_axis>Y_UP</up_axis>", "<up_axis>Z_UP</up_axis>")
    )
    (resources / "Slot_env.dae").write_text(dae)
    (resources / "Slot.cfg").write_text(CFG)
    (resources / "Apartment.cfg").write_text("[problem]\nname=apartment\nworld = Apartment_env.dae\nstart.x = 1\n")
    entries, skipped = convert_ompl.convert(resources, tmp_path / "out", resolution=48)
    assert [e["name"] for e in entries] == ["Slot"]
    assert skipped == ["Apartment.cfg: [problem] has no volume.min.x, volume.min.y, volume.min.z"]
    assert json.loads((tmp_path / "out" / "scenes.json").read_text()) == entries
    entry = entries[0]
    assert entry["mesh"] == "Slot_env.ply" and entry["triangles"] == 24 and entry["watertight"] is True
    assert (
        entry["bounds"] == [[-4, -3, -2], [4, 3, 2]] and entry["start"] == [-3, 0.5, 0] and entry["goal"] == [3, 0.5, 0]
    )
    written = _load(tmp_path / "out" / "Slot_env.ply")
    np.testing.assert_allclose(
        _triangles(written), _triangles(world), atol=1e-6
    )  # COLLADA keeps the triangles, not their order
    h = 8.0 / 48
    assert entry["start_clearance"] == pytest.approx(2.9, abs=1e-4)  # to the wall's face x = -0.1
    assert entry["bottleneck_radius_estimate"] == pytest.approx(
        1.0, abs=h
    )  # the slot's half-width (its ends are the bounds)
    assert entry["ball_radius"] == pytest.approx(entry["bottleneck_radius_estimate"] / 2, abs=1e-4)


def test_only_the_named_scenes_and_each_must_exist(tmp_path: Path) -> None:
    (tmp_path / "Slot.cfg").write_text(CFG)
    with pytest.raises(
        ValueError, match=r"defines \['Home', 'Slot'\]; skipped: \['Slot.cfg: world Slot_env.dae not found'\]"
    ):
        convert_ompl.convert(tmp_path, tmp_path / "out", names=["Home", "Slot"], estimate=False)


def test_scenes_folder_is_the_variable_else_shared_beside_the_repository(tmp_path: Path) -> None:
    assert scenes_dir({ENV_VAR: str(tmp_path)}) == tmp_path
    assert scenes_dir({ENV_VAR: ""}) == scenes_dir({}) == DEFAULT_DIR == ROOT.parent / "shared" / "scenes" / "ompl"
    reason = missing_reason(tmp_path)
    assert reason is not None and ENV_VAR in reason and "bench/convert_ompl.py" in reason
    with pytest.raises(FileNotFoundError, match=ENV_VAR):
        load_scenes(tmp_path)
    (tmp_path / "scenes.json").write_text(json.dumps([{"name": "Home", "mesh": "Home_env.ply"}]))
    assert missing_reason(tmp_path, ("Home",)) is None
    assert "have no ['cubicles']" in str(missing_reason(tmp_path, ("Home", "cubicles")))
    assert load_scenes(tmp_path)["Home"]["mesh_path"] == str((tmp_path / "Home_env.ply").resolve())


def test_stored_ompl_results_cover_the_six_scenes_for_both_robots() -> None:
    results = load_results()
    assert sorted(results) == ["Abstract", "Easy", "Home", "Twistycooler", "bugtrap", "cubicles"]
    for name, result in results.items():
        assert result["ball_radius"] > 0, name
        for robot in ("ompl_5s_point", "ompl_5s_ball"):
            assert set(result[robot]) == {"BITstar", "PRMstar", "RRTConnect", "RRTstar"}, (name, robot)


RAW = scenes_dir() / "raw"


@pytest.mark.skipif(
    not (RAW.is_dir() and (RAW.parent / "scenes.json").is_file()),
    reason=f"no OMPL.app raw files at {RAW} (set RFVOL_OMPL_SCENES to the shared scenes folder, which keeps them in raw/)",
)
def test_the_shared_scenes_are_what_the_script_makes_of_their_raw_files(tmp_path: Path) -> None:
    """Same bounds, start, goal, mesh, counts; the same vertices (the PLYs hold float32) and faces; r* within a voxel."""
    shared = {e["name"]: e for e in json.loads((RAW.parent / "scenes.json").read_text())}
    entries, _ = convert_ompl.convert(RAW, tmp_path, estimate=False)
    made = {e["name"]: e for e in entries}
    assert set(made) == set(shared)
    for name, entry in made.items():
        for key in ("mesh", "triangles", "watertight", "bounds", "start", "goal"):
            assert entry[key] == shared[name][key], (name, key)
        ours, theirs = (_load(folder / entry["mesh"]) for folder in (tmp_path, RAW.parent))
        scale = float(np.abs(theirs.vertices).max())
        np.testing.assert_allclose(ours.vertices, theirs.vertices, rtol=0, atol=1e-6 * scale, err_msg=name)
        np.testing.assert_array_equal(ours.faces, theirs.faces, err_msg=name)
    estimated, _ = convert_ompl.convert(RAW, tmp_path / "estimated", names=["bugtrap"], resolution=64)
    pitch = float(np.max(np.subtract(*shared["bugtrap"]["bounds"][::-1]))) / 64
    assert estimated[0]["bottleneck_radius_estimate"] == pytest.approx(
        shared["bugtrap"]["bottleneck_radius_estimate"], abs=pitch
    )
    for key in ("start_clearance", "goal_clearance"):
        assert estimated[0][key] == pytest.approx(shared["bugtrap"][key], abs=1e-3)
