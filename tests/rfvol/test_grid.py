"""Tests of the voxel grid (rfvol.grid): bounds → pitch and shape, index ↔ world, slabs, errors."""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from rfvol.errors import GridTooLargeError, InvalidParameterError, PointOutsideBoundsError
from rfvol.grid import DEFAULT_MAX_VOXELS, Grid, check_bounds, check_points

PROFILE = settings(max_examples=200, deadline=None, derandomize=True)

ROOM = [[0.0, 0.0, 0.0], [10.0, 6.0, 4.0]]
CUBE = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]


def all_ijk(shape: tuple[int, int, int]) -> np.ndarray:
    """(n, 3) every voxel index of ``shape`` in C order (x slowest)."""
    i, j, k = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    return np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)


# --- from_bounds -----------------------------------------------------------------------------


def test_from_resolution_puts_resolution_voxels_on_the_longest_side() -> None:
    grid = Grid.from_bounds(ROOM, resolution=64)
    assert grid.pitch == 10.0 / 64
    # 6 / 0.15625 = 38.4 and 4 / 0.15625 = 25.6 round up so that the voxels cover the bounds
    assert grid.shape == (64, 39, 26)
    assert grid.size == 64 * 39 * 26
    np.testing.assert_array_equal(grid.origin, np.asarray(ROOM[0]) + grid.pitch / 2)
    np.testing.assert_array_equal(grid.bounds, ROOM)
    assert grid.bounds.dtype == np.float64
    assert grid.scale == pytest.approx(np.sqrt(10**2 + 6**2 + 4**2), rel=1e-15)


def test_from_pitch() -> None:
    bounds = [[-1.0, -2.0, -3.0], [1.0, 2.0, 3.0]]
    grid = Grid.from_bounds(bounds, pitch=0.5)
    assert grid.pitch == 0.5
    assert grid.shape == (4, 8, 12)
    np.testing.assert_array_equal(grid.origin, [-0.75, -1.75, -2.75])
    x, y, z = grid.axes()
    np.testing.assert_array_equal(x, [-0.75, -0.25, 0.25, 0.75])
    assert (len(y), len(z)) == (8, 12)
    np.testing.assert_allclose(z[-1], 2.75, rtol=0, atol=1e-15)


def test_centres_lie_inside_the_bounds_when_the_pitch_divides_them() -> None:
    grid = Grid.from_bounds([[0.0, -1.0, 2.0], [2.0, 0.0, 2.5]], resolution=8)
    assert (grid.pitch, grid.shape) == (0.25, (8, 4, 2))
    centres = grid.centres(all_ijk(grid.shape))
    assert np.all(grid.contains(centres))
    # every centre is half a pitch inside: no voxel sticks out
    np.testing.assert_allclose(centres.min(axis=0), grid.bounds[0] + 0.125, rtol=0, atol=1e-15)
    np.testing.assert_allclose(centres.max(axis=0), grid.bounds[1] - 0.125, rtol=0, atol=1e-15)


def test_pitch_a_little_off_a_divisor_adds_no_extra_voxel_layer() -> None:
    # 1 / 0.1 = 10.000000000000002 in floating point; the grid still has 10 voxels
    grid = Grid.from_bounds(CUBE, pitch=0.1)
    assert grid.shape == (10, 10, 10)
    assert np.all(grid.contains(grid.centres(all_ijk(grid.shape))))


extents = st.floats(0.05, 20.0)


