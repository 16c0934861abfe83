"""The choice of each obstacle's blocks (:mod:`rfvol.block_choice`) against the numpy rule it replaced.

Over random boxes, centre distances and block grids, the compiled rounds ask the same
centres and give the same tiers, bit for bit, as the rule spelt in numpy arrays: box
distances from :func:`rfvol.sparse.range_box_gap`, bounds tightened obstacle by
obstacle, the least upper bound of the others by ``np.where``. Centres already known
before the rounds (as an unmoved obstacle's are) are not asked again and change nothing.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from rfvol.block_choice import EXACT, ROUNDS, SMOOTH, BlockChoice, known_list
from rfvol.sparse import range_box_gap

BAND, NEAR, MARGIN, RADIUS, PITCH = 4.0, 1.5, 0.36, 0.25, 0.1


def reference_tiers(
    boxes: NDArray[np.float64],
    axes: tuple[list[NDArray[np.float64]], list[NDArray[np.float64]]],
    boundary_high: NDArray[np.float64],
    centres: NDArray[np.float32],
    convex: NDArray[np.bool_],
    *,
    near: float,
) -> tuple[list[list[NDArray[np.bool_]]], list[NDArray[np.int8]]]:
    """The three rounds and the tiers in numpy, per obstacle: the blocks each round asks, and the tiers."""
    m, shape = len(boxes), boundary_high.shape
    gap = [range_box_gap(box, *axes) for box in boxes]
    low = list(gap)
    lowest = boundary_high.astype(np.float32)
    second = np.full(shape, np.inf, dtype=np.float32)
    holder = np.full(shape, -1, dtype=np.int32)
    radius = np.float32(RADIUS)

    def others(k: int) -> NDArray[np.float32]:
        return np.where(holder == k, second, lowest)

    asked = []
    for rule in ROUNDS:
        if rule == ROUNDS[0]:
            nearest = np.argmin(np.stack(low), axis=0)
            wheres = [(nearest == k) & (low[k] < lowest) for k in range(m)]
        elif rule == ROUNDS[1]:
            wheres = [low[k] < lowest for k in range(m)]
        else:
            wheres = [low[k] < BAND * (np.maximum(others(k), 0) + PITCH) for k in range(m)]
        asked.append(wheres)
        for k, where in enumerate(wheres):
            d = centres[k][where]
            up = (d + radius).astype(np.float32)
            raised = low[k].copy()
            raised[where] = np.maximum(raised[where], d - radius)
            low[k] = raised
            was = lowest[where]
            below = up < was
            second[where] = np.where(below, was, np.minimum(second[where], up))
            lowest[where] = np.where(below, up, was)
            holder.reshape(-1)[np.flatnonzero(where)[below]] = k
    border = np.ones(shape, dtype=bool)
    border[1:-1, 1:-1, 1:-1] = False
    margin = np.float32(MARGIN)
    tiers = []
    for k in range(m):
        bound = np.maximum(others(k), 0) + PITCH
        keep = (low[k] < BAND * bound) | (gap[k] < BAND * bound)
        below = np.where(border, margin, np.float32(0.0)) if convex[k] else margin
        exact = keep if near >= BAND else keep & (low[k] < near * bound + below)
        tiers.append(np.where(exact, EXACT, np.where(keep, SMOOTH, 0)).astype(np.int8))
    return asked, tiers


def chosen(
    boxes: NDArray[np.float64],
    axes: tuple[list[NDArray[np.float64]], list[NDArray[np.float64]]],
    boundary_high: NDArray[np.float64],
    centres: NDArray[np.float32],
    convex: NDArray[np.bool_],
    before: NDArray[np.bool_],
    *,
    near: float,
) -> tuple[list[list[NDArray[np.bool_]]], list[list[NDArray[np.bool_]]], NDArray[np.int8]]:
    """:class:`BlockChoice`'s rounds, the centres told where they are missing (``before``: known already).

    Returns what each round asked, what it found missing, and the tiers.
    """
    m, shape = len(boxes), boundary_high.shape
    known = [np.where(before[k], centres[k], np.float32(np.nan)).astype(np.float32) for k in range(m)]
    choice = BlockChoice.start(boxes, *axes, boundary_high, radius=RADIUS, pitch=PITCH)
    asked, missed = [], []
    for rule in ROUNDS:
        listed, missing = choice.wanted(rule, known_list(known), BAND)
        starts, flat = listed
        asked.append([_mask(flat[starts[k] : starts[k + 1]], shape) for k in range(m)])
        missed.append([_mask(missing[k], shape) for k in range(m)])
        for k in range(m):
            assert np.all(np.diff(missing[k]) > 0) and np.all(np.diff(flat[starts[k] : starts[k + 1]]) > 0)
            told = known[k].copy()  # as the scene's fields do: copied, the missing centres written
            told.reshape(-1)[missing[k]] = centres[k].reshape(-1)[missing[k]]
            known[k] = told
        choice.tighten(listed, known_list(known))
    return asked, missed, choice.tiers(BAND, near, MARGIN, convex).reshape(m, *shape)


def _mask(flat: NDArray[np.int64], shape: tuple[int, ...]) -> NDArray[np.bool_]:
    mask = np.zeros(int(np.prod(shape)), dtype=bool)
    mask[flat] = True
    return mask.reshape(shape)


def random_case(
    seed: int, m: int, shape: tuple[int, int, int]
) -> tuple[
    NDArray[np.float64],
    tuple[list[NDArray[np.float64]], list[NDArray[np.float64]]],
    NDArray[np.float64],
    NDArray[np.float32],
    NDArray[np.bool_],
]:
    """Boxes in a room of blocks 0.4 apart, centre distances near the boxes' (some ties), a boundary, convexity."""
    rng = np.random.default_rng(seed)
    size = 0.4 * np.array(shape)
    low_axes = [np.arange(n, dtype=np.float64) * np.float64(0.4) for n in shape]
    axes = (low_axes, [a + np.float64(0.3) for a in low_axes])
    corner = rng.uniform(0, size, size=(m, 3))
    boxes = np.stack([corner, corner + rng.uniform(0.05, 1.0, size=(m, 3))], axis=1)
    gaps = np.stack([range_box_gap(box, *axes) for box in boxes])
    # a centre is about its box's distance, within a few radii more; on a coarse ladder, so that
    # one obstacle's lower bound ties another's upper bound, and the boundary's
    centres = (np.round(20 * (gaps + rng.uniform(0, 3 * RADIUS, size=gaps.shape))) / 20).astype(np.float32)
    centres[rng.random(centres.shape) < 0.05] *= -1  # inside a box
    boundary_high = np.round(20 * rng.uniform(0.2, 0.5 * size.min() + 0.3, size=shape)) / 20
    return boxes, axes, boundary_high, centres, rng.random(m) < 0.5


