"""The obstacles stood in beyond their band, folded into ``F_alpha`` together through two sums (docs/design.md §1.12).

Beyond its band an obstacle moves ``F_alpha`` by a small share of the clearance, but a
scene has tens of them, so they cannot be left out; folded one by one as box distances
they made ``F_alpha`` depend on every obstacle at every voxel, so a move re-folded all
of it. Here they enter through two sums per voxel over the obstacles stood in there::

    S₁ = Σ_j h / (λ_j b_j),   S₂ = Σ_j (h / (λ_j b_j))²

(``b_j`` the box distance), and ``F_alpha`` is the fold of the kept terms ``F_k``
(:meth:`rfvol.field.SceneFields.kept_fold`) carried through them::

    F = F_k / (1 + A·(F_k/h)·S₁ + B·(F_k/h)²·S₂),   A = (1 − α)/2,   B = α(1 − α)/2 + A²/2

Each far step of the sorted fold multiplies the running value ``a`` by
``g(t) = r_and(1, t)`` at ``t = λ_j b_j / a``, and ``1/g(t) = 1 + A/t + (α(1 − α)/2 + A²)/t² + …``:
the terms add up in ``1/F``. ``B`` takes half of ``A²`` (the running value falls as the
terms fold in; measured the closer of the two on ``bench/band_error.py``'s room). With it,
``1/g(t) − 1 ≥ A/t + B/t²`` for every α and ``t ≥ 1`` (tested), so ``F`` stays between
``F_k·Π g(t_j)`` and ``F_k``, where the fold of the stand-ins lies, and the bound of §1.12
holds as before.

The sums are int64 fixed point (``FAR_ONE`` a unit, each ratio at most 1), so adding or
taking away an obstacle's terms is exact: a version of the scene updates them by the
terms that changed (:func:`updated_sums`), bit for bit the sums made afresh (by
:mod:`rfvol.kept_fold`'s kernel, or block by block by :func:`far_sums`, its reference).
A move then changes ``F_k`` only near the moved obstacle, and ``F`` elsewhere only
through this elementwise step.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from rfvol.grid import Grid
from rfvol.lattice import BLOCK, THREADS, on_threads, thread_ranges
from rfvol.sparse import BlockField, block_shape, marked_blocks

__all__ = ["FAR_ONE", "FarSums", "compile_kernels", "far_sums", "far_terms", "squared_gaps", "updated_sums", "with_far"]

FAR_ONE = float(2**40)
"""The sums' unit: a ratio ``h / (λ b) ≤ 1`` is ``round(ratio · FAR_ONE)``; 2²³ obstacles fit an int64."""
_POOLED_BLOCKS = 1024
"""From this many blocks, an obstacle's terms are added on the kernels' threads."""
_DENOMINATOR_FLOOR = 0.5
"""Inside an obstacle (``F_k < 0``) the first sum lowers the denominator: it is kept at least this."""


