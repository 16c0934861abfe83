"""The fast distance (open3d) against the numpy reference, and both against trimesh."""

from __future__ import annotations

from types import ModuleType

import numpy as np
import pytest
import trimesh
from conftest import MESHES

from rfvol import distance as distance_module
from rfvol.distance import MeshDistance, point_triangle_distance, resolve_backend, winding_number
from rfvol.errors import InvalidParameterError, MeshError
from rfvol.mesh_io import load_mesh
from rfvol.scene import Obstacle


def _canopy() -> trimesh.Trimesh:
    return load_mesh(MESHES / "canopy.ply")


def _rotated_torus() -> tuple[trimesh.Trimesh, np.ndarray]:
    angle = 0.7
    c, s = np.cos(angle), np.sin(angle)
    transform = np.array([[c, -s, 0, 3.0], [s, c, 0, -2.0], [0, 0, 1, 1.0], [0, 0, 0, 1]])
    return trimesh.creation.torus(major_radius=1.0, minor_radius=0.3), transform


CASES = {
    "box": lambda: (trimesh.creation.box(extents=[1.0, 2.0, 0.5]), np.eye(4)),
    "icosphere": lambda: (trimesh.creation.icosphere(subdivisions=2, radius=0.8), np.eye(4)),
    "torus": lambda: (trimesh.creation.torus(major_radius=1.0, minor_radius=0.3), np.eye(4)),
    "open surface": lambda: (_canopy(), np.eye(4)),
    "transformed": _rotated_torus,
}


def _grid_points(bounds: np.ndarray, n: int = 14) -> np.ndarray:
    lo, hi = bounds[0] - 0.5, bounds[1] + 0.5
    axes = [np.linspace(lo[a], hi[a], n) for a in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


@pytest.mark.parametrize("name", list(CASES))
def test_fast_agrees_with_reference_to_1e_6_of_scale(name: str) -> None:
    mesh, transform = CASES[name]()
    obstacle = Obstacle(
        id=name,
        vertices=mesh.vertices,
        faces=mesh.faces,
        transform=transform,
        watertight=bool(mesh.is_watertight and mesh.is_winding_consistent),
    )
    world = obstacle.world_bounds()
    points = _grid_points(world)
    scale = float(np.linalg.norm(world[1] - world[0] + 1.0))
    local = obstacle.to_local(points)
    ref = MeshDistance(mesh.vertices, mesh.faces, watertight=obstacle.watertight, backend="reference").distance(local)
    fast_mesh = MeshDistance(mesh.vertices, mesh.faces, watertight=obstacle.watertight, backend="open3d")
    fast = fast_mesh.distance(local)
    assert np.abs(fast - ref).max() <= 1e-6 * scale
    # one thread (a Dask worker's) gives the same values bit for bit as all of them
    assert np.array_equal(fast_mesh.distance(local, threads=1), fast)
    # and the reference agrees with trimesh's own (positive-inside) signed distance
    placed = trimesh.Trimesh(vertices=obstacle.world_vertices(), faces=mesh.faces, process=False)
    if obstacle.watertight:
        expected = -trimesh.proximity.signed_distance(placed, points)
        assert (ref < 0).any(), "some grid points lie inside a watertight obstacle"
    else:
        expected = trimesh.proximity.closest_point(placed, points)[1]
        assert (ref >= 0).all()
    np.testing.assert_allclose(ref, expected, atol=1e-9 * scale)


def test_point_triangle_distance_regions() -> None:
    tri = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])
    points = np.array(
        [
            [0.2, 0.2, 0.5],  # above the face
            [-1, -1, 0],  # vertex a
            [2, -0.5, 0],  # vertex b region
            [0.5, -1, 0],  # edge ab
            [1, 1, 0],  # edge bc
            [-1, 0.5, 0],  # edge ac
            [-0.5, 2, 0],  # vertex c region
        ]
    )
    expected = [0.5, np.sqrt(2), np.hypot(1, 0.5), 1.0, np.sqrt(0.5), 1.0, np.hypot(0.5, 1)]
    np.testing.assert_allclose(point_triangle_distance(points, tri), expected, rtol=1e-12)


