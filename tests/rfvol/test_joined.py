"""The search from both ends (:mod:`rfvol.joined`) against a labelling of the voxels that keep the level."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rfvol import joined as joined_module
from rfvol.errors import InvalidParameterError
from rfvol.graph import same_component
from rfvol.joined import joined

Voxel = tuple[int, int, int]


def _meet(mask: np.ndarray, values: np.ndarray, level: float, source: Voxel, target: Voxel, limit: int) -> int:
    """The kernel's own answer: 1 joined, 0 apart, −1 gave up."""
    ends = np.array([np.ravel_multi_index(source, mask.shape), np.ravel_multi_index(target, mask.shape)])
    seen = np.zeros(mask.size, dtype=np.uint8)
    threshold = values.dtype.type(level)
    _, ny, nz = mask.shape
    cells, heights = mask.reshape(-1).view(), values.reshape(-1).view()
    cells.flags.writeable = heights.flags.writeable = False
    return int(joined_module._meet(cells, heights, threshold, ends, ny, nz, limit, seen))


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    shape=st.tuples(st.integers(1, 12), st.integers(1, 12), st.integers(1, 6)),
    density=st.floats(0.2, 0.9),
    dtype=st.sampled_from([np.float32, np.float64]),
)
def test_joined_is_the_labelling_s_answer_whether_the_search_finishes_or_gives_up(
    seed: int, shape: tuple[int, int, int], density: float, dtype: type
) -> None:
    rng = np.random.default_rng(seed)
    mask = rng.random(shape) < density
    values: np.ndarray = rng.uniform(0.0, 3.0, size=shape).round(1).astype(dtype)  # ties with the level on purpose
    size = mask.size
    for _ in range(6):
        source: Voxel = (int(rng.integers(shape[0])), int(rng.integers(shape[1])), int(rng.integers(shape[2])))
        target: Voxel = (int(rng.integers(shape[0])), int(rng.integers(shape[1])), int(rng.integers(shape[2])))
        level = float(rng.choice([0.0, 1.0, 1.5, float(values[source])]))
        expected = same_component(mask & (values >= values.dtype.type(level)), source, target)
        assert _meet(mask, values, level, source, target, size + 2) == int(expected)  # the search alone, to the end
        assert joined(mask, values, level, source, target) == expected
        assert joined(mask, values, level, source, target, limit=3) == expected  # the labelling, after giving up


def test_the_search_meets_across_an_open_grid_seeing_few_voxels() -> None:
    """Corner to corner of an open 200 × 200 × 60 grid the two searches meet after seeing a small share of it."""
    mask = np.ones((200, 200, 60), dtype=bool)
    values = np.ones(mask.shape, dtype=np.float32)
    assert _meet(mask, values, 1.0, (0, 0, 0), (199, 199, 59), 20_000) == 1
    values[100, :, :] = 0.5  # a wall below the level: apart, but only after seeing half the grid
    assert _meet(mask, values, 1.0, (0, 0, 0), (199, 199, 59), 20_000) == -1
    assert not joined(mask, values, 1.0, (0, 0, 0), (199, 199, 59))
    assert joined(mask, values, 0.5, (0, 0, 0), (199, 199, 59))


def test_a_negative_limit_is_refused() -> None:
    mask = np.ones((3, 3, 3), dtype=bool)
    with pytest.raises(InvalidParameterError, match=r"limit must be >= 0, got -2"):
        joined(mask, np.ones(mask.shape), 0.5, (0, 0, 0), (2, 2, 2), limit=-2)
    assert joined(mask, np.ones(mask.shape), 0.5, (0, 0, 0), (2, 2, 2), limit=0)  # the labelling answers


def test_an_end_in_a_closed_pocket_is_apart_after_its_pocket_is_seen() -> None:
    mask = np.ones((60, 60, 20), dtype=bool)
    values = np.ones(mask.shape, dtype=np.float32)
    values[9:14, 9:14, 9:14] = 0.0
    values[10:13, 10:13, 10:13] = 1.0  # a 3 × 3 × 3 pocket walled off below the level
    assert _meet(mask, values, 1.0, (11, 11, 11), (50, 50, 5), 1_000) == 0
    assert not joined(mask, values, 1.0, (11, 11, 11), (50, 50, 5))
    assert joined(mask, values, 0.0, (11, 11, 11), (50, 50, 5))
