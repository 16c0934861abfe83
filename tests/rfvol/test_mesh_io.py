"""Tests of mesh reading and primitives (rfvol.mesh_io): formats, placement in a scene, errors."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh
from conftest import BOUNDS, MESHES, one_obstacle, write
from scenes import translate

from rfvol.errors import MeshError, SceneFileError
from rfvol.mesh_io import MESH_FORMATS, load_mesh, primitive_mesh
from rfvol.scene_file import load_scene, scene_from_dict

# --- primitives ------------------------------------------------------------------------------


def test_box_primitive() -> None:
    mesh = primitive_mesh({"type": "box", "extents": [1.0, 2.0, 3.0]})
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert len(mesh.faces) == 12
    np.testing.assert_allclose(mesh.bounds, [[-0.5, -1.0, -1.5], [0.5, 1.0, 1.5]], rtol=0, atol=1e-15)
    assert mesh.volume == pytest.approx(6.0, rel=1e-12)


def test_sphere_primitive() -> None:
    mesh = primitive_mesh({"type": "sphere", "radius": 0.75})
    assert mesh.is_watertight and mesh.is_winding_consistent
    np.testing.assert_allclose(np.linalg.norm(mesh.vertices, axis=1), 0.75, rtol=1e-12)
    np.testing.assert_allclose(mesh.bounds, [[-0.75] * 3, [0.75] * 3], rtol=0, atol=1e-12)
    assert mesh.volume > 0  # outward normals


def test_cylinder_primitive() -> None:
    mesh = primitive_mesh({"type": "cylinder", "radius": 0.5, "height": 2.0})
    assert mesh.is_watertight and mesh.is_winding_consistent
    np.testing.assert_allclose(mesh.bounds, [[-0.5, -0.5, -1.0], [0.5, 0.5, 1.0]], rtol=0, atol=1e-12)
    # axis z: every vertex off the axis (the cap centres are on it) lies on the rim
    off_axis = np.hypot(mesh.vertices[:, 0], mesh.vertices[:, 1])
    off_axis = off_axis[off_axis > 1e-12]
    assert len(off_axis) == 2 * 48
    np.testing.assert_allclose(off_axis, 0.5, rtol=1e-12)


def test_primitives_in_a_scene_are_watertight_and_placed_by_their_transform() -> None:
    scene = scene_from_dict(
        {
            "bounds": BOUNDS,
            "obstacles": [
                {"id": "box", "primitive": {"type": "box", "extents": [1, 2, 3]}, "transform": translate(1, 0, 0)},
                {"id": "ball", "primitive": {"type": "sphere", "radius": 0.5}, "transform": translate(0, 2, 0)},
                {
                    "id": "can",
                    "primitive": {"type": "cylinder", "radius": 0.5, "height": 2},
                    "transform": translate(0, 0, -3),
                },
            ],
        }
    )
    by_id = {o.id: o for o in scene.obstacles}
    assert all(o.watertight for o in scene.obstacles)
    np.testing.assert_allclose(by_id["box"].world_bounds(), [[0.5, -1, -1.5], [1.5, 1, 1.5]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(by_id["ball"].world_bounds(), [[-0.5, 1.5, -0.5], [0.5, 2.5, 0.5]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(by_id["can"].world_bounds(), [[-0.5, -0.5, -4], [0.5, 0.5, -2]], rtol=0, atol=1e-12)
    assert {o.id: o.source for o in scene.obstacles} == {"box": "box", "ball": "sphere", "can": "cylinder"}
    assert scene.resolution == 64  # the default when neither resolution nor pitch is given


def test_a_rotation_turns_the_box() -> None:
    quarter_turn_about_z = [[0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    scene = scene_from_dict(
        one_obstacle(primitive={"type": "box", "extents": [1, 2, 3]}, transform=quarter_turn_about_z)
    )
    np.testing.assert_allclose(scene.obstacles[0].world_bounds(), [[-1, -0.5, -1.5], [1, 0.5, 1.5]], rtol=0, atol=1e-12)
    # to_local undoes the placement
    obstacle = scene.obstacles[0]
    np.testing.assert_allclose(obstacle.to_local(obstacle.world_vertices()), obstacle.vertices, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"type": "cone", "radius": 1}, r"^primitive type of 'p' must be 'box', 'sphere' or 'cylinder', got 'cone'$"),
        ({"radius": 1}, r"^primitive type of 'p' must be 'box', 'sphere' or 'cylinder', got None$"),
        ({"type": "sphere", "radius": -1}, r"^primitive 'sphere' of 'p' needs 0 < radius <= 1e\+09, got -1$"),
        ({"type": "sphere", "radius": True}, r"^primitive 'sphere' of 'p' needs 0 < radius <= 1e\+09, got True$"),
        ({"type": "sphere"}, r"^primitive 'sphere' of 'p' needs 0 < radius <= 1e\+09, got None$"),
        (
            {"type": "cylinder", "radius": 1, "height": math.nan},
            r"^primitive 'cylinder' of 'p' needs 0 < height <= 1e\+09, got nan$",
        ),
        (
            {"type": "box", "extents": [1, 0, 1]},
            r"^box of 'p' needs extents \[x, y, z\] with 0 < each <= 1e\+09, got \[1, 0, 1\]$",
        ),
        (
            {"type": "box", "extents": [1, 1]},
            r"^box of 'p' needs extents \[x, y, z\] with 0 < each <= 1e\+09, got \[1, 1\]$",
        ),
        ({"type": "box", "extents": [1, 1, 1], "radius": 2}, r"^primitive 'box' of 'p' has unknown keys \['radius'\]$"),
        ([1, 2, 3], r"^primitive of 'p' must be an object, got \[1, 2, 3\]$"),
    ],
)
def test_bad_primitives_are_rejected(spec: object, message: str) -> None:
    with pytest.raises(SceneFileError, match=message):
        primitive_mesh(spec, name="p")  # type: ignore[arg-type]


# --- mesh files ------------------------------------------------------------------------------


def test_wall_stl() -> None:
    mesh = load_mesh(MESHES / "wall.stl")
    assert len(mesh.faces) == 36
    np.testing.assert_allclose(mesh.bounds, [[-0.1, 0.0, 0.0], [0.1, 6.0, 4.0]], rtol=0, atol=1e-6)


def test_torus_obj_is_watertight() -> None:
    mesh = load_mesh(MESHES / "torus.obj")
    assert mesh.is_watertight and mesh.is_winding_consistent
    np.testing.assert_allclose(mesh.bounds, [[-1.05, -1.05, -0.25], [1.05, 1.05, 0.25]], rtol=0, atol=1e-9)
    assert mesh.euler_number == 0  # a torus


def test_canopy_ply_is_an_open_surface() -> None:
    scene = scene_from_dict({"bounds": BOUNDS, "obstacles": [{"id": "canopy", "mesh": str(MESHES / "canopy.ply")}]})
    (canopy,) = scene.obstacles
    assert canopy.watertight is False
    assert len(canopy.faces) == 32
    np.testing.assert_allclose(canopy.world_bounds(), [[-1.0, -1.0, 0.0], [1.0, 1.0, 1.0]], rtol=0, atol=1e-9)


def test_split_wall_gives_one_watertight_obstacle_per_box() -> None:
    scene = scene_from_dict(
        {
            "bounds": [[-1, -1, -1], [1, 7, 5]],
            "obstacles": [{"id": "wall", "mesh": str(MESHES / "wall.stl"), "split": True}],
        }
    )
    assert [o.id for o in scene.obstacles] == ["wall.0", "wall.1", "wall.2"]
    assert all(o.watertight and len(o.faces) == 12 for o in scene.obstacles)
    assert all(o.source == str(MESHES / "wall.stl") for o in scene.obstacles)
    # the three boxes: left of the door, right of it, the lintel (in some order)
    boxes = sorted(np.round(o.world_bounds(), 5).tolist() for o in scene.obstacles)
    assert boxes == [
        [[-0.1, 0.0, 0.0], [0.1, 2.4, 4.0]],
        [[-0.1, 2.4, 2.4], [0.1, 3.6, 4.0]],
        [[-0.1, 3.6, 0.0], [0.1, 6.0, 4.0]],
    ]


def test_unsplit_wall_is_one_obstacle() -> None:
    scene = scene_from_dict(
        {"bounds": [[-1, -1, -1], [1, 7, 5]], "obstacles": [{"id": "wall", "mesh": str(MESHES / "wall.stl")}]}
    )
    assert [o.id for o in scene.obstacles] == ["wall"]
    assert len(scene.obstacles[0].faces) == 36


def test_mesh_paths_are_relative_to_the_scene_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    folder = tmp_path / "scenes"
    folder.mkdir()
    shutil.copy(MESHES / "torus.obj", folder / "ring.obj")
    scene_file = folder / "scene.json"
    scene_file.write_text(
        json.dumps(
            {
                "bounds": BOUNDS,
                "resolution": 16,
                "obstacles": [{"id": "ring", "mesh": "ring.obj", "transform": translate(1, 2, 3)}],
            }
        ),
        encoding="utf-8",
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the lookup must not depend on the working directory
    scene = load_scene(scene_file)
    (ring,) = scene.obstacles
    reference = load_mesh(MESHES / "torus.obj")
    np.testing.assert_array_equal(ring.vertices, reference.vertices)
    np.testing.assert_array_equal(ring.faces, reference.faces)
    np.testing.assert_allclose(ring.world_bounds(), reference.bounds + np.array([1, 2, 3]), rtol=0, atol=1e-12)
    assert ring.watertight and ring.source == "ring.obj"


def test_a_missing_mesh_in_a_scene_file_is_named(tmp_path: Path) -> None:
    scene_file = tmp_path / "scene.json"
    scene_file.write_text(
        json.dumps({"bounds": BOUNDS, "obstacles": [{"id": "x", "mesh": "nowhere.stl"}]}), encoding="utf-8"
    )
    with pytest.raises(MeshError, match=r"^mesh file 'nowhere\.stl' does not exist$"):
        load_scene(scene_file)


def test_demo_scene_loads() -> None:
    scene = load_scene(MESHES / "demo.json")
    assert [o.id for o in scene.obstacles] == ["canopy", "pillar", "torus", "wall"]
    assert {o.id: o.watertight for o in scene.obstacles} == {
        "canopy": False,
        "pillar": True,
        "torus": True,
        "wall": False,
    }
    assert scene.obstacle("torus").weight == pytest.approx(math.tan(math.radians(40)), rel=1e-15)


@pytest.mark.parametrize("file_type", ["stl", "obj", "ply", "off", "glb"])
def test_round_trip_through_each_format(tmp_path: Path, file_type: str) -> None:
    assert file_type in MESH_FORMATS
    box = trimesh.creation.box(extents=[1.0, 2.0, 3.0])
    path = tmp_path / f"box.{file_type}"
    box.export(path)
    for loaded in (load_mesh(path), load_mesh(path.read_bytes(), file_type=file_type.upper())):
        assert len(loaded.faces) == 12
        assert loaded.is_watertight
        np.testing.assert_allclose(loaded.bounds, [[-0.5, -1.0, -1.5], [0.5, 1.0, 1.5]], rtol=0, atol=1e-6)
        assert loaded.volume == pytest.approx(6.0, rel=1e-6)


def test_glb_round_trip_keeps_the_geometry(tmp_path: Path) -> None:
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    sphere.apply_translation([1.0, -2.0, 0.25])
    path = tmp_path / "ball.glb"
    sphere.export(path)
    loaded = load_mesh(path)
    assert len(loaded.faces) == len(sphere.faces)
    assert loaded.is_watertight
    np.testing.assert_allclose(loaded.bounds, sphere.bounds, rtol=0, atol=1e-6)  # glTF stores float32
    np.testing.assert_allclose(loaded.volume, sphere.volume, rtol=1e-5)


def test_collada_round_trip(tmp_path: Path) -> None:
    pytest.importorskip("collada")
    box = trimesh.creation.box(extents=[1.0, 2.0, 3.0])
    box.apply_translation([0.5, 0.0, -1.0])
    path = tmp_path / "b.dae"
    box.export(path)
    loaded = load_mesh(path)
    assert len(loaded.faces) == 12
    assert loaded.is_watertight
    np.testing.assert_allclose(loaded.bounds, [[0.0, -1.0, -2.5], [1.0, 1.0, 0.5]], rtol=0, atol=1e-6)
    scene = scene_from_dict({"bounds": BOUNDS, "obstacles": [{"id": "dae", "mesh": "b.dae"}]}, base_dir=tmp_path)
    assert scene.obstacles[0].watertight


# --- load_mesh errors ------------------------------------------------------------------------


def test_load_mesh_missing_file(tmp_path: Path) -> None:
    missing = tmp_path / "absent.stl"
    with pytest.raises(MeshError, match=r"^mesh file '.*absent\.stl' does not exist$") as info:
        load_mesh(missing)
    assert info.value.parameter == "mesh"


def test_load_mesh_unsupported_suffix(tmp_path: Path) -> None:
    path = write(tmp_path / "cloud.xyz", "0 0 0\n1 0 0\n0 1 0\n")
    with pytest.raises(
        MeshError, match=r"file type 'xyz' is not one of \['stl', 'obj', 'ply', 'off', 'glb', 'gltf', 'dae'\]$"
    ) as info:
        load_mesh(path)
    assert info.value.parameter == "file_type"
    with pytest.raises(MeshError, match=r"^mesh 'upload': file type '3mf' is not one of"):
        load_mesh(b"PK", file_type=".3MF")


def test_load_mesh_bytes_need_a_file_type() -> None:
    with pytest.raises(MeshError, match=r"^file_type is required to read a mesh from bytes$"):
        load_mesh(b"solid x\nendsolid x\n")


@pytest.mark.parametrize(
    ("data", "file_type"),
    [
        (b"garbage", "stl"),
        ((MESHES / "wall.stl").read_bytes()[:100], "stl"),  # header and a bit: truncated binary STL
        ((MESHES / "wall.stl").read_bytes()[:942], "stl"),  # half the triangles
        (b"\x00\xff\x10garbage", "ply"),
        (b"glTF garbage", "glb"),
    ],
)
def test_load_mesh_garbage_bytes(data: bytes, file_type: str) -> None:
    # trimesh either raises (wrapped, with the reason) or returns nothing: both are MeshError
    with pytest.raises(MeshError, match=rf"^mesh 'upload' (has no triangles|could not be read as {file_type}: )"):
        load_mesh(data, file_type=file_type)


def test_load_mesh_truncated_glb_keeps_the_reason() -> None:
    data = trimesh.creation.box().export(file_type="glb")
    with pytest.raises(MeshError, match=r"^mesh 'upload' could not be read as glb: \w+") as info:
        load_mesh(data[: len(data) // 2], file_type="glb")
    assert info.value.__cause__ is not None


def test_load_mesh_empty_obj(tmp_path: Path) -> None:
    path = write(tmp_path / "empty.obj", "")
    with pytest.raises(MeshError, match=r"^mesh '.*empty\.obj' has no triangles$"):
        load_mesh(path)


def test_load_mesh_obj_with_vertices_but_no_faces(tmp_path: Path) -> None:
    path = write(tmp_path / "points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(MeshError, match=r"^mesh 'points' has no triangles$"):
        load_mesh(path, name="points")


def test_load_mesh_obj_with_a_nan_vertex(tmp_path: Path) -> None:
    path = write(tmp_path / "nan.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n")
    with pytest.raises(MeshError, match=r"^mesh 'nan' has 1 vertices with NaN or infinite coordinates$"):
        load_mesh(path, name="nan")


def test_load_mesh_obj_whose_faces_have_no_area(tmp_path: Path) -> None:
    # three collinear vertices, and a face that repeats a vertex
    path = write(tmp_path / "flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n")
    with pytest.raises(MeshError, match=r"^mesh 'flat' has no triangle of non-zero area \(2 degenerate faces\)$"):
        load_mesh(path, name="flat")


def test_load_mesh_drops_the_faces_without_area(tmp_path: Path) -> None:
    path = write(tmp_path / "mixed.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n")
    mesh = load_mesh(path)
    assert len(mesh.faces) == 1
    assert len(mesh.vertices) == 3  # the unreferenced vertex is gone too
