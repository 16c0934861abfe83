"""Triangle counts read from headers and streamed counts, against trimesh's parse; part counts against trimesh's split."""

from __future__ import annotations

import io
import json

import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scenes import translate

import rfvol.mesh_size
from rfvol.errors import InvalidParameterError, LimitExceededError, MeshError, SceneFileError
from rfvol.mesh_io import MESH_FORMATS, count_parts, load_mesh
from rfvol.mesh_size import least_triangles
from rfvol.scene_file import scene_from_dict

BOUNDS = [[0, 0, 0], [10, 10, 10]]


def _exported(mesh: trimesh.Trimesh, file_type: str) -> bytes:
    if file_type == "gltf":
        files = trimesh.Scene(mesh).export(file_type="gltf")
        return bytes(files["model.gltf"])
    data = mesh.export(file_type=file_type)
    return data.encode() if isinstance(data, str) else bytes(data)


@pytest.mark.parametrize("file_type", MESH_FORMATS)
@pytest.mark.parametrize("chunk", [5, 1 << 20])
def test_the_count_is_the_parsed_count_for_triangle_files(
    file_type: str, chunk: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(rfvol.mesh_size, "_CHUNK", chunk)  # 5-byte chunks cut every record somewhere
    mesh = trimesh.creation.icosphere(subdivisions=2)
    data = _exported(mesh, file_type)
    stream = io.BytesIO(data)
    stream.seek(17)
    assert least_triangles(stream, file_type) == len(mesh.faces) == 320
    assert stream.tell() == 0  # left at its start for the parser
    if file_type != "gltf":  # the text glTF's buffers live in other files
        assert len(load_mesh(data, file_type=file_type).faces) == 320


def test_ascii_stl_and_polygons_give_a_lower_bound(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(rfvol.mesh_size, "_CHUNK", 3)
    box = trimesh.creation.box()
    ascii_stl = trimesh.exchange.stl.export_stl_ascii(box).encode()
    assert least_triangles(io.BytesIO(ascii_stl), "stl") == 12
    quads = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nf 1 2 3 4\nf 1 2 6 5\nf\t1 2 3\n"
    counted = least_triangles(io.BytesIO(quads), "obj")
    parsed = len(load_mesh(quads, file_type="obj").faces)
    assert counted == 2 and parsed == 4  # a quad is two triangles: the count stays below


def test_headers_that_say_nothing_give_zero() -> None:
    for file_type, data in [
        ("ply", b"not a ply"),
        ("off", b"OFF\n"),
        ("glb", b"glTF\x02"),
        ("gltf", b"{"),
        ("dae", b"<COLLADA/>"),
    ]:
        assert least_triangles(io.BytesIO(data), file_type) == 0


@settings(max_examples=25, deadline=None, derandomize=True, database=None)
@given(st.lists(st.integers(0, 5), min_size=1, max_size=12))
def test_part_count_equals_the_split(gaps: list[int]) -> None:
    boxes = []
    x = 0.0
    for gap in gaps:  # touching boxes (gap 0) share no edge: each is its own part, as in trimesh
        boxes.append(trimesh.creation.box(extents=[1, 1, 1]).apply_translation([x, 0, 0]))
        x += 1.0 + gap
    mesh = trimesh.util.concatenate(boxes)
    assert isinstance(mesh, trimesh.Trimesh)
    assert count_parts(mesh) == len(mesh.split(only_watertight=False)) == len(gaps)


def test_a_split_over_the_limit_is_refused_before_splitting(monkeypatch: pytest.MonkeyPatch) -> None:
    def no_split(*_: object, **__: object) -> None:
        raise AssertionError("split before the limit was checked")

    boxes = trimesh.util.concatenate([trimesh.creation.box().apply_translation([3 * i, 0, 0]) for i in range(5)])
    assert isinstance(boxes, trimesh.Trimesh)
    spec = {
        "bounds": BOUNDS,
        "obstacles": [
            {"id": "boxes", "mesh": "b", "split": True},
            {"id": "p", "primitive": {"type": "sphere", "radius": 1}},
        ],
    }
    monkeypatch.setattr(trimesh.Trimesh, "split", no_split)
    with pytest.raises(LimitExceededError, match="splits into 5 parts, more than the 4 obstacles") as info:
        scene_from_dict(spec, resolve_mesh=lambda _: boxes, max_obstacles=5)  # the sphere takes one of five
    assert info.value.limit == 4 and info.value.parameter == "split"
    monkeypatch.undo()
    assert len(scene_from_dict(spec, resolve_mesh=lambda _: boxes, max_obstacles=6).obstacles) == 6


def test_the_grid_and_the_entry_count_are_checked_before_any_mesh() -> None:
    def no_mesh(_: str) -> trimesh.Trimesh:
        raise AssertionError("a mesh was read before a cheaper limit")

    spec = {"bounds": BOUNDS, "resolution": 10_000, "obstacles": [{"id": "m", "mesh": "m"}]}
    with pytest.raises(InvalidParameterError, match="voxels"):
        scene_from_dict(spec, resolve_mesh=no_mesh, max_voxels=1_000_000)
    many = {"bounds": BOUNDS, "obstacles": [{"id": f"m{i}", "mesh": "m"} for i in range(3)]}
    with pytest.raises(LimitExceededError, match="at most 2 obstacles, got 3"):
        scene_from_dict(many, resolve_mesh=no_mesh, max_obstacles=2)


@pytest.mark.parametrize(
    ("obstacle", "error", "message"),
    [
        (
            {"primitive": {"type": "box", "extents": [1, 1, 1]}, "transform": translate(2e9, 0, 0)},
            InvalidParameterError,
            "translation must lie within",
        ),
        ({"primitive": {"type": "sphere", "radius": 2e9}}, SceneFileError, r"radius <= 1e\+09"),
        ({"primitive": {"type": "cylinder", "radius": 1, "height": float("inf")}}, SceneFileError, r"height <= 1e\+09"),
    ],
)
def test_numbers_entering_the_geometry_have_the_bounds_range(obstacle: dict, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        scene_from_dict({"bounds": BOUNDS, "obstacles": [{"id": "o", **obstacle}]})


def test_mesh_coordinates_have_the_bounds_range() -> None:
    far = trimesh.Trimesh(
        vertices=[[0.0, 0.0, 0.0], [2e9, 0.0, 0.0], [0.0, 1.0, 0.0]], faces=[[0, 1, 2]], process=False
    )
    with pytest.raises(MeshError, match=r"beyond ±1e\+09"):
        scene_from_dict({"bounds": BOUNDS, "obstacles": [{"id": "far", "mesh": "far"}]}, resolve_mesh=lambda _: far)
    near = trimesh.Trimesh(
        vertices=[[0.0, 0.0, 0.0], [1e9, 0.0, 0.0], [0.0, 1.0, 0.0]], faces=[[0, 1, 2]], process=False
    )
    assert scene_from_dict(
        {"bounds": BOUNDS, "obstacles": [{"id": "near", "mesh": "near"}]}, resolve_mesh=lambda _: near
    )


def test_comments_and_geometry_no_node_draws_are_not_counted(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(rfvol.mesh_size, "_CHUNK", 7)  # comments and tags cut at chunk ends
    mesh = trimesh.creation.icosphere(subdivisions=2)
    dae = _exported(mesh, "dae")
    unused = b'<!-- <triangles count="5000000"> --><library_geometries><geometry id="spare"><mesh><triangles count="9"/></mesh></geometry></library_geometries>'
    at = dae.index(b"<library_geometries")
    padded = dae[:at] + unused + dae[at:]
    assert least_triangles(io.BytesIO(padded), "dae") == 320
    assert len(load_mesh(padded, file_type="dae").faces) == 320
    document = json.loads(_exported(mesh, "gltf"))
    document["meshes"].append(document["meshes"][0])  # a second mesh no node draws
    assert least_triangles(io.BytesIO(json.dumps(document).encode()), "gltf") == 320
