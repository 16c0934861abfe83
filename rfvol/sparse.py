"""One obstacle's distances, kept only in the blocks of voxels where they are exact.

An obstacle's exact distance matters only near where it can decide the clearance
or ``F_alpha`` (docs/design.md §1.12); elsewhere its distance to its world bounding
box, a lower bound that costs nothing to keep, stands in. :class:`BlockField` holds
the exact values of whole blocks (``BLOCK`` voxels a side, as :mod:`rfvol.lattice`
computes them) and answers any index box of the grid with exact values where it has
them and the box distance elsewhere.

Memory: 4 bytes per exact voxel, plus an int32 per block of the grid (``1/16`` byte a
voxel) to find a block's values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from rfvol.grid import Grid
from rfvol.lattice import BLOCK

__all__ = ["BlockField", "block_shape", "box_distance", "compile_kernels"]


def block_shape(grid: Grid) -> tuple[int, int, int]:
    """Blocks along each axis of ``grid`` (the last ones may stick out of it)."""
    return tuple(-(-n // BLOCK) for n in grid.shape)  # type: ignore[return-value]


def box_distance(box: NDArray[np.float64], grid: Grid, where: tuple[slice, ...]) -> NDArray[np.float32]:
    """Distance from the voxel centres of the index box ``where`` to the world box ``box`` (2, 3).

    A lower bound of the distance to anything inside the box (0 inside it).
    """
    # Strategy: the distance to a box is separable: sqrt of the sum over axes of the
    # squared 1-D gap, each a profile along one axis broadcast over the other two.
    gaps = []
    for a, axis in enumerate(grid.axes()):
        x = axis[where[a]]
        gaps.append(np.maximum(np.maximum(box[0, a] - x, x - box[1, a]), 0.0) ** 2)
    squared = gaps[0][:, None, None] + gaps[1][None, :, None] + gaps[2][None, None, :]
    return np.sqrt(squared).astype(np.float32)


@dataclass(frozen=True, eq=False)
class BlockField:
    """Exact distances of one obstacle in some blocks of a grid; its box distance elsewhere.

    Attributes
    ----------
    grid : Grid
    box : (2, 3) float64 ndarray
        The obstacle's world bounding box.
    blocks : (n, 3) int64 ndarray
        The exact blocks, sorted (x slowest).
    values : (n, BLOCK, BLOCK, BLOCK) float32 ndarray
        Their voxels' exact distances (read-only; shared with later versions).
    """

    grid: Grid
    box: NDArray[np.float64]
    blocks: NDArray[np.int64]
    values: NDArray[np.float32]

    def __post_init__(self) -> None:
        """Freeze the arrays: they are shared with later versions of the scene."""
        self.values.flags.writeable = False
        self.blocks.flags.writeable = False

    @property
    def nbytes(self) -> int:
        """Bytes held: the exact values and their block indices."""
        return int(self.values.nbytes + self.blocks.nbytes)

    def slots(self) -> NDArray[np.int32]:
        """Block-grid-shaped index of each block's values, −1 where the block is not exact."""
        table = np.full(block_shape(self.grid), -1, dtype=np.int32)
        if len(self.blocks):
            table[tuple(self.blocks.T)] = np.arange(len(self.blocks), dtype=np.int32)
        return table

    def exact_mask(self) -> NDArray[np.bool_]:
        """Grid-shaped mask of the voxels holding the exact distance."""
        table = self.slots() >= 0
        full = np.repeat(np.repeat(np.repeat(table, BLOCK, 0), BLOCK, 1), BLOCK, 2)
        return np.ascontiguousarray(full[: self.grid.shape[0], : self.grid.shape[1], : self.grid.shape[2]])

    def window(self, where: tuple[slice, ...] | None = None) -> NDArray[np.float32]:
        """Values over the index box ``where`` (default the grid): exact in the exact blocks, the box distance elsewhere.

        Returns
        -------
        float32 ndarray
            The box's shape.
        """
        if where is None:
            where = tuple(slice(0, n) for n in self.grid.shape)
        out = box_distance(self.box, self.grid, where)
        if len(self.blocks):
            lo = np.array([w.start for w in where], dtype=np.int64)
            # only the blocks along x that reach into the box need a look
            first = np.searchsorted(self.blocks[:, 0], lo[0] // BLOCK, side="left")
            last = np.searchsorted(self.blocks[:, 0], (where[0].stop - 1) // BLOCK, side="right")
            _scatter(out, self.values, self.blocks, first, last, lo)
        return out

    def at(self, ijk: NDArray[np.integer]) -> NDArray[np.float32]:
        """(n,) values at voxel indices ``ijk`` (n, 3): exact where known, the box distance elsewhere."""
        cells = np.asarray(ijk, dtype=np.int64).reshape(-1, 3)
        points = self.grid.centres(cells)
        gap = np.maximum(np.maximum(self.box[0] - points, points - self.box[1]), 0.0)
        out = np.sqrt((gap**2).sum(axis=1)).astype(np.float32)
        if len(self.blocks) and len(cells):
            slot = self.slots()[tuple((cells // BLOCK).T)]
            known = slot >= 0
            inner = cells[known] % BLOCK
            out[known] = self.values[slot[known], inner[:, 0], inner[:, 1], inner[:, 2]]
        return out

    def min_into(self, out: NDArray[np.float32]) -> None:
        """``out = min(out, exact values)`` over the grid-shaped ``out``, in place (the box distance is never lower there)."""
        if len(self.blocks):
            _scatter_min(out, self.values, self.blocks)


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


@numba.njit(cache=True, nogil=True)
def _scatter_min(out, values, blocks):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``out = min(out, values)`` at the voxels of every block that lie in the grid."""
    side = values.shape[1]
    nx, ny, nz = out.shape
    for q in range(len(blocks)):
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
    out = np.zeros((2, 2, 2), dtype=np.float32)
    _scatter(out, values, blocks, 0, 1, np.zeros(3, dtype=np.int64))
    _scatter_min(out, values, blocks)
