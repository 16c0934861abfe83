"""Fields, their symmetric fold, and the medial zone's measured behaviour."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest
import trimesh
from conftest import MESHES
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import ArrayLike, NDArray
from scenes import translate

from rfvol.errors import InvalidParameterError
from rfvol.field import SceneFields, boundary_distance
from rfvol.grid import Grid
from rfvol.lattice import BLOCK
from rfvol.planner import Planner
from rfvol.rfunctions import r_and
from rfvol.scene import Obstacle
from rfvol.scene_file import load_scene
from rfvol.zones import crest_measure, laplacian, medial_zone


def test_combined_folds_the_kept_terms_from_the_smallest_up_and_the_far_ones_through_their_sums(
    slot_planner: Planner,
) -> None:
    fields: SceneFields = slot_planner.fields
    lam = {"left": 2.0, "right": 1.0}
    kept = {oid: _voxel_mask(fields.fields[oid].kept_blocks, fields.grid.shape) for oid in lam}
    assert all(0 < m.sum() < m.size for m in kept.values())  # both kept somewhere and stood in elsewhere
    terms = np.stack(
        [np.float32(0.5) * fields.boundary]
        + [np.where(kept[oid], np.float32(lam[oid]) * fields.distances[oid], np.float32(np.inf)) for oid in lam]
    )
    low, mid, high = np.sort(terms, axis=0)
    expected_kept = r_and(r_and(low, mid, alpha=0.8), high, alpha=0.8)  # r_and(a, +inf) = a
    got_kept = fields.kept_fold(alpha=0.8, weights={"left": 2.0}, boundary_weight=0.5)
    np.testing.assert_array_equal(got_kept, expected_kept)
    by_id = r_and(r_and(terms[0], terms[1], alpha=0.8), terms[2], alpha=0.8)
    assert not np.array_equal(got_kept, by_id)  # the order matters, and it is the values', not the ids'
    # the stood-in terms through S1 and S2 (docs/design.md §1.12), here in float64 from the box distances
    h = fields.grid.pitch
    ratios = [
        np.where(kept[oid], 0.0, np.minimum(h / (lam[oid] * fields.distances[oid].astype(np.float64)), 1.0))
        for oid in lam
    ]
    s1, s2 = sum(ratios), sum(r * r for r in ratios)
    a, b = 0.1, 0.8 * 0.2 / 2 + 0.1**2 / 2
    x = got_kept.astype(np.float64) / h
    expected = got_kept / (1 + a * x * s1 + b * x * x * s2)
    got = fields.combined(alpha=0.8, weights={"left": 2.0}, boundary_weight=0.5)
    np.testing.assert_allclose(got, expected, rtol=2e-7)
    assert not np.array_equal(got, got_kept)  # the far terms count
    free = got_kept > 0
    assert np.all(got[free] <= got_kept[free])  # in free space the far terms only lower F
    np.testing.assert_array_equal(
        fields.clearance, np.minimum(np.minimum(fields.boundary, fields.distances["left"]), fields.distances["right"])
    )


def _voxel_mask(blocks: NDArray[np.bool_], shape: tuple[int, ...]) -> NDArray[np.bool_]:
    """Grid-shaped: the voxels of the marked blocks."""
    full = blocks.repeat(BLOCK, 0).repeat(BLOCK, 1).repeat(BLOCK, 2)
    return full[: shape[0], : shape[1], : shape[2]]


def test_renaming_and_reordering_the_obstacles_leaves_the_field_and_zone_bit_for_bit() -> None:
    # three spheres and a box of different sizes: their ids' order is not their distances' order
    shapes = [("sphere", 0.6, (1.5, 1.5, 1.5)), ("box", 0.8, (3.4, 1.4, 1.6)), ("sphere", 0.4, (2.5, 3.2, 1.2))]
    shapes.append(("sphere", 0.5, (3.6, 3.4, 2.0)))
    meshes = [
        trimesh.creation.icosphere(subdivisions=2, radius=size)
        if kind == "sphere"
        else trimesh.creation.box([size] * 3)
        for kind, size, _ in shapes
    ]
    grid = Grid.from_bounds(np.array([[0.0, 0, 0], [5, 5, 3]]), resolution=40)

    def fields(names: list[str], order: list[int]) -> SceneFields:
        obstacles = [
            Obstacle(
                id=names[k],
                vertices=np.asarray(meshes[k].vertices),
                faces=np.asarray(meshes[k].faces),
                transform=np.asarray(translate(*shapes[k][2])),
                watertight=True,
                weight=1.0 + 0.5 * k,
            )
            for k in order
        ]
        return SceneFields(grid, obstacles, backend="reference")

    one = fields(["a", "b", "c", "d"], [0, 1, 2, 3])
    other = fields(["z", "m", "b", "a"], [3, 1, 0, 2])
    for alpha in (1.0, 0.9, 0.6):
        f_one, f_other = one.combined(alpha=alpha), other.combined(alpha=alpha)
        np.testing.assert_array_equal(f_one, f_other)
        zone_one, zone_other = (medial_zone(f, pitch=grid.pitch, tau=0.5) for f in (f_one, f_other))
        assert zone_one.any()
        np.testing.assert_array_equal(zone_one, zone_other)


def test_boundary_field_is_the_box_distance(slot_planner: Planner) -> None:
    grid = slot_planner.grid
    points = grid.slab_points(0, grid.shape[0])
    np.testing.assert_allclose(slot_planner.fields.boundary.ravel(), boundary_distance(points, grid.bounds), atol=1e-6)


def test_exact_clearance_matches_the_grid_at_voxel_centres(slot_planner: Planner) -> None:
    grid = slot_planner.grid
    ijk = np.array([[3, 4, 5], [30, 12, 6], [24, 9, 3]])
    clearance, nearest = slot_planner.fields.exact_clearance(grid.centres(ijk))
    np.testing.assert_allclose(clearance, slot_planner.fields.clearance[tuple(ijk.T)], atol=1e-6)
    assert nearest.min() >= -1 and nearest.max() < len(slot_planner.fields.ids)


def _crowd() -> SceneFields:
    """Nine obstacles in a 10-unit box: rotated boxes (two of them overlapping), spheres and an open sheet."""
    rng = np.random.default_rng(3)
    obstacles = []
    for k in range(6):
        mesh = trimesh.creation.box(extents=rng.uniform(0.5, 1.5, 3))
        place = trimesh.transformations.random_rotation_matrix(rng.random(3))
        place[:3, 3] = (
            [1.5 + 3 * (k % 3), 2.5 + 5 * (k // 3), 5] if k != 5 else [1.6, 2.55, 5.05]
        )  # box 5 overlaps box 0
        obstacles.append(Obstacle(f"box{k}", np.asarray(mesh.vertices), np.asarray(mesh.faces), place, watertight=True))
    for k, centre in enumerate([(3.0, 5.0, 2.0), (7.0, 5.0, 8.0)]):
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.8)
        obstacles.append(
            Obstacle(
                f"sphere{k}",
                np.asarray(mesh.vertices),
                np.asarray(mesh.faces),
                np.array(translate(*centre)),
                watertight=True,
            )
        )
    sheet = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 3.0, 0.5], [0.0, 3.0, 0.5]])
    obstacles.append(Obstacle("sheet", sheet, np.array([[0, 1, 2], [0, 2, 3]]), np.array(translate(6.0, 6.0, 1.0))))
    return SceneFields(Grid.from_bounds([[0.0] * 3, [10.0] * 3], resolution=12), obstacles)


_CROWD: list[SceneFields] = []


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), weighted=st.booleans())
def test_exact_distances_ask_only_the_obstacles_that_can_be_nearest(seed: int, weighted: bool) -> None:
    if not _CROWD:
        _CROWD.append(_crowd())
    fields = _CROWD[0]
    rng = np.random.default_rng(seed)
    # round the obstacles, a few beyond the bounds, and deep inside each (box 5's centre is inside box 0 too)
    centres = np.array([o.world_vertices().mean(axis=0) for o in fields.obstacles.values()])
    points = np.concatenate([rng.uniform(-1.0, 11.0, (300, 3)), centres + rng.uniform(-0.1, 0.1, centres.shape)])
    lam = rng.uniform(0.3, 3.0, 1 + len(fields.ids)) if weighted else np.ones(1 + len(fields.ids))
    # the reference asks every obstacle at every point
    every = [lam[0] * boundary_distance(points, fields.grid.bounds)]
    every += [
        lam[1 + k] * fields.meshes[oid].distance(fields.obstacles[oid].to_local(points))
        for k, oid in enumerate(fields.ids)
    ]
    reference = np.stack(every)
    asked: list[int] = []
    for mesh in fields.meshes.values():
        original = mesh.distance

        def counted(
            local: ArrayLike, original: Callable[[ArrayLike], NDArray[np.float64]] = original
        ) -> NDArray[np.float64]:
            asked.append(len(np.asarray(local)))
            return original(local)

        mesh.distance = counted  # type: ignore[method-assign, assignment]  # the bound method swapped for a counting wrapper
    try:
        if weighted:
            np.testing.assert_array_equal(fields.exact_weighted_clearance(points, lam), reference.min(axis=0))
        else:
            clearance, nearest = fields.exact_clearance(points)
            np.testing.assert_array_equal(clearance, reference.min(axis=0))
            np.testing.assert_array_equal(nearest, np.argmin(reference, axis=0) - 1)
    finally:
        for mesh in fields.meshes.values():
            del mesh.distance
    assert sum(asked) < 0.3 * len(points) * len(fields.ids)  # most points ask one or two of the nine


def test_laplacian_of_a_quadratic() -> None:
    h = 0.1
    x = np.arange(20) * h
    field = (x[:, None, None] ** 2 + 0 * x[None, :, None] + 0 * x[None, None, :]).astype(np.float32)
    lap = laplacian(field, pitch=h)
    np.testing.assert_allclose(lap[1:-1, 1:-1, 1:-1], 2.0, rtol=1e-3)


def test_zone_thickens_as_alpha_falls_and_is_resolution_independent() -> None:
    """docs/design.md §1.6: the share of free voxels in the zone grows as α falls.

    For α < 1 it stays within a few points across resolutions (demo scene, 40 and 56).
    """
    scene = load_scene(MESHES / "demo.json")
    shares = {}
    for res in (40, 56):
        planner = Planner(dataclasses.replace(scene, resolution=res))
        free = planner.fields.clearance > 0
        for a in (1.0, 0.9, 0.8):
            shares[(res, a)] = float(planner.zone(alpha=a, tau=0.5)[free].mean())
    for res in (40, 56):
        assert shares[(res, 1.0)] < shares[(res, 0.9)] < shares[(res, 0.8)]
    for a in (0.9, 0.8):
        assert abs(shares[(40, a)] - shares[(56, a)]) < 0.03


def test_zone_errors() -> None:
    with pytest.raises(InvalidParameterError, match=r"tau must be >= 0, got -1"):
        medial_zone(np.ones((3, 3, 3)), pitch=1.0, tau=-1)
    with pytest.raises(InvalidParameterError, match=r"field must be 3-D, got shape \(3, 3\)"):
        laplacian(np.ones((3, 3)), pitch=1.0)
    with pytest.raises(InvalidParameterError, match=r"pitch must be > 0, got 0"):
        laplacian(np.ones((3, 3, 3)), pitch=0)
    with pytest.raises(InvalidParameterError, match=r"field must be 3-D, got shape \(3, 3\)"):
        medial_zone(np.ones((3, 3)), pitch=1.0, tau=0.5)
    with pytest.raises(InvalidParameterError, match=r"pitch must be > 0, got -0.5"):
        medial_zone(np.ones((3, 3, 3)), pitch=-0.5, tau=0.5)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    shape=st.tuples(st.integers(1, 9), st.integers(1, 9), st.integers(1, 9)),
    scale=st.floats(-6, 6),
    pitch=st.floats(1e-3, 10.0),
    tau=st.sampled_from([0.0, 1e-3, 0.5, 3.0, 1e40]),
    signs=st.sampled_from(["positive", "mixed"]),
)
def test_the_zone_kernel_is_the_crest_measure_thresholded_bit_for_bit(
    seed: int, shape: tuple[int, int, int], scale: float, pitch: float, tau: float, signs: str
) -> None:
    """The compiled mask against ndimage's Laplacian, the edges replicated, on fields of any scale and sign."""
    rng = np.random.default_rng(seed)
    field = (rng.normal(size=shape) * 10.0**scale).astype(np.float32)
    if signs == "positive":
        field = np.abs(field)
    expected = (field > 0) & (crest_measure(field, pitch=pitch) >= np.float64(tau))
    assert np.array_equal(medial_zone(field, pitch=pitch, tau=tau), expected)
    assert np.array_equal(medial_zone(field.astype(np.float64), pitch=pitch, tau=tau), expected)


def test_zone_threshold_beyond_float32_selects_nothing(slot_planner: Planner) -> None:
    field = slot_planner.combined_field(alpha=0.9)
    assert not medial_zone(field, pitch=slot_planner.grid.pitch, tau=1e300).any()
    crest = -laplacian(field, pitch=slot_planner.grid.pitch) * field
    assert np.array_equal(medial_zone(field, pitch=slot_planner.grid.pitch, tau=0.0), (field > 0) & (crest >= 0))
