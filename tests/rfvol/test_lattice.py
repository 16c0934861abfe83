"""The block-culled lattice distance against the per-face numpy reference, the culling, and the tree it leaves crowded blocks to."""

from __future__ import annotations

import functools
import threading

import numpy as np
import pytest
import trimesh
from conftest import MESHES
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rfvol.distance import Backend, MeshDistance, open3d_module, point_triangle_distance, winding_number
from rfvol.errors import InvalidParameterError
from rfvol.field import SceneFields
from rfvol.lattice import (
    BLOCK,
    GROUP,
    _parents,
    block_distance,
    lattice_distance,
    on_threads,
    thread_ranges,
    tree_distance,
)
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


def _frame(origin: np.ndarray, pitch: float, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The origin and steps (rows) of the lattice ``_lattice`` makes, for :func:`lattice_distance`."""
    return rotation @ origin, pitch * rotation.T


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(["sphere", "box", "torus", "soup"]),
    seed=st.integers(0, 2**31),
    pitch=st.floats(0.04, 0.4),
    shape=st.tuples(st.integers(1, 24), st.integers(1, 24), st.integers(1, 24)),
    backend=st.sampled_from(BACKENDS),
)
def test_equals_the_per_face_reference_whatever_blocks_are_asked_with_it(
    kind: str, seed: int, pitch: float, shape: tuple[int, int, int], backend: Backend
) -> None:
    mesh, watertight = _mesh(kind, seed)
    rng = np.random.default_rng(seed + 1)
    rotation = trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3]
    corner = rng.uniform(-3.0, 0.0, 3)
    points = _lattice(corner, pitch, shape, rotation)
    origin, steps = _frame(corner, pitch, rotation)
    distance = MeshDistance(mesh.vertices, mesh.faces, watertight=watertight, backend=backend)
    scale = float(np.ptp(mesh.vertices, axis=0).max() + np.abs(points).max())
    full = lattice_distance(distance, origin, steps, shape, scale=scale)
    expected = _reference(mesh, points, watertight)
    assert full.shape == shape
    assert np.abs(full - expected).max() <= 1e-6 * scale
    # some of the blocks asked alone (other parents, other neighbours) get the same values, bit for bit
    nb = [-(-n // BLOCK) for n in shape]
    blocks = np.indices(nb).reshape(3, -1).T
    some = blocks[rng.random(len(blocks)) < rng.uniform(0.05, 1.0)]
    again = block_distance(distance, origin, steps, some, scale=scale)
    padded = block_distance(distance, origin, steps, blocks, scale=scale).reshape(*nb, BLOCK, BLOCK, BLOCK)
    assert np.array_equal(again, padded[tuple(some.T)])


@settings(max_examples=30)
@given(
    blocks=st.lists(st.tuples(*[st.integers(-9, 40)] * 3), min_size=1, max_size=60),
    wide=st.booleans(),
)
def test_the_parents_are_numpys_unique_rows(blocks: list[tuple[int, int, int]], wide: bool) -> None:
    ids = np.array(blocks + ([(-(2**40), 0, 0), (2**40, 2**40, 2**40)] if wide else []), dtype=np.int64)
    parents, parent_of = _parents(ids)
    expected, inverse = np.unique(ids // GROUP, axis=0, return_inverse=True)
    assert np.array_equal(parents, expected) and np.array_equal(parent_of, inverse.ravel())


class _Counting(MeshDistance):
    """A mesh that counts the points its own query answers."""

    asked = 0

    def distance(self, points: np.ndarray) -> np.ndarray:  # type: ignore[override]
        self.asked += len(points)
        return super().distance(points)


def test_an_open_mesh_is_never_asked_the_tree_answers_the_centres() -> None:
    box = trimesh.creation.box(extents=[1.0, 0.6, 0.8])
    counting = _Counting(box.vertices, box.faces, watertight=False, backend=BACKENDS[-1])
    counts: dict[str, int] = {}
    origin = np.array([-1.0, -1.0, -1.0])
    values = lattice_distance(counting, origin, 0.125 * np.eye(3), (16, 16, 16), scale=4.0, counts=counts)
    assert counting.asked == 0  # no sign to ask, and the block and parent centres go to the triangle tree
    assert counts == {"points": 16**3, "crowded": 0}
    points = _lattice(origin, 0.125, (16, 16, 16), np.eye(3))
    assert np.abs(values - _reference(box, points, False)).max() <= 1e-6 * 4


@pytest.mark.parametrize("half", [0.5, 0.3125], ids=["centres off the surface", "centres on it"])
def test_a_watertight_mesh_is_asked_for_signs_at_centres_in_its_box_and_near_voxels_its_centre_cannot_reach(
    half: float,
) -> None:
    box = trimesh.creation.box(extents=[2 * half] * 3)
    counting = _Counting(box.vertices, box.faces, watertight=True, backend=BACKENDS[-1])
    origin, pitch, scale = np.array([-1.0, -1.0, -1.0]), 0.125, 4.0
    values = lattice_distance(counting, origin, pitch * np.eye(3), (17, 17, 17), scale=scale)
    expected = _reference(box, _lattice(origin, pitch, (17, 17, 17), np.eye(3)), True)
    assert np.abs(values - expected).max() <= 1e-6 * scale
    assert (values < 0).sum() == (expected < 0).sum() > 0  # the inside keeps its sign
    # the 5³ blocks' centres: 2 of 5 along each axis lie in the box (in its closure: a face at
    # ±0.3125 passes through the centres at -0.3125). A block the surface may cross (centre within
    # ρ = 1.5·√3·h of it, and the margin) asks at the voxels whose surface-free ball misses its
    # centre's, and at all 64 where the centre is within the margin of the surface
    triangles, margin, slack = box.vertices[box.faces], 1e-5 * scale, 1e-9 * scale
    ijk = np.indices((5, 5, 5)).reshape(3, -1).T
    centres = origin + pitch * (BLOCK * ijk + 1.5)
    reach = point_triangle_distance(centres, triangles)
    crossed = reach <= 1.5 * np.sqrt(3) * pitch + margin
    voxels = origin + pitch * (BLOCK * ijk[crossed][:, None, :] + np.indices((BLOCK,) * 3).reshape(3, -1).T[None])
    unsigned = point_triangle_distance(voxels.reshape(-1, 3), triangles).reshape(len(voxels), -1)
    apart = np.linalg.norm(voxels - centres[crossed][:, None, :], axis=2)
    asked = (apart + slack >= unsigned + reach[crossed][:, None]) | (reach[crossed] <= margin)[:, None]
    assert counting.asked == 2**3 + int(asked.sum())
    assert (reach[crossed] <= margin).any() == (half == 0.3125)
    if half == 0.5:
        assert counting.asked < BLOCK**3 * int(crossed.sum()) / 3  # most near voxels take their centre's side


@pytest.mark.parametrize(
    ("where", "pitch"),
    [(np.array([-0.5, -0.5, -0.5]), 1 / 15), (np.array([2.0, -1.0, -1.0]), 1 / 8)],
    ids=["near its centre", "far from it"],
)
def test_crowded_blocks_go_to_the_triangle_tree_and_get_the_same_values(where: np.ndarray, pitch: float) -> None:
    # a fine sphere seen from near its centre or from far: hundreds of triangles about as far
    fine = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    mesh = MeshDistance(fine.vertices, fine.faces, watertight=True, backend="reference")
    counts: dict[str, int] = {}
    values = lattice_distance(mesh, where, pitch * np.eye(3), (16, 16, 16), scale=6.0, counts=counts)
    assert counts["points"] == 16**3 and counts["crowded"] > 16**3 // 2
    expected = _reference(fine, _lattice(where, pitch, (16, 16, 16), np.eye(3)), True)
    assert np.abs(values - expected).max() <= 1e-6 * 6


def test_the_kernels_compile_on_a_lattice_that_crowds(monkeypatch: pytest.MonkeyPatch) -> None:
    import rfvol.lattice as lattice

    counts: dict[str, int] = {}
    monkeypatch.setattr(lattice, "lattice_distance", functools.partial(lattice_distance, counts=counts))
    lattice.compile_kernel()
    assert counts == {"points": 64, "crowded": 64}  # both kernels ran, so both are compiled


@pytest.mark.parametrize(
    ("call", "parameter", "message"),
    [
        (
            lambda m: block_distance(m, np.zeros(3), np.eye(3), np.zeros((4, 2), int), scale=1.0),
            "blocks",
            r"blocks must be \(n, 3\) integers",
        ),
        (
            lambda m: block_distance(m, np.zeros(3), np.eye(3), np.zeros((4, 3)), scale=1.0),
            "blocks",
            r"blocks must be \(n, 3\) integers",
        ),
        (
            lambda m: block_distance(m, np.full(3, np.nan), np.eye(3), np.zeros((1, 3), int), scale=1.0),
            "points",
            "origin, steps and scale must be finite",
        ),
    ],
)
def test_bad_input_names_the_parameter(call: object, parameter: str, message: str) -> None:
    box = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    mesh = MeshDistance(box.vertices, box.faces, watertight=True, backend="reference")
    with pytest.raises(InvalidParameterError, match=message) as caught:
        call(mesh)  # type: ignore[operator]
    assert caught.value.parameter == parameter


def test_no_blocks_give_no_values() -> None:
    box = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    mesh = MeshDistance(box.vertices, box.faces, watertight=True, backend="reference")
    assert block_distance(mesh, np.zeros(3), np.eye(3), np.zeros((0, 3), int), scale=1.0).shape == (0, 4, 4, 4)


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
    fast = SceneFields(grid, scene.obstacles, backend="open3d", band=None)  # exact at every voxel: the same voxels
    slow = SceneFields(grid, scene.obstacles, backend="reference", band=None)
    for oid in fast.ids:
        assert np.abs(fast.distances[oid].astype(float) - slow.distances[oid]).max() <= 1e-6 * grid.scale, oid
    assert not load_mesh(MESHES / "canopy.ply").is_watertight and (slow.distances["box"] < 0).any()


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(["sphere", "box", "torus", "soup"]), seed=st.integers(0, 2**31), threads=st.integers(1, 3))
def test_the_tree_distance_is_the_per_face_reference_and_signed_only_when_asked(
    kind: str, seed: int, threads: int
) -> None:
    mesh, watertight = _mesh(kind, seed)
    rng = np.random.default_rng(seed + 2)
    low, high = np.asarray(mesh.bounds, dtype=float)
    # 1,200 points: enough for two and three threads of at least 512 each (thread_ranges' least)
    inside_box, around = rng.uniform(low, high, (600, 3)), rng.uniform(-2.5, 2.5, (600, 3))
    points = np.concatenate([inside_box, around])
    distance = MeshDistance(mesh.vertices, mesh.faces, watertight=watertight, backend="reference")
    triangles = mesh.vertices[mesh.faces]
    unsigned = tree_distance(distance, points, threads=threads)
    assert np.array_equal(unsigned, tree_distance(distance, points, threads=1))  # whatever the threads
    assert np.abs(unsigned - point_triangle_distance(points, triangles)).max() <= 1e-12 * 5
    signed = tree_distance(distance, points, signed=True, threads=threads)
    inside = np.abs(winding_number(points, triangles)) > 0.5 if watertight else np.zeros(len(points), bool)
    assert np.array_equal(signed, np.where(inside, -unsigned, unsigned))
    assert not watertight or inside.any() or kind == "soup"


@pytest.mark.parametrize(
    ("n", "threads", "least", "runs"),
    [
        (0, 2, 1, []),
        (1, 2, 1, [[0, 1]]),
        (7, 2, 1, [[0, 4], [4, 7]]),
        (5, 8, 1, [[0, 1], [1, 2], [2, 3], [3, 4], [4, 5]]),
        (1023, 2, 512, [[0, 1023]]),  # two runs would be shorter than the least
        (1100, 2, 512, [[0, 550], [550, 1100]]),
    ],
)
def test_thread_ranges_are_consecutive_runs_of_at_least_the_least(
    n: int, threads: int, least: int, runs: list[list[int]]
) -> None:
    parts = thread_ranges(n, threads, least=least)
    assert [p.tolist() for p in parts] == runs and all(p.dtype == np.int64 for p in parts)


def test_on_threads_runs_each_part_once_a_single_one_here_and_raises_what_a_part_raises() -> None:
    seen: list[tuple[int, int]] = []
    on_threads(lambda part: seen.append((part, threading.get_ident())), [5])
    assert seen == [(5, threading.get_ident())]  # no pool for one part
    seen.clear()
    on_threads(lambda part: seen.append((part, threading.get_ident())), [1, 2, 3])
    assert sorted(part for part, _ in seen) == [1, 2, 3]
    on_threads(lambda part: seen.append((part, 0)), [])
    assert len(seen) == 3

    def fail(part: int) -> None:
        if part == 2:
            raise ValueError(f"part {part} failed")

    with pytest.raises(ValueError, match="part 2 failed"):
        on_threads(fail, [1, 2])
