"""Property tests of the R-function algebra (rfvol.rfunctions).

Every property runs under one fixed hypothesis profile (200 examples, derandomized),
on bounded floats; the accuracy tests compare with the textbook formula where it is
well conditioned and with a 50-digit decimal evaluation everywhere else.
"""

from __future__ import annotations

import math
from decimal import Decimal, localcontext

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import ArrayLike

from rfvol.errors import InvalidParameterError
from rfvol.rfunctions import check_alpha, fold_and, r_and, r_not, r_or, r_sub, sorted_and

PROFILE = settings(max_examples=200, deadline=None, derandomize=True)

values = st.floats(-1e3, 1e3, allow_nan=False)
alphas = st.floats(0.0, 1.0)
# values away from 0 (the sign laws say nothing at 0, and products of subnormals underflow)
nonzero = st.one_of(st.floats(1e-6, 1e3), st.floats(-1e3, -1e-6))
# bounded values whose squares do not underflow (the literal formula loses them)
moderate = st.one_of(st.just(0.0), nonzero)


def textbook_and(a: float, b: float, alpha: float) -> float:
    """Paper Eq. 1, "−" form, evaluated literally in float64."""
    return (a + b - math.sqrt(a * a + b * b - 2 * alpha * a * b)) / (1 + alpha)


def textbook_or(a: float, b: float, alpha: float) -> float:
    """Paper Eq. 1, "+" form, evaluated literally in float64."""
    return (a + b + math.sqrt(a * a + b * b - 2 * alpha * a * b)) / (1 + alpha)


def decimal_and(a: float, b: float, alpha: float) -> float:
    """Paper Eq. 1, "−" form, in 50-digit decimal arithmetic (a brute-force reference)."""
    with localcontext() as ctx:
        ctx.prec = 50
        da, db, dal = Decimal(a), Decimal(b), Decimal(alpha)
        # at alpha = 1 and a = b the radicand is 0 and may round to −1e-50
        root = max(da * da + db * db - 2 * dal * da * db, Decimal(0)).sqrt()
        return float((da + db - root) / (1 + dal))


# --- sign laws -----------------------------------------------------------------------------


@PROFILE
@given(a=nonzero, b=nonzero, alpha=alphas)
def test_r_and_is_positive_exactly_when_both_are(a: float, b: float, alpha: float) -> None:
    assert (r_and(a, b, alpha=alpha) > 0) == (a > 0 and b > 0)


@PROFILE
@given(a=nonzero, b=nonzero, alpha=alphas)
def test_r_or_is_positive_exactly_when_either_is(a: float, b: float, alpha: float) -> None:
    assert (r_or(a, b, alpha=alpha) > 0) == (a > 0 or b > 0)


@PROFILE
@given(a=nonzero, b=nonzero, alpha=alphas)
def test_sign_laws_hold_in_float32(a: float, b: float, alpha: float) -> None:
    a32, b32 = np.float32(a), np.float32(b)
    assert (r_and(a32, b32, alpha=alpha) > 0) == (a32 > 0 and b32 > 0)
    assert (r_or(a32, b32, alpha=alpha) > 0) == (a32 > 0 or b32 > 0)


# --- alpha = 1 is min / max ------------------------------------------------------------------


@PROFILE
@given(a=values, b=values)
def test_alpha_one_is_exactly_min_and_max(a: float, b: float) -> None:
    assert r_and(a, b, alpha=1.0) == np.minimum(a, b)
    assert r_or(a, b, alpha=1.0) == np.maximum(a, b)


def test_alpha_one_is_min_and_max_elementwise_on_arrays() -> None:
    rng = np.random.default_rng(7)
    a = rng.uniform(-10, 10, size=(4, 5, 6))
    b = rng.uniform(-10, 10, size=(4, 5, 6))
    np.testing.assert_array_equal(r_and(a, b), np.minimum(a, b))
    np.testing.assert_array_equal(r_or(a, b), np.maximum(a, b))


# --- algebraic identities --------------------------------------------------------------------


@PROFILE
@given(a=values, b=values, alpha=alphas)
def test_de_morgan(a: float, b: float, alpha: float) -> None:
    np.testing.assert_allclose(r_or(a, b, alpha=alpha), -r_and(-a, -b, alpha=alpha), rtol=1e-9, atol=0)


@PROFILE
@given(a=values, b=values, alpha=alphas)
def test_commutative(a: float, b: float, alpha: float) -> None:
    # equal to rounding only: the kernel evaluates 2(1 − α)·a·b left to right, so swapping
    # the operands can move the last bit (about 4 % of random pairs)
    assert r_and(a, b, alpha=1.0) == r_and(b, a, alpha=1.0)
    np.testing.assert_allclose(r_and(a, b, alpha=alpha), r_and(b, a, alpha=alpha), rtol=1e-14, atol=0)
    np.testing.assert_allclose(r_or(a, b, alpha=alpha), r_or(b, a, alpha=alpha), rtol=1e-14, atol=0)


