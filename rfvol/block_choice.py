"""Which blocks each obstacle keeps exact, smooth, or stands in for by its box distance.

The rule is :meth:`rfvol.field.SceneFields._exact_blocks`'s: obstacle ``i``'s distance
over a block is at least ``low_i`` (its box distance ``g``, raised to ``d_c − ρ`` once
its distance ``d_c`` at the block's centre is asked) and at most ``d_c + ρ``; the
least and second least upper bounds over the obstacles and the boundary, and which
obstacle holds the least, bound the clearance of everything but ``i``. Centres are
asked in three rounds, each after the bounds of the round before:

* ``NEAREST_BOX``: at each block, the obstacle whose box is nearest, where it may be
  below the least upper bound;
* ``BELOW_LEAST``: every obstacle whose lower bound is below the least upper bound;
* ``WITHIN_BAND``: every obstacle that may be within ``band`` of the others.

:class:`BlockChoice` holds the bounds of every obstacle at every block and does the
rounds' bookkeeping in compiled passes over them, in the order of the obstacles'
ids; the mesh queries are its caller's. Every comparison is the float32 one of the
numpy rule it replaced, so the choice is the same bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "BELOW_LEAST",
    "EXACT",
    "NEAREST_BOX",
    "ROUNDS",
    "SMOOTH",
    "STOOD_IN",
    "WITHIN_BAND",
    "BlockChoice",
    "compile_kernels",
    "known_list",
]

NEAREST_BOX = 0
"""The first round: the obstacle whose box is nearest the block."""
BELOW_LEAST = 1
"""The second: every obstacle whose lower bound is below the least upper bound."""
WITHIN_BAND = 2
"""The third: every obstacle that may be within the band of the others."""
ROUNDS = (NEAREST_BOX, BELOW_LEAST, WITHIN_BAND)

Listed = tuple[NDArray[np.int64], NDArray[np.int64]]
"""Blocks listed obstacle by obstacle, ``(starts, flat)``: obstacle ``k``'s are ``flat[starts[k]:starts[k + 1]]``."""

EXACT = np.int8(2)
"""A block's tier where the obstacle's exact distance is kept (as :attr:`rfvol.sparse.BlockField.tiers`)."""
SMOOTH = np.int8(1)
"""Where its smooth value is."""
STOOD_IN = np.int8(0)
"""Where its box distance stands in."""


