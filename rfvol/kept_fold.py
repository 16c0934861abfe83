"""Each voxel's kept terms gathered from the obstacles' blocks, sorted and folded; the far sums on the way.

:meth:`rfvol.field.SceneFields.kept_fold` folds, at each voxel, the boundary's term
and those of the obstacles kept in the voxel's block (exact or smooth, docs/design.md
§1.12), smallest first; the obstacles stood in there add their terms to the sums of
:mod:`rfvol.far_field` instead. :func:`gather_fold` does both in one pass over the
voxels, reading per block one code per obstacle (an exact block's slot, a smooth
block, or neither), so its cost grows with the terms a voxel keeps (about 11 in
``bench/scale_up.py``'s 40-obstacle room), not with every obstacle's box distance.

It computes what :func:`rfvol.fold.sorted_fold` computes from the stacked terms, bit for
bit: the same values (an exact block's, or a smooth block's interpolation raised to
the box distance, as :meth:`rfvol.sparse.BlockField.window` gives them), weighted by
the same float32 products, ``−0`` made ``+0``, sorted (an insertion sort: equal values
fold alike whichever comes first), and folded by :func:`rfvol.fold.r_and_step`; and the
far terms of :func:`rfvol.far_field.far_terms`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from rfvol.far_field import far_terms, squared_gaps
from rfvol.fold import r_and_step
from rfvol.grid import Grid
from rfvol.lattice import BLOCK, THREADS, on_threads, thread_ranges
from rfvol.sparse import BlockField, axis_weight, marked_blocks, trilinear

__all__ = ["GatherInputs", "block_corners", "box_corners", "compile_kernels", "gather_fold"]


@numba.njit(cache=True, nogil=True, inline="always")
def _axis_table(n):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Per voxel index along an axis of ``n`` voxels: :func:`rfvol.sparse.axis_weight`'s two blocks and weight."""
    near = np.empty(n, dtype=np.int64)
    other = np.empty(n, dtype=np.int64)
    weight = np.empty(n, dtype=np.float64)
    for i in range(n):
        near[i], other[i], weight[i] = axis_weight(i, n)
    return near, other, weight


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _gather_fold(  # type: ignore[no-untyped-def]  # pragma: no cover - compiled  # noqa: C901 - a compiled loop is kept flat on purpose
    boxes, lo, out, first, second, boundary, lam_b, codes, values, nodes, gx, gy, gz, lams, scales, alpha_terms, flags
):
    """Each index box ``boxes[q]`` (x0, x1, y0, y1, z0, z1): ``out`` the kept fold, ``first``/``second`` the far sums.

    The outputs start at voxel ``lo`` (one not asked for may be a dummy). ``codes[bi, bj, bk, o]`` is obstacle ``o``'s
    block's slot in ``values[o]`` (≥ 0), ``SMOOTH_SLOT`` or −1; ``values`` and ``nodes`` are lists of each
    obstacle's exact values and block-centre distances; ``flags`` is (fold wanted, sums wanted, the fold is the
    minimum). Per block, each kept obstacle's terms are made for all its voxels at once, then each voxel's are
    sorted and folded.
    """
    n = codes.shape[3]
    zero = np.float32(0.0)
    side = BLOCK * BLOCK * BLOCK
    terms = np.empty(n + 1, dtype=np.float32)
    block_terms = np.empty((n, side), dtype=np.float32)
    kept = np.empty(n, dtype=np.int64)
    slot = np.empty(n, dtype=np.int64)
    far = np.empty(n, dtype=np.int64)
    fold, sums, minimum = flags[0], flags[1], flags[2]
    two_one_minus_alpha, one_plus_alpha = alpha_terms[0], alpha_terms[1]
    nx, ny, nz = boundary.shape
    x_near, x_other, x_weight = _axis_table(nx)
    y_near, y_other, y_weight = _axis_table(ny)
    z_near, z_other, z_weight = _axis_table(nz)
    for q in range(boxes.shape[0]):
        x0, x1, y0, y1, z0, z1 = boxes[q, 0], boxes[q, 1], boxes[q, 2], boxes[q, 3], boxes[q, 4], boxes[q, 5]
        for bi in range(x0 // BLOCK, (x1 - 1) // BLOCK + 1):
            i0, i1 = max(x0, bi * BLOCK), min(x1, bi * BLOCK + BLOCK)
            for bj in range(y0 // BLOCK, (y1 - 1) // BLOCK + 1):
                j0, j1 = max(y0, bj * BLOCK), min(y1, bj * BLOCK + BLOCK)
                for bk in range(z0 // BLOCK, (z1 - 1) // BLOCK + 1):
                    k0, k1 = max(z0, bk * BLOCK), min(z1, bk * BLOCK + BLOCK)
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
                    if fold:
                        for t in range(kept_count):
                            o = kept[t]
                            code = slot[t]
                            weight = lams[o]
                            v = 0
                            if code >= 0:
                                exact = values[o]
                                for i in range(i0, i1):
                                    for j in range(j0, j1):
                                        for k in range(k0, k1):
                                            value = exact[code, i - bi * BLOCK, j - bj * BLOCK, k - bk * BLOCK]
                                            block_terms[t, v] = weight * value + zero
                                            v += 1
                                continue
                            centres = nodes[o]
                            for i in range(i0, i1):
                                a0, a1, ta = x_near[i], x_other[i], x_weight[i]
                                for j in range(j0, j1):
                                    b0, b1, tb = y_near[j], y_other[j], y_weight[j]
                                    for k in range(k0, k1):
                                        box = np.float32(np.sqrt(gx[o, i] + gy[o, j] + gz[o, k]))
                                        value = trilinear(
                                            centres, a0, a1, ta, b0, b1, tb, z_near[k], z_other[k], z_weight[k]
                                        )
                                        value = value if value > box else box
                                        block_terms[t, v] = weight * value + zero
                                        v += 1
                    v = 0
                    for i in range(i0, i1):
                        for j in range(j0, j1):
                            for k in range(k0, k1):
                                at = (i - lo[0], j - lo[1], k - lo[2])
                                if sums:
                                    s1 = np.int64(0)
                                    s2 = np.int64(0)
                                    for f in range(far_count):
                                        o = far[f]
                                        one, two = far_terms(gx[o, i], gy[o, j], gz[o, k], scales[o])
                                        s1 += one
                                        s2 += two
                                    first[at] = s1
                                    second[at] = s2
                                if fold:
                                    terms[0] = lam_b * boundary[i, j, k] + zero
                                    count = 1
                                    for t in range(kept_count):
                                        term = block_terms[t, v]
                                        p = count
                                        while p > 0 and terms[p - 1] > term:
                                            terms[p] = terms[p - 1]
                                            p -= 1
                                        terms[p] = term
                                        count += 1
                                    running = terms[0]
                                    if not minimum:
                                        for t in range(1, count):
                                            running = r_and_step(running, terms[t], two_one_minus_alpha, one_plus_alpha)
                                    out[at] = running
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
        parts = [np.ascontiguousarray(boxes[t::THREADS]) for t in range(THREADS) if len(boxes[t::THREADS])]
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
            *inputs.gaps, lams, scales, alpha_terms, flags,
        )  # fmt: skip

    on_threads(run, parts)
    return (out if fold else None), (first if sums else None), (second if sums else None)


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
