"""The symmetric n-ary ``r_and`` of float32 terms with a compiled fold.

:func:`rfvol.rfunctions.sorted_and` sorts a stack of terms and folds it with
numpy: about twenty passes over the running values per term. :func:`sorted_fold`
sorts the same way and folds with the same float32 operations in the same order,
a chunk of points at a time, in one pass per term. Its result is the same bit for
bit (tested); on the 40-obstacle room of ``bench/scale_up.py`` its fold took 0.67 s
against numpy's 0.87 s (docs/benchmarks.md).
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from rfvol.errors import InvalidParameterError
from rfvol.rfunctions import check_alpha

__all__ = ["compile_kernels", "sorted_fold"]


_CHUNK = 2048
"""Points one pass of the fold takes together (their running values stay in the first level of cache)."""


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def r_and_step(a, b, two_one_minus_alpha, one_plus_alpha):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``r_and(a, b)`` of two float32 values with :func:`rfvol.rfunctions._combine`'s float32 operations, in its order.

    Shared by every compiled fold (:func:`_fold_sorted`, :mod:`rfvol.kept_fold`), so
    that they agree bit for bit.
    """
    zero, one, two = np.float32(0.0), np.float32(1.0), np.float32(2.0)
    inf = np.float32(np.inf)
    # both scaled by the larger magnitude (1 where that is 0 or infinite)
    magnitude = max(abs(a), abs(b))
    magnitude = magnitude if (magnitude > zero) & (magnitude < inf) else one
    a_s = a / magnitude
    b_s = b / magnitude
    product = a_s * b_s
    total = a_s + b_s
    difference = a_s - b_s
    root = np.sqrt(max(difference * difference + two_one_minus_alpha * product, zero))
    # the conjugate form where the direct one would cancel
    conjugate = two * product / (total + root)
    direct = (total - root) / one_plus_alpha
    value = magnitude * (conjugate if (total > zero) & (total + root != zero) else direct)
    # r_and(a, +inf) = a, and −inf absorbs
    value = a if b == inf else value
    value = b if a == inf else value
    return -inf if (a == -inf) | (b == -inf) else value


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _fold_sorted(stack, two_one_minus_alpha, one_plus_alpha, out):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``out[j]`` = ``r_and`` folded down the sorted column ``stack[:, j]``, as :func:`rfvol.rfunctions._combine` computes it.

    The points are taken a chunk at a time and each term across the chunk, so the
    running values stay in cache and each term is read once. The loop is scalar (numba
    did not vectorise it); numpy's passes are vectorised but read and write the running
    values about twenty times a term.
    """
    count, size = stack.shape
    for start in range(0, size, _CHUNK):
        stop = min(size, start + _CHUNK)
        for j in range(start, stop):
            out[j] = stack[0, j]
        for k in range(1, count):
            for j in range(start, stop):
                out[j] = r_and_step(out[j], stack[k, j], two_one_minus_alpha, one_plus_alpha)


def sorted_fold(stack: NDArray[np.float32], *, alpha: float) -> NDArray[np.float32]:
    """The terms of each point sorted and folded with ``r_and``, smallest first: :func:`~rfvol.rfunctions.sorted_and` of float32 terms, compiled.

    Parameters
    ----------
    stack : (k, n) float32 ndarray
        ``k ≥ 1`` terms at each of ``n`` points; no NaN. Not changed.
    alpha : float, keyword-only
        The R-function parameter, in [0, 1]; at 1 the fold is the minimum.

    Returns
    -------
    (n,) float32 ndarray
    """
    alpha = check_alpha(alpha)
    stack = np.asarray(stack)
    if stack.dtype != np.float32 or stack.ndim != 2 or stack.shape[0] == 0:
        raise InvalidParameterError(
            f"stack must be a (k, n) float32 array with k ≥ 1, got {stack.dtype} of shape {stack.shape}",
            parameter="stack",
            value=list(stack.shape),
        )
    # + 0 makes every −0.0 a +0.0, so ties sort to one order (as sorted_and does)
    terms = stack + np.float32(0.0)
    if alpha == 1.0:
        return np.asarray(terms.min(axis=0))
    terms.sort(axis=0)
    out = np.empty(stack.shape[1], dtype=np.float32)
    _fold_sorted(terms, np.float32(2.0 * (1.0 - alpha)), np.float32(1.0 + alpha), out)
    return out


def compile_kernels() -> None:
    """Compile (or load from numba's cache) the fold on a tiny input."""
    sorted_fold(np.ones((2, 3), dtype=np.float32), alpha=0.5)
