"""Each voxel's kept terms gathered from the obstacles' blocks, sorted and folded; the far sums on the way.

:meth:`rfvol.field.SceneFields.kept_fold` folds, at each voxel, the boundary's term
and those of the obstacles kept in the voxel's block (exact or smooth, docs/design.md
§1.12), smallest first; the obstacles stood in there add their terms to the sums of
:mod:`rfvol.far_field` instead. :func:`gather_fold` does both in one pass over the
voxels, reading per block one code per obstacle (an exact block's slot, a smooth
block, or neither), so its cost grows with the terms a voxel keeps (about 11 in
``bench/scale_up.py``'s 40-obstacle room), not with every obstacle's box distance.
A block's voxels keep the same obstacles, so each step runs across the block's voxels
side by side, which the compiler vectorises.

It computes what :func:`rfvol.fold.sorted_fold` computes from the stacked terms, bit for
bit: the same values (an exact block's, or a smooth block's interpolation raised to
the box distance, as :meth:`rfvol.sparse.BlockField.window` gives them), weighted by
the same float32 products, ``−0`` made ``+0``, sorted (inserted one term at a time by
selects: equal values fold alike whichever comes first), and folded by
:func:`rfvol.fold.r_and_step`; and the sums of :func:`rfvol.far_field.far_term_floats`,
the terms :func:`rfvol.far_field.far_terms` adds.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from rfvol.far_field import far_term_floats, squared_gaps
from rfvol.fold import r_and_step
from rfvol.grid import Grid
from rfvol.lattice import BLOCK, THREADS, on_threads, thread_ranges
from rfvol.sparse import BlockField, axis_weight, marked_blocks

__all__ = ["EXACT_SUMS", "GatherInputs", "block_corners", "box_corners", "compile_kernels", "gather_fold"]


@numba.njit(cache=True, nogil=True, inline="always")
def _axis_table(n):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Per voxel index along an axis of ``n`` voxels: :func:`rfvol.sparse.axis_weight`'s two blocks and weight."""
    near = np.empty(n, dtype=np.int64)
    other = np.empty(n, dtype=np.int64)
    weight = np.empty(n, dtype=np.float64)
    for i in range(n):
        near[i], other[i], weight[i] = axis_weight(i, n)
    return near, other, weight