@PROFILE
@given(a=values, alpha=alphas)
def test_infinitely_far_operand_is_neutral(a: float, alpha: float) -> None:
    assert r_and(a, np.inf, alpha=alpha) == a
    assert r_and(np.inf, a, alpha=alpha) == a
    assert r_or(a, -np.inf, alpha=alpha) == a
    assert r_or(-np.inf, a, alpha=alpha) == a


@PROFILE
@given(a=values, alpha=alphas)
def test_opposite_infinity_absorbs(a: float, alpha: float) -> None:
    assert r_and(a, -np.inf, alpha=alpha) == -np.inf
    assert r_or(a, np.inf, alpha=alpha) == np.inf


@PROFILE
@given(a=values, b=values, alpha=alphas)
def test_r_sub_is_r_and_with_the_negation(a: float, b: float, alpha: float) -> None:
    assert r_sub(a, b, alpha=alpha) == r_and(a, -b, alpha=alpha)
    assert r_not(a) == -a


# --- accuracy --------------------------------------------------------------------------------


@PROFILE
@given(a=moderate, b=moderate, alpha=st.floats(0.0, 0.9))
def test_agrees_with_the_textbook_formula(a: float, b: float, alpha: float) -> None:
    # for alpha <= 0.9 the radicand is >= 0.1 (a² + b²): the literal formula has an absolute
    # error of a few ulps of max(|a|, |b|), which bounds the comparison
    scale = max(abs(a), abs(b))
    assert abs(float(r_and(a, b, alpha=alpha)) - textbook_and(a, b, alpha)) <= 1e-13 * scale
    assert abs(float(r_or(a, b, alpha=alpha)) - textbook_or(a, b, alpha)) <= 1e-13 * scale


@PROFILE
@given(a=st.floats(-1e3, -1e-6), b=st.floats(-1e3, -1e-6), alpha=st.floats(0.0, 0.9))
def test_agrees_with_the_textbook_formula_to_relative_precision_where_it_does_not_cancel(
    a: float, b: float, alpha: float
) -> None:
    # both operands < 0: a + b and −sqrt(...) have one sign, nothing cancels
    np.testing.assert_allclose(r_and(a, b, alpha=alpha), textbook_and(a, b, alpha), rtol=1e-14, atol=0)
    np.testing.assert_allclose(r_or(-a, -b, alpha=alpha), textbook_or(-a, -b, alpha), rtol=1e-14, atol=0)


@PROFILE
@given(a=nonzero, b=nonzero, alpha=alphas)
def test_relative_precision_everywhere_against_decimal_reference(a: float, b: float, alpha: float) -> None:
    # the cancellation-free form is accurate to relative precision even where the
    # literal formula cancels (a + b > 0 for r_and, alpha near 1 with a ≈ b)
    np.testing.assert_allclose(r_and(a, b, alpha=alpha), decimal_and(a, b, alpha), rtol=1e-13, atol=0)
    np.testing.assert_allclose(r_or(a, b, alpha=alpha), -decimal_and(-a, -b, alpha), rtol=1e-13, atol=0)


@PROFILE
@given(a=st.one_of(st.floats(0.125, 1024, width=32), st.floats(-1024, -0.125, width=32)), alpha=st.floats(0.99, 1.0))
def test_float32_with_equal_operands_near_alpha_one_gives_no_nan(a: float, alpha: float) -> None:
    # docs/design.md §6.4: in float32 the textbook radicand a² + a² − 2αa² cancels to a small
    # negative number and its root is NaN
    a32 = np.full(3, a, dtype=np.float32)
    for result in (r_and(a32, a32, alpha=alpha), r_or(a32, a32, alpha=alpha)):
        assert result.dtype == np.float32
        assert np.all(np.isfinite(result))
    expected = decimal_and(float(a32[0]), float(a32[0]), alpha)
    np.testing.assert_allclose(r_and(a32, a32, alpha=alpha), expected, rtol=1e-6, atol=0)


def test_float32_at_alpha_one_with_equal_operands_is_the_operand() -> None:
    a = np.array([-3.5, -1e-3, 0.0, 1e-3, 1.1, 7.0, 1e3], dtype=np.float32)
    for result in (r_and(a, a, alpha=1.0), r_or(a, a, alpha=1.0)):
        assert result.dtype == np.float32
        assert not np.any(np.isnan(result))
        np.testing.assert_array_equal(result, a)


@pytest.mark.parametrize(
    ("a", "b", "expected"),
    [
        (np.float32(1), np.float32(2), np.float32),
        (np.float32(1), np.float64(2), np.float64),
        (np.array([1, 2]), np.array([3, 4]), np.float64),
        (1.0, 2.0, np.float64),
    ],
)
def test_result_dtype(a: ArrayLike, b: ArrayLike, expected: type) -> None:
    assert r_and(a, b, alpha=0.5).dtype == expected
    assert r_or(a, b, alpha=0.5).dtype == expected


