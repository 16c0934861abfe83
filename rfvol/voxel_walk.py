"""The voxels a segment passes through, and whether they all lie in a mask.

A shortcut in zone and skeleton modes may replace a stretch of the path only if it
stays in the medial zone, a set of voxels. Each voxel owns the cell of the points
nearest its centre (:meth:`rfvol.grid.Grid.index_of`); a segment is in a mask when
every cell it passes through is, found by walking the cells along it (Amanatides
and Woo's traversal: from the cell of one end, step into the neighbouring cell
whose face the segment crosses first, until the cell of the other end). Where the
segment crosses an edge or a corner exactly, the walk steps one axis at a time and
visits one of the cells that meet there. A point outside the grid belongs to the
nearest voxel on its faces, as in :meth:`~rfvol.grid.Grid.index_of`.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from rfvol.grid import Grid, check_points

__all__ = ["compile_kernels", "segments_within", "walked_voxels"]


def walked_voxels(grid: Grid, points: NDArray[np.float64]) -> NDArray[np.int64]:
    """Sorted flat indices (C order) of every voxel the polyline ``points`` (n, 3) passes through."""
    pts = np.ascontiguousarray(check_points(points))
    if len(pts) == 1:
        pts = np.vstack([pts, pts])
    shape = np.asarray(grid.shape, dtype=np.int64)
    ends = _cell_space(grid, pts)
    # the walk clamps to the grid, so the cells it may visit are those of the clamped ends' span
    span = np.abs(np.diff(np.clip(ends, 0.0, shape.astype(np.float64)), axis=0)).sum(axis=1)
    room = int(np.ceil(span).sum()) + 4 * (len(pts) - 1)  # cells a walk may visit: its steps plus its first
    cells = np.empty(room, dtype=np.int64)
    count = _walk_cells(ends, shape, cells)
    return np.unique(cells[:count])


def segments_within(
    grid: Grid,
    mask: NDArray[np.bool_],
    also: NDArray[np.int64],
    p: NDArray[np.float64],
    q: NDArray[np.float64],
) -> NDArray[np.bool_]:
    """Which segments ``p[k] → q[k]`` ((n, 3) each) pass only through voxels of ``mask`` or of ``also``.

    Parameters
    ----------
    grid : Grid
    mask : bool ndarray
        Grid-shaped.
    also : (m,) int64 ndarray
        Sorted flat indices of more voxels that count as in (:func:`walked_voxels`).
    p, q : (n, 3) float64 ndarray

    Returns
    -------
    (n,) bool ndarray
    """
    shape = np.asarray(grid.shape, dtype=np.int64)
    flat = np.ascontiguousarray(mask).reshape(-1)
    ends = np.stack([_cell_space(grid, check_points(p)), _cell_space(grid, check_points(q))], axis=1)
    return _within(np.ascontiguousarray(ends), shape, flat, np.ascontiguousarray(also, dtype=np.int64))


def _cell_space(grid: Grid, points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Points in cell units: voxel ``i`` owns ``[i, i + 1)`` along each axis."""
    return (points - grid.origin) / grid.pitch + 0.5


@numba.njit(cache=True, nogil=True)
def _walk(a, b, shape, mask, also, cells, count):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Walk the cells from ``a`` to ``b`` (cell units).

    With ``cells`` empty: whether every cell is in ``mask`` or in the sorted ``also``
    (stopping at the first that is not). Otherwise each cell's flat index goes to
    ``cells[count[0]]`` and ``count[0]`` grows; returns True.
    """
    cell = np.empty(3, dtype=np.int64)
    last = np.empty(3, dtype=np.int64)
    step = np.zeros(3, dtype=np.int64)
    t_max = np.full(3, np.inf)
    t_delta = np.full(3, np.inf)
    for axis in range(3):
        cell[axis] = min(max(int(np.floor(a[axis])), 0), shape[axis] - 1)
        last[axis] = min(max(int(np.floor(b[axis])), 0), shape[axis] - 1)
        d = b[axis] - a[axis]
        if d > 0 and cell[axis] < last[axis]:
            step[axis] = 1
            t_delta[axis] = 1.0 / d
            t_max[axis] = (cell[axis] + 1 - a[axis]) / d
        elif d < 0 and cell[axis] > last[axis]:
            step[axis] = -1
            t_delta[axis] = -1.0 / d
            t_max[axis] = (a[axis] - cell[axis]) / -d
    remaining = abs(last[0] - cell[0]) + abs(last[1] - cell[1]) + abs(last[2] - cell[2])
    while True:
        flat = (cell[0] * shape[1] + cell[1]) * shape[2] + cell[2]
        if len(cells):
            cells[count[0]] = flat
            count[0] += 1
        elif not mask[flat]:
            at = np.searchsorted(also, flat)
            if at >= len(also) or also[at] != flat:
                return False
        if remaining == 0:
            return True
        axis = -1  # the face crossed first, among the axes that still have cells to go
        for other in range(3):
            if step[other] != 0 and cell[other] != last[other] and (axis < 0 or t_max[other] < t_max[axis]):
                axis = other
        cell[axis] += step[axis]
        t_max[axis] += t_delta[axis]
        remaining -= 1


@numba.njit(cache=True, nogil=True)
def _walk_cells(points, shape, cells):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Every cell each segment of the polyline ``points`` (cell units) passes through, into ``cells``; returns how many."""
    count = np.zeros(1, dtype=np.int64)
    none = np.zeros(1, dtype=np.bool_)
    for k in range(len(points) - 1):
        _walk(points[k], points[k + 1], shape, none, cells[:0], cells, count)
    return count[0]


@numba.njit(cache=True, nogil=True)
def _within(ends, shape, mask, also):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Per segment (its two ends in cell units), whether every cell it passes through is in ``mask`` or ``also``."""
    out = np.empty(len(ends), dtype=np.bool_)
    count = np.zeros(1, dtype=np.int64)
    for k in range(len(ends)):
        out[k] = _walk(ends[k, 0], ends[k, 1], shape, mask, also, also[:0], count)
    return out


def compile_kernels() -> None:
    """Compile (or load from numba's disk cache) both walks, for the zone masks plans pass (writeable and read-only)."""
    grid = Grid.from_bounds(np.array([[0.0, 0, 0], [1, 1, 1]]), resolution=2)
    path = np.array([[0.0, 0, 0], [1.0, 1, 1]])
    also = walked_voxels(grid, path)
    for writeable in (True, False):
        mask = np.ones(grid.shape, dtype=bool)
        mask.flags.writeable = writeable
        segments_within(grid, mask, also, path[:1], path[1:])
