"""The far sums (docs/design.md §1.12), against the fold and against a fresh build.

Their step lies within the fold's interval, the kernel's sums equal the block-by-block
reference, and an updated version's sums and field equal a fresh build's, bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scenes import primitive_obstacle, translate

from rfvol import far_field
from rfvol.far_field import FAR_ONE, far_sums, updated_sums, with_far
from rfvol.field import SceneFields
from rfvol.grid import Grid
from rfvol.kept_fold import block_corners
from rfvol.lattice import BLOCK
from rfvol.planner import Planner
from rfvol.rfunctions import r_and
from rfvol.scene import Scene


def _step(alpha: float, ratios: np.ndarray) -> np.ndarray:
    """``with_far`` of a kept fold of 1 (pitch 1) and far terms at ``ratios`` (k, n) of it: one value per column."""
    first = np.round(ratios * FAR_ONE).astype(np.int64).sum(axis=0)
    second = np.round(ratios**2 * FAR_ONE).astype(np.int64).sum(axis=0)
    kept = np.ones(ratios.shape[1], dtype=np.float32)
    return with_far(kept, first, second, alpha=alpha, pitch=1.0).astype(np.float64)


def test_one_far_terms_step_lies_between_its_fold_and_the_kept_value() -> None:
    """``1/g(t) − 1 ≥ A/t + B/t²`` for t ≥ 1, every α: the step is never below ``g(t) = r_and(1, t)``."""
    t = np.geomspace(1.0, 1e4, 4001)
    for alpha in np.linspace(0.0, 1.0, 41):
        step = _step(float(alpha), (1.0 / t)[None, :])
        fold = r_and(np.ones_like(t), t, alpha=float(alpha))
        assert np.all(step >= fold - 2e-7), float(alpha)
        assert np.all(step <= 1.0)
        if alpha < 1.0:
            assert np.all(step[t < 100] < 1.0)  # the far terms count


@settings(max_examples=30, deadline=None)
@given(
    alpha=st.floats(0.0, 1.0),
    t=st.lists(st.floats(1.0, 1e3), min_size=1, max_size=40),
)
def test_many_far_terms_stay_within_the_product_of_their_folds(alpha: float, t: list[float]) -> None:
    ratios = (1.0 / np.array(t))[:, None]
    step = float(_step(alpha, ratios)[0])
    product = float(np.prod([r_and(np.float64(1.0), np.float64(x), alpha=alpha) for x in t]))
    assert product - 2e-7 <= step <= 1.0


def test_without_far_terms_or_at_alpha_one_the_kept_fold_is_returned_bit_for_bit() -> None:
    kept = np.random.default_rng(0).uniform(-2, 5, size=50).astype(np.float32)
    zero = np.zeros(50, dtype=np.int64)
    assert np.array_equal(with_far(kept, zero, zero, alpha=0.6, pitch=0.1), kept)
    some = np.full(50, int(FAR_ONE // 8), dtype=np.int64)
    assert with_far(kept, some, some, alpha=1.0, pitch=0.1) is kept


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31),
    count=st.integers(2, 6),
    band=st.floats(1.0, 4.0),
    change=st.sampled_from(["move", "move two", "move and add", "add", "remove", "reweight"]),
)
def test_updated_sums_and_field_equal_a_fresh_builds(seed: int, count: int, band: float, change: str) -> None:
    rng = np.random.default_rng(seed)

    def place() -> list[float]:
        return rng.uniform([1, 1, 1], [15, 15, 3]).tolist()

    obstacles = [
        primitive_obstacle(k, str(rng.choice(["sphere", "box"])), place(), float(rng.uniform(0.2, 0.6)))
        for k in range(count)
    ]
    grid = Grid.from_bounds([[0, 0, 0], [16, 16, 4]], resolution=40)
    fields = SceneFields(grid, obstacles, band=band)
    lams = {oid: 1.0 for oid in fields.ids}
    kernel = fields.far_sums(lams)  # the kernel's sums
    reference = far_sums(grid, fields.fields, lams)  # block by block
    assert np.array_equal(kernel.first, reference.first) and np.array_equal(kernel.second, reference.second)
    assert kernel.first.any()  # some obstacle stood in somewhere
    if change == "move":
        later = [o.moved(np.asarray(translate(*place()))) if k == 0 else o for k, o in enumerate(obstacles)]
    elif change == "move two":  # the second replaced in place in the sums the first made
        later = [o.moved(np.asarray(translate(*place()))) if k < 2 else o for k, o in enumerate(obstacles)]
    elif change == "move and add":
        moved = [o.moved(np.asarray(translate(*place()))) if k == 0 else o for k, o in enumerate(obstacles)]
        later = [*moved, primitive_obstacle(count, "box", place(), 0.4)]
    elif change == "add":
        later = [*obstacles, primitive_obstacle(count, "sphere", place(), 0.4)]
    elif change == "remove":
        later = obstacles[1:]
    else:
        later = [o.reweighted(2.0) if k == 0 else o for k, o in enumerate(obstacles)]
    updated = fields.updated(grid, later)
    fresh = SceneFields(grid, later, band=band)
    own = {o.id: float(np.float32(o.weight)) for o in later}
    assert len(updated._far) == 1  # carried: updated by the changed terms, not summed afresh
    carried, made = updated.far_sums(own), fresh.far_sums(own)
    assert np.array_equal(carried.first, made.first) and np.array_equal(carried.second, made.second)
    for alpha in (0.8, 0.5):
        assert np.array_equal(updated.combined(alpha=alpha), fresh.combined(alpha=alpha))


def test_the_sums_added_on_threads_equal_those_added_in_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every obstacle's blocks split between the kernels' threads, as a grid of 1,024 blocks and more has them."""
    obstacles = [primitive_obstacle(k, "sphere", [2.0 + 3 * k, 8.0, 2.0], 0.4) for k in range(4)]
    grid = Grid.from_bounds([[0, 0, 0], [16, 16, 4]], resolution=40)
    fields = SceneFields(grid, obstacles, band=2.0)
    lams = {oid: 1.0 for oid in fields.ids}
    alone = far_sums(grid, fields.fields, lams)
    monkeypatch.setattr(far_field, "_POOLED_BLOCKS", 1)
    pooled = far_sums(grid, fields.fields, lams)
    assert alone.first.any()
    assert np.array_equal(alone.first, pooled.first) and np.array_equal(alone.second, pooled.second)
    moved = [o.moved(np.asarray(translate(9.0, 3.0, 2.0))) if o.id == "o01" else o for o in obstacles]
    later = fields.updated(grid, moved)
    fresh = SceneFields(grid, moved, band=2.0)
    assert np.array_equal(far_sums(grid, later.fields, lams).first, fresh.far_sums(lams).first)
    carried = updated_sums(pooled, fields.fields, later.fields, (lams, lams))  # the moved one's terms, on threads
    assert np.array_equal(carried.first, fresh.far_sums(lams).first)
    assert np.array_equal(carried.second, fresh.far_sums(lams).second)


