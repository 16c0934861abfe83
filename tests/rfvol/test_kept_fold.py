"""The kept fold's kernel (:mod:`rfvol.kept_fold`) against the numpy reference: sorted terms folded by ``r_and``.

Over random scenes whose grid is not a whole number of blocks, with smooth blocks,
weights and boxes that cut blocks, the kernel's fold and sums equal, bit for bit, the
terms each field's window gives, sorted and folded smallest first, and the sums
added block by block (:func:`rfvol.far_field.far_sums`).
"""

from __future__ import annotations

import gc
import itertools

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scenes import primitive_obstacle, translate

from rfvol.far_field import far_sums
from rfvol.field import SceneFields
from rfvol.grid import Grid
from rfvol.kept_fold import EXACT_SUMS, GatherInputs, _balanced_runs, block_corners, box_corners, gather_fold
from rfvol.lattice import BLOCK, THREADS
from rfvol.rfunctions import r_and
from rfvol.scene import Obstacle


def reference_fold(fields: SceneFields, alpha: float, lam_b: float, lams: dict[str, float]) -> NDArray[np.float32]:
    """The boundary's and the kept obstacles' weighted terms at every voxel, sorted, folded with numpy's ``r_and``."""
    terms = [np.float32(lam_b) * fields.boundary]
    for oid in fields.ids:
        field = fields.fields[oid]
        kept = field.kept_blocks.repeat(BLOCK, 0).repeat(BLOCK, 1).repeat(BLOCK, 2)
        kept = kept[: fields.grid.shape[0], : fields.grid.shape[1], : fields.grid.shape[2]]
        terms.append(np.where(kept, np.float32(lams[oid]) * field.window(), np.float32(np.inf)))
    ordered = np.sort(np.stack(terms), axis=0) + np.float32(0.0)  # −0 made +0, as the kernel does
    running = ordered[0]
    for term in ordered[1:]:
        running = r_and(running, term, alpha=alpha)  # r_and(a, +inf) = a: a term stood in changes nothing
    return running.astype(np.float32)


def check_against_the_reference(fields: SceneFields, alpha: float, lam_b: float, rng: np.random.Generator) -> None:
    """The whole grid's fold, a random box's, a refold of random blocks and the far sums, each as the reference."""
    grid = fields.grid
    lams = {oid: float(np.float32(o.weight)) for oid, o in fields.obstacles.items()}
    expected = reference_fold(fields, alpha, lam_b, lams)
    assert np.array_equal(fields.kept_fold(alpha=alpha, boundary_weight=lam_b), expected)
    low = rng.integers(0, np.array(grid.shape))
    high = rng.integers(low + 1, np.array(grid.shape) + 1)
    box = tuple(slice(int(a), int(b)) for a, b in zip(low, high, strict=True))
    assert np.array_equal(fields.kept_fold(alpha=alpha, boundary_weight=lam_b, box=box), expected[box])
    blocks = rng.random(fields.fields[fields.ids[0]].kept_blocks.shape) < 0.3
    refolded = fields.refold(np.zeros(grid.shape, dtype=np.float32), blocks, alpha=alpha, boundary_weight=lam_b)
    voxels = (
        blocks.repeat(BLOCK, 0).repeat(BLOCK, 1).repeat(BLOCK, 2)[: grid.shape[0], : grid.shape[1], : grid.shape[2]]
    )
    if alpha == 1.0 and lam_b == 1.0 and all(lam == 1.0 for lam in lams.values()):
        assert refolded is fields.clearance  # the clearance itself, read-only
    else:
        assert np.array_equal(refolded, np.where(voxels, expected, np.float32(0.0)))
    kernel, reference = fields.far_sums(lams), far_sums(grid, fields.fields, lams)
    assert np.array_equal(kernel.first, reference.first) and np.array_equal(kernel.second, reference.second)


def scene(rng: np.random.Generator, count: int, *, weighted: bool) -> list[Obstacle]:
    """``count`` spheres and boxes at random in the 15 × 15 × 3.1 box, weighted at random if asked."""
    return [
        primitive_obstacle(
            k,
            str(rng.choice(["sphere", "box"])),
            rng.uniform([1, 1, 0.5], [14, 14, 2.5]).tolist(),
            float(rng.uniform(0.3, 1.0)),
            weight=float(rng.uniform(0.5, 2.0)) if weighted else 1.0,
        )
        for k in range(count)
    ]


GRID = Grid.from_bounds(np.array([[0, 0, 0], [15, 15, 3.1]]), resolution=37)
"""37 × 37 × 8 voxels: the last blocks along x and y are cut by the grid."""


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31),
    count=st.integers(1, 6),
    band=st.floats(1.0, 4.0),
    alpha=st.sampled_from([1.0, 0.9, 0.6, 0.3]),
    weighted=st.booleans(),
)
def test_the_kernel_folds_and_sums_as_the_reference_over_any_box(
    seed: int, count: int, band: float, alpha: float, weighted: bool
) -> None:
    rng = np.random.default_rng(seed)
    fields = SceneFields(GRID, scene(rng, count, weighted=weighted), band=band)
    check_against_the_reference(fields, alpha, 0.5 if weighted else 1.0, rng)


