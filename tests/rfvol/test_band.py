"""The band (docs/design.md §1.12): exact where an obstacle decides, smooth farther, its box distance beyond.

Against the build exact at every voxel (``band=None``): the clearance equal bit for bit,
``F_alpha`` within the stated bound per stood-in obstacle, the α = 1 field equal, the
smooth values within their bound; and a scene of 40 obstacles plans a path the
independent checker certifies.
"""

from __future__ import annotations

import numpy as np
import pytest
from checker import check_path, world_meshes
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from scenes import primitive_obstacle

from rfvol.distance import MeshDistance
from rfvol.errors import InvalidParameterError
from rfvol.field import DEFAULT_EXACT_BAND, SceneFields
from rfvol.grid import Grid
from rfvol.lattice import BLOCK
from rfvol.planner import Planner
from rfvol.rfunctions import r_and
from rfvol.scene import Scene
from rfvol.sparse import SMOOTH_ERROR


def stood_in_bound(fields: SceneFields, exact: SceneFields, alpha: float, lam: np.ndarray) -> np.ndarray:
    """Per voxel: Σ over the obstacles stood in there of ``(1 − r_and(1, t·λ_i/λ_max)) · λ_max · |c|``.

    ``t`` is the band where the box distance stands in and ``DEFAULT_EXACT_BAND`` where the
    smooth value does: both it and the exact value are at least ``t`` times the clearance.
    """
    assert fields.band is not None
    lam_max = float(lam.max())
    total = np.zeros(fields.grid.shape)
    for k, oid in enumerate(fields.ids):
        losses = [
            1.0 - float(r_and(np.float64(1.0), np.float64(t * lam[1 + k] / lam_max), alpha=alpha))
            for t in (fields.band, min(fields.band, DEFAULT_EXACT_BAND))
        ]
        smooth = fields.fields[oid].smooth_mask()
        total += np.where(fields.exact_mask(oid), 0.0, np.where(smooth, losses[1], losses[0]))
    return total * lam_max * np.abs(exact.clearance.astype(np.float64))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@example(seed=74337329, count=3, band=1.0, alpha=0.5, weighted=False)  # d_c − ρ ruled out a block its box did not
@given(
    seed=st.integers(0, 2**31),
    count=st.integers(1, 6),
    band=st.floats(1.0, 6.0),
    alpha=st.floats(0.5, 1.0),
    weighted=st.booleans(),
)
def test_the_banded_field_is_within_its_bound_of_the_exact_one(
    seed: int, count: int, band: float, alpha: float, weighted: bool
) -> None:
    rng = np.random.default_rng(seed)
    obstacles = [
        primitive_obstacle(
            k,
            str(rng.choice(["sphere", "box"])),
            rng.uniform([1, 1, 1], [11, 11, 3]).tolist(),
            float(rng.uniform(0.2, 0.8)),
            float(rng.uniform(0.5, 2.0)) if weighted else 1.0,
        )
        for k in range(count)
    ]
    weights = [o.weight for o in obstacles] + [1.0]  # the boundary's λ is 1
    band = max(band, max(weights) / min(weights))  # the bound holds while λ_max / λ_i ≤ band (docs/design.md §1.12)
    grid = Grid.from_bounds([[0, 0, 0], [12, 12, 4]], resolution=36)
    banded = SceneFields(grid, obstacles, band=band)
    exact = SceneFields(grid, obstacles, band=None)
    assert np.array_equal(banded.clearance, exact.clearance)  # exact wherever it is read
    lam = banded.weights_of(None, 1.0)
    error = np.abs(banded.combined(alpha=alpha).astype(np.float64) - exact.combined(alpha=alpha))
    bound = stood_in_bound(banded, exact, alpha, lam) + 1e-5
    assert np.all(error <= bound), float((error - bound).max())
    if max(weights) / min(weights) <= min(band, DEFAULT_EXACT_BAND):  # then a stood-in term is never the min
        assert np.array_equal(banded.combined(alpha=1.0), exact.combined(alpha=1.0))
    if not weighted:  # the fold at α = 1 of unit weights, which combined() skips, is the clearance bit for bit
        whole = tuple(slice(0, n) for n in grid.shape)
        ones = {oid: np.float32(1.0) for oid in banded.ids}
        centred = SceneFields(grid, obstacles, band=band, bounds_mode="centre")  # the boundary a constant
        for fields in (banded, exact, centred):
            assert np.array_equal(fields._fold(1.0, np.float32(1.0), ones, whole), fields.clearance)
    inner = _inner_voxels(grid)
    for oid in banded.ids:
        smooth = banded.fields[oid].smooth_mask()
        stand_in, truth = banded.distances[oid], exact.distances[oid]
        assert np.all(stand_in[~smooth] <= truth[~smooth] + 1e-6)  # the box distance is a lower bound
        off = np.abs(stand_in[smooth].astype(np.float64) - truth[smooth])  # the smooth value is near
        assert np.all(off <= SMOOTH_ERROR * grid.pitch + 1e-5), float(off.max(initial=0.0))
        assert banded.meshes[oid].convex  # spheres and boxes: off the border, the smooth value is never below
        assert np.all(stand_in[smooth & inner] >= truth[smooth & inner] - 1e-5)


