"""The planes' walk (:mod:`rfvol.convex_walk`) against the per-face numpy reference.

Over random convex meshes — icospheres, boxes (whose coplanar triangle pairs tie), hulls of
random points — in random poses, every voxel of random blocks, outside and inside, gets the
least distance over every face to within the walk's slack; most of those outside are proved
by a plane (on spheres and boxes nearly all); a block gets the same values alone as with others; and the walk's rings and fans
are the surface's edges and faces. Scattered points (the blocks' centres) get the signed least distance
through ``tree_distance``, each the same alone as in any batch, those proved outside.
"""

from __future__ import annotations

import numpy as np
import trimesh
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from rfvol.distance import MeshDistance, point_triangle_distance
from rfvol.lattice import BLOCK, _convex_blocks, _convex_points, lattice_distance, tree_distance

SLACK = 1e-9


def _convex(kind: str, seed: int) -> trimesh.Trimesh:
    rng = np.random.default_rng(seed)
    if kind == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=int(rng.integers(0, 4)), radius=float(rng.uniform(0.2, 1.0)))
    elif kind == "box":
        mesh = trimesh.creation.box(extents=rng.uniform(0.2, 1.5, 3))
    else:
        mesh = trimesh.convex.convex_hull(rng.normal(size=(int(rng.integers(6, 60)), 3)))
    mesh.apply_transform(trimesh.transformations.random_rotation_matrix(rng.random(3)))
    mesh.apply_translation(rng.uniform(-0.3, 0.3, 3))
    return mesh


def _walk(distance: MeshDistance, origin: np.ndarray, steps: np.ndarray, blocks: np.ndarray) -> tuple[np.ndarray, int]:
    """Every voxel of ``blocks`` through the walk alone (no culling first), and how many a plane proved."""
    assert distance.walk is not None
    out = np.full((len(blocks), BLOCK**3), np.nan)
    proved = np.zeros(1, dtype=np.int64)
    part = np.arange(len(blocks), dtype=np.int64)
    _convex_blocks(
        origin, steps, blocks, *distance.tree.arrays(), *distance.walk.arrays(), part, SLACK, out, proved
    )  # fmt: skip
    return out, int(proved[0])


def _voxels(origin: np.ndarray, steps: np.ndarray, blocks: np.ndarray) -> np.ndarray:
    offsets = np.indices((BLOCK,) * 3).reshape(3, -1).T
    return origin + (BLOCK * blocks[:, None, :] + offsets[None]) @ steps


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(["sphere", "box", "hull"]),
    seed=st.integers(0, 2**31),
    pitch=st.floats(0.02, 0.3),
)
def test_every_voxel_gets_the_least_distance_over_every_face(kind: str, seed: int, pitch: float) -> None:
    mesh = _convex(kind, seed)
    distance = MeshDistance(mesh.vertices, mesh.faces, watertight=True, backend="reference")
    assume(distance.convex)
    rng = np.random.default_rng(seed + 1)
    rotation = trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3]
    steps = pitch * rotation.T
    origin = rng.uniform(-2.5, -0.5, 3)
    blocks = rng.integers(0, max(2, int(3.0 / (BLOCK * pitch))), (12, 3))
    values, proved = _walk(distance, origin, steps, blocks)
    points = _voxels(origin, steps, blocks)
    expected = point_triangle_distance(points.reshape(-1, 3), mesh.vertices[mesh.faces]).reshape(values.shape)
    assert np.abs(values - expected).max() <= SLACK + 1e-12
    outside = expected > 0.05 * pitch
    assume(outside.sum() >= 64)
    # most outside voxels need no tree; a hull of random points, with its slivers and long faces,
    # changes its nearest face more often between voxels, and asks the tree more
    assert proved >= (0.8 if kind != "hull" else 0.1) * outside.sum()
    # a block alone gets its values bit for bit
    alone, _ = _walk(distance, origin, steps, blocks[3:4])
    assert np.array_equal(alone[0], values[3])