@PROFILE
@given(
    lower=st.tuples(*[st.floats(-100, 100)] * 3),
    extent=st.tuples(extents, extents, extents),
    resolution=st.integers(2, 60),
)
def test_resolution_grid_covers_the_bounds_with_centres_at_most_half_a_pitch_outside(
    lower: tuple[float, float, float], extent: tuple[float, float, float], resolution: int
) -> None:
    lo = np.asarray(lower)
    hi = lo + np.asarray(extent)
    grid = Grid.from_bounds([lo, hi], resolution=resolution)
    shape = np.asarray(grid.shape)
    assert max(grid.shape) == resolution
    np.testing.assert_allclose(grid.pitch, (hi - lo).max() / resolution, rtol=1e-15)
    np.testing.assert_array_equal(grid.origin, grid.bounds[0] + grid.pitch / 2)
    # the voxels' cells cover the bounds, and no layer of voxels starts beyond them
    slack = 1e-9 * grid.pitch + 1e-12 * np.abs(grid.bounds).max()
    assert np.all(grid.bounds[0] + shape * grid.pitch >= grid.bounds[1] - slack)
    assert np.all(grid.bounds[0] + (shape - 1) * grid.pitch < grid.bounds[1])
    # so the first centre is inside and the last at most half a pitch beyond the upper bound
    last = grid.centres(shape - 1)
    assert np.all(grid.origin > grid.bounds[0])
    assert np.all(last < grid.bounds[1] + grid.pitch / 2)


# --- index ↔ world ---------------------------------------------------------------------------


def test_index_of_inverts_centres_for_every_voxel() -> None:
    grid = Grid.from_bounds([[-1.0, 0.0, 5.0], [2.0, 1.5, 6.0]], pitch=0.25)
    ijk = all_ijk(grid.shape)
    centres = grid.centres(ijk)
    assert centres.shape == (grid.size, 3)
    np.testing.assert_array_equal(grid.index_of(centres), ijk)
    assert grid.index_of(centres).dtype == np.intp


@PROFILE
@given(points=st.lists(st.tuples(st.floats(0, 10), st.floats(0, 6), st.floats(0, 4)), min_size=1, max_size=20))
def test_index_of_finds_the_voxel_whose_centre_is_nearest(points: list[tuple[float, float, float]]) -> None:
    grid = Grid.from_bounds(ROOM, resolution=20)
    pts = np.asarray(points)
    ijk = grid.index_of(pts)
    assert ijk.shape == (len(points), 3)
    assert np.all((ijk >= 0) & (ijk < np.asarray(grid.shape)))
    offset = np.abs(grid.centres(ijk) - pts)
    assert np.all(offset <= grid.pitch / 2 * (1 + 1e-12))


def test_index_of_clips_points_outside_into_the_grid() -> None:
    grid = Grid.from_bounds(CUBE, resolution=4)
    ijk = grid.index_of([[-5.0, 0.5, 9.0], [0.1, 2.0, -0.2]])
    np.testing.assert_array_equal(ijk, [[0, 2, 3], [0, 3, 0]])


def test_index_of_promotes_one_point() -> None:
    grid = Grid.from_bounds(CUBE, resolution=4)
    np.testing.assert_array_equal(grid.index_of([0.9, 0.1, 0.4]), [[3, 0, 1]])


@PROFILE
@given(
    points=st.lists(st.tuples(st.floats(-3, 13), st.floats(-3, 9), st.floats(-3, 7)), min_size=1, max_size=20),
    dtype=st.sampled_from([np.float32, np.float64]),
)
@example(points=[(0.5, 1.0, 1.5), (2.0, 0.5, 3.5)], dtype=np.float64)  # halfway between centres: rounded half to even
@example(points=[(-3.0, 2.0, 7.0), (13.0, -3.0, 2.0)], dtype=np.float32)  # outside: clipped onto the faces
def test_nearest_values_reads_the_voxel_index_of_picks(
    points: list[tuple[float, float, float]], dtype: type[np.floating]
) -> None:
    grid = Grid.from_bounds(ROOM, resolution=20)
    values = np.random.default_rng(3).random(grid.shape).astype(dtype)
    pts = np.asarray(points)
    value, away = grid.nearest_values(values, pts)
    ijk = grid.index_of(pts)  # points outside the grid are clipped onto its faces, as index_of does
    np.testing.assert_array_equal(value, values[tuple(ijk.T)].astype(np.float64))
    np.testing.assert_allclose(away, np.linalg.norm(pts - grid.centres(ijk), axis=1), rtol=1e-12, atol=1e-12)
    assert value.dtype == away.dtype == np.float64