@dataclass(frozen=True, eq=False)
class FarSums:
    """``S₁`` and ``S₂`` over a grid, in units of ``1 / FAR_ONE``.

    Attributes
    ----------
    first, second : (nx, ny, nz) int64 ndarray
        ``Σ round(FAR_ONE · ρ_j)`` and ``Σ round(FAR_ONE · ρ_j²)`` over the obstacles
        stood in at each voxel, ``ρ_j = min(h / (λ_j b_j), 1)``. Read-only.
    """

    first: NDArray[np.int64]
    second: NDArray[np.int64]

    def __post_init__(self) -> None:
        """Freeze the arrays: a later version copies them before it changes them."""
        self.first.flags.writeable = False
        self.second.flags.writeable = False

    @property
    def nbytes(self) -> int:
        """Bytes held (16 a voxel)."""
        return int(self.first.nbytes + self.second.nbytes)


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def far_term_floats(squared, scale):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """One stood-in obstacle's two terms at a voxel, in units of ``1 / FAR_ONE``, as whole float64 numbers.

    ``squared`` is the voxel centre's squared distance to the obstacle's box and
    ``scale`` is ``h / λ``: ``ρ = min(scale / b, 1)``, and the terms are ``ρ`` and ``ρ²``
    rounded to the nearest unit (``floor(x + 0.5)``: a select and a rounding, which
    vectorise where an int64 cast does not). Every kernel that adds to the sums
    computes them here, so they agree bit for bit; their float64 sums are exact
    below 2⁵³ (the terms of 4,096 obstacles at least).
    """
    b = np.sqrt(squared)
    ratio = min(scale / b, 1.0) if b > 0.0 else 1.0
    return np.floor(ratio * FAR_ONE + 0.5), np.floor(ratio * ratio * FAR_ONE + 0.5)


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def far_terms(gx, gy, gz, scale):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """One stood-in obstacle's two int64 terms at a voxel (:func:`far_term_floats`).

    ``gx + gy + gz`` (in that order) is the voxel centre's squared distance to the obstacle's box.
    """
    one, two = far_term_floats(gx + gy + gz, scale)
    return np.int64(one), np.int64(two)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _add_terms(first, second, gx, gy, gz, scale, blocks, sign):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Add ``sign`` times one obstacle's terms (:func:`far_terms`) at the voxels of ``blocks`` (the grid's part of each).

    ``gx, gy, gz`` are the squared gaps of the voxel centres to the obstacle's box
    along each axis and ``scale`` is ``h / λ``.
    """
    nx, ny, nz = first.shape
    for q in range(blocks.shape[0]):
        for i in range(blocks[q, 0] * BLOCK, min(blocks[q, 0] * BLOCK + BLOCK, nx)):
            for j in range(blocks[q, 1] * BLOCK, min(blocks[q, 1] * BLOCK + BLOCK, ny)):
                for k in range(blocks[q, 2] * BLOCK, min(blocks[q, 2] * BLOCK + BLOCK, nz)):
                    one, two = far_terms(gx[i], gy[j], gz[k], scale)
                    first[i, j, k] += sign * one
                    second[i, j, k] += sign * two


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _replace_terms(first, second, out_first, out_second, was, old, now, new, rows):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``out = sums − one obstacle's old terms + its new terms`` over the x ``rows`` (start, stop), in one pass.

    ``was`` and ``now`` are block-grid masks of where it stood in before and after;
    ``old`` and ``new`` are tuples ``(gx, gy, gz, scale)`` of its squared gaps and
    ``h / λ`` in each version (:func:`_add_terms`). ``out`` may be the sums themselves.

    Strategy: along each z line, both versions' terms at every voxel (where it did not
    stand in, multiplied by 0) and their difference, a whole number below 2⁴², in
    float64 — exact, and what vectorises — then one int64 addition a voxel and sum.
    """
    _, ny, nz = first.shape
    ogx, ogy, ogz, old_scale = old
    ngx, ngy, ngz, new_scale = new
    was_line = np.empty(nz, dtype=np.float64)
    now_line = np.empty(nz, dtype=np.float64)
    one_line = np.empty(nz, dtype=np.float64)
    two_line = np.empty(nz, dtype=np.float64)
    for i in range(rows[0], rows[1]):
        bi = i // BLOCK
        for j in range(ny):
            bj = j // BLOCK
            for k in range(nz):
                was_line[k] = 1.0 if was[bi, bj, k // BLOCK] else 0.0
                now_line[k] = 1.0 if now[bi, bj, k // BLOCK] else 0.0
            old_xy, new_xy = ogx[i] + ogy[j], ngx[i] + ngy[j]
            for k in range(nz):
                a, b = far_term_floats(old_xy + ogz[k], old_scale)
                c, d = far_term_floats(new_xy + ngz[k], new_scale)
                one_line[k] = now_line[k] * c - was_line[k] * a
                two_line[k] = now_line[k] * d - was_line[k] * b
            for k in range(nz):
                out_first[i, j, k] = first[i, j, k] + np.int64(one_line[k])
                out_second[i, j, k] = second[i, j, k] + np.int64(two_line[k])


def squared_gaps(box: NDArray[np.float64], grid: Grid) -> list[NDArray[np.float64]]:
    """Per axis, the squared gap from each voxel centre's coordinate to the box ``box`` (2, 3).

    The same float64 operations as :func:`rfvol.sparse.range_box_gap`: ``sqrt(gx + gy + gz)``
    in that order is the box distance it gives, before its cast to float32.
    """
    return [np.maximum(np.maximum(box[0, a] - axis, axis - box[1, a]), 0.0) ** 2 for a, axis in enumerate(grid.axes())]


def _add(
    sums: tuple[NDArray[np.int64], NDArray[np.int64]],
    field: BlockField,
    lam: float,
    blocks: NDArray[np.int64],
    sign: int,
) -> None:
    """Add ``sign`` times the terms of ``field``'s obstacle (weight ``lam``) at ``blocks``, on the kernels' threads (disjoint voxels)."""
    if not len(blocks):
        return
    gx, gy, gz = squared_gaps(field.box, field.grid)
    scale = field.grid.pitch / float(lam)
    if len(blocks) < _POOLED_BLOCKS:  # a few blocks where a tier changed: not worth the threads
        _add_terms(*sums, gx, gy, gz, scale, np.ascontiguousarray(blocks, dtype=np.int64), sign)
        return
    # C-contiguous int64 parts, the layout the kernel was compiled for
    parts = [np.ascontiguousarray(p, dtype=np.int64) for p in np.array_split(blocks, THREADS) if len(p)]
    on_threads(lambda p: _add_terms(*sums, gx, gy, gz, scale, p, sign), parts)


def far_sums(grid: Grid, fields: Mapping[str, BlockField], lams: Mapping[str, float]) -> FarSums:
    """The sums over every obstacle's stood-in blocks (those of ``fields`` neither exact nor smooth).

    Parameters
    ----------
    grid : Grid
    fields : mapping of obstacle id to BlockField
    lams : mapping of obstacle id to float
        Each obstacle's λ.
    """
    sums = (np.zeros(grid.shape, dtype=np.int64), np.zeros(grid.shape, dtype=np.int64))
    for oid, field in fields.items():
        _add(sums, field, lams[oid], marked_blocks(~field.kept_blocks), 1)
    return FarSums(*sums)


def updated_sums(
    sums: FarSums,
    old: Mapping[str, BlockField],
    new: Mapping[str, BlockField],
    lams: tuple[Mapping[str, float], Mapping[str, float]],
) -> FarSums:
    """The sums of the fields ``new`` from those of ``old``, changing only the terms that differ.

    An obstacle with the same box and λ in both keeps its terms; only the blocks it
    left or joined the stand-ins in change. Any other has its old terms taken away and
    its new ones added (an obstacle in one version alone, one of them). The result
    equals :func:`far_sums` of ``new`` bit for bit: the sums are integers.

    Parameters
    ----------
    sums : FarSums
        Those of ``old`` with the weights ``lams[0]``.
    old, new : mapping of obstacle id to BlockField
    lams : (mapping, mapping) of obstacle id to float
        λ of each obstacle in ``old`` and in ``new``.
    """
    changed: list[str] = []  # obstacles whose every term may change: their old and new terms replaced in one pass
    out: tuple[NDArray[np.int64], NDArray[np.int64]] | None = None
    for oid in sorted(set(old) | set(new)):
        before, after = old.get(oid), new.get(oid)
        same = before is not None and after is not None and np.array_equal(before.box, after.box)
        if not (same and lams[0][oid] == lams[1][oid]):
            changed.append(oid)
    for oid in changed:
        before, after = old.get(oid), new.get(oid)
        weights = (None if before is None else lams[0][oid], None if after is None else lams[1][oid])
        out = _replace(sums if out is None else out, before, after, weights)
    if out is None:
        out = (sums.first.copy(), sums.second.copy())
    for oid in sorted(set(old) & set(new)):
        if oid in changed:
            continue
        before, after = old[oid], new[oid]
        if before is after or np.array_equal(before.kept_blocks, after.kept_blocks):
            continue  # the same stood-in blocks: the same terms
        was, now = ~before.kept_blocks, ~after.kept_blocks
        _add(out, after, lams[1][oid], marked_blocks(now & ~was), 1)
        _add(out, after, lams[1][oid], marked_blocks(was & ~now), -1)
    return FarSums(*out)


def _replace(
    sums: FarSums | tuple[NDArray[np.int64], NDArray[np.int64]],
    before: BlockField | None,
    after: BlockField | None,
    lams: tuple[float | None, float | None],
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """``sums`` less one obstacle's terms in ``before``, plus its terms in ``after`` (either may be absent), on the kernels' threads.

    A :class:`FarSums` is left as it is (the result is new arrays); a pair of arrays is changed in place.
    """
    grid = (after if after is not None else before).grid  # type: ignore[union-attr]
    if isinstance(sums, FarSums):
        first, second = sums.first, sums.second
        out = (np.empty_like(first), np.empty_like(second))
    else:
        out = sums
        first, second = (_read_only_view(a) for a in sums)
    nothing = np.zeros(block_shape(grid), dtype=np.bool_)
    terms = []
    for field, lam in zip((before, after), lams, strict=True):
        if field is None:
            terms.append(([np.zeros(n) for n in grid.shape], 1.0, nothing))
            continue
        assert lam is not None  # every field in a version has its λ
        terms.append((squared_gaps(field.box, grid), grid.pitch / float(lam), np.ascontiguousarray(~field.kept_blocks)))
    (old_gaps, old_scale, was), (new_gaps, new_scale, now) = terms
    old, new = (*old_gaps, old_scale), (*new_gaps, new_scale)
    on_threads(lambda r: _replace_terms(first, second, *out, was, old, now, new, r), thread_ranges(grid.shape[0]))
    return out


def _read_only_view(array: NDArray[np.int64]) -> NDArray[np.int64]:
    """A read-only view of ``array``: the kernel reads the sums it writes through one compiled variant."""
    view = array.view()
    view.flags.writeable = False
    return view


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _with_far(kept, first, second, a, b, pitch, out):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``out = kept / max(1 + A·x·S₁ + B·x²·S₂, floor)``, ``x = kept / h``, elementwise over flat arrays (float64 inside)."""
    for n in range(kept.shape[0]):
        ratio = np.float64(kept[n]) / pitch
        denominator = 1.0 + ratio * a * np.float64(first[n]) + ratio * ratio * b * np.float64(second[n])
        out[n] = np.float32(np.float64(kept[n]) / max(denominator, _DENOMINATOR_FLOOR))


def with_far(
    kept: NDArray[np.float32], first: NDArray[np.int64], second: NDArray[np.int64], *, alpha: float, pitch: float
) -> NDArray[np.float32]:
    """``F_alpha`` from the fold of the kept terms and the sums over the same voxels (any shape, elementwise).

    Parameters
    ----------
    kept : float32 ndarray
        ``F_k``.
    first, second : int64 ndarray
        ``S₁`` and ``S₂`` there (:class:`FarSums`).
    alpha : float, keyword-only
    pitch : float, keyword-only
        ``h``.

    Returns
    -------
    float32 ndarray
        ``kept`` itself at α = 1 (far terms do not change a minimum); where nothing
        stands in, ``kept``'s values.
    """
    a = (1.0 - alpha) / 2.0
    b = alpha * (1.0 - alpha) / 2.0 + a * a / 2.0
    if a == 0.0:
        return kept
    out = np.empty(kept.shape, dtype=np.float32)
    values, ones, twos = (_read_only(x) for x in (kept, first, second))
    _with_far(values, ones, twos, a / FAR_ONE, b / FAR_ONE, float(pitch), out.reshape(-1))
    return out


def _read_only(array: NDArray[np.generic]) -> NDArray[np.generic]:
    """A flat, C-contiguous, read-only view of ``array`` (or of its contiguous copy): one kernel variant for every caller."""
    flat = np.ascontiguousarray(array).reshape(-1).view()
    flat.flags.writeable = False
    return flat


def compile_kernels() -> None:
    """Compile (or load from numba's cache) the sums' kernel on a tiny input."""
    sums = (np.zeros((2, 2, 2), dtype=np.int64), np.zeros((2, 2, 2), dtype=np.int64))
    gaps = np.zeros(2, dtype=np.float64)
    _add_terms(*sums, gaps, gaps, gaps, 1.0, np.zeros((1, 3), dtype=np.int64), 1)
    nothing = np.zeros((1, 1, 1), dtype=np.bool_)
    terms = (gaps, gaps, gaps, 1.0)
    first, second = (_read_only_view(a) for a in sums)
    _replace_terms(first, second, sums[0], sums[1], nothing, terms, nothing, terms, np.array([0, 2]))
    ones = np.ones(2, dtype=np.int64)
    with_far(np.ones(2, dtype=np.float32), ones, ones, alpha=0.5, pitch=1.0)
