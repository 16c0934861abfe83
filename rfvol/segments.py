"""Certified segment checks and clearance sampling along a polyline.

A sampled segment check proves nothing by itself for a point robot — every
sample has ``d ≥ 0`` (docs/design.md §3). Here a segment is free for a ball of radius
``r`` only when the balls of its samples *cover* it: the ball of radius
``d_k − r`` around sample ``p_k`` holds only centres whose ball of radius ``r``
is free, so consecutive samples cover the piece between them when
``(d_k − r) + (d_{k+1} − r) ≥ |p_{k+1} − p_k|``. Uncovered pieces are bisected
until they are covered, a sample falls below ``r`` (a collision), or a piece is
shorter than the give-up length (a gap too thin to certify: called blocked).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["BoundFn", "ClearanceFn", "polyline_length", "sample_polyline", "segment_is_free", "segments_are_free"]

ClearanceFn = Callable[[NDArray[np.float64]], NDArray[np.float64]]
"""Exact clearance at (n, 3) points → (n,)."""

BoundFn = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]
"""Clearance at (n, 3) points for balls of the (n,) radii → (n,): lower bounds of it at or above the radius (see :func:`segments_are_free`)."""

_MAX_LEVELS = 60


def segment_is_free(
    p: NDArray[np.float64],
    q: NDArray[np.float64],
    radius: float,
    clearance: ClearanceFn,
    *,
    spacing: float,
    give_up: float,
) -> bool:
    """Whether a ball of ``radius`` can move along the segment ``p → q`` without collision.

    Parameters
    ----------
    p, q : (3,) float ndarray
        Segment ends.
    radius : float
        Ball radius (0 for a point robot).
    clearance : callable
        Exact clearance at (n, 3) points.
    spacing : float
        Initial sample spacing (a voxel pitch is a good start).
    give_up : float
        Uncovered pieces shorter than this count as blocked.

    Returns
    -------
    bool
        True only when the sample balls provably cover the segment.
    """
    free = segments_are_free(
        np.asarray(p, dtype=np.float64)[None],
        np.asarray(q, dtype=np.float64)[None],
        np.array([radius], dtype=np.float64),
        lambda points, _radius: clearance(points),
        spacing=spacing,
        give_up=give_up,
    )
    return bool(free[0])


def segments_are_free(
    p: NDArray[np.float64],
    q: NDArray[np.float64],
    radius: NDArray[np.float64],
    clearance: BoundFn,
    *,
    spacing: float,
    give_up: float,
    upper: ClearanceFn | None = None,
) -> NDArray[np.bool_]:
    """:func:`segment_is_free` for many segments at once: one clearance query per round for all of them.

    Parameters
    ----------
    p, q : (m, 3) float ndarray
        Segment ends.
    radius : (m,) float ndarray
        Each segment's ball radius.
    clearance : callable
        ``clearance(points, radius)`` at (n, 3) points, with the (n,) radius of
        each point's segment. A value at or above the radius must be a lower bound
        of the clearance; a value below it calls the segment blocked, so it should
        be one only where the clearance is below the radius, or within an error of
        it (the radius lets a caller spend exact queries only where they decide).
    spacing, give_up : float
        As for :func:`segment_is_free`.
    upper : callable, optional
        An upper bound of the clearance at (n, 3) points, cheaper than ``clearance``:
        a segment with a first sample whose bound is below its radius is blocked
        before ``clearance`` sees any of its samples (in a batch of long jumps, many
        cross an obstacle, and their queries would cost the most).

    Returns
    -------
    (m,) bool ndarray
        True only where the sample balls provably cover the segment.
    """
    m = len(p)
    free = np.ones(m, dtype=np.bool_)
    if m == 0:
        return free
    direction = q - p
    length = np.linalg.norm(direction, axis=1)
    # Strategy: every segment's samples in flat arrays, tagged with their segment
    # (``owner``) and parameter ``t``; the pieces between consecutive samples of one
    # segment are kept as aligned (t0, t1, d0, d1, owner) arrays. Each round drops
    # the covered pieces and those of segments already known blocked, queries the
    # midpoints of the rest in one call, and splits each piece in two.
    t, owner = _first_samples(length, spacing)
    points = p[owner] + t[:, None] * direction[owner]
    if upper is not None:
        free[owner[upper(points) < radius[owner]]] = False
        if not free.any():
            return free
        live = free[owner]  # whole segments go, so consecutive samples stay pieces of one segment
        t, owner, points = t[live], owner[live], points[live]
    d = clearance(points, radius[owner])
    free[owner[d < radius[owner]]] = False
    piece = owner[:-1] == owner[1:]
    t0, t1, d0, d1, own = t[:-1][piece], t[1:][piece], d[:-1][piece], d[1:][piece], owner[:-1][piece]
    for _ in range(_MAX_LEVELS):
        live = free[own]
        t0, t1, d0, d1, own = t0[live], t1[live], d0[live], d1[live], own[live]
        gap = (t1 - t0) * length[own]
        r = radius[own]
        uncovered = (d0 - r) + (d1 - r) < gap
        if not uncovered.any():
            return free
        t0, t1, d0, d1, own, gap, r = (
            t0[uncovered],
            t1[uncovered],
            d0[uncovered],
            d1[uncovered],
            own[uncovered],
            gap[uncovered],
            r[uncovered],
        )
        free[own[gap < give_up]] = False
        live = free[own]  # no midpoints for the segments just given up
        t0, t1, d0, d1, own, r = t0[live], t1[live], d0[live], d1[live], own[live], r[live]
        if len(own) == 0:
            return free
        tm = 0.5 * (t0 + t1)
        dm = clearance(p[own] + tm[:, None] * direction[own], r)
        free[own[dm < r]] = False
        # each uncovered piece becomes two halves sharing the new midpoint
        t0, t1 = np.concatenate([t0, tm]), np.concatenate([tm, t1])
        d0, d1 = np.concatenate([d0, dm]), np.concatenate([dm, d1])
        own = np.concatenate([own, own])
    free[own] = False  # still uncovered after every level
    return free


def _first_samples(length: NDArray[np.float64], spacing: float) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """The samples :func:`segments_are_free` starts from: both ends and at most ``spacing`` apart.

    Parameters
    ----------
    length : (m,) float ndarray
        Segment lengths.
    spacing : float

    Returns
    -------
    t : (s,) float64 ndarray
        Parameters along their segments, 0 and 1 included, increasing within each segment.
    owner : (s,) intp ndarray
        The segment of each sample, non-decreasing.
    """
    count = np.maximum(2, np.ceil(length / max(spacing, 1e-300)).astype(np.int64) + 1)
    owner = np.repeat(np.arange(len(length)), count)
    first = np.cumsum(count) - count
    return (np.arange(len(owner)) - first[owner]) / (count[owner] - 1), owner


def sample_polyline(path: NDArray[np.float64], spacing: float) -> NDArray[np.float64]:
    """Points along a polyline, every segment sampled at spacing ≤ ``spacing``.

    Parameters
    ----------
    path : (k, 3) float ndarray
    spacing : float

    Returns
    -------
    (s, 3) float64 ndarray
        Includes every vertex of the path.
    """
    pieces = [path[:1]]
    for a, b in itertools.pairwise(path):
        count = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        t = np.arange(1, count + 1) / count
        pieces.append(a + t[:, None] * (b - a))
    return np.concatenate(pieces)


def polyline_length(path: NDArray[np.float64]) -> float:
    """Sum of segment lengths of a (k, 3) polyline."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