def test_nearest_values_refuses_a_field_of_another_shape() -> None:
    grid = Grid.from_bounds(CUBE, resolution=4)
    with pytest.raises(InvalidParameterError, match=r"values must have the grid's shape \(4, 4, 4\), got \(4, 4, 3\)"):
        grid.nearest_values(np.zeros((4, 4, 3)), [[0.5, 0.5, 0.5]])


def test_contains_uses_the_closed_bounds() -> None:
    grid = Grid.from_bounds(ROOM, resolution=8)
    points = [
        [0.0, 0.0, 0.0],  # a corner
        [10.0, 6.0, 4.0],  # the other corner
        [5.0, 3.0, 2.0],
        [10.0 + 1e-9, 3.0, 2.0],
        [5.0, -1e-9, 2.0],
        [5.0, 3.0, 4.5],
    ]
    mask = grid.contains(points)
    assert mask.dtype == np.bool_
    np.testing.assert_array_equal(mask, [True, True, True, False, False, False])
    np.testing.assert_array_equal(grid.contains([1.0, 1.0, 1.0]), [True])


# --- slabs -----------------------------------------------------------------------------------


@pytest.mark.parametrize("max_points", [1, 12, 24, 25, 59, 60, 1 << 20])
def test_slabs_cover_every_voxel_once_in_c_order(max_points: int) -> None:
    grid = Grid.from_bounds([[0.0, 0.0, 0.0], [5.0, 3.0, 4.0]], pitch=1.0)
    assert grid.shape == (5, 3, 4)
    slabs = list(grid.slabs(max_points=max_points))
    # contiguous, in order, from 0 to nx
    assert slabs[0][0] == 0 and slabs[-1][1] == grid.shape[0]
    assert all(stop == start for (_, stop), (start, _) in itertools.pairwise(slabs))
    per_slab = grid.shape[1] * grid.shape[2]
    for start, stop in slabs:
        assert stop > start
        assert (stop - start) * per_slab <= max(max_points, per_slab)
    points = np.concatenate([grid.slab_points(start, stop) for start, stop in slabs])
    x, y, z = grid.axes()
    gx, gy, gz = np.meshgrid(x, y, z, indexing="ij")
    np.testing.assert_array_equal(points, np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1))
    # the flat index of each point is its position: C order, x slowest
    np.testing.assert_array_equal(np.ravel_multi_index(grid.index_of(points).T, grid.shape), np.arange(grid.size))


def test_slab_counts_for_a_given_budget() -> None:
    grid = Grid.from_bounds([[0.0, 0.0, 0.0], [5.0, 3.0, 4.0]], pitch=1.0)
    assert list(grid.slabs(max_points=24)) == [(0, 2), (2, 4), (4, 5)]
    assert list(grid.slabs(max_points=5)) == [(k, k + 1) for k in range(5)]
    assert list(grid.slabs()) == [(0, 5)]
    assert grid.slab_points(1, 3).shape == (2 * 3 * 4, 3)


# --- errors ----------------------------------------------------------------------------------


def test_too_many_voxels_is_refused_before_allocating() -> None:
    began = time.perf_counter()
    with pytest.raises(
        GridTooLargeError,
        match=r"^resolution=100000 gives a grid of 100000×100000×100000 = 1000000000000000 voxels, "
        r"over the limit of 32000000$",
    ) as info:
        Grid.from_bounds(CUBE, resolution=100_000)
    # 10^15 voxels would take petabytes: it must fail on arithmetic alone
    assert time.perf_counter() - began < 1.0
    assert info.value.parameter == "resolution"
    assert info.value.value == 100_000
    assert isinstance(info.value, InvalidParameterError)
    assert DEFAULT_MAX_VOXELS == 32_000_000


def test_too_many_voxels_from_a_pitch_names_the_pitch() -> None:
    with pytest.raises(
        GridTooLargeError, match=r"^pitch=0\.004 gives a grid of 2500×1500×1000 = 3750000000 voxels, over the limit"
    ) as info:
        Grid.from_bounds(ROOM, pitch=0.004)
    assert info.value.parameter == "pitch"