def test_a_scene_of_every_tier_folds_as_the_reference() -> None:
    """Exact, smooth and stood-in blocks of each obstacle all met, on a grid whose last blocks are cut."""
    rng = np.random.default_rng(5)
    fields = SceneFields(GRID, scene(rng, 8, weighted=True), band=4.0)
    for oid in fields.ids:
        assert set(np.unique(fields.fields[oid].tiers)) == {0, 1, 2}, oid
    for alpha in (0.9, 0.4):
        check_against_the_reference(fields, alpha, 0.5, rng)


def test_a_later_version_s_inputs_rewrite_only_what_changed_and_equal_fresh_ones() -> None:
    """After a move, the kernel's view of the new blocks made from the old one's equals one made afresh."""
    rng = np.random.default_rng(11)
    obstacles = scene(rng, 6, weighted=False)
    fields = SceneFields(GRID, obstacles, band=4.0)
    fields.kept_fold(alpha=0.8)  # the first fold makes the inputs
    moved = [
        o.moved(np.asarray(translate(1.5, -1.0, 0.2)) @ o.transform) if k == 2 else o for k, o in enumerate(obstacles)
    ]
    later = fields.updated(GRID, moved)
    before = fields._inputs
    assert before is not None and later._inputs_before is not None and later._inputs_before() is before
    ordered = [later.fields[oid] for oid in later.ids]
    carried, fresh = GatherInputs.of(ordered, before), GatherInputs.of(ordered)
    assert np.array_equal(carried.codes, fresh.codes)
    assert all(np.array_equal(a, b) for a, b in zip(carried.gaps, fresh.gaps, strict=True))
    assert all(a is b for a, b in zip(carried.values, fresh.values, strict=True))  # the fields' own arrays
    assert not np.array_equal(before.codes, fresh.codes)  # the move changed some blocks
    untouched = [oid for oid in later.ids if later.fields[oid].blocks is fields.fields[oid].blocks]
    assert untouched and all(later.fields[oid].values is fields.fields[oid].values for oid in untouched)
    assert np.array_equal(later.kept_fold(alpha=0.8), SceneFields(GRID, moved, band=4.0).kept_fold(alpha=0.8))


def test_a_version_holds_no_inputs_of_one_dropped_and_folds_from_its_own() -> None:
    rng = np.random.default_rng(12)
    obstacles = scene(rng, 4, weighted=False)
    first = SceneFields(GRID, obstacles, band=4.0)
    first.kept_fold(alpha=0.7)
    moved = [
        o.moved(np.asarray(translate(-1.0, 0.5, 0.0)) @ o.transform) if k == 0 else o for k, o in enumerate(obstacles)
    ]
    later = first.updated(GRID, moved)
    del first
    gc.collect()
    assert later._inputs_before is not None and later._inputs_before() is None  # a weak reference: gone with it
    assert np.array_equal(later.kept_fold(alpha=0.7), SceneFields(GRID, moved, band=4.0).kept_fold(alpha=0.7))


def test_the_sums_moved_into_int64_a_few_obstacles_at_a_time_are_the_same() -> None:
    """However many far obstacles a voxel adds in float64 before its int64 sums take them, the sums are the reference's."""
    rng = np.random.default_rng(13)
    fields = SceneFields(GRID, scene(rng, 8, weighted=True), band=1.0)
    lams = {oid: np.float32(o.weight) for oid, o in fields.obstacles.items()}
    reference = far_sums(GRID, fields.fields, {oid: float(lam) for oid, lam in lams.items()})
    inputs = GatherInputs.of([fields.fields[oid] for oid in fields.ids])
    whole = box_corners([tuple(slice(0, n) for n in GRID.shape)])
    stood_in = (inputs.codes == -1).sum(axis=-1)
    assert stood_in.max() >= 5  # several chunks of 1 and of 3 obstacles at some voxels
    for chunk in (1, 3, EXACT_SUMS):
        _, first, second = gather_fold(
            whole,
            inputs,
            boundary=fields.boundary,
            lam_b=np.float32(1.0),
            lams=np.array([lams[oid] for oid in fields.ids], dtype=np.float32),
            alpha=1.0,
            pitch=GRID.pitch,
            fold=False,
            sums=True,
            chunk=chunk,
        )
        assert first is not None and second is not None
        assert np.array_equal(first, reference.first) and np.array_equal(second, reference.second), chunk


def test_the_threads_runs_cover_the_blocks_in_order_each_with_about_half_the_work() -> None:
    """Blocks keeping many obstacles count for more: the runs cut where the work, not the count, is halved."""
    codes = np.full((6, 6, 6, 5), -1, dtype=np.int32)
    codes[:2, :, :, :] = 0  # the first third of the blocks keep all five obstacles, the rest none
    boxes = block_corners(np.ones((6, 6, 6), dtype=bool), (24, 24, 24))
    runs = _balanced_runs(boxes, codes)
    assert len(runs) == THREADS and runs[0][0] == 0 and runs[-1][1] == len(boxes)
    assert all(b == c for (_, b), (c, _) in itertools.pairwise(runs))  # contiguous, in order
    work = 1 + (codes[tuple((boxes[:, ::2] // BLOCK).T)] != -1).sum(axis=1)
    shares = np.array([work[a:b].sum() for a, b in runs])
    assert np.all(np.abs(shares - work.sum() / THREADS) <= work.max())  # within one heavy block of even
    assert runs[0][1] - runs[0][0] < len(boxes) // THREADS  # fewer blocks in the run of heavy ones
    assert _balanced_runs(boxes[:1], codes) == [(0, 1)]