@dataclass(eq=False)
class BlockChoice:
    """The bounds of every obstacle over every block of a grid, tightened round by round.

    Attributes
    ----------
    squared_gaps : tuple of (m, bx), (m, by), (m, bz) float64 ndarray
        Per obstacle (in id order) and block row along each axis: the squared gap between
        the row's voxel centres and the obstacle's box (0 where they overlap).
    low : (m, bx·by·bz) float32 ndarray
        Per obstacle and block (C order): the lower bound of its distance over the block.
    lowest, second : (bx·by·bz,) float32 ndarray
        Per block: the least and second least upper bound of the obstacles' and the
        boundary's distance over it.
    holder : (bx·by·bz,) int32 ndarray
        The obstacle holding ``lowest`` (−1: the boundary).
    radius : numpy.float32
        No voxel centre of a block is farther than this from the block's centre.
    pitch : numpy.float32
    """

    squared_gaps: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]
    low: NDArray[np.float32]
    lowest: NDArray[np.float32]
    second: NDArray[np.float32]
    holder: NDArray[np.int32]
    radius: np.float32
    pitch: np.float32

    @classmethod
    def start(
        cls,
        boxes: NDArray[np.float64],
        low: list[NDArray[np.float64]],
        high: list[NDArray[np.float64]],
        boundary_high: NDArray[np.float64],
        *,
        radius: float,
        pitch: float,
    ) -> BlockChoice:
        """The bounds before any centre is asked: the box distances, and the boundary's upper bound.

        Parameters
        ----------
        boxes : (m, 2, 3) float64 ndarray
            The obstacles' world boxes, in id order.
        low, high : list of three float64 ndarray
            Per axis, the lowest and highest voxel centre of each block row.
        boundary_high : (bx, by, bz) float ndarray
            The boundary's largest distance over each block.
        radius, pitch : float, keyword-only
        """
        boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 2, 3)
        # Strategy: the distance from a block to a box is separable: per axis the
        # squared 1-D gap between the block's range and the box's, summed, rooted.
        gaps = [
            np.maximum(np.maximum(boxes[:, 0, a, None] - high[a][None], low[a][None] - boxes[:, 1, a, None]), 0.0) ** 2
            for a in range(3)
        ]
        squared = (np.ascontiguousarray(gaps[0]), np.ascontiguousarray(gaps[1]), np.ascontiguousarray(gaps[2]))
        box_low = np.empty((len(boxes), int(np.prod(boundary_high.shape))), dtype=np.float32)
        _box_gaps(*squared, box_low)
        lowest = np.ascontiguousarray(boundary_high, dtype=np.float32).reshape(-1).copy()
        return cls(
            squared_gaps=squared,
            low=box_low,
            lowest=lowest,
            second=np.full(lowest.shape, np.inf, dtype=np.float32),
            holder=np.full(lowest.shape, -1, dtype=np.int32),
            radius=np.float32(radius),
            pitch=np.float32(pitch),
        )

    def wanted(self, rule: int, known: numba.typed.List, band: float) -> tuple[Listed, list[NDArray[np.int64]]]:
        """The blocks each obstacle's centre is asked at in round ``rule``, on the bounds as they are now.

        Parameters
        ----------
        rule : {NEAREST_BOX, BELOW_LEAST, WITHIN_BAND}
        known : numba typed list of (bx·by·bz,) float32 ndarray
            Per obstacle, its distance at each block's centre, NaN where never asked (:func:`known_list`).
        band : float

        Returns
        -------
        blocks : tuple of (m + 1,) and (q,) int64 ndarray
            The round's blocks, for :meth:`tighten`: obstacle ``k``'s are
            ``flat[starts[k]:starts[k + 1]]`` (flat, ascending).
        missing : list of int64 ndarray
            Per obstacle, those of them whose centre is not known yet (flat, ascending).
        """
        starts, flat, missing_starts, missing = _wanted(
            rule, self.low, self.lowest, self.second, self.holder, known, np.float32(band), self.pitch
        )
        return (starts, flat), [missing[missing_starts[k] : missing_starts[k + 1]] for k in range(len(self.low))]

    def tighten(self, blocks: Listed, known: numba.typed.List) -> None:
        """Tighten every obstacle's bounds at its round's ``blocks`` (from :meth:`wanted`), whose centre distances are now ``known``, in id order."""
        _tighten(*blocks, known, self.radius, self.low, self.lowest, self.second, self.holder)

    def tiers(
        self,
        band: float,
        near: float,
        margin: float,
        convex: NDArray[np.bool_],
    ) -> NDArray[np.int8]:
        """Each obstacle's tier at each block: exact, smooth, or stood in.

        Kept where its lower bound, or its box distance (all that stands in elsewhere),
        is below ``band · (u + h)``, ``u`` the least upper bound of the others; of those,
        exact where the lower bound is below ``near · (u + h) + margin`` (no margin for a
        ``convex`` obstacle but on the grid's border blocks), smooth in the rest.

        Parameters
        ----------
        band, near : float
            ``near >= band``: exact wherever kept.
        margin : float
        convex : (m,) bool ndarray

        Returns
        -------
        (m, bx·by·bz) int8 ndarray
            2 exact, 1 smooth, 0 stood in.
        """
        out = np.empty(self.low.shape, dtype=np.int8)
        _tiers(
            self.low,
            *self.squared_gaps,
            self.lowest,
            self.second,
            self.holder,
            np.float32(band),
            np.float32(near),
            near >= band,
            np.float32(margin),
            np.ascontiguousarray(convex, dtype=np.bool_),
            self.pitch,
            out,
        )
        return out


def known_list(rows: list[NDArray[np.float32]]) -> numba.typed.List:
    """Each obstacle's centre distances, flat and read-only, as the kernels read them (the arrays themselves, not copies)."""
    known = numba.typed.List()
    for row in rows:
        view = row.reshape(-1).view()
        view.flags.writeable = False  # one compiled variant, whatever the owner's flags
        known.append(view)
    return known


@numba.njit(cache=True, nogil=True)
def _box_gaps(gx, gy, gz, low):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``low[k, b]``: the float32 root of block ``b``'s squared gaps to box ``k``, summed x, y, z."""
    for k in range(low.shape[0]):
        b = 0
        for i in range(gx.shape[1]):
            for j in range(gy.shape[1]):
                xy = gx[k, i] + gy[k, j]
                for w in range(gz.shape[1]):
                    low[k, b] = np.float32(np.sqrt(xy + gz[k, w]))
                    b += 1


# The kernels below store unconditionally, or at indices listed beforehand: a loop whose
# stores hang on a comparison is vectorised into masked stores, which some processors
# execute tens of times slower than the scalar loop. The least upper bound of the others,
# ``u`` (at least 0), is spelt out in each loop: called as a function, even one numba
# inlines, it keeps the loop from being vectorised (ten times slower, measured).


@numba.njit(cache=True, nogil=True)
def _wanted(rule, low, lowest, second, holder, known, band, pitch):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The round's blocks and, of them, those whose centre is not known, each as ``(starts, flat)`` obstacle by obstacle."""
    return _listed(_round_mask(rule, low, lowest, second, holder, band, pitch), known)