def test_the_lattice_routes_a_convex_mesh_s_crowded_blocks_through_the_walk() -> None:
    fine = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    convex = MeshDistance(fine.vertices, fine.faces, watertight=True, backend="reference")
    counts: dict[str, int] = {}
    origin, pitch = np.array([-1.5, -1.5, -1.5]), 0.1
    values = lattice_distance(convex, origin, pitch * np.eye(3), (24, 24, 24), scale=6.0, counts=counts)
    assert counts["crowded"] > 0 and counts["proved"] > 0.8 * counts["crowded"]
    axes = [origin[d] + pitch * np.arange(24) for d in range(3)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    expected = point_triangle_distance(points, fine.vertices[fine.faces])
    expected[fine.contains(points)] *= -1.0
    assert np.abs(values.reshape(-1) - expected).max() <= 1e-6 * 6.0
    # a mesh that is not convex (open: no inside) keeps the tree alone
    open_mesh = MeshDistance(fine.vertices, fine.faces[1:], watertight=False, backend="reference")
    assert open_mesh.walk is None
    counts = {}
    lattice_distance(open_mesh, origin, pitch * np.eye(3), (8, 8, 8), scale=6.0, counts=counts)
    assert "proved" not in counts


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(["sphere", "box", "hull"]), seed=st.integers(0, 2**31))
def test_scattered_points_get_the_signed_least_distance_each_as_alone(kind: str, seed: int) -> None:
    mesh = _convex(kind, seed)
    distance = MeshDistance(mesh.vertices, mesh.faces, watertight=True, backend="reference")
    walk = distance.walk
    assume(walk is not None)
    assert walk is not None
    rng = np.random.default_rng(seed + 2)
    points = rng.uniform(-2.0, 2.0, (400, 3)) * rng.uniform(0.05, 1.0, (400, 1))  # in and around the mesh
    values = tree_distance(distance, points, signed=True)
    expected = point_triangle_distance(points, mesh.vertices[mesh.faces])
    inside = mesh.contains(points)
    expected[inside] *= -1.0
    assert np.abs(values - expected).max() <= 1e-9 * 4.0 + 1e-12
    assume((~inside).sum() >= 50)
    # each point's value is its own: alone, or in another order and batch, the same bits
    order = rng.permutation(len(points))
    assert np.array_equal(tree_distance(distance, points[order], signed=True), values[order])
    assert all(tree_distance(distance, points[n : n + 1], signed=True)[0] == values[n] for n in range(0, 400, 37))
    # the planes answer most of the points outside, and only points outside
    lowest, highest = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    out, proved = np.empty(len(points)), np.zeros(len(points), dtype=np.bool_)
    reach = float(np.abs(mesh.vertices).max())
    _convex_points(
        points, *distance.tree.arrays(), *walk.arrays(), 0.5 * (lowest + highest), reach, 1e-9 * 4.0, out, proved,
    )  # fmt: skip
    assert not (proved & inside).any()
    # around spheres and boxes nearly all; a hull of random points, with its slivers, fewer
    assert proved.sum() >= (0.95 if kind != "hull" else 0.3) * (~inside).sum()


@settings(max_examples=20, deadline=None)
@given(kind=st.sampled_from(["sphere", "box", "hull"]), seed=st.integers(0, 2**31))
def test_the_rings_are_the_surface_s_edges_and_the_fans_its_faces(kind: str, seed: int) -> None:
    mesh = _convex(kind, seed)
    distance = MeshDistance(mesh.vertices, mesh.faces, watertight=True, backend="reference")
    assume(distance.convex)
    walk = distance.walk
    assert walk is not None
    edges = {tuple(sorted(e)) for e in mesh.edges.tolist()}
    rings = {
        tuple(sorted((w, int(x)))) for w in range(len(mesh.vertices)) for x in walk.ring[walk.ring_start[w] : walk.ring_start[w + 1]]
    }  # fmt: skip
    assert rings == edges
    leaf = mesh.faces[distance.tree.order]  # the tree's faces, in its order
    assert np.array_equal(walk.corner, leaf[:, 0])
    for w in range(len(mesh.vertices)):
        fan = walk.fan[walk.fan_start[w] : walk.fan_start[w + 1]]
        assert sorted(fan.tolist()) == np.flatnonzero((leaf == w).any(axis=1)).tolist()