def test_voxel_limit_is_inclusive() -> None:
    assert Grid.from_bounds(CUBE, resolution=10, max_voxels=1000).size == 1000
    with pytest.raises(
        GridTooLargeError, match=r"resolution=10 gives a grid of 10×10×10 = 1000 voxels, over the limit of 999"
    ):
        Grid.from_bounds(CUBE, resolution=10, max_voxels=999)


@pytest.mark.parametrize(
    ("bounds", "message"),
    [
        ([[0, 0, 0]], r"bounds must have shape \(2, 3\), got shape \(1, 3\)"),
        ([0, 0, 0, 1, 1, 1], r"bounds must have shape \(2, 3\), got shape \(6,\)"),
        ([[0, 0], [1, 1]], r"bounds must have shape \(2, 3\), got shape \(2, 2\)"),
        ([[0, 0, 0], [1, 1, 1], [2, 2, 2]], r"bounds must have shape \(2, 3\), got shape \(3, 3\)"),
        ([[0, 0, 0], [1, 1]], r"bounds must be \[\[xmin, ymin, zmin\], \[xmax, ymax, zmax\]\], got "),
        ("big", r"bounds must be \[\[xmin, ymin, zmin\], \[xmax, ymax, zmax\]\], got 'big'"),
        (
            [[0, 0, 0], [1, 1, 0]],
            r"bounds must have max > min on every axis, got \[\[0\.0, 0\.0, 0\.0\], \[1\.0, 1\.0, 0\.0\]\]",
        ),
        ([[0, 0, 0], [-1, 1, 1]], r"bounds must have max > min on every axis"),
        ([[0, 0, np.nan], [1, 1, 1]], r"bounds must be finite, got \[\[0\.0, 0\.0, nan\], \[1\.0, 1\.0, 1\.0\]\]"),
        ([[0, 0, 0], [1, np.inf, 1]], r"bounds must be finite, got "),
        (
            [[0, 0, 0], [1e200, 1e200, 1e200]],
            r"bounds must lie within ±1e\+09 with every side at least 1e-06 long, got ",
        ),
        ([[0, 0, 0], [1, 1e-7, 1]], r"bounds must lie within ±1e\+09 with every side at least 1e-06 long"),
        ([[-2e9, 0, 0], [0, 1, 1]], r"bounds must lie within ±1e\+09"),
    ],
)
def test_bad_bounds_are_rejected(bounds: object, message: str) -> None:
    with pytest.raises(InvalidParameterError, match=message) as info:
        Grid.from_bounds(bounds, resolution=8)  # type: ignore[arg-type]
    assert info.value.parameter == "bounds"
    with pytest.raises(InvalidParameterError, match=message):
        check_bounds(bounds)  # type: ignore[arg-type]


@pytest.mark.parametrize(("resolution", "pitch"), [(None, None), (8, 0.5)])
def test_exactly_one_of_resolution_and_pitch(resolution: int | None, pitch: float | None) -> None:
    with pytest.raises(
        InvalidParameterError,
        match=rf"^give exactly one of resolution and pitch, got resolution={resolution!r}, pitch={pitch!r}$",
    ):
        Grid.from_bounds(CUBE, resolution=resolution, pitch=pitch)


@pytest.mark.parametrize(
    ("pitch", "shown"),
    [(0, "0"), (-0.5, r"-0\.5"), (np.nan, "nan"), (np.inf, "inf"), ("wide", "'wide'"), ([0.5], r"\[0\.5\]")],
)
def test_pitch_must_be_a_positive_number(pitch: object, shown: str) -> None:
    with pytest.raises(InvalidParameterError, match=rf"^pitch must be a positive number, got {shown}$") as info:
        Grid.from_bounds(CUBE, pitch=pitch)  # type: ignore[arg-type]
    assert info.value.parameter == "pitch"


