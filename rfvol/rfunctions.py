"""R-function algebra on arrays (the principal system R_alpha, paper Eq. 1–2).

For ``0 <= alpha <= 1``::

    r_and(a, b) = (a + b - sqrt(a² + b² - 2·alpha·a·b)) / (1 + alpha)
    r_or(a, b)  = (a + b + sqrt(a² + b² - 2·alpha·a·b)) / (1 + alpha)

``r_and`` is min-like: its sign is that of "both positive", and at
``alpha = 1`` it is exactly ``min(a, b)``. ``r_or`` is max-like. The paper's
text calls the "−" form *R-disjunction*; the standard literature (Shapiro
2007) calls it R-conjunction, which is what it computes, so the code names the
functions by behaviour.

Numerics (docs/design.md §6.4): the radicand is computed as ``(a − b)² + 2(1 − α)ab``
and clamped at zero, and the root is taken in the cancellation-free form
``2ab / (a + b + s)`` on the side where ``a + b`` and the root add up
(``(a + b)² − s² = 2(1 + α)ab``). ``r_and(a, +inf) == a``: an obstacle
infinitely far away changes nothing. ``r_and`` is commutative but, for
``alpha < 1``, not associative: :func:`fold_and` folds in the order given, and
depends on it. :func:`sorted_and` folds each point's values from the smallest
up, which makes the n-ary combination symmetric (docs/design.md §1.5): the field of
a scene does not depend on its obstacles' names or order.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rfvol.errors import InvalidParameterError

__all__ = ["check_alpha", "fold_and", "r_and", "r_not", "r_or", "r_sub", "sorted_and"]


def check_alpha(alpha: float | np.floating) -> float:
    """Return ``alpha`` as a float after checking ``0 <= alpha <= 1``."""
    try:
        if isinstance(alpha, (bool, str, bytes)):
            raise TypeError
        value = float(alpha)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"alpha must be a number in [0, 1], got {alpha!r}", parameter="alpha", value=alpha
        ) from None
    if not 0.0 <= value <= 1.0:
        raise InvalidParameterError(f"alpha must lie in [0, 1], got {alpha!r}", parameter="alpha", value=alpha)
    return value


def _combine(a: ArrayLike, b: ArrayLike, alpha: float, sign: float) -> NDArray[np.floating]:
    """Shared kernel of ``r_and`` (sign −1) and ``r_or`` (sign +1)."""
    alpha = check_alpha(alpha)
    a_arr = np.asarray(a)
    b_arr = np.asarray(b)
    dtype = np.result_type(a_arr, b_arr, np.float32)
    a_arr = a_arr.astype(dtype, copy=False)
    b_arr = b_arr.astype(dtype, copy=False)
    if alpha == 1.0:
        return np.minimum(a_arr, b_arr) if sign < 0 else np.maximum(a_arr, b_arr)
    # Strategy: both arguments are divided by m = max(|a|, |b|) so squares and
    # products neither overflow nor underflow (R-functions are homogeneous of
    # degree 1: the result is m times that of the scaled pair). s = sqrt((a − b)²
    # + 2(1 − α)ab) is the root of Eq. 1. Where a + b and sign·s have the same sign
    # the textbook form adds two like numbers and is exact; elsewhere it cancels,
    # and the conjugate form 2ab / (a + b − sign·s) is used instead. Products are
    # written a·b first so the result is exactly symmetric in a and b. Infinite
    # arguments are fixed up last (inf − inf is NaN).
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        magnitude = np.maximum(np.abs(a_arr), np.abs(b_arr))
        magnitude = np.where(np.isfinite(magnitude) & (magnitude > 0), magnitude, dtype.type(1.0))
        a_s, b_s = a_arr / magnitude, b_arr / magnitude
        product = a_s * b_s
        total = a_s + b_s
        radicand = np.maximum((a_s - b_s) ** 2 + dtype.type(2.0 * (1.0 - alpha)) * product, 0)
        root = np.sqrt(radicand)
        direct = (total + sign * root) / dtype.type(1.0 + alpha)
        conjugate = 2 * product / (total - sign * root)
        # the direct form cancels when total and sign·root have opposite signs
        cancels = (total * sign) < 0
        out = magnitude * np.where(cancels & (total - sign * root != 0), conjugate, direct)
        # an infinite argument: r_and(a, +inf) = a, r_and(a, -inf) = -inf (and mirrored for r_or)
        neutral = np.inf if sign < 0 else -np.inf
        out = np.where(b_arr == neutral, a_arr, out)
        out = np.where(a_arr == neutral, b_arr, out)
        absorbing = -neutral
        out = np.where((a_arr == absorbing) | (b_arr == absorbing), absorbing, out)
    return np.asarray(out, dtype=dtype)


def r_and(a: ArrayLike, b: ArrayLike, *, alpha: float = 1.0) -> NDArray[np.floating]:
    """R-conjunction (min-like) of two real-valued functions.

    Parameters
    ----------
    a, b : array_like
        Function values, broadcastable to one shape.
    alpha : float, keyword-only
        The R-function parameter, ``0 <= alpha <= 1``. ``alpha = 1`` is ``min``.

    Returns
    -------
    ndarray
        Same broadcast shape; float32 when both inputs are float32, else float64.
    """
    return _combine(a, b, alpha, -1.0)


def r_or(a: ArrayLike, b: ArrayLike, *, alpha: float = 1.0) -> NDArray[np.floating]:
    """R-disjunction (max-like) of two real-valued functions; ``alpha = 1`` is ``max``."""
    return _combine(a, b, alpha, +1.0)


def r_not(a: ArrayLike) -> NDArray[np.floating]:
    """R-negation: ``-a``."""
    return np.negative(np.asarray(a))


def r_sub(a: ArrayLike, b: ArrayLike, *, alpha: float = 1.0) -> NDArray[np.floating]:
    """R-subtraction ``a − b`` as ``r_and(a, −b)`` (paper Eq. 2)."""
    return r_and(a, r_not(b), alpha=alpha)


def fold_and(fields: Iterable[ArrayLike], *, alpha: float = 1.0) -> NDArray[np.floating]:
    """Fold ``r_and`` over ``fields`` left to right, in the order given.

    Parameters
    ----------
    fields : iterable of array_like
        At least one array; all broadcastable to one shape.
    alpha : float, keyword-only
        The R-function parameter.

    Returns
    -------
    ndarray
        ``r_and(...r_and(r_and(f0, f1), f2)..., fn)``.
    """
    alpha = check_alpha(alpha)
    iterator = iter(fields)
    try:
        first = np.asarray(next(iterator))
        result = first.astype(np.result_type(first, np.float32), copy=False)
    except StopIteration:
        raise InvalidParameterError("fold_and needs at least one field", parameter="fields", value=[]) from None
    for field in iterator:
        result = r_and(result, field, alpha=alpha)
    return result


def sorted_and(fields: Iterable[ArrayLike], *, alpha: float = 1.0) -> NDArray[np.floating]:
    """Symmetric n-ary ``r_and``: at each point, its values folded from the smallest up.

    ``fold_and`` of the values sorted at each point, so any permutation of ``fields``
    gives the same array, bit for bit. For positive values it lies between the
    ``alpha = 0`` value (folded in the same order) and the minimum, which it equals
    at ``alpha = 1``; a value folded in last and ``t`` times the one before moves
    the result by a relative ``1 − r_and(1, t)`` at most (docs/design.md §1.5).

    Parameters
    ----------
    fields : iterable of array_like
        At least one array; all broadcastable to one shape.
    alpha : float, keyword-only
        The R-function parameter.

    Returns
    -------
    ndarray
        The broadcast shape; float32 when every field is float32, else float64.
    """
    alpha = check_alpha(alpha)
    arrays = [np.asarray(f) for f in fields]
    if not arrays:
        raise InvalidParameterError("sorted_and needs at least one field", parameter="fields", value=[])
    dtype = np.result_type(*arrays, np.float32)
    # (k, …) values per point; + 0 makes every −0.0 a +0.0, so ties sort to one order
    stack = np.stack(np.broadcast_arrays(*arrays), dtype=dtype)
    stack += dtype.type(0.0)
    if alpha == 1.0:
        return stack.min(axis=0)
    stack.sort(axis=0)
    return fold_and(stack, alpha=alpha)
