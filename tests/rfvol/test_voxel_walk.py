"""The voxels a segment passes through (:mod:`rfvol.voxel_walk`), against the cells' boxes and dense samples."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rfvol.grid import Grid
from rfvol.voxel_walk import segments_within, walked_voxels

GRID = Grid.from_bounds(np.array([[0.0, 0, 0], [2, 1.5, 1]]), resolution=12)
coordinate = st.tuples(*(st.floats(-0.2, hi + 0.2, allow_nan=False) for hi in (2.0, 1.5, 1.0)))


def _meets(p: np.ndarray, q: np.ndarray, low: np.ndarray, high: np.ndarray, slack: float) -> np.ndarray:
    """Per cell box ``low[k] … high[k]`` (widened by ``slack``), whether the segment ``p → q`` meets it (slabs)."""
    d = q - p
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t0 = (low - slack - p) / d
        t1 = (high + slack - p) / d
    flat = d == 0
    inside = (p >= low - slack) & (p <= high + slack)
    enter = np.where(flat, np.where(inside, -np.inf, np.inf), np.minimum(t0, t1)).max(axis=1)
    leave = np.where(flat, np.where(inside, np.inf, -np.inf), np.maximum(t0, t1)).min(axis=1)
    return np.maximum(enter, 0.0) <= np.minimum(leave, 1.0)


def _cell_boxes(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World boxes of the cells (flat indices) each voxel owns: its centre ± h/2, the grid's faces outermost."""
    ijk = np.stack(np.unravel_index(cells, GRID.shape), axis=1)
    low = GRID.centres(ijk) - GRID.pitch / 2
    high = GRID.centres(ijk) + GRID.pitch / 2
    last = np.asarray(GRID.shape) - 1
    low = np.where(ijk == 0, -np.inf, low)  # a point outside the grid belongs to the voxel on its face
    high = np.where(ijk == last, np.inf, high)
    return low, high


@settings(max_examples=150, deadline=None)
@given(a=coordinate, b=coordinate)
def test_the_walk_visits_exactly_the_cells_the_segment_meets(a: tuple, b: tuple) -> None:
    p, q = np.array(a), np.array(b)
    walked = walked_voxels(GRID, np.array([p, q]))
    samples = p + np.linspace(0.0, 1.0, 4001)[:, None] * (q - p)
    sampled = np.unique(np.ravel_multi_index(GRID.index_of(samples).T, GRID.shape))
    assert set(sampled.tolist()) <= set(walked.tolist())  # every cell a sample falls in
    low, high = _cell_boxes(walked)
    assert _meets(p, q, low, high, 1e-9 * GRID.pitch).all()  # and only cells the segment meets
    assert len(walked) <= sum(abs(np.diff(GRID.index_of(np.array([p, q])), axis=0)).ravel()) + 1


@settings(max_examples=60, deadline=None)
@given(a=coordinate, b=coordinate, seed=st.integers(0, 2**31))
def test_a_segment_is_within_a_mask_when_every_cell_it_meets_is(a: tuple, b: tuple, seed: int) -> None:
    p, q = np.array(a), np.array(b)
    rng = np.random.default_rng(seed)
    mask = rng.random(GRID.shape) < 0.9
    walked = walked_voxels(GRID, np.array([p, q]))
    also = np.sort(rng.choice(GRID.size, size=40, replace=False)).astype(np.int64)
    expected = bool(np.all(mask.reshape(-1)[walked] | np.isin(walked, also)))
    assert segments_within(GRID, mask, also, p[None], q[None])[0] == expected
    # the cells of the segment itself, given as ``also``, let it through any mask
    assert segments_within(GRID, np.zeros(GRID.shape, dtype=bool), walked, p[None], q[None])[0]


def test_a_polyline_walks_the_union_of_its_segments() -> None:
    path = np.array([[0.1, 0.1, 0.1], [1.9, 0.2, 0.5], [1.0, 1.4, 0.9], [1.0, 1.4, 0.9]])
    pieces = [walked_voxels(GRID, path[k : k + 2]) for k in range(len(path) - 1)]
    assert np.array_equal(walked_voxels(GRID, path), np.unique(np.concatenate(pieces)))
    assert np.array_equal(walked_voxels(GRID, path[:1]), np.ravel_multi_index(GRID.index_of(path[:1]).T, GRID.shape))