def _inner_voxels(grid: Grid) -> np.ndarray:
    """The voxels of the blocks off the grid's border: there a smooth value interpolates between nodes."""
    nb = [-(-n // BLOCK) for n in grid.shape]
    inner = np.zeros(nb, dtype=bool)
    inner[1:-1, 1:-1, 1:-1] = True
    return np.kron(inner, np.ones((BLOCK,) * 3, dtype=bool))[: grid.shape[0], : grid.shape[1], : grid.shape[2]]


def test_a_convex_obstacle_is_exact_off_the_border_only_where_it_may_be_within_the_exact_band(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Its smooth value cannot fall below the exact one there, so the margin for that goes; the clearance stays exact."""
    obstacles = [primitive_obstacle(k, "sphere" if k % 2 else "box", [2.0 + 4 * k, 6.0, 2.0], 0.6) for k in range(3)]
    grid = Grid.from_bounds([[0, 0, 0], [12, 12, 4]], resolution=48)
    convex = SceneFields(grid, obstacles, band=4.0)
    monkeypatch.setattr(MeshDistance, "convex", property(lambda self: False))
    margined = SceneFields(grid, obstacles, band=4.0)
    exact = SceneFields(grid, obstacles, band=None)
    nb = [-(-n // BLOCK) for n in grid.shape]
    border = np.ones(nb, dtype=bool)
    border[1:-1, 1:-1, 1:-1] = False
    fewer = 0
    for oid in convex.ids:
        mine, theirs = convex.fields[oid].tiers == 2, margined.fields[oid].tiers == 2
        assert np.array_equal(mine[border], theirs[border])  # past the outermost nodes the margin stays
        assert not (mine & ~theirs).any()
        fewer += int((theirs & ~mine).sum())
    assert fewer > 0
    for fields in (convex, margined):
        assert np.array_equal(fields.clearance, exact.clearance)
        for alpha in (0.6, 0.9):  # and either rule keeps F within its bound
            lam = fields.weights_of(None, 1.0)
            error = np.abs(fields.combined(alpha=alpha).astype(np.float64) - exact.combined(alpha=alpha))
            assert np.all(error <= stood_in_bound(fields, exact, alpha, lam) + 1e-5)


def test_exact_blocks_grow_with_the_band_and_cover_the_nearest() -> None:
    obstacles = [primitive_obstacle(k, "sphere", [2.0 + 4 * k, 6.0, 2.0], 0.5) for k in range(3)]
    grid = Grid.from_bounds([[0, 0, 0], [12, 12, 4]], resolution=48)
    counts = []
    for band in (1.0, 2.0, 4.0):
        fields = SceneFields(grid, obstacles, band=band)
        masks = {oid: fields.exact_mask(oid) for oid in fields.ids}
        counts.append(sum(int(m.sum()) for m in masks.values()))
        stack = np.stack([fields.boundary, *(fields.distances[oid] for oid in fields.ids)])
        nearest = np.argmin(stack, axis=0) - 1  # −1: the boundary
        for k, oid in enumerate(fields.ids):  # wherever an obstacle is the nearest, it is exact
            assert masks[oid][nearest == k].all(), (band, oid)
    assert counts[0] <= counts[1] <= counts[2] < 3 * grid.size


def test_an_empty_scene_and_a_far_obstacle_keep_nothing_they_need_not() -> None:
    grid = Grid.from_bounds([[0, 0, 0], [12, 12, 4]], resolution=48)
    assert SceneFields(grid, [], band=4.0).nbytes == 2 * 4 * grid.size  # the boundary and the clearance
    far = SceneFields(grid, [primitive_obstacle(0, "sphere", [30.0, 30.0, 2.0], 0.5)], band=4.0)
    assert far.exact_mask("o00").sum() == 0
    assert np.array_equal(far.clearance, far.boundary)


@pytest.mark.slow
def test_a_40_obstacle_plan_is_certified_end_to_end() -> None:
    rng = np.random.default_rng(0)
    obstacles = []
    for k in range(40):
        i, j = divmod(k, 7)
        place = [(i + 0.5 + rng.uniform(-0.2, 0.2)) * 20 / 7, (j + 0.5 + rng.uniform(-0.2, 0.2)) * 20 / 7, 3.0]
        obstacles.append(primitive_obstacle(k, "sphere" if k % 2 == 0 else "box", place, 0.5 if k % 2 == 0 else 1.0))
    scene = Scene(bounds=np.array([[0.0, 0, 0], [20, 20, 6]]), resolution=80, obstacles=tuple(obstacles))
    planner = Planner(scene)
    assert 0 < sum(len(f.blocks) for f in planner.fields.fields.values()) * 64 < 12 * planner.grid.size
    result = planner.plan([0.5, 0.5, 3.0], [19.5, 19.5, 3.0], radius=0.2)
    check_path(result.path, world_meshes(planner), scene.bounds, 0.2)
    assert result.min_clearance >= 0.2


def test_the_smooth_tier_lies_between_the_exact_and_the_box_tiers() -> None:
    """With exact_band below the band, some kept blocks turn smooth; without it none do, and the exact ones stay."""
    obstacles = [primitive_obstacle(k, "sphere", [2.0 + 4 * k, 6.0, 2.0], 0.5) for k in range(3)]
    grid = Grid.from_bounds([[0, 0, 0], [12, 12, 4]], resolution=48)
    throughout = SceneFields(grid, obstacles, band=4.0, exact_band=None)
    tiered = SceneFields(grid, obstacles, band=4.0)
    same = SceneFields(grid, obstacles, band=4.0, exact_band=4.0)
    for oid in tiered.ids:
        kept = throughout.exact_mask(oid)
        exact, smooth = tiered.exact_mask(oid), tiered.fields[oid].smooth_mask()
        assert smooth.any() and not (exact & smooth).any()
        assert np.array_equal(exact | smooth, kept)  # the same blocks are kept, some of them smooth
        assert not same.fields[oid].smooth_mask().any() and np.array_equal(same.exact_mask(oid), kept)
        # exact values are the same numbers whichever tier chose them
        assert np.array_equal(tiered.distances[oid][exact], throughout.distances[oid][exact])
    assert np.array_equal(tiered.clearance, throughout.clearance)


def test_a_voxel_reads_the_same_value_alone_as_in_a_window() -> None:
    """``BlockField.at`` (the roadmap's labels) gives what ``window`` gives, in every tier."""
    obstacles = [primitive_obstacle(k, "box" if k else "sphere", [2.0 + 4 * k, 5.0 + k, 2.0], 0.6) for k in range(3)]
    grid = Grid.from_bounds([[0, 0, 0], [12, 12, 4]], resolution=47)  # blocks cut by the grid's far faces
    fields = SceneFields(grid, obstacles, band=4.0)
    cells = np.random.default_rng(3).integers(0, grid.shape, size=(4000, 3))
    for oid, field in fields.fields.items():
        assert len(field.smooth) and len(field.blocks)
        assert np.array_equal(field.at(cells), field.window()[tuple(cells.T)]), oid
        box = (slice(5, 23), slice(7, 40), slice(3, 16))  # a window that starts inside blocks
        assert np.array_equal(field.window(box), field.window()[box]), oid


@pytest.mark.parametrize("value", [0.5, 0.0, float("inf"), True, "2"])
def test_an_exact_band_below_one_is_refused(value: object) -> None:
    grid = Grid.from_bounds([[0, 0, 0], [4, 4, 4]], resolution=8)
    with pytest.raises(InvalidParameterError, match=r"exact_band must be a finite number >= 1, got") as caught:
        SceneFields(grid, [], exact_band=value)  # type: ignore[arg-type]
    assert caught.value.parameter == "exact_band"
