"""Certified segment checks and clearance sampling along a polyline.

A sampled segment check proves nothing by itself for a point robot — every
sample has ``d ≥ 0`` (DESIGN §3). Here a segment is free for a ball of radius
``r`` only when the balls of its samples *cover* it: the ball of radius
``d_k − r`` around sample ``p_k`` holds only centres whose ball of radius ``r``
is free, so consecutive samples cover the piece between them when
``(d_k − r) + (d_{k+1} − r) ≥ |p_{k+1} − p_k|``. Uncovered pieces are bisected
until they are covered, a sample falls below ``r`` (a collision), or a piece is
shorter than the give-up length (a gap too thin to certify: called blocked).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["ClearanceFn", "segment_is_free", "sample_polyline", "polyline_length"]

ClearanceFn = Callable[[NDArray[np.float64]], NDArray[np.float64]]
"""Exact clearance at (n, 3) points → (n,)."""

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
    length = float(np.linalg.norm(q - p))
    count = max(2, int(np.ceil(length / max(spacing, 1e-300))) + 1)
    t = np.linspace(0.0, 1.0, count)
    d = clearance(p + t[:, None] * (q - p))
    if np.any(d < radius):
        return False
    # Strategy: keep the parameters t of the samples and their clearances d in
    # two aligned arrays; each round finds the uncovered neighbour pairs, inserts
    # their midpoints (one batched clearance query), and repeats on just those.
    t0, t1, d0, d1 = t[:-1], t[1:], d[:-1], d[1:]
    for _ in range(_MAX_LEVELS):
        gap = (t1 - t0) * length
        uncovered = (d0 - radius) + (d1 - radius) < gap
        if not uncovered.any():
            return True
        t0, t1, d0, d1, gap = t0[uncovered], t1[uncovered], d0[uncovered], d1[uncovered], gap[uncovered]
        if np.any(gap < give_up):
            return False
        tm = 0.5 * (t0 + t1)
        dm = clearance(p + tm[:, None] * (q - p))
        if np.any(dm < radius):
            return False
        # each uncovered piece becomes two halves sharing the new midpoint
        t0, t1 = np.concatenate([t0, tm]), np.concatenate([tm, t1])
        d0, d1 = np.concatenate([d0, dm]), np.concatenate([dm, d1])
    return False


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
    for a, b in zip(path[:-1], path[1:], strict=True):
        count = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        t = np.arange(1, count + 1) / count
        pieces.append(a + t[:, None] * (b - a))
    return np.concatenate(pieces)


def polyline_length(path: NDArray[np.float64]) -> float:
    """Sum of segment lengths of a (k, 3) polyline."""
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