@numba.njit(cache=True, nogil=True)
def _round_mask(rule, low, lowest, second, holder, band, pitch):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """(m, n) bool: whether the round asks obstacle ``k``'s centre at block ``b``."""
    m, n = low.shape
    mask = np.empty((m, n), dtype=np.bool_)
    if rule == 0:
        # the first of the nearest boxes, as argmin takes it, obstacle by obstacle (rows of ``low`` in order)
        best = np.zeros(n, dtype=np.int64)
        nearest = low[0].copy() if m else np.empty(0, dtype=np.float32)
        for k in range(1, m):
            for b in range(n):
                nearer = low[k, b] < nearest[b]
                nearest[b] = low[k, b] if nearer else nearest[b]
                best[b] = k if nearer else best[b]
        for k in range(m):
            for b in range(n):
                mask[k, b] = best[b] == k and low[k, b] < lowest[b]
    elif rule == 1:
        for k in range(m):
            for b in range(n):
                mask[k, b] = low[k, b] < lowest[b]
    else:
        for k in range(m):
            for b in range(n):
                others, least = second[b], lowest[b]  # both read: a select, not a branch
                u = others if holder[b] == k else least
                mask[k, b] = low[k, b] < band * (max(u, np.float32(0.0)) + pitch)
    return mask


@numba.njit(cache=True, nogil=True)
def _listed(mask, known):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``mask``'s blocks and those of them whose centre is not ``known``, each as ``(starts, flat)`` obstacle by obstacle."""
    m, n = mask.shape
    starts = np.zeros(m + 1, dtype=np.int64)
    missing_starts = np.zeros(m + 1, dtype=np.int64)
    for k in range(m):
        row = known[k]
        count, unknown = 0, 0
        for b in range(n):
            count += mask[k, b]
            unknown += mask[k, b] and np.isnan(row[b])
        starts[k + 1] = starts[k] + count
        missing_starts[k + 1] = missing_starts[k] + unknown
    flat = np.empty(starts[m], dtype=np.int64)
    missing = np.empty(missing_starts[m], dtype=np.int64)
    for k in range(m):
        row = known[k]
        at, unknown = starts[k], missing_starts[k]
        for b in range(n):
            if mask[k, b]:
                flat[at] = b
                at += 1
                if np.isnan(row[b]):
                    missing[unknown] = b
                    unknown += 1
    return starts, flat, missing_starts, missing


@numba.njit(cache=True, nogil=True)
def _tighten(starts, flat, known, radius, low, lowest, second, holder):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """At obstacle ``k``'s blocks ``flat[starts[k]:starts[k + 1]]``, k by k: its lower bound raised to ``d_c − ρ``, ``d_c + ρ`` among the upper bounds."""
    for k in range(len(starts) - 1):
        row = known[k]
        for q in range(starts[k], starts[k + 1]):
            b = flat[q]
            d = row[b]
            up = d + radius
            low[k, b] = max(low[k, b], d - radius)
            was = lowest[b]
            if up < was:
                second[b] = was
                lowest[b] = up
                holder[b] = k
            else:
                second[b] = min(second[b], up)


@numba.njit(cache=True, nogil=True)
def _tiers(low, gx, gy, gz, lowest, second, holder, band, near, exact_kept, margin, convex, pitch, out):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Each obstacle's tier at each block (see :meth:`BlockChoice.tiers`).

    Per z row of blocks, the margins first (they depend on the row's place on the grid's
    border alone), then the row's tiers as arithmetic on the comparisons, which vectorises.
    """
    nx, ny, nz = gx.shape[1], gy.shape[1], gz.shape[1]
    zero = np.float32(0.0)
    inner = np.empty(nz, dtype=np.float32)  # the margins of a row off the x and y borders
    edge = np.empty(nz, dtype=np.float32)  # and of one on them
    for k in range(low.shape[0]):
        for w in range(nz):
            edge[w] = margin
            inner[w] = margin if w == 0 or w == nz - 1 or not convex[k] else zero
        b = 0
        for i in range(nx):
            for j in range(ny):
                xy = gx[k, i] + gy[k, j]
                below = edge if i == 0 or j == 0 or i == nx - 1 or j == ny - 1 else inner
                for w in range(nz):
                    others, least = second[b + w], lowest[b + w]  # both read: a select, not a branch
                    u = others if holder[b + w] == k else least
                    bound = max(u, zero) + pitch
                    reach = band * bound
                    gap = np.float32(np.sqrt(xy + gz[k, w]))
                    bottom = low[k, b + w]
                    exact = exact_kept | (bottom < near * bound + below[w])
                    keep = (bottom < reach) | (gap < reach)
                    out[k, b + w] = np.int8(keep) * (np.int8(1) + np.int8(exact))
                b += nz


def compile_kernels() -> None:
    """Compile (or load from numba's cache) the kernels on two obstacles over a 2 × 2 × 2 block grid."""
    axes = [np.array([0.0, 4.0])] * 3
    boxes = np.array([[[0.0, 0, 0], [1, 1, 1]], [[5.0, 5, 5], [6, 6, 6]]])
    choice = BlockChoice.start(boxes, axes, [a + 3.0 for a in axes], np.full((2, 2, 2), 9.0), radius=2.6, pitch=1.0)
    known = known_list([np.full((2, 2, 2), 1.0, dtype=np.float32)] * 2)
    for rule in ROUNDS:
        asked, _ = choice.wanted(rule, known, 4.0)
        choice.tighten(asked, known)
    choice.tiers(4.0, 1.5, 3.6, np.array([True, False]))