@pytest.mark.parametrize(("resolution", "shown"), [(True, "True"), (False, "False"), (32.0, r"32\.0"), ("32", "'32'")])
def test_resolution_must_be_an_integer(resolution: object, shown: str) -> None:
    with pytest.raises(
        InvalidParameterError, match=rf"^resolution must be an integer voxel count, got {shown}$"
    ) as info:
        Grid.from_bounds(CUBE, resolution=resolution)  # type: ignore[arg-type]
    assert info.value.parameter == "resolution"


@pytest.mark.parametrize("resolution", [-4, 0, 1, 100_001])
def test_resolution_must_be_in_range(resolution: int) -> None:
    with pytest.raises(
        InvalidParameterError, match=rf"^resolution must be between 2 and 100000 voxels, got {resolution}$"
    ):
        Grid.from_bounds(CUBE, resolution=resolution)


def test_numpy_integer_resolution_is_accepted() -> None:
    assert Grid.from_bounds(CUBE, resolution=np.int64(5)).shape == (5, 5, 5)


def test_require_inside_returns_the_point() -> None:
    grid = Grid.from_bounds(ROOM, resolution=8)
    point = grid.require_inside([10, 0, 2], parameter="goal")
    assert point.shape == (3,)
    np.testing.assert_array_equal(point, [10.0, 0.0, 2.0])


def test_require_inside_names_the_parameter_of_a_point_outside() -> None:
    grid = Grid.from_bounds(ROOM, resolution=8)
    with pytest.raises(
        PointOutsideBoundsError,
        match=r"^start \[11\.0, 1\.0, 1\.0\] lies outside the bounds \[\[0\.0, 0\.0, 0\.0\], \[10\.0, 6\.0, 4\.0\]\]$",
    ) as info:
        grid.require_inside([11, 1, 1], parameter="start")
    assert info.value.parameter == "start"
    assert info.value.value == [11.0, 1.0, 1.0]
    assert isinstance(info.value, InvalidParameterError)


@pytest.mark.parametrize(
    ("point", "message"),
    [
        ([[1, 1, 1], [2, 2, 2]], r"^via\[0\] must be one point \[x, y, z\], got shape \(2, 3\)$"),
        ([1, 1], r"^via\[0\] must have shape \(n, 3\), got shape \(1, 2\)$"),
        ([1, np.nan, 1], r"^via\[0\] must be finite, got \[\[1\.0, nan, 1\.0\]\]$"),
        (["a", 1, 1], r"^via\[0\] must be numbers \[x, y, z\], got \['a', 1, 1\]$"),
    ],
)
def test_require_inside_rejects_what_is_not_one_finite_point(point: object, message: str) -> None:
    grid = Grid.from_bounds(ROOM, resolution=8)
    with pytest.raises(InvalidParameterError, match=message) as info:
        grid.require_inside(point, parameter="via[0]")  # type: ignore[arg-type]
    assert info.value.parameter == "via[0]"
    assert not isinstance(info.value, PointOutsideBoundsError)


def test_check_points_shapes() -> None:
    assert check_points([1, 2, 3]).shape == (1, 3)
    assert check_points(np.zeros((0, 3))).shape == (0, 3)
    with pytest.raises(InvalidParameterError, match=r"^points must have shape \(n, 3\), got shape \(2, 2, 3\)$"):
        check_points(np.zeros((2, 2, 3)))


@pytest.mark.parametrize("pitch", [5e-324, 1e-300])
def test_vanishing_pitch_is_too_large_not_an_overflow(pitch: float) -> None:
    with pytest.raises(GridTooLargeError, match=r"more than 32000000 voxels along one axis alone"):
        Grid.from_bounds([[0, 0, 0], [1, 1, 1]], pitch=pitch)


@pytest.mark.parametrize("pitch", [True, "0.5"])
def test_pitch_must_be_a_number(pitch: object) -> None:
    with pytest.raises(InvalidParameterError, match=r"pitch must be a positive number"):
        Grid.from_bounds([[0, 0, 0], [1, 1, 1]], pitch=pitch)  # type: ignore[arg-type]