def test_a_plan_with_other_weights_carries_its_fold_and_sums_over_a_move() -> None:
    """A plan's weight overrides key the carried fold and sums; the moved version equals a fresh one for them."""
    obstacles = [primitive_obstacle(k, "box" if k % 2 else "sphere", [2.0 + 3 * k, 8.0, 2.0], 0.5) for k in range(4)]
    scene = Scene(bounds=np.array([[0.0, 0, 0], [16, 16, 4]]), resolution=40, obstacles=tuple(obstacles))
    planner = Planner(scene, band=2.0)
    heavier = {"o02": 1.5}
    planner.combined_field(alpha=0.7, weights=heavier)
    assert len(planner.fields._far) == 1  # the sums of those weights
    moved = scene.with_obstacles(
        [o.moved(np.asarray(translate(5.0, 5.0, 2.0))) if o.id == "o00" else o for o in obstacles]
    )
    derived, fresh = Planner(moved, previous=planner, band=2.0), Planner(moved, band=2.0)
    ((key, _),) = derived.fields._far.items()
    assert dict(key)["o02"] == 1.5  # the override kept, not the obstacle's own weight
    assert (0.7, (("o02", 1.5),)) in dict(derived.caches.kept.items())
    assert np.array_equal(
        derived.combined_field(alpha=0.7, weights=heavier), fresh.combined_field(alpha=0.7, weights=heavier)
    )
    assert np.array_equal(
        derived.zone(alpha=0.7, tau=0.5, weights=heavier), fresh.zone(alpha=0.7, tau=0.5, weights=heavier)
    )


@given(
    shape=st.tuples(st.integers(1, 13), st.integers(1, 13), st.integers(1, 13)),
    seed=st.integers(0, 2**31),
)
def test_block_corners_cover_the_marked_blocks_voxels_cut_to_the_grid_in_c_order(
    shape: tuple[int, int, int], seed: int
) -> None:
    nb = tuple(-(-n // BLOCK) for n in shape)
    marked = np.random.default_rng(seed).random(nb) < 0.4
    corners = block_corners(marked, shape)
    assert corners.dtype == np.int64 and corners.shape == (int(marked.sum()), 6) and corners.flags.c_contiguous
    covered = np.zeros(shape, dtype=int)
    for x0, x1, y0, y1, z0, z1 in corners:
        covered[x0:x1, y0:y1, z0:z1] += 1
    expected = np.kron(marked, np.ones((BLOCK,) * 3, dtype=int))[: shape[0], : shape[1], : shape[2]]
    assert np.array_equal(covered, expected)  # each marked voxel once, no other
    assert np.array_equal(corners[:, ::2] // BLOCK, np.argwhere(marked))  # C order, as the blocks