def test_winding_number_inside_and_outside() -> None:
    mesh = trimesh.creation.icosphere(subdivisions=2)
    w = winding_number([[0.0, 0.0, 0.0], [0.5, 0.1, 0.0], [2.0, 0.0, 0.0]], mesh.triangles)
    np.testing.assert_allclose(w, [1, 1, 0], atol=1e-9)


def test_missing_open3d_falls_back_with_a_warning_naming_libusb(monkeypatch: pytest.MonkeyPatch) -> None:
    distance_module.open3d_module.cache_clear()
    real = distance_module.importlib.import_module

    def fake(name: str) -> ModuleType:
        if name == "open3d":
            raise ImportError("libusb-1.0.so.0: cannot open shared object file: No such file or directory")
        return real(name)

    monkeypatch.setattr(distance_module.importlib, "import_module", fake)
    try:
        with pytest.warns(RuntimeWarning, match=r"libusb-1\.0-0 \(Debian: apt-get install libusb-1\.0-0\)"):
            assert resolve_backend("auto") == "reference"
        with pytest.raises(
            InvalidParameterError, match=r"backend='open3d' was asked for but open3d cannot be imported"
        ):
            resolve_backend("open3d")
        box = trimesh.creation.box()
        assert MeshDistance(box.vertices, box.faces, watertight=True).backend == "reference"
    finally:
        distance_module.open3d_module.cache_clear()


def test_bad_backend_and_bad_mesh() -> None:
    with pytest.raises(InvalidParameterError, match=r"backend must be 'auto', 'open3d' or 'reference', got 'gpu'"):
        resolve_backend("gpu")
    with pytest.raises(MeshError, match=r"a mesh needs at least one triangle"):
        MeshDistance(np.zeros((3, 3)), np.zeros((0, 3), int), watertight=False)
    with pytest.raises(MeshError, match=r"a mesh needs vertices \(v, 3\) and faces \(f, 3\)"):
        MeshDistance(np.zeros((3, 2)), np.zeros((1, 3), int), watertight=False)


def _two_boxes() -> trimesh.Trimesh:
    left, right = trimesh.creation.box(), trimesh.creation.box()
    right.apply_translation([3.0, 0, 0])
    faces = np.vstack([left.faces, right.faces + len(left.vertices)])
    return trimesh.Trimesh(np.vstack([left.vertices, right.vertices]), faces, process=False)


def _twice(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    return trimesh.Trimesh(mesh.vertices, np.vstack([mesh.faces, mesh.faces]), process=False)


def _inside_out() -> trimesh.Trimesh:
    box = trimesh.creation.box()
    box.invert()
    return box


@pytest.mark.parametrize(
    ("mesh", "watertight", "convex"),
    [
        (trimesh.creation.icosphere(subdivisions=3, radius=0.5), True, True),
        (trimesh.creation.box(extents=[1.0, 2.0, 0.5]), True, True),
        (trimesh.creation.torus(major_radius=1.0, minor_radius=0.3), True, False),
        (_two_boxes(), True, False),  # each part convex, not the two together
        (_inside_out(), True, False),  # the faces point in
        (_twice(trimesh.creation.box()), True, False),  # every face on the hull, the hull covered twice
        (trimesh.creation.box(), False, False),  # an open surface has no inside
        (
            trimesh.util.concatenate([trimesh.creation.box([2.0, 1, 1]), trimesh.creation.box([1.0, 2, 1])]),
            True,
            False,
        ),  # two boxes that cross: a vertex of each lies in front of the other's faces
    ],
    ids=["sphere", "box", "torus", "two boxes", "inside out", "twice", "open", "a cross"],
)
def test_a_mesh_is_convex_only_when_it_bounds_one_convex_body(
    mesh: trimesh.Trimesh, watertight: bool, convex: bool
) -> None:
    assert MeshDistance(mesh.vertices, mesh.faces, watertight=watertight, backend="reference").convex is convex


def test_a_mesh_too_large_to_check_counts_as_not_convex(monkeypatch: pytest.MonkeyPatch) -> None:
    sphere = trimesh.creation.icosphere(subdivisions=2)
    monkeypatch.setattr(distance_module, "CONVEX_PAIRS", len(sphere.faces) * len(sphere.vertices) - 1)
    assert not MeshDistance(sphere.vertices, sphere.faces, watertight=True, backend="reference").convex
