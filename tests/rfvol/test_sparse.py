"""The block grid's bookkeeping (:mod:`rfvol.sparse`) against numpy's own spelling of it.

:func:`rfvol.sparse.marked_blocks` lists a mask's blocks as ``np.argwhere`` does, in the
same order, for empty, single and random masks of any block-grid shape; a field's minimum
taken at some blocks and :func:`rfvol.sparse.copy_blocks` change exactly those blocks'
voxels, on a grid that cuts its last blocks.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rfvol.grid import Grid
from rfvol.lattice import BLOCK
from rfvol.sparse import BlockField, block_shape, copy_blocks, marked_blocks


@settings(max_examples=30)
@given(
    shape=st.tuples(st.integers(0, 6), st.integers(0, 6), st.integers(0, 6)),
    share=st.floats(0.0, 1.0),
    seed=st.integers(0, 2**31),
)
def test_marked_blocks_are_argwhere_rows(shape: tuple[int, int, int], share: float, seed: int) -> None:
    mask = np.random.default_rng(seed).random(shape) < share
    blocks = marked_blocks(mask)
    assert blocks.dtype == np.int64 and blocks.flags.c_contiguous
    assert np.array_equal(blocks, np.argwhere(mask)) and blocks.shape == (int(mask.sum()), 3)


@settings(max_examples=20, deadline=None)
@given(share=st.floats(0.0, 1.0), seed=st.integers(0, 2**31))
def test_a_minimum_and_a_copy_at_some_blocks_change_those_blocks_alone(share: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    grid = Grid.from_bounds(np.array([[0.0, 0, 0], [9, 7, 5]]), resolution=9)  # 9 × 7 × 5: every axis cuts a block
    shape = block_shape(grid)
    exact = marked_blocks(rng.random(shape) < 0.6)
    values = rng.uniform(-1.0, 2.0, size=(len(exact), BLOCK, BLOCK, BLOCK)).astype(np.float32)
    field = BlockField(grid, np.array([[1.0, 1, 1], [2, 2, 2]]), exact, values, np.zeros((0, 3), dtype=np.int64),
                       np.zeros(shape, dtype=np.float32))  # fmt: skip
    where = rng.random(shape) < share
    voxels = where.repeat(BLOCK, 0).repeat(BLOCK, 1).repeat(BLOCK, 2)[: grid.shape[0], : grid.shape[1], : grid.shape[2]]
    start = rng.uniform(0.0, 1.0, size=grid.shape).astype(np.float32)
    everywhere, some = start.copy(), start.copy()
    field.min_into(everywhere)
    field.min_into(some, where=where)
    assert np.array_equal(some, np.where(voxels, everywhere, start))
    assert (everywhere < start).any()  # the values reach below the start somewhere
    source = rng.uniform(5.0, 6.0, size=grid.shape).astype(np.float32)
    copied = start.copy()
    copy_blocks(copied, source, marked_blocks(where))
    assert np.array_equal(copied, np.where(voxels, source, start))
