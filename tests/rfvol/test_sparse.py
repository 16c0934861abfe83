"""The block grid's bookkeeping (:mod:`rfvol.sparse`) against numpy's own spelling of it.

:func:`rfvol.sparse.marked_blocks` lists a mask's blocks as ``np.argwhere`` does, in the
same order, for empty, single and random masks of any block-grid shape.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rfvol.sparse import marked_blocks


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