@settings(max_examples=25)
@given(
    seed=st.integers(0, 2**31),
    m=st.integers(1, 6),
    shape=st.tuples(st.integers(1, 7), st.integers(1, 7), st.integers(1, 5)),
    near=st.sampled_from([NEAR, BAND, 10.0]),
)
def test_the_rounds_and_tiers_are_the_numpy_rules(seed: int, m: int, shape: tuple[int, int, int], near: float) -> None:
    boxes, axes, boundary_high, centres, convex = random_case(seed, m, shape)
    asked, tiers = reference_tiers(boxes, axes, boundary_high, centres, convex, near=near)
    none = np.zeros((m, *shape), dtype=bool)
    got_asked, missed, got_tiers = chosen(boxes, axes, boundary_high, centres, convex, none, near=near)
    for r in range(len(ROUNDS)):
        for k in range(m):
            assert np.array_equal(got_asked[r][k], asked[r][k]), (r, k)
            # nothing known beforehand: a round asks what no earlier round did
            earlier = np.any([asked[q][k] for q in range(r)], axis=0) if r else np.zeros(shape, dtype=bool)
            assert np.array_equal(missed[r][k], asked[r][k] & ~earlier), (r, k)
    assert np.array_equal(got_tiers, np.stack(tiers))
    # centres known from before (an unmoved obstacle's) are not asked again and change nothing
    before = np.random.default_rng(seed + 1).random((m, *shape)) < 0.5
    again_asked, again_missed, again = chosen(boxes, axes, boundary_high, centres, convex, before, near=near)
    assert np.array_equal(again, got_tiers)
    for r in range(len(ROUNDS)):
        for k in range(m):
            assert np.array_equal(again_asked[r][k], asked[r][k])
            assert not (again_missed[r][k] & before[k]).any()


def test_the_nearest_box_round_takes_the_first_of_equal_boxes() -> None:
    box = np.array([[1.0, 1.0, 1.0], [1.2, 1.2, 1.2]])
    boxes = np.stack([box, box, box + 5.0])
    low_axes = [np.arange(4, dtype=np.float64) * np.float64(0.4) for _ in range(3)]
    choice = BlockChoice.start(
        boxes, low_axes, [a + np.float64(0.3) for a in low_axes], np.full((4, 4, 4), 9.0), radius=RADIUS, pitch=PITCH
    )
    known = known_list([np.full((4, 4, 4), np.nan, dtype=np.float32)] * 3)
    (starts, _), missing = choice.wanted(ROUNDS[0], known, BAND)
    assert starts.tolist() == [0, 64, 64, 64]  # the first of two equal boxes, everywhere below the boundary's 9
    assert np.array_equal(missing[0], np.arange(64))
    # a box exactly as far as the boundary's bound is not asked: it cannot be below it
    points = [np.arange(4.0)] * 3
    far = np.array([[[12.0, -1, -1], [13, 5, 5]]])  # 9 from the blocks at x = 3
    choice = BlockChoice.start(far, points, points, np.full((4, 4, 4), 9.0), radius=RADIUS, pitch=PITCH)
    assert choice.low.reshape(4, 4, 4)[3].tolist() == np.full((4, 4), 9.0).tolist()
    known = known_list([np.full((4, 4, 4), np.nan, dtype=np.float32)])
    for rule in ROUNDS[:2]:
        (starts, _), _ = choice.wanted(rule, known, BAND)
        assert starts.tolist() == [0, 0]


def test_no_obstacle_and_a_single_block() -> None:
    axes = [np.zeros(1)] * 3
    empty = BlockChoice.start(np.zeros((0, 2, 3)), axes, axes, np.full((1, 1, 1), 0.5), radius=RADIUS, pitch=PITCH)
    assert empty.tiers(BAND, NEAR, MARGIN, np.zeros(0, dtype=bool)).shape == (0, 1)
    box = np.array([[[0.0, 0, 0], [0.1, 0.1, 0.1]]])
    choice = BlockChoice.start(box, axes, axes, np.full((1, 1, 1), 0.5), radius=RADIUS, pitch=PITCH)
    known = known_list([np.zeros((1, 1, 1), dtype=np.float32)])
    for rule in ROUNDS:
        listed, missing = choice.wanted(rule, known, BAND)
        assert listed[1].tolist() == [0] and len(missing[0]) == 0  # asked, but known already
        choice.tighten(listed, known)
    assert choice.tiers(BAND, NEAR, MARGIN, np.ones(1, dtype=bool)).tolist() == [[EXACT]]  # on its surface
