"""The compiled sorted fold against numpy's ``sorted_and``, bit for bit, and its checks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rfvol.errors import InvalidParameterError
from rfvol.fold import sorted_fold
from rfvol.rfunctions import sorted_and

SPECIAL = np.array([0.0, -0.0, np.inf, -np.inf, 1e-30, -1e-30, 3e38], dtype=np.float32)


@given(
    seed=st.integers(0, 2**31),
    count=st.integers(1, 45),
    alpha=st.sampled_from([0.0, 0.3, 0.5, 0.9, 0.999, 1.0]),
)
def test_the_compiled_fold_is_numpys_sorted_and_bit_for_bit(seed: int, count: int, alpha: float) -> None:
    """Random terms with zeros of both signs, infinities, tiny and huge values and negatives mixed in."""
    rng = np.random.default_rng(seed)
    stack = rng.uniform(-2, 10, size=(count, 5000)).astype(np.float32)
    special = rng.random(stack.shape) < 0.1
    stack[special] = rng.choice(SPECIAL, size=int(special.sum()))
    got = sorted_fold(stack, alpha=alpha)
    want = sorted_and(list(stack), alpha=alpha)
    assert got.dtype == np.float32 and got.shape == (5000,)
    np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))


def test_the_fold_does_not_change_its_input() -> None:
    stack = np.array([[3.0, -0.0], [1.0, 2.0]], dtype=np.float32)
    before = stack.copy()
    sorted_fold(stack, alpha=0.5)
    np.testing.assert_array_equal(stack.view(np.uint32), before.view(np.uint32))


@pytest.mark.parametrize(
    "stack",
    [np.ones((2, 3)), np.ones(3, dtype=np.float32), np.ones((0, 3), dtype=np.float32)],
    ids=["float64", "one-dimensional", "no-terms"],
)
def test_a_stack_that_is_not_float32_terms_by_points_is_refused(stack: np.ndarray) -> None:
    with pytest.raises(InvalidParameterError, match=r"stack must be a \(k, n\) float32 array with k ≥ 1") as caught:
        sorted_fold(stack, alpha=0.5)
    assert caught.value.parameter == "stack"


def test_a_bad_alpha_is_refused() -> None:
    with pytest.raises(InvalidParameterError, match=r"alpha must lie in \[0, 1\], got 1.5"):
        sorted_fold(np.ones((2, 3), dtype=np.float32), alpha=1.5)