def test_broadcasts_to_one_shape() -> None:
    a = np.linspace(-1, 1, 4)[:, None]
    b = np.linspace(-2, 2, 3)[None, :]
    result = r_and(a, b, alpha=0.5)
    assert result.shape == (4, 3)
    for i in range(4):
        for j in range(3):
            assert result[i, j] == r_and(a[i, 0], b[0, j], alpha=0.5)


# --- fold_and --------------------------------------------------------------------------------


def test_fold_and_folds_left_to_right_in_the_order_given() -> None:
    f0, f1, f2 = np.array([1.0, -1.0]), np.array([2.0, 3.0]), np.array([3.0, 0.5])
    folded = fold_and([f0, f1, f2], alpha=0.0)
    left = r_and(r_and(f0, f1, alpha=0.0), f2, alpha=0.0)
    right = r_and(f0, r_and(f1, f2, alpha=0.0), alpha=0.0)
    np.testing.assert_array_equal(folded, left)
    # r_and is not associative for alpha < 1, so the order matters: (1 ∧ 2) ∧ 3 ≠ 1 ∧ (2 ∧ 3)
    np.testing.assert_allclose(folded[0], 3.0 + (3 - math.sqrt(5)) - math.sqrt((3 - math.sqrt(5)) ** 2 + 9), rtol=1e-14)
    assert abs(folded[0] - right[0]) > 1e-3
    # a permutation gives another answer
    assert fold_and([f2, f1, f0], alpha=0.0)[0] != folded[0]


def test_fold_and_at_alpha_one_is_the_minimum() -> None:
    rng = np.random.default_rng(3)
    fields = [rng.uniform(-5, 5, size=(3, 4, 5)) for _ in range(6)]
    np.testing.assert_array_equal(fold_and(fields), np.min(np.stack(fields), axis=0))


def test_fold_and_of_one_field_is_that_field() -> None:
    field = np.array([[1.5, -2.0], [0.0, 4.0]])
    np.testing.assert_array_equal(fold_and([field], alpha=0.3), field)


def test_fold_and_accepts_a_generator() -> None:
    fields = (np.full(2, float(v)) for v in (4, 2, 3))
    np.testing.assert_array_equal(fold_and(fields), [2.0, 2.0])


# --- errors ----------------------------------------------------------------------------------


@pytest.mark.parametrize("alpha", [-0.1, 1.0000001, 2, -np.inf, np.inf, np.nan])
def test_alpha_outside_unit_interval_is_rejected(alpha: float) -> None:
    for call in (
        lambda: r_and(1.0, 2.0, alpha=alpha),
        lambda: r_or(1.0, 2.0, alpha=alpha),
        lambda: r_sub(1.0, 2.0, alpha=alpha),
        lambda: fold_and([1.0, 2.0], alpha=alpha),
    ):
        with pytest.raises(InvalidParameterError, match=r"alpha must lie in \[0, 1\], got ") as info:
            call()
        assert info.value.parameter == "alpha"
        assert info.value.value is alpha


@pytest.mark.parametrize("alpha", ["abc", None, [0.5], {"alpha": 0.5}])
def test_alpha_not_a_number_is_rejected(alpha: object) -> None:
    with pytest.raises(InvalidParameterError, match=r"alpha must be a number in \[0, 1\], got ") as info:
        r_and(1.0, 2.0, alpha=alpha)  # type: ignore[arg-type]
    assert info.value.parameter == "alpha"
    assert isinstance(info.value, ValueError)


def test_check_alpha_echoes_the_value() -> None:
    with pytest.raises(InvalidParameterError, match=r"alpha must lie in \[0, 1\], got 1\.5$"):
        check_alpha(1.5)
    assert check_alpha(0) == 0.0
    assert check_alpha(np.float32(0.5)) == 0.5


def test_fold_and_of_no_fields_is_rejected() -> None:
    with pytest.raises(InvalidParameterError, match=r"^fold_and needs at least one field$") as info:
        fold_and([])
    assert info.value.parameter == "fields"
    with pytest.raises(InvalidParameterError, match=r"fold_and needs at least one field"):
        fold_and(iter(()), alpha=0.5)


