"""One obstacle's distances: exact in the blocks where they decide, smooth or a bound elsewhere.

An obstacle's exact distance matters only near where it can decide the clearance
or ``F_alpha`` (docs/design.md §1.12). :class:`BlockField` answers any index box of
the grid with, per block of ``BLOCK`` voxels a side:

* the exact values (``exact`` blocks, as :mod:`rfvol.lattice` computes them) where the
  obstacle may be the nearest or nearly so;
* farther out (``smooth`` blocks), the trilinear interpolation of its distances at the
  centres of the blocks around (``nodes``), never below the box distance: within
  ``SMOOTH_ERROR · h`` of the exact value (the distance is 1-Lipschitz) and
  continuous, so the Laplacian of ``F_alpha`` sees no step there;
* elsewhere its distance to its world bounding box, a lower bound that costs nothing.

Memory: 4 bytes per exact voxel, a float32 node and an int32 slot per block of the
grid (``1/8`` byte a voxel).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numba
import numpy as np
from numpy.typing import NDArray

from rfvol.grid import Grid
from rfvol.lattice import BLOCK

__all__ = [
    "SMOOTH_ERROR",
    "SMOOTH_SLOT",
    "BlockField",
    "axis_weight",
    "block_shape",
    "box_distance",
    "compile_kernels",
    "copy_blocks",
    "interpolate",
    "marked_blocks",
    "range_box_gap",
    "trilinear",
]

SMOOTH_ERROR = BLOCK * math.sqrt(3 * 15 / 64)
"""Bound, in voxels, of a smooth value's error: ``Σ w_k |x − c_k| ≤ (Σ_axes t(1 − t))^½ · BLOCK·h``, ``t ≤ 3/8``."""
SMOOTH_SLOT = -2
"""Slot of a smooth block in :meth:`BlockField.table` (−1: the box distance)."""


