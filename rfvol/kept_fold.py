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

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from rfvol.far_field import far_terms, squared_gaps
from rfvol.fold import r_and_step
from rfvol.lattice import BLOCK, THREADS
from rfvol.sparse import SMOOTH_SLOT, BlockField, axis_weight, trilinear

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
    block's slot in ``values`` (≥ 0), ``SMOOTH_SLOT`` or −1; ``flags`` is (fold wanted,
    sums wanted, the fold is the minimum). A block's codes are read once, for all its voxels.
    """
    n = codes.shape[3]
    zero = np.float32(0.0)
    terms = np.empty(n + 1, dtype=np.float32)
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
            for bj in range(y0 // BLOCK, (y1 - 1) // BLOCK + 1):
                for bk in range(z0 // BLOCK, (z1 - 1) // BLOCK + 1):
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
                    for i in range(max(x0, bi * BLOCK), min(x1, bi * BLOCK + BLOCK)):
                        a0, a1, ta = x_near[i], x_other[i], x_weight[i]
                        for j in range(max(y0, bj * BLOCK), min(y1, bj * BLOCK + BLOCK)):
                            b0, b1, tb = y_near[j], y_other[j], y_weight[j]
                            for k in range(max(z0, bk * BLOCK), min(z1, bk * BLOCK + BLOCK)):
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
                                if not fold:
                                    continue
                                c0, c1, tc = z_near[k], z_other[k], z_weight[k]
                                terms[0] = lam_b * boundary[i, j, k] + zero
                                count = 1
                                for t in range(kept_count):
                                    o = kept[t]
                                    code = slot[t]
                                    if code >= 0:
                                        value = values[code, i - bi * BLOCK, j - bj * BLOCK, k - bk * BLOCK]
                                    else:
                                        box = np.float32(np.sqrt(gx[o, i] + gy[o, j] + gz[o, k]))
                                        value = trilinear(nodes[o], a0, a1, ta, b0, b1, tb, c0, c1, tc)
                                        value = value if value > box else box
                                    term = lams[o] * value + zero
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


@dataclass(frozen=True, eq=False)
class GatherInputs:
    """A version's blocks as the kernel reads them (made once per version of the fields).

    Attributes
    ----------
    codes : (bx, by, bz, n) int32 ndarray
        Per block and obstacle: its exact block's row in ``values``, ``SMOOTH_SLOT``, or −1 (stood in).
    values : (m, BLOCK, BLOCK, BLOCK) float32 ndarray
        Every obstacle's exact blocks' values, one after another.
    nodes : (n, bx, by, bz) float32 ndarray
        Each obstacle's distances at the blocks' centres.
    gaps : tuple of (n, nx), (n, ny), (n, nz) float64 ndarray
        Each obstacle's squared gaps to its box along each axis (:func:`rfvol.far_field.squared_gaps`).
    """

    codes: NDArray[np.int32]
    values: NDArray[np.float32]
    nodes: NDArray[np.float32]
    gaps: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]

    @classmethod
    def of(cls, fields: list[BlockField]) -> GatherInputs:
        """From the obstacles' fields, in the order the λ will be given (at least one)."""
        tables, offset = [], 0
        for field in fields:
            table = field.table()
            tables.append(np.where(table >= 0, table + offset, table).astype(np.int32))
            offset += len(field.values)
        gaps = [squared_gaps(field.box, field.grid) for field in fields]
        values = fields[0].values if len(fields) == 1 else np.concatenate([f.values for f in fields])
        values.flags.writeable = False  # one compiled kernel, for the fields' read-only values
        return cls(
            codes=np.stack(tables, axis=-1),
            values=values,
            nodes=np.stack([field.nodes for field in fields]),
            gaps=tuple(np.stack([g[a] for g in gaps]) for a in range(3)),  # type: ignore[arg-type]
        )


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
        rows = [p for p in np.array_split(np.arange(box[0], box[1]), THREADS) if len(p)]
        parts = [np.array([[r[0], r[-1] + 1, *box[2:]]], dtype=np.int64) for r in rows]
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

    with ThreadPoolExecutor(max(1, len(parts))) as pool:
        list(pool.map(run, parts))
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
    low = np.argwhere(blocks).astype(np.int64) * BLOCK
    high = np.minimum(low + BLOCK, np.asarray(shape, dtype=np.int64))
    return np.ascontiguousarray(np.stack([low, high], axis=2).reshape(-1, 6))


def compile_kernels() -> None:
    """Compile (or load from numba's cache) the kernel on a tiny input, with read-only values as the fields give."""
    values = np.zeros((1, BLOCK, BLOCK, BLOCK), dtype=np.float32)
    values.flags.writeable = False
    gaps = (np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2)))
    inputs = GatherInputs(
        np.full((1, 1, 1, 1), SMOOTH_SLOT, dtype=np.int32), values, np.zeros((1, 1, 1, 1), dtype=np.float32), gaps
    )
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
