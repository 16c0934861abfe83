"""The block-culled lattice distance against the per-face numpy reference, and the culling itself."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh
from conftest import MESHES
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rfvol import lattice
from rfvol.distance import Backend, MeshDistance, open3d_module, point_triangle_distance, winding_number
from rfvol.errors import InvalidParameterError
from rfvol.field import SceneFields
from rfvol.lattice import grouped_distance, lattice_distance
from rfvol.mesh_io import load_mesh
from rfvol.scene_file import scene_from_dict

BACKENDS: list[Backend] = ["reference", "open3d"] if open3d_module() is not None else ["reference"]


def _reference(mesh: trimesh.Trimesh, points: np.ndarray, watertight: bool) -> np.ndarray:
    flat = points.reshape(-1, 3)
    triangles = mesh.vertices[mesh.faces]
    values = point_triangle_distance(flat, triangles)
    if watertight:
        values[np.abs(winding_number(flat, triangles)) > 0.5] *= -1.0
    return values.reshape(points.shape[:3])


def _lattice(origin: np.ndarray, pitch: float, shape: tuple[int, int, int], rotation: np.ndarray) -> np.ndarray:
    axes = [origin[d] + pitch * np.arange(shape[d]) for d in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1) @ rotation.T


def _mesh(kind: str, seed: int) -> tuple[trimesh.Trimesh, bool]:
    rng = np.random.default_rng(seed)
    if kind == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=int(rng.integers(0, 3)), radius=float(rng.uniform(0.3, 1.5)))
    elif kind == "box":
        mesh = trimesh.creation.box(extents=rng.uniform(0.2, 2.0, 3))
    elif kind == "torus":
        mesh = trimesh.creation.torus(major_radius=1.0, minor_radius=float(rng.uniform(0.1, 0.4)))
    else:  # a soup of triangles, sizes from slivers to the whole box
        vertices = rng.uniform(-1.5, 1.5, (24, 3))
        faces = np.array([f for f in rng.integers(0, 24, (30, 3)) if len(set(f)) == 3])
        mesh = trimesh.Trimesh(vertices, faces, process=False)
        mesh.update_faces(mesh.nondegenerate_faces())
    mesh.apply_transform(trimesh.transformations.random_rotation_matrix(rng.random(3)))
    mesh.apply_translation(rng.uniform(-0.5, 0.5, 3))
    return mesh, kind != "soup"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(["sphere", "box", "torus", "soup"]),
    seed=st.integers(0, 2**31),
    pitch=st.floats(0.04, 0.4),
    shape=st.tuples(st.integers(1, 24), st.integers(1, 24), st.integers(1, 24)),
    backend=st.sampled_from(BACKENDS),
)
def test_equals_the_per_face_reference_whatever_the_grouping(
    kind: str, seed: int, pitch: float, shape: tuple[int, int, int], backend: Backend
) -> None:
    mesh, watertight = _mesh(kind, seed)
    rng = np.random.default_rng(seed + 1)
    rotation = trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3]
    points = _lattice(rng.uniform(-3.0, 0.0, 3), pitch, shape, rotation)
    distance = MeshDistance(mesh.vertices, mesh.faces, watertight=watertight, backend=backend)
    full = lattice_distance(distance, points)
    expected = _reference(mesh, points, watertight)
    scale = float(np.ptp(mesh.vertices, axis=0).max() + np.abs(points).max())
    assert full.shape == shape
    assert np.abs(full - expected).max() <= 1e-6 * scale
    # a partial re-query of some voxels (other blocks, other centres) gives them the same values, bit for bit,
    # where the kernel answers them (crowded blocks go to the mesh's own query, which the law does not cover)
    cells = np.indices(shape).reshape(3, -1).T
    some = rng.random(len(cells)) < rng.uniform(0.05, 1.0)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(lattice, "CROWDED_BLOCK", 2**40)
        patch.setattr(lattice, "CROWDED_PARENT", 2**40)
        kernel = lattice_distance(distance, points)
        again = grouped_distance(distance, points.reshape(-1, 3)[some], cells[some])
    assert np.abs(kernel - expected).max() <= 1e-6 * scale
    assert np.array_equal(again, kernel.reshape(-1)[some])


class _Counting(MeshDistance):
    """A mesh that counts the points its own query answers."""

    asked = 0

    def distance(self, points: np.ndarray) -> np.ndarray:  # type: ignore[override]
        self.asked += len(points)
        return super().distance(points)


def test_the_mesh_is_asked_only_at_the_block_centres() -> None:
    box = trimesh.creation.box(extents=[1.0, 0.6, 0.8])
    points = _lattice(np.array([-1.0, -1.0, -1.0]), 0.125, (16, 16, 16), np.eye(3))  # the box inside the lattice
    counting = _Counting(box.vertices, box.faces, watertight=False, backend=BACKENDS[-1])
    counts: dict[str, int] = {}
    values = lattice_distance(counting, points, counts=counts)
    assert counting.asked == 4**3  # one query per block of 4 × 4 × 4, near the surface or not
    assert counts == {"points": 16**3, "crowded": 0}
    assert np.abs(values - _reference(box, points, False)).max() <= 1e-6 * 4


def test_a_watertight_mesh_asks_for_signs_only_where_the_surface_is_near() -> None:
    box = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    counting = _Counting(box.vertices, box.faces, watertight=True, backend=BACKENDS[-1])
    points = _lattice(np.array([-1.0, -1.0, -1.0]), 0.125, (17, 17, 17), np.eye(3))
    values = lattice_distance(counting, points)
    expected = _reference(box, points, True)
    assert np.abs(values - expected).max() <= 1e-6 * 4
    assert (values < 0).sum() == (expected < 0).sum() > 0  # the inside keeps its sign
    assert 5**3 < counting.asked < 0.6 * 17**3  # the centres, plus the points of the blocks the surface passes


@pytest.mark.skipif(open3d_module() is None, reason="open3d cannot be imported")
def test_crowded_blocks_and_meshes_are_answered_point_by_point() -> None:
    # a fine sphere seen from near its centre: every triangle is a candidate there
    fine = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
    mesh = MeshDistance(fine.vertices, fine.faces, watertight=True, backend="open3d")
    points = _lattice(np.array([-0.5, -0.5, -0.5]), 1 / 15, (16, 16, 16), np.eye(3))
    counts: dict[str, int] = {}
    values = lattice_distance(mesh, points, counts=counts)
    assert counts["points"] == 16**3 and counts["crowded"] > 16**3 // 2
    assert np.abs(values - mesh.distance(points.reshape(-1, 3)).reshape(values.shape)).max() <= 1e-6
    # a scene of it measures that on its first slab and keeps to the mesh's own query: the same values as per point
    scene = scene_from_dict(
        {
            "bounds": [[-1.2, -1.2, -1.2], [1.2, 1.2, 1.2]],
            "resolution": 20,
            "obstacles": [{"id": "s", "primitive": {"type": "box", "extents": [1, 1, 1]}}],
        }
    )
    fine_scene = scene.with_obstacles(
        [dataclasses.replace(scene.obstacles[0], vertices=fine.vertices, faces=fine.faces)]
    )
    fields = SceneFields(fine_scene.grid(), fine_scene.obstacles, backend="open3d")
    grid = fine_scene.grid()
    assert fields.culled == {"s": False}
    per_point = (
        mesh.distance(grid.centres(np.argwhere(np.ones(grid.shape, bool)))).astype(np.float32).reshape(grid.shape)
    )
    assert np.array_equal(fields.distances["s"], per_point)
    coarse = SceneFields(scene.grid(), scene.obstacles, backend="open3d")
    assert coarse.culled == {"s": True}


@pytest.mark.parametrize(
    ("call", "parameter", "message"),
    [
        (
            lambda m: lattice_distance(m, np.zeros((4, 4, 3))),
            "points",
            r"points must have shape \(nx, ny, nz, 3\), got \(4, 4, 3\)",
        ),
        (lambda m: lattice_distance(m, np.full((2, 2, 2, 3), np.nan)), "points", "points must be finite"),
        (
            lambda m: grouped_distance(m, np.zeros((5, 2)), np.zeros((5, 3), int)),
            "points",
            r"points must have shape \(n, 3\)",
        ),
        (
            lambda m: grouped_distance(m, np.zeros((5, 3)), np.zeros((4, 3), int)),
            "cells",
            r"cells must be \(n, 3\) integers",
        ),
        (
            lambda m: grouped_distance(m, np.zeros((5, 3)), np.zeros((5, 3))),  # type: ignore[arg-type]  # float cells on purpose
            "cells",
            r"cells must be \(n, 3\) integers",
        ),
    ],
)
def test_bad_input_names_the_parameter(call: object, parameter: str, message: str) -> None:
    box = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    mesh = MeshDistance(box.vertices, box.faces, watertight=True, backend="reference")
    with pytest.raises(InvalidParameterError, match=message) as caught:
        call(mesh)  # type: ignore[operator]
    assert caught.value.parameter == parameter


def test_no_points_give_no_values() -> None:
    box = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    mesh = MeshDistance(box.vertices, box.faces, watertight=True, backend="reference")
    assert grouped_distance(mesh, np.zeros((0, 3)), np.zeros((0, 3), int)).shape == (0,)
    assert lattice_distance(mesh, np.zeros((0, 3, 2, 3))).shape == (0, 3, 2)


@pytest.mark.skipif(open3d_module() is None, reason="open3d cannot be imported")
def test_scene_fields_on_open3d_agree_with_the_reference_backend() -> None:
    # an open surface (the canopy) and a watertight box turned off the grid's axes, at 40 voxels
    c, s = np.cos(0.6), np.sin(0.6)
    scene = scene_from_dict(
        {
            "bounds": [[0, 0, 0], [6, 4, 3]],
            "resolution": 40,
            "obstacles": [
                {
                    "id": "canopy",
                    "mesh": "canopy.ply",
                    "transform": [[1, 0, 0, 2], [0, 1, 0, 2], [0, 0, 1, 0], [0, 0, 0, 1]],
                },
                {
                    "id": "box",
                    "primitive": {"type": "box", "extents": [1.0, 0.6, 2.0]},
                    "transform": [[c, -s, 0, 4.5], [s, c, 0, 2], [0, 0, 1, 1.5], [0, 0, 0, 1]],
                },
            ],
        },
        base_dir=MESHES,
    )
    grid = scene.grid()
    fast = SceneFields(grid, scene.obstacles, backend="open3d")
    slow = SceneFields(grid, scene.obstacles, backend="reference")
    for oid in fast.ids:
        assert np.abs(fast.distances[oid].astype(float) - slow.distances[oid]).max() <= 1e-6 * grid.scale, oid
    assert not load_mesh(MESHES / "canopy.ply").is_watertight and (slow.distances["box"] < 0).any()