def block_shape(grid: Grid) -> tuple[int, int, int]:
    """Blocks along each axis of ``grid`` (the last ones may stick out of it)."""
    return tuple(-(-n // BLOCK) for n in grid.shape)  # type: ignore[return-value]


def marked_blocks(mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """The indices of the marked blocks of a block-grid-shaped ``mask``, in C order.

    ``np.argwhere``'s rows, made from the flat indices (several times faster on a block grid).

    Parameters
    ----------
    mask : (bx, by, bz) bool ndarray

    Returns
    -------
    (n, 3) int64 ndarray
        C-contiguous, one row a marked block.
    """
    flat = np.flatnonzero(mask)
    return np.stack(np.unravel_index(flat, mask.shape), axis=1).astype(np.int64, copy=False).reshape(-1, mask.ndim)


def box_distance(box: NDArray[np.float64], grid: Grid, where: tuple[slice, ...]) -> NDArray[np.float32]:
    """Distance from the voxel centres of the index box ``where`` to the world box ``box`` (2, 3).

    A lower bound of the distance to anything inside the box (0 inside it).
    """
    axes = [axis[where[a]] for a, axis in enumerate(grid.axes())]
    return range_box_gap(box, axes, axes)


def range_box_gap(
    box: NDArray[np.float64], low: list[NDArray[np.float64]], high: list[NDArray[np.float64]]
) -> NDArray[np.float32]:
    """Distance from each cell of a rectilinear lattice of ranges to the world box ``box`` (2, 3).

    Cell ``(i, j, k)`` spans ``low[a][·] … high[a][·]`` along each axis ``a`` (a point
    when the two are equal); the result is the (len(low[0]), len(low[1]), len(low[2]))
    float32 distance from its nearest point to the box.
    """
    # Strategy: the distance to a box is separable: sqrt of the sum over axes of the
    # squared 1-D gap, each a profile along one axis broadcast over the other two.
    gaps = [np.maximum(np.maximum(box[0, a] - high[a], low[a] - box[1, a]), 0.0) ** 2 for a in range(3)]
    squared = gaps[0][:, None, None] + gaps[1][None, :, None] + gaps[2][None, None, :]
    return np.sqrt(squared).astype(np.float32)


@dataclass(frozen=True, eq=False)
class BlockField:
    """One obstacle's distances over a grid: exact blocks, smooth blocks, its box distance elsewhere.

    Attributes
    ----------
    grid : Grid
    box : (2, 3) float64 ndarray
        The obstacle's world bounding box.
    blocks : (n, 3) int64 ndarray
        The exact blocks, sorted (x slowest).
    values : (n, BLOCK, BLOCK, BLOCK) float32 ndarray
        Their voxels' exact distances (read-only; shared with later versions).
    smooth : (m, 3) int64 ndarray
        The smooth blocks, sorted, none of them exact.
    nodes : float32 ndarray, block-grid-shaped
        The obstacle's distance at each block's centre (the centre of its voxel
        centres): known at least at every smooth block and at the blocks of the
        grid around it, NaN where never asked.
    """

    grid: Grid
    box: NDArray[np.float64]
    blocks: NDArray[np.int64]
    values: NDArray[np.float32]
    smooth: NDArray[np.int64]
    nodes: NDArray[np.float32]

    def __post_init__(self) -> None:
        """Freeze the arrays: they are shared with later versions of the scene."""
        for array in (self.values, self.blocks, self.smooth, self.nodes):
            array.flags.writeable = False

    @property
    def nbytes(self) -> int:
        """Bytes held: the exact values, the block indices and the nodes."""
        return int(self.values.nbytes + self.blocks.nbytes + self.smooth.nbytes + self.nodes.nbytes)

    def renewed(self, nodes: NDArray[np.float32]) -> BlockField:
        """The field of a later version of the scene in which the obstacle, unmoved, keeps the same exact and smooth blocks.

        The same blocks and values, and ``nodes`` (the later version's centre distances,
        which hold this one's known ones and maybe more); the tables already made are carried.
        """
        if nodes is self.nodes:
            return self
        field = BlockField(self.grid, self.box, self.blocks, self.values, self.smooth, nodes)
        for name in ("tiers", "kept_blocks"):  # cached properties that depend on the blocks alone
            if name in self.__dict__:
                field.__dict__[name] = self.__dict__[name]
        return field

    def _table(self, *, smooth: bool = True) -> NDArray[np.int32]:
        """Block-grid-shaped: an exact block's slot in ``values``, ``SMOOTH_SLOT`` (if asked) or −1."""
        table = np.full(block_shape(self.grid), -1, dtype=np.int32)
        if len(self.blocks):
            table[tuple(self.blocks.T)] = np.arange(len(self.blocks), dtype=np.int32)
        if smooth and len(self.smooth):
            table[tuple(self.smooth.T)] = SMOOTH_SLOT
        return table

    @cached_property
    def tiers(self) -> NDArray[np.int8]:
        """Block-grid-shaped tier of each block: 2 exact, 1 smooth, 0 the box distance (read-only)."""
        tiers = np.zeros(block_shape(self.grid), dtype=np.int8)
        tiers[tuple(self.smooth.T)] = 1
        tiers[tuple(self.blocks.T)] = 2  # (none of the smooth blocks is exact)
        tiers.flags.writeable = False
        return tiers

    @cached_property
    def kept_blocks(self) -> NDArray[np.bool_]:
        """Block-grid-shaped: the blocks where the obstacle's own value is kept (exact or smooth; read-only)."""
        kept = self.tiers > 0
        kept.flags.writeable = False
        return kept

    def table(self) -> NDArray[np.int32]:
        """Block-grid-shaped: an exact block's slot in ``values``, ``SMOOTH_SLOT`` for a smooth one, −1 elsewhere."""
        return self._table()

    def slots(self) -> NDArray[np.int32]:
        """Block-grid-shaped index of each exact block's values, −1 where the block is not exact."""
        return self._table(smooth=False)

    def smooth_mask(self) -> NDArray[np.bool_]:
        """Grid-shaped mask of the voxels holding the smooth value."""
        return _voxels(self.grid, self.tiers == 1)

    def exact_mask(self) -> NDArray[np.bool_]:
        """Grid-shaped mask of the voxels holding the exact distance."""
        return _voxels(self.grid, self.tiers == 2)

    def window(self, where: tuple[slice, ...] | None = None) -> NDArray[np.float32]:
        """Values over the index box ``where`` (default the grid): exact, smooth or the box distance, by block.

        Returns
        -------
        float32 ndarray
            The box's shape.
        """
        if where is None:
            where = tuple(slice(0, n) for n in self.grid.shape)
        out = box_distance(self.box, self.grid, where)
        lo = np.array([w.start for w in where], dtype=np.int64)
        shape = np.array(self.grid.shape, dtype=np.int64)
        for blocks, values in ((self.smooth, None), (self.blocks, self.values)):
            if len(blocks):
                # only the blocks along x that reach into the box need a look
                first = np.searchsorted(blocks[:, 0], lo[0] // BLOCK, side="left")
                last = np.searchsorted(blocks[:, 0], (where[0].stop - 1) // BLOCK, side="right")
                if values is None:
                    _scatter_smooth(out, self.nodes, shape, blocks, first, last, lo)
                else:
                    _scatter(out, values, blocks, first, last, lo)
        return out

    def at(self, ijk: NDArray[np.integer]) -> NDArray[np.float32]:
        """(n,) values at voxel indices ``ijk`` (n, 3), the same as :meth:`window` gives there."""
        cells = np.asarray(ijk, dtype=np.int64).reshape(-1, 3)
        points = self.grid.centres(cells)
        gap = np.maximum(np.maximum(self.box[0] - points, points - self.box[1]), 0.0)
        out = np.sqrt((gap**2).sum(axis=1)).astype(np.float32)
        if len(cells):
            slot = self._table()[tuple((cells // BLOCK).T)]
            known = slot >= 0
            inner = cells[known] % BLOCK
            out[known] = self.values[slot[known], inner[:, 0], inner[:, 1], inner[:, 2]]
            smooth = np.flatnonzero(slot == SMOOTH_SLOT)
            shape = np.array(self.grid.shape, dtype=np.int64)
            for n in smooth:
                out[n] = max(out[n], interpolate(self.nodes, shape, cells[n, 0], cells[n, 1], cells[n, 2]))
        return out

    def min_into(self, out: NDArray[np.float32], where: NDArray[np.bool_] | None = None) -> None:
        """``out = min(out, exact values)`` over the grid-shaped ``out``, in place (the box distance is never lower there).

        With ``where`` (block-grid-shaped), only at the exact blocks it marks.
        """
        rows = np.arange(len(self.blocks)) if where is None else np.flatnonzero(where[tuple(self.blocks.T)])
        if len(rows):
            _scatter_min(out, self.values, self.blocks, rows)


def copy_blocks(out: NDArray[np.float32], source: NDArray[np.float32], blocks: NDArray[np.int64]) -> None:
    """``out = source`` at the voxels of ``blocks`` (k, 3), both grid-shaped, in place."""
    if len(blocks):
        _copy_blocks(out, source, np.ascontiguousarray(blocks, dtype=np.int64))


@numba.njit(cache=True, nogil=True)
def _copy_blocks(out, source, blocks):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``out = source`` at the voxels of every block that lie in the grid."""
    nx, ny, nz = out.shape
    for q in range(len(blocks)):
        for i in range(blocks[q, 0] * BLOCK, min(blocks[q, 0] * BLOCK + BLOCK, nx)):
            for j in range(blocks[q, 1] * BLOCK, min(blocks[q, 1] * BLOCK + BLOCK, ny)):
                for k in range(blocks[q, 2] * BLOCK, min(blocks[q, 2] * BLOCK + BLOCK, nz)):
                    out[i, j, k] = source[i, j, k]


@numba.njit(cache=True, nogil=True)
def _scatter(out, values, blocks, first, last, lo):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Copy the voxels of blocks ``first … last − 1`` that fall in the window ``out`` (starting at ``lo``)."""
    side = values.shape[1]
    nx, ny, nz = out.shape
    for q in range(first, last):
        for a in range(side):
            i = blocks[q, 0] * side + a - lo[0]
            if i < 0 or i >= nx:
                continue
            for b in range(side):
                j = blocks[q, 1] * side + b - lo[1]
                if j < 0 or j >= ny:
                    continue
                for c in range(side):
                    k = blocks[q, 2] * side + c - lo[2]
                    if 0 <= k < nz:
                        out[i, j, k] = values[q, a, b, c]


def _voxels(grid: Grid, table: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Grid-shaped mask of the voxels of the blocks ``table`` marks."""
    full = np.repeat(np.repeat(np.repeat(table, BLOCK, 0), BLOCK, 1), BLOCK, 2)
    return np.ascontiguousarray(full[: grid.shape[0], : grid.shape[1], : grid.shape[2]])


@numba.njit(cache=True, nogil=True, inline="always")
def axis_weight(i, n):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Along one axis of ``n`` voxels: voxel ``i``'s block, the neighbour block it leans to, and that one's weight.

    A block's node is the centre of its voxel centres (its last block may be cut by
    the grid); past the first or last node the value is the nearest node's.
    """
    side = BLOCK
    b = i // side
    here = 0.5 * (side * b + min(side * b + side - 1, n - 1))
    other = b - 1 if i < here else b + 1
    if other < 0 or side * other > n - 1:
        return b, b, 0.0
    there = 0.5 * (side * other + min(side * other + side - 1, n - 1))
    return b, other, (i - here) / (there - here)


@numba.njit(cache=True, nogil=True, inline="always")
def trilinear(nodes, a0, a1, ta, b0, b1, tb, c0, c1, tc):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The trilinear interpolation of ``nodes`` with each axis's blocks and weight (:func:`axis_weight`)."""
    low = (1.0 - tb) * ((1.0 - tc) * nodes[a0, b0, c0] + tc * nodes[a0, b0, c1]) + tb * (
        (1.0 - tc) * nodes[a0, b1, c0] + tc * nodes[a0, b1, c1]
    )
    high = (1.0 - tb) * ((1.0 - tc) * nodes[a1, b0, c0] + tc * nodes[a1, b0, c1]) + tb * (
        (1.0 - tc) * nodes[a1, b1, c0] + tc * nodes[a1, b1, c1]
    )
    return np.float32((1.0 - ta) * low + ta * high)


@numba.njit(cache=True, nogil=True, inline="always")
def interpolate(nodes, shape, i, j, k):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Trilinear interpolation of the block-centre ``nodes`` at voxel ``(i, j, k)``."""
    a0, a1, ta = axis_weight(i, shape[0])
    b0, b1, tb = axis_weight(j, shape[1])
    c0, c1, tc = axis_weight(k, shape[2])
    return trilinear(nodes, a0, a1, ta, b0, b1, tb, c0, c1, tc)


@numba.njit(cache=True, nogil=True)
def _scatter_smooth(out, nodes, shape, blocks, first, last, lo):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``out = max(out, interpolated)`` at the voxels of blocks ``first … last − 1`` that fall in the window ``out``."""
    side = BLOCK
    nx, ny, nz = out.shape
    for q in range(first, last):
        for a in range(side):
            i = blocks[q, 0] * side + a
            if i - lo[0] < 0 or i - lo[0] >= nx:
                continue
            for b in range(side):
                j = blocks[q, 1] * side + b
                if j - lo[1] < 0 or j - lo[1] >= ny:
                    continue
                for c in range(side):
                    k = blocks[q, 2] * side + c
                    if 0 <= k - lo[2] < nz:
                        value = interpolate(nodes, shape, i, j, k)
                        if value > out[i - lo[0], j - lo[1], k - lo[2]]:
                            out[i - lo[0], j - lo[1], k - lo[2]] = value


@numba.njit(cache=True, nogil=True)
def _scatter_min(out, values, blocks, rows):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``out = min(out, values)`` at the voxels of the blocks ``rows`` that lie in the grid."""
    side = values.shape[1]
    nx, ny, nz = out.shape
    for q in rows:
        for a in range(side):
            i = blocks[q, 0] * side + a
            if i >= nx:
                continue
            for b in range(side):
                j = blocks[q, 1] * side + b
                if j >= ny:
                    continue
                for c in range(side):
                    k = blocks[q, 2] * side + c
                    if k < nz and values[q, a, b, c] < out[i, j, k]:
                        out[i, j, k] = values[q, a, b, c]


def compile_kernels() -> None:
    """Compile (or load from numba's disk cache) the scatter kernels, for the read-only values they are given."""
    values = np.zeros((1, BLOCK, BLOCK, BLOCK), dtype=np.float32)
    values.flags.writeable = False
    blocks = np.zeros((1, 3), dtype=np.int64)
    blocks.flags.writeable = False
    nodes = np.zeros((1, 1, 1), dtype=np.float32)
    nodes.flags.writeable = False
    out = np.zeros((2, 2, 2), dtype=np.float32)
    _scatter(out, values, blocks, 0, 1, np.zeros(3, dtype=np.int64))
    _scatter_smooth(out, nodes, np.full(3, 2, dtype=np.int64), blocks, 0, 1, np.zeros(3, dtype=np.int64))
    interpolate(nodes, np.full(3, 2, dtype=np.int64), 0, 1, 1)
    _scatter_min(out, values, blocks, np.zeros(1, dtype=np.int64))
    _copy_blocks(out, out.copy(), np.zeros((1, 3), dtype=np.int64))