@pytest.mark.parametrize("scale", [1e-200, 1e-30, 1.0, 1e30, 1e200])
@pytest.mark.parametrize("alpha", [0.0, 0.5, 0.9])
def test_homogeneous_without_overflow_or_underflow(scale: float, alpha: float) -> None:
    """R-functions are homogeneous of degree 1: extreme magnitudes neither overflow to NaN nor flush to 0."""
    a, b = 1.0, 0.25
    base_and, base_or = r_and(a, b, alpha=alpha), r_or(-a, -b, alpha=alpha)
    np.testing.assert_allclose(r_and(a * scale, b * scale, alpha=alpha), scale * base_and, rtol=1e-12)
    np.testing.assert_allclose(r_or(-a * scale, -b * scale, alpha=alpha), scale * base_or, rtol=1e-12)
    assert r_and(a * scale, b * scale, alpha=alpha) > 0


def test_float32_extremes_keep_sign() -> None:
    tiny, huge = np.float32(1e-23), np.float32(1e20)
    assert r_and(tiny, tiny, alpha=0.9) > 0
    assert np.isfinite(r_and(huge, huge, alpha=0.5))


def test_exactly_commutative() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 100_000))
    np.testing.assert_array_equal(r_and(a, b, alpha=0.37), r_and(b, a, alpha=0.37))
    np.testing.assert_array_equal(r_or(a, b, alpha=0.37), r_or(b, a, alpha=0.37))


def test_fold_and_checks_alpha_even_for_one_field() -> None:
    with pytest.raises(InvalidParameterError, match=r"alpha must lie in \[0, 1\], got 5"):
        fold_and([np.array([1, 2])], alpha=5)
    assert fold_and([np.array([1, 2])]).dtype == np.float64


@pytest.mark.parametrize("alpha", [True, "0.5"])
def test_alpha_must_be_a_number(alpha: object) -> None:
    with pytest.raises(InvalidParameterError, match=r"alpha must be a number in \[0, 1\]"):
        r_and(1.0, 2.0, alpha=alpha)  # type: ignore[arg-type]


# --- sorted_and --------------------------------------------------------------------------------

stacks = st.integers(1, 7).flatmap(
    lambda k: st.lists(st.lists(values, min_size=5, max_size=5), min_size=k, max_size=k).map(np.array)
)


@PROFILE
@given(stack=stacks, alpha=alphas, seed=st.integers(0, 2**31))
def test_sorted_and_is_the_same_for_every_permutation_bit_for_bit(stack: np.ndarray, alpha: float, seed: int) -> None:
    shuffled = stack[np.random.default_rng(seed).permutation(len(stack))]
    np.testing.assert_array_equal(sorted_and(stack, alpha=alpha), sorted_and(list(shuffled), alpha=alpha))
    # it is the fold of each point's values in increasing order
    np.testing.assert_array_equal(sorted_and(stack, alpha=alpha), fold_and(np.sort(stack, axis=0), alpha=alpha))


@PROFILE
@given(stack=stacks, alpha=alphas)
def test_sorted_and_of_positive_values_lies_between_the_alpha_zero_value_and_the_minimum(
    stack: np.ndarray, alpha: float
) -> None:
    positive = np.abs(stack) + 1e-3
    value = sorted_and(positive, alpha=alpha)
    floor = sorted_and(positive, alpha=0.0)
    assert (value <= positive.min(axis=0) * (1 + 1e-12)).all()
    assert (value >= floor * (1 - 1e-12)).all()
    np.testing.assert_array_equal(sorted_and(positive, alpha=1.0), positive.min(axis=0))


@PROFILE
@given(stack=stacks, alpha=alphas, which=st.integers(0, 6), step=st.floats(0.0, 100.0))
def test_sorted_and_is_monotone_in_every_term(stack: np.ndarray, alpha: float, which: int, step: float) -> None:
    raised = stack.copy()
    raised[which % len(stack)] += step
    assert (sorted_and(raised, alpha=alpha) >= sorted_and(stack, alpha=alpha) - 1e-9 * (1 + np.abs(stack).max())).all()


def test_sorted_and_differs_from_the_fold_in_the_order_given_and_keeps_float32() -> None:
    fields = [np.array([3.0], dtype=np.float32), np.array([1.0], dtype=np.float32), np.array([2.0], dtype=np.float32)]
    value = sorted_and(fields, alpha=0.0)
    assert value.dtype == np.float32
    assert value[0] == fold_and([fields[1], fields[2], fields[0]], alpha=0.0)[0] != fold_and(fields, alpha=0.0)[0]


def test_sorted_and_treats_both_zeros_as_one() -> None:
    a, b = np.array([-0.0, 0.0]), np.array([0.0, -0.0])
    np.testing.assert_array_equal(
        sorted_and([a, b, np.array([1.0, 1.0])], alpha=0.5), sorted_and([b, a, np.ones(2)], alpha=0.5)
    )
    assert not np.signbit(sorted_and([a, b], alpha=0.5)).any()


def test_sorted_and_needs_a_field() -> None:
    with pytest.raises(InvalidParameterError, match="sorted_and needs at least one field") as caught:
        sorted_and([], alpha=0.5)
    assert caught.value.parameter == "fields"
