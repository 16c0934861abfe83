"""The search's per-voxel cost factors: the zone's penalty outside it, and the clearance's term (docs/design.md §1.8).

A voxel's factor is ``c = base + w·m*² · clearance_part``: ``base`` is 1 in the zone
and the outside penalty elsewhere; ``clearance_part = base / max(F₁ − r, h/4)²`` makes
the search keep away from the obstacles, ``w`` the clearance weight and ``m*`` the leg's
bottleneck margin. Each array is made in one compiled pass over the voxels, with their
minima over the ball's region (the A* heuristic's scale), in the float32 operations
numpy would use, so the factors are numpy's bit for bit (tested).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from rfvol.lattice import on_threads, thread_ranges

__all__ = ["SearchCosts", "compile_kernels", "search_costs"]


@dataclass(frozen=True, eq=False)
class SearchCosts:
    """Per-voxel cost factors of the search, in two parts: ``c = base + w·m*² · clearance_part``.

    ``floors`` are the parts' minima over the region, so ``floors[0] + w·m*²·floors[1]``
    bounds ``c`` from below (the A* heuristic's scale).

    Attributes
    ----------
    base : (nx, ny, nz) float32 ndarray
        1 in the zone, the outside penalty elsewhere.
    clearance_part : (nx, ny, nz) float32 ndarray or None
        ``base / max(F₁ − r, h/4)²``; None where the search does not weigh the clearance.
    floors : (float, float)
        The minima of ``base`` and of ``clearance_part`` (0 without it) over the region.
    """

    base: NDArray[np.float32]
    clearance_part: NDArray[np.float32] | None
    floors: tuple[float, float]

    def with_reference(self, weight: float, margin: float) -> tuple[NDArray[np.float32], float]:
        """The cost factor for clearance weight ``w`` and bottleneck margin ``m*``, and its floor."""
        scale = weight * margin * margin
        if self.clearance_part is None or scale == 0:  # no term (and no 0 · inf)
            return self.base, self.floors[0]
        cost = np.empty_like(self.base)
        parts = thread_ranges(cost.shape[0])
        lows = np.full(len(parts), np.inf, dtype=np.float32)
        base, part = _read_only(self.base), _read_only(self.clearance_part)
        on_threads(lambda t: _summed(base, part, np.float32(scale), parts[t], cost, lows, t), range(len(parts)))
        # the floor of the sum, from the float32 values the search reads (compared as float64: against a
        # float32, the float would be rounded first and could win the tie while above the minimum)
        return cost, min(self.floors[0] + scale * self.floors[1], float(lows.min()))


def search_costs(
    region: NDArray[np.bool_],
    zone: NDArray[np.bool_] | None,
    weighted: NDArray[np.float32] | None,
    *,
    radius: float,
    outside_penalty: float,
    pitch: float,
) -> SearchCosts:
    """The cost factors over the grid and their floors over ``region``.

    Parameters
    ----------
    region : (nx, ny, nz) bool ndarray
        The ball's region: the floors are its minima.
    zone : (nx, ny, nz) bool ndarray, optional
        Where the base factor is 1; elsewhere it is ``outside_penalty`` (1 everywhere without a zone).
    weighted : (nx, ny, nz) float32 ndarray, optional
        ``F₁``: with it, the clearance part ``base / max(F₁ − r, h/4)²`` (the margin floored at a
        quarter voxel: a repelling λ < 1 can put ``F₁`` below ``r``). Free of NaN, as the fields
        are: the floors skip a NaN where numpy's minimum would return it.
    radius, outside_penalty, pitch : float, keyword-only

    Returns
    -------
    SearchCosts
        float32 arrays, as the fields: the search reads them as they are (4 bytes a voxel each).
    """
    shape = region.shape
    cells = _read_only(np.ascontiguousarray(region))
    inside = _read_only(np.ascontiguousarray(zone if zone is not None else region))
    heights = _read_only(np.ascontiguousarray(weighted if weighted is not None else np.zeros((1, 1, 1), np.float32)))
    flags = np.array([zone is not None, weighted is not None], dtype=np.bool_)
    terms = np.array([1.0 if zone is None else outside_penalty, radius, pitch / 4], dtype=np.float32)
    base = np.empty(shape, dtype=np.float32)
    part = np.empty(shape if weighted is not None else (1, 1, 1), dtype=np.float32)
    parts = thread_ranges(shape[0])
    lows = np.full((len(parts), 2), np.inf, dtype=np.float32)
    counts = np.zeros(len(parts), dtype=np.int64)
    on_threads(
        lambda t: _factors(cells, inside, heights, flags, terms, parts[t], base, part, lows, counts, t),
        range(len(parts)),
    )
    if not counts.sum():
        return SearchCosts(base=base, clearance_part=None, floors=(1.0, 0.0))
    floors = (float(lows[:, 0].min()), float(lows[:, 1].min()) if weighted is not None else 0.0)
    return SearchCosts(base=base, clearance_part=part if weighted is not None else None, floors=floors)


def _read_only(array: NDArray[np.generic]) -> NDArray[np.generic]:
    """A read-only view: one compiled variant, whatever the caller's flags."""
    view = array.view()
    view.flags.writeable = False
    return view


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _factors(region, zone, weighted, flags, terms, rows, base, part, lows, counts, t):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``base`` and ``part`` over x ``rows``; ``lows[t]`` their minima over the region voxels, ``counts[t]`` how many.

    ``flags`` is (a zone is given, ``F₁`` is given); ``terms`` (the outside penalty, ``r``, ``h/4``) in float32.
    """
    one = np.float32(1.0)
    penalty, radius, quarter = terms[0], terms[1], terms[2]
    has_zone, has_clearance = flags[0], flags[1]
    low_base, low_part = lows[t, 0], lows[t, 1]
    count = 0
    _, ny, nz = base.shape
    for i in range(rows[0], rows[1]):
        for j in range(ny):
            for k in range(nz):
                b = (one if zone[i, j, k] else penalty) if has_zone else one
                base[i, j, k] = b
                if has_clearance:
                    margin = weighted[i, j, k] - radius
                    margin = margin if (margin > quarter) or (margin != margin) else quarter
                    p = b / (margin * margin)
                    part[i, j, k] = p
                    if region[i, j, k] and p < low_part:
                        low_part = p
                if region[i, j, k]:
                    count += 1
                    if b < low_base:
                        low_base = b
    lows[t, 0], lows[t, 1] = low_base, low_part
    counts[t] = count


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _summed(base, part, scale, rows, out, lows, t):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``out = base + scale · part`` over x ``rows`` in float32, ``lows[t]`` its minimum there."""
    low = lows[t]
    _, ny, nz = base.shape
    for i in range(rows[0], rows[1]):
        for j in range(ny):
            for k in range(nz):
                value = base[i, j, k] + scale * part[i, j, k]
                out[i, j, k] = value
                if value < low:
                    low = value
    lows[t] = low


def compile_kernels() -> None:
    """Compile (or load from numba's cache) both kernels on a tiny grid, with and without a zone and ``F₁``."""
    region = np.ones((2, 2, 2), dtype=np.bool_)
    for zone in (None, region):
        for weighted in (None, np.ones((2, 2, 2), dtype=np.float32)):
            costs = search_costs(region, zone, weighted, radius=0.1, outside_penalty=4.0, pitch=1.0)
            costs.with_reference(1.0, 0.5)