EXACT_SUMS = 4096
"""Far obstacles whose rounded terms a float64 sum adds exactly (each at most 2⁴⁰ + 1, the sum below 2⁵³)."""


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _exact_row(row, exact, weight, i0, i1, j0, j1, k0, k1, di, dj, dk):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``row[v]`` = the weighted exact values of one block at its voxels ``[i0, i1) × [j0, j1) × [k0, k1)``, ``−0`` made ``+0``.

    ``exact`` is the block's (BLOCK, BLOCK, BLOCK) values and ``(di, dj, dk)`` its first voxel.
    """
    zero = np.float32(0.0)
    v = 0
    for i in range(i0, i1):
        for j in range(j0, j1):
            for k in range(k0, k1):
                row[v] = weight * exact[i - di, j - dj, k - dk] + zero
                v += 1


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _smooth_row(row, centres, weight, gx, gy, gz, block, ranges, tables, lines, planes):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``row[v]`` = the weighted smooth values of one block, :func:`rfvol.sparse.trilinear` raised to the box distance.

    Strategy: the trilinear interpolation is three nested linear ones, z innermost, and a
    block's voxels share them: the z-lines of the 3 × 3 node columns around the block
    (``lines``), then the y-planes of its three node rows (``planes``), then x, each in
    the float64 operations and order of :func:`rfvol.sparse.trilinear` — the same value
    with 148 interpolations a full block instead of 448. ``block`` is its (bi, bj),
    ``ranges`` its voxels (i0, i1, j0, j1, k0, k1), ``tables`` the axes' (near, other,
    weight) tables of :func:`_axis_table` and ``gx``/``gy``/``gz`` the obstacle's squared gaps.
    """
    zero = np.float32(0.0)
    bi, bj = block
    i0, i1, j0, j1, k0, k1 = ranges
    x_near, x_other, x_weight, y_near, y_other, y_weight, z_near, z_other, z_weight = tables
    nbx, nby = centres.shape[0], centres.shape[1]
    for a in range(max(bi - 1, 0), min(bi + 1, nbx - 1) + 1):
        for b in range(max(bj - 1, 0), min(bj + 1, nby - 1) + 1):
            for k in range(k0, k1):
                c0, c1, tc = z_near[k], z_other[k], z_weight[k]
                lines[a - bi + 1, b - bj + 1, k - k0] = (1.0 - tc) * centres[a, b, c0] + tc * centres[a, b, c1]
    for a in range(max(bi - 1, 0), min(bi + 1, nbx - 1) + 1):
        for j in range(j0, j1):
            b0, b1, tb = y_near[j] - bj + 1, y_other[j] - bj + 1, y_weight[j]
            for k in range(k1 - k0):
                planes[a - bi + 1, j - j0, k] = (1.0 - tb) * lines[a - bi + 1, b0, k] + tb * lines[a - bi + 1, b1, k]
    # the box distance is largest at a corner of the voxels (each squared gap is quasi-convex
    # along its axis, the rounded sum and root monotone): where every value is above that, none is raised
    highest = np.float32(np.sqrt(max(gx[i0], gx[i1 - 1]) + max(gy[j0], gy[j1 - 1]) + max(gz[k0], gz[k1 - 1])))
    raised = 0
    v = 0
    for i in range(i0, i1):
        a0, a1, ta = x_near[i] - bi + 1, x_other[i] - bi + 1, x_weight[i]
        for j in range(j0, j1):
            for k in range(k0, k1):
                value = np.float32((1.0 - ta) * planes[a0, j - j0, k - k0] + ta * planes[a1, j - j0, k - k0])
                raised += not value > highest
                row[v] = value
                v += 1
    if raised:
        v = 0
        for i in range(i0, i1):
            for j in range(j0, j1):
                for k in range(k0, k1):
                    box = np.float32(np.sqrt(gx[i] + gy[j] + gz[k]))
                    row[v] = row[v] if row[v] > box else box
                    v += 1
    count = v
    for v in range(count):
        row[v] = weight * row[v] + zero


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _insert(terms, count, row, nv):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Insert ``row[v]`` into each voxel's ascending ``terms[:count, v]``, for ``v < nv``, without a branch.

    Strategy: the new column ``p`` is ``max(old[p − 1], min(x, old[p]))`` (``old[−1]`` =
    −∞, ``old[count]`` = +∞), computed from the top down so that ``old[p − 1]`` is read
    before it moves: a select per voxel and position, which vectorises across the voxels.
    Equal terms are equal floats (no ``−0``), so the columns are those of any stable sort.
    """
    for v in range(nv):
        a, x = terms[count - 1, v], row[v]
        terms[count, v] = a if a > x else x
    for p in range(count - 1, 0, -1):
        for v in range(nv):
            x, b, a = row[v], terms[p, v], terms[p - 1, v]
            low = b if b < x else x
            terms[p, v] = a if a > low else low
    for v in range(nv):
        x, b = row[v], terms[0, v]
        terms[0, v] = b if b < x else x


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _far_sums(first, second, far, far_count, gx, gy, gz, scales, lo, ranges, squares, one, two, chunk):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``first``/``second`` at one block's voxels (``ranges``): the sums of the ``far`` obstacles' :func:`rfvol.far_field.far_terms`.

    Strategy: per obstacle, the block's squared box distances in one flat row
    (``squares``), then its two terms for all the voxels at once, rounded down with
    ``floor`` (the terms are positive: what the int64 cast of ``far_terms`` truncates
    to) and added in float64 (``one``, ``two``), exact below 2⁵³: every ``chunk``
    obstacles (at most :data:`EXACT_SUMS`) they are moved into the int64 sums. The same
    integers as ``far_terms``' sums.
    """
    i0, i1, j0, j1, k0, k1 = ranges
    nv = (i1 - i0) * (j1 - j0) * (k1 - k0)
    for i in range(i0, i1):
        for j in range(j0, j1):
            for k in range(k0, k1):
                first[i - lo[0], j - lo[1], k - lo[2]] = 0
                second[i - lo[0], j - lo[1], k - lo[2]] = 0
    for start in range(0, far_count, chunk):
        for v in range(nv):
            one[v] = 0.0
            two[v] = 0.0
        for f in range(start, min(far_count, start + chunk)):
            o = far[f]
            scale = scales[o]
            v = 0
            for i in range(i0, i1):
                for j in range(j0, j1):
                    for k in range(k0, k1):
                        squares[v] = gx[o, i] + gy[o, j] + gz[o, k]
                        v += 1
            for v in range(nv):
                term_one, term_two = far_term_floats(squares[v], scale)
                one[v] += term_one
                two[v] += term_two
        v = 0
        for i in range(i0, i1):
            for j in range(j0, j1):
                for k in range(k0, k1):
                    first[i - lo[0], j - lo[1], k - lo[2]] += np.int64(one[v])
                    second[i - lo[0], j - lo[1], k - lo[2]] += np.int64(two[v])
                    v += 1


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _gather_fold(  # type: ignore[no-untyped-def]  # pragma: no cover - compiled  # noqa: C901 - a compiled loop is kept flat on purpose
    boxes,
    lo,
    out,
    first,
    second,
    boundary,
    lam_b,
    codes,
    values,
    nodes,
    gx,
    gy,
    gz,
    lams,
    scales,
    alpha_terms,
    flags,
    chunk,
):
    """Each index box ``boxes[q]`` (x0, x1, y0, y1, z0, z1): ``out`` the kept fold, ``first``/``second`` the far sums.

    The outputs start at voxel ``lo`` (one not asked for may be a dummy). ``codes[bi, bj, bk, o]`` is obstacle ``o``'s
    block's slot in ``values[o]`` (≥ 0), ``SMOOTH_SLOT`` or −1; ``values`` and ``nodes`` are lists of each
    obstacle's exact values and block-centre distances; ``flags`` is (fold wanted, sums wanted, the fold is the
    minimum); ``chunk`` is :func:`_far_sums`' (:data:`EXACT_SUMS`). A block's voxels keep the same obstacles, so
    each step runs across them: each kept obstacle's terms for all its voxels (:func:`_exact_row`,
    :func:`_smooth_row`) inserted into their sorted columns (:func:`_insert`), then the columns folded term by
    term, the voxels side by side (what vectorises).
    """
    n = codes.shape[3]
    zero = np.float32(0.0)
    side = BLOCK * BLOCK * BLOCK
    terms = np.empty((n + 1, side), dtype=np.float32)
    row = np.empty(side, dtype=np.float32)
    running = np.empty(side, dtype=np.float32)
    lines = np.empty((3, 3, BLOCK), dtype=np.float64)
    planes = np.empty((3, BLOCK, BLOCK), dtype=np.float64)
    squares = np.empty(side, dtype=np.float64)
    one = np.empty(side, dtype=np.float64)
    two = np.empty(side, dtype=np.float64)
    kept = np.empty(n, dtype=np.int64)
    slot = np.empty(n, dtype=np.int64)
    far = np.empty(n, dtype=np.int64)
    fold, sums, minimum = flags[0], flags[1], flags[2]
    two_one_minus_alpha, one_plus_alpha = alpha_terms[0], alpha_terms[1]
    nx, ny, nz = boundary.shape
    x_near, x_other, x_weight = _axis_table(nx)
    y_near, y_other, y_weight = _axis_table(ny)
    z_near, z_other, z_weight = _axis_table(nz)
    tables = (x_near, x_other, x_weight, y_near, y_other, y_weight, z_near, z_other, z_weight)
    for q in range(boxes.shape[0]):
        x0, x1, y0, y1, z0, z1 = boxes[q, 0], boxes[q, 1], boxes[q, 2], boxes[q, 3], boxes[q, 4], boxes[q, 5]
        for bi in range(x0 // BLOCK, (x1 - 1) // BLOCK + 1):
            i0, i1 = max(x0, bi * BLOCK), min(x1, bi * BLOCK + BLOCK)
            for bj in range(y0 // BLOCK, (y1 - 1) // BLOCK + 1):
                j0, j1 = max(y0, bj * BLOCK), min(y1, bj * BLOCK + BLOCK)
                for bk in range(z0 // BLOCK, (z1 - 1) // BLOCK + 1):
                    k0, k1 = max(z0, bk * BLOCK), min(z1, bk * BLOCK + BLOCK)
                    ranges = (i0, i1, j0, j1, k0, k1)
                    nv = (i1 - i0) * (j1 - j0) * (k1 - k0)
                    kept_count = 0
                    far_count = 0
                    for o in range(n):
                        code = codes[bi, bj, bk, o]
                        if code == -1:
                            far[far_count] = o
                            far_count += 1
                        else:
                            kept[kept_count] = o
                            slot[kept_count] = code
                            kept_count += 1
                    if sums:
                        _far_sums(
                            first, second, far, far_count, gx, gy, gz, scales, lo, ranges, squares, one, two, chunk
                        )
                    if not fold:
                        continue
                    v = 0
                    for i in range(i0, i1):
                        for j in range(j0, j1):
                            for k in range(k0, k1):
                                terms[0, v] = lam_b * boundary[i, j, k] + zero
                                v += 1
                    for t in range(kept_count):
                        o = kept[t]
                        if slot[t] >= 0:
                            _exact_row(
                                row, values[o][slot[t]], lams[o], i0, i1, j0, j1, k0, k1,
                                bi * BLOCK, bj * BLOCK, bk * BLOCK,
                            )  # fmt: skip
                        else:
                            _smooth_row(
                                row, nodes[o], lams[o], gx[o], gy[o], gz[o], (bi, bj), ranges, tables, lines, planes
                            )
                        if minimum:
                            for v in range(nv):
                                low, x = terms[0, v], row[v]
                                terms[0, v] = low if low < x else x
                        else:
                            _insert(terms, t + 1, row, nv)
                    for v in range(nv):
                        running[v] = terms[0, v]
                    if not minimum:
                        for t in range(1, kept_count + 1):
                            for v in range(nv):
                                running[v] = r_and_step(running[v], terms[t, v], two_one_minus_alpha, one_plus_alpha)
                    v = 0
                    for i in range(i0, i1):
                        for j in range(j0, j1):
                            for k in range(k0, k1):
                                out[i - lo[0], j - lo[1], k - lo[2]] = running[v]
                                v += 1


@dataclass(frozen=True, eq=False)
class GatherInputs:
    """A version's blocks as the kernel reads them (made once per version of the fields).

    Attributes
    ----------
    fields : tuple of BlockField
        The obstacles' fields, in the order the λ will be given.
    codes : (bx, by, bz, n) int32 ndarray
        Per block and obstacle: its exact block's row in that obstacle's values, ``SMOOTH_SLOT``, or −1 (stood in).
    values : numba typed list of (m_o, BLOCK, BLOCK, BLOCK) float32 ndarray
        Each obstacle's exact blocks' values, the fields' own arrays (never copied).
    nodes : numba typed list of (bx, by, bz) float32 ndarray
        Each obstacle's distances at the blocks' centres, the fields' own arrays.
    gaps : tuple of (n, nx), (n, ny), (n, nz) float64 ndarray
        Each obstacle's squared gaps to its box along each axis (:func:`rfvol.far_field.squared_gaps`).
    """

    fields: tuple[BlockField, ...]
    codes: NDArray[np.int32]
    values: Any
    nodes: Any
    gaps: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]

    @classmethod
    def of(cls, fields: list[BlockField], before: GatherInputs | None = None) -> GatherInputs:
        """From the obstacles' fields, in the order the λ will be given (at least one).

        Parameters
        ----------
        fields : list of BlockField
        before : GatherInputs, optional
            The inputs of an earlier version of the same obstacles in the same order, on the
            same grid: only the obstacles whose blocks changed are read again (the codes are
            copied and their columns rewritten; an obstacle whose box moved has its gaps made anew).

        Returns
        -------
        GatherInputs
        """
        if before is not None:
            codes = before.codes.copy()
            gaps = [row.copy() for row in before.gaps]
            for k, (field, old) in enumerate(zip(fields, before.fields, strict=True)):
                if not (field.blocks is old.blocks and field.smooth is old.smooth):
                    codes[..., k] = field.table()
                if not np.array_equal(field.box, old.box):
                    for axis, gap in zip(gaps, squared_gaps(field.box, field.grid), strict=True):
                        axis[k] = gap
        else:
            codes = np.stack([field.table() for field in fields], axis=-1)
            per_field = [squared_gaps(field.box, field.grid) for field in fields]
            gaps = [np.stack([g[a] for g in per_field]) for a in range(3)]
        values, nodes = numba.typed.List(), numba.typed.List()
        for field in fields:  # read-only, C-contiguous: the one compiled variant
            values.append(field.values)
            nodes.append(field.nodes)
        return cls(fields=tuple(fields), codes=codes, values=values, nodes=nodes, gaps=(gaps[0], gaps[1], gaps[2]))


def gather_fold(
    boxes: NDArray[np.int64],
    inputs: GatherInputs,
    *,
    boundary: NDArray[np.float32],
    lam_b: np.float32,
    lams: NDArray[np.float32],
    alpha: float,
    pitch: float,
    out: NDArray[np.float32] | None = None,
    fold: bool = True,
    sums: bool = False,
    chunk: int = EXACT_SUMS,
) -> tuple[NDArray[np.float32] | None, NDArray[np.int64] | None, NDArray[np.int64] | None]:
    """The kept fold over the index ``boxes`` and, if asked, the far sums there, on the kernels' threads.

    Parameters
    ----------
    boxes : (q, 6) int64 ndarray
        Disjoint index boxes, each row ``(x0, x1, y0, y1, z0, z1)`` (:func:`box_corners`).
    inputs : GatherInputs
    boundary : (nx, ny, nz) float32 ndarray
        The boundary's term, unweighted.
    lam_b : float32
        Its λ.
    lams : (n,) float32 ndarray
        Each obstacle's λ.
    alpha : float
    pitch : float
        ``h``.
    out : (nx, ny, nz) float32 ndarray, optional
        Written at the boxes' voxels and returned. Without it, the one box's fold is returned (and the sums, with ``sums``).
    fold, sums : bool
        Which of the two to compute, for one box without ``out``.
    chunk : int
        How many far obstacles' terms a voxel adds in float64 before its int64 sums take
        them (1 … :data:`EXACT_SUMS`; the sums are the same whatever it is).

    Returns
    -------
    (kept, first, second)
        The fold, and the box's int64 sums or ``None``.
    """
    whole = out is None
    if whole:
        (box,) = boxes
        lo = np.ascontiguousarray(box[::2])
        shape = tuple(int(n) for n in box[1::2] - box[::2])
        out = np.empty(shape if fold else (1, 1, 1), dtype=np.float32)
        # one box: its rows shared out among the threads
        rows = thread_ranges(int(box[1] - box[0]))
        parts = [np.array([[box[0] + r[0], box[0] + r[1], *box[2:]]], dtype=np.int64) for r in rows]
    else:
        lo, shape = np.zeros(3, dtype=np.int64), (1, 1, 1)
        parts = [np.ascontiguousarray(boxes[first:last]) for first, last in _balanced_runs(boxes, inputs.codes)]
        fold, sums = True, False
    first = np.empty(shape if sums else (1, 1, 1), dtype=np.int64)
    second = np.empty_like(first)
    alpha_terms = np.array([2.0 * (1.0 - alpha), 1.0 + alpha], dtype=np.float32)
    flags = np.array([fold, sums, alpha == 1.0], dtype=np.bool_)
    scales = pitch / lams.astype(np.float64)
    written = out

    def run(part: NDArray[np.int64]) -> None:
        _gather_fold(
            part, lo, written, first, second, boundary, lam_b, inputs.codes, inputs.values, inputs.nodes,
            *inputs.gaps, lams, scales, alpha_terms, flags, np.int64(min(max(chunk, 1), EXACT_SUMS)),
        )  # fmt: skip

    on_threads(run, parts)
    return (out if fold else None), (first if sums else None), (second if sums else None)


def _balanced_runs(boxes: NDArray[np.int64], codes: NDArray[np.int32]) -> list[tuple[int, int]]:
    """``boxes`` cut into one run of consecutive boxes a thread, each about the same work.

    A box's work is taken as its voxels times one more than the obstacles kept at its
    first block (each kept term is made, sorted in and folded at every voxel): near a
    moved obstacle the blocks keep twice as many terms as elsewhere, so runs of as many
    boxes would leave one thread waiting for the other. Runs keep neighbouring blocks
    together: blocks split between threads in turn write the same cache lines.
    """
    first = boxes[:, ::2] // BLOCK
    kept = (codes[first[:, 0], first[:, 1], first[:, 2]] != -1).sum(axis=1)
    voxels = (boxes[:, 1] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 2]) * (boxes[:, 5] - boxes[:, 4])
    work = np.cumsum(voxels * (1 + kept))
    count = max(1, min(THREADS, len(boxes)))
    cuts = np.searchsorted(work, work[-1] * np.arange(1, count) / count, side="right") if len(boxes) else []
    edges = [0, *(int(c) for c in cuts), len(boxes)]
    return [(a, b) for a, b in itertools.pairwise(edges) if b > a]


def box_corners(boxes: list[tuple[slice, ...]]) -> NDArray[np.int64]:
    """Index boxes as :func:`gather_fold` takes them: (q, 6) int64, ``(x0, x1, y0, y1, z0, z1)`` per box."""
    return np.array([[x for b in box for x in (b.start, b.stop)] for box in boxes], dtype=np.int64).reshape(-1, 6)


def block_corners(blocks: NDArray[np.bool_], shape: tuple[int, ...]) -> NDArray[np.int64]:
    """The index boxes of the marked ``blocks`` (block-grid-shaped), each cut to the grid of ``shape``, in C order.

    Returns
    -------
    (q, 6) int64 ndarray
        As :func:`box_corners`.
    """
    low = marked_blocks(blocks) * BLOCK
    high = np.minimum(low + BLOCK, np.asarray(shape, dtype=np.int64))
    return np.ascontiguousarray(np.stack([low, high], axis=2).reshape(-1, 6))


def compile_kernels() -> None:
    """Compile (or load from numba's cache) the kernel on a tiny input, with read-only values as the fields give."""
    grid = Grid.from_bounds(np.array([[0.0, 0, 0], [2, 2, 2]]), resolution=2)
    nodes = np.zeros((1, 1, 1), dtype=np.float32)
    field = BlockField(
        grid, np.array([[0.5, 0.5, 0.5], [1.5, 1.5, 1.5]]), np.zeros((0, 3), dtype=np.int64),
        np.zeros((0, BLOCK, BLOCK, BLOCK), dtype=np.float32), np.zeros((1, 3), dtype=np.int64), nodes,
    )  # fmt: skip
    inputs = GatherInputs.of([field])
    for out in (None, np.zeros((2, 2, 2), dtype=np.float32)):
        gather_fold(
            np.array([[0, 2, 0, 2, 0, 2]], dtype=np.int64),
            inputs,
            boundary=np.ones((2, 2, 2), dtype=np.float32),
            lam_b=np.float32(1.0),
            lams=np.ones(1, dtype=np.float32),
            alpha=0.5,
            pitch=1.0,
            out=out,
            sums=out is None,
        )
