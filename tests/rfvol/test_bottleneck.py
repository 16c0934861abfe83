"""The widest-path search against brute force, and the bottleneck tree against the search."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rfvol.bottleneck import _largest_first, bottleneck_tree, joined_above, widest_path_value
from rfvol.errors import InvalidParameterError
from rfvol.graph import same_component


def _brute_widest(values: np.ndarray, region: np.ndarray, source: tuple[int, ...], target: tuple[int, ...]) -> float:
    """The largest voxel value t with source and target 26-connected through region voxels of value ≥ t."""
    best = -np.inf
    for t in np.unique(values[region]):
        if same_component(region & (values >= t), source, target):  # type: ignore[arg-type]
            best = max(best, float(t))
    return best


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    shape=st.tuples(st.integers(1, 8), st.integers(1, 8), st.integers(1, 8)),
    density=st.floats(0.3, 1.0),
)
def test_widest_path_value_is_the_brute_force_bottleneck(
    seed: int, shape: tuple[int, int, int], density: float
) -> None:
    rng = np.random.default_rng(seed)
    region = rng.random(shape) < density
    voxels = np.argwhere(region)
    if len(voxels) == 0:
        return
    values = rng.uniform(-1.0, 5.0, size=shape).round(1)  # ties on purpose
    source = tuple(int(v) for v in voxels[rng.integers(len(voxels))])
    target = tuple(int(v) for v in voxels[rng.integers(len(voxels))])
    assert widest_path_value(values, region, source, target) == _brute_widest(values, region, source, target)  # type: ignore[arg-type]


def test_widest_path_value_of_separated_ends_is_minus_infinity() -> None:
    region = np.ones((5, 3, 3), dtype=bool)
    region[2] = False
    assert widest_path_value(np.ones(region.shape), region, (0, 0, 0), (4, 0, 0)) == -np.inf
    with pytest.raises(InvalidParameterError, match=r"target \(2, 0, 0\) is not a voxel of the region"):
        widest_path_value(np.ones(region.shape), region, (0, 0, 0), (2, 0, 0))


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    shape=st.tuples(st.integers(1, 8), st.integers(1, 8), st.integers(1, 8)),
    density=st.floats(0.2, 1.0),
)
def test_bottleneck_tree_answers_every_pair_as_the_widest_path_search(
    seed: int, shape: tuple[int, int, int], density: float
) -> None:
    rng = np.random.default_rng(seed)
    region = rng.random(shape) < density
    voxels = [tuple(int(c) for c in v) for v in np.argwhere(region)]
    if not voxels:
        return
    values = rng.uniform(-1.0, 5.0, size=shape).round(1)  # ties on purpose
    pairs = [(voxels[rng.integers(len(voxels))], voxels[rng.integers(len(voxels))]) for _ in range(8)]
    for typed in (values, values.astype(np.float32)):  # float32: the radix order
        tree = bottleneck_tree(typed, region)
        for source, target in pairs:
            assert tree(source, target) == widest_path_value(typed, region, source, target)  # type: ignore[arg-type]


def test_bottleneck_tree_names_a_voxel_it_does_not_hold() -> None:
    region = np.ones((3, 3, 3), dtype=bool)
    region[1, 1, 1] = False
    tree = bottleneck_tree(np.ones((3, 3, 3)), region)
    with pytest.raises(InvalidParameterError, match=r"source \(1, 1, 1\) is not a voxel of the region"):
        tree((1, 1, 1), (0, 0, 0))
    with pytest.raises(InvalidParameterError, match=r"target \(-1, 0, 0\) is not a voxel of the region"):
        tree((0, 0, 0), (-1, 0, 0))  # a negative index must not wrap round


def test_a_widest_path_search_whose_heap_grows_answers_as_the_tree() -> None:
    """A frontier of thousands of voxels: the heap outgrows its first 1024 slots mid-search."""
    rng = np.random.default_rng(11)
    shape = (32, 32, 32)
    region = rng.random(shape) < 0.9
    region[0, 0, 0] = region[-1, -1, -1] = True
    values = rng.uniform(1.0, 3.0, size=shape)
    source, target = (0, 0, 0), (31, 31, 31)
    assert widest_path_value(values, region, source, target) == bottleneck_tree(values, region)(source, target)


@settings(max_examples=30, deadline=None)
@given(
    values=st.lists(
        st.floats(width=32, allow_nan=False) | st.sampled_from([0.0, -0.0, np.inf, -np.inf, 1e-45, -1e-45]),
        min_size=1,
        max_size=300,
    ),
    seed=st.integers(0, 2**31),
)
def test_the_trees_radix_order_is_largest_first_as_numpys_sort(values: list[float], seed: int) -> None:
    flat = np.array(values, dtype=np.float32)
    inside = np.sort(np.random.default_rng(seed).permutation(len(flat))[: max(1, len(flat) // 2)]).astype(np.int32)
    order = _largest_first(flat.view(np.uint32), inside)
    assert np.array_equal(np.sort(order), inside)  # every voxel once
    expected = -np.sort(-flat[inside])  # ties, and +0 against −0, in any order
    assert np.array_equal(flat[order], expected)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    shape=st.tuples(st.integers(1, 8), st.integers(1, 8), st.integers(1, 8)),
    density=st.floats(0.2, 1.0),
)
def test_joined_above_a_level_is_the_widest_path_keeping_it(
    seed: int, shape: tuple[int, int, int], density: float
) -> None:
    """The planner's shortcut: the ends joined above their lower value ⇔ the widest path keeps it, and then equals it."""
    rng = np.random.default_rng(seed)
    region = rng.random(shape) < density
    voxels = [(int(v[0]), int(v[1]), int(v[2])) for v in np.argwhere(region)]
    if not voxels:
        return
    values = rng.uniform(-1.0, 5.0, size=shape).round(1).astype(np.float32)  # ties on purpose
    tree = bottleneck_tree(values, region)
    for _ in range(8):
        source = voxels[rng.integers(len(voxels))]
        target = voxels[rng.integers(len(voxels))]
        widest = tree(source, target)
        ends = float(min(values[source], values[target]))
        for wanted in (ends, ends - 0.1, float(rng.uniform(-1.0, 5.0))):
            level = float(np.float32(wanted))  # compared in the values' float32
            assert joined_above(values, region, source, target, level) == (widest >= level)
        if joined_above(values, region, source, target, ends):
            assert widest == ends


def test_joined_above_a_lower_wall_across_a_large_slab() -> None:
    """A slab of 300 × 300 × 2 cut by a wall a hair lower than the ends: joined at the wall's level, not above."""
    region = np.ones((300, 300, 2), dtype=bool)
    values = np.ones(region.shape, dtype=np.float32)
    values[150, :, :] = 0.5  # a wall a hair lower than the ends
    assert joined_above(values, region, (0, 0, 0), (299, 299, 1), 0.5)
    assert not joined_above(values, region, (0, 0, 0), (299, 299, 1), 1.0)
    assert bottleneck_tree(values, region)((0, 0, 0), (299, 299, 1)) == 0.5
