"""Pull a path taut against the clearance it must keep.

The search runs on voxel centres whose clearance is at least ``r + h·√3/2``,
so even after the shortcuts every corner of a path keeps up to ``0.87 h`` more
clearance than the ball needs, and the path is that much longer around each
obstacle. :func:`tighten` repeats, in rounds: shortcut the path
(:func:`farthest_jumps`; the first round may skip it), split its segments into short pieces, and slide each
interior vertex towards the chord of its neighbours as far as both of its
segments stay certified free, until a sweep gains almost nothing. Sliding
shortens the path monotonically: ``|a − x| + |x − c|`` is convex along the way
and smallest on the chord. A vertex that reaches its chord is dropped once the
chord is certified too.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from rfvol.segments import polyline_length, sample_polyline

__all__ = ["SegmentsFreeFn", "farthest_jumps", "tighten"]

SegmentsFreeFn = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.bool_]]
"""Whether each segment ``p[k] → q[k]`` of (m, 3) ends is certified free → (m,) bool."""

_STEPS: NDArray[np.float64] = 2.0 ** -np.arange(7.0)
"""Fractions of the way to the chord tried for each vertex, largest first (the last is 1/64)."""


def tighten(
    path: NDArray[np.float64],
    free: SegmentsFreeFn,
    *,
    piece: float,
    rounds: int = 3,
    sweeps: int = 12,
    gain: float = 1e-4,
    shortcut_first: bool = True,
) -> NDArray[np.float64]:
    """Shorten ``path`` by sliding its interior vertices towards their neighbours' chords.

    Parameters
    ----------
    path : (k, 3) float ndarray
        A path whose segments ``free`` accepts; its ends stay where they are.
    free : callable
        Certifies segments (see :data:`SegmentsFreeFn`).
    piece : float
        Segments are first split into pieces no longer than this, so that the
        path can bend around a curved obstacle, not only at the shortcuts' corners.
    rounds : int
        At most this many rounds of shortcuts, pieces and slides; a round ends the
        loop when its slides settled before ``sweeps`` passes.
    sweeps : int
        At most this many passes over the vertices in a round.
    gain : float
        A pass that shortens the path by less than this fraction settles the slides.
    shortcut_first : bool
        Shortcut the path before the first round. False for a path that was just
        shortcut through segments at least as loose as ``free``'s, where it would find
        little (the last shortcut, after the slides, still runs).

    Returns
    -------
    (j, 3) float64 ndarray
        The same ends; every segment accepted by ``free``, and no longer than ``path``.
    """
    points = np.asarray(path, dtype=np.float64)
    for k in range(rounds):
        if k > 0 or shortcut_first:
            points = _shortcut(points, free)
        points, settled = _slide(sample_polyline(points, piece), free, sweeps, gain)
        if settled:
            break  # the last sweep gained almost nothing; else the slides are slow to spread along the pieces
    return _shortcut(points, free)


def farthest_jumps(count: int, free_from: Callable[[int, NDArray[np.intp]], NDArray[np.bool_]]) -> list[int]:
    """Greedy string pulling over ``count`` vertices: the indices kept, first and last included.

    From vertex ``i``, the jumps to ``i + 2, i + 4, i + 8, …`` (and the last
    vertex) are checked in one batch; between the first that fails and the one
    before it, batches of three evenly spread jumps narrow the choice until the
    path jumps to a free ``j`` whose ``j + 1`` failed (``i + 1``, an edge of the
    path, is always free). A batch costs one clearance query per bisection round
    for all of its segments; checking every ``j`` below the failure at once would
    spend exact queries on many segments that are never used.

    Parameters
    ----------
    count : int
        Number of vertices.
    free_from : callable
        ``free_from(i, ends)``: whether the segments from vertex ``i`` to each of
        the vertices ``ends`` (all ``≥ i + 2``) may replace the path between.
    """
    out = [0]
    i, last = 0, count - 1
    while i < last:
        # Strategy: the probes are i + 2^k clipped to the last vertex; the first one
        # that fails and the probe before it bound the jump, and rounds of three
        # probes spread between the bounds narrow it to neighbours (a 4-ary search).
        probes = np.unique(np.minimum(i + 2 ** np.arange(1, max(2, last - i).bit_length() + 1), last))
        good, bad = i + 1, last + 1
        probes = probes[probes >= i + 2]
        while len(probes):
            failed = np.flatnonzero(~free_from(i, probes))
            if len(failed) == 0:
                good = int(probes[-1])
            else:
                bad = int(probes[failed[0]])
                good = int(probes[failed[0] - 1]) if failed[0] > 0 else good
            probes = np.unique(np.linspace(good, bad, 5)[1:-1].round().astype(np.intp))
            probes = probes[(probes > good) & (probes < bad)]
        out.append(good)
        i = good
    return out


def _shortcut(points: NDArray[np.float64], free: SegmentsFreeFn) -> NDArray[np.float64]:
    """:func:`farthest_jumps` on coordinates."""
    return points[
        farthest_jumps(len(points), lambda i, ends: free(np.repeat(points[i][None], len(ends), axis=0), points[ends]))
    ]


def _slide(
    points: NDArray[np.float64], free: SegmentsFreeFn, sweeps: int, gain: float
) -> tuple[NDArray[np.float64], bool]:
    """Slide the interior vertices towards their neighbours' chords, ``sweeps`` passes at most; whether a pass gained under ``gain``."""
    for _ in range(sweeps):
        before = polyline_length(points)
        for parity in (1, 2):  # alternate vertices: each moves while its neighbours stay put
            moving = np.arange(parity, len(points) - 1, 2)
            if len(moving) == 0:
                continue
            points[moving] = _towards_chords(points[moving - 1], points[moving], points[moving + 1], free)
        points = _drop_straight(points, free)
        if before - polyline_length(points) <= gain * before:
            return points, True
    return points, False


def _towards_chords(
    a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64], free: SegmentsFreeFn
) -> NDArray[np.float64]:
    """Each vertex ``b`` (between ``a`` and ``c``) moved by the largest of :data:`_STEPS` towards the chord ``a → c`` that keeps both its segments free.

    Parameters
    ----------
    a, b, c : (n, 3) float ndarray
    free : callable

    Returns
    -------
    (n, 3) float64 ndarray
        The moved vertices; ``b`` itself where no step is certified.
    """
    # Strategy: the candidates for b are b + s·(m − b) for the steps s, where m is
    # b's nearest point on the chord. Most vertices reach the chord outright, so the
    # full step is checked first for all of them and the shorter steps only for
    # those it failed: the same step is chosen as when all steps are checked at
    # once, with about 40% of the segment checks on OMPL.app's scenes.
    chord = c - a
    t = np.clip(np.einsum("ij,ij->i", b - a, chord) / np.maximum(np.einsum("ij,ij->i", chord, chord), 1e-300), 0.0, 1.0)
    foot = a + t[:, None] * chord
    moved, slid = _certified_steps(a, b, c, foot, _STEPS[:1], free)
    stuck = np.flatnonzero(~slid)
    if len(stuck):
        moved[stuck] = _certified_steps(a[stuck], b[stuck], c[stuck], foot[stuck], _STEPS[1:], free)[0]
    return moved


def _certified_steps(
    a: NDArray[np.float64],
    b: NDArray[np.float64],
    c: NDArray[np.float64],
    foot: NDArray[np.float64],
    steps: NDArray[np.float64],
    free: SegmentsFreeFn,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Each vertex ``b`` (between ``a`` and ``c``) moved the largest of ``steps`` towards ``foot`` that keeps both its segments free.

    Parameters
    ----------
    a, b, c, foot : (n, 3) float ndarray
    steps : (s,) float ndarray
        Fractions of the way to ``foot``, largest first.
    free : callable

    Returns
    -------
    moved : (n, 3) float64 ndarray
        The moved vertices; ``b`` itself where no step is certified.
    slid : (n,) bool ndarray
        Where a step is certified.
    """
    candidates = b[:, None, :] + steps[None, :, None] * (foot - b)[:, None, :]  # (n, s, 3)
    flat = candidates.reshape(-1, 3)
    count = len(flat)
    # both new segments of every candidate in one batch: a query round serves them all
    both = free(
        np.concatenate([np.repeat(a, len(steps), axis=0), flat]),
        np.concatenate([flat, np.repeat(c, len(steps), axis=0)]),
    )
    ok = (both[:count] & both[count:]).reshape(len(b), len(steps))
    slid: NDArray[np.bool_] = np.any(ok, axis=1)
    moved = b.copy()
    moved[slid] = candidates[slid, np.argmax(ok, axis=1)[slid]]
    return moved, slid


def _drop_straight(points: NDArray[np.float64], free: SegmentsFreeFn) -> NDArray[np.float64]:
    """Remove interior vertices that lie on the chord of their neighbours, where the chord is certified free.

    Such a vertex's two segments make up the chord to rounding; the chord is
    still checked, so rounding cannot let it graze an obstacle. No two
    neighbouring vertices go in one call (each one's chord ends at the other).
    """
    if len(points) < 3:
        return points
    a, b, c = points[:-2], points[1:-1], points[2:]
    chord = np.linalg.norm(c - a, axis=1)
    detour = np.linalg.norm(b - a, axis=1) + np.linalg.norm(c - b, axis=1) - chord
    straight = np.flatnonzero(detour <= 1e-9 * np.maximum(chord, 1.0))
    apart = [int(k) for i, k in enumerate(straight) if i == 0 or k > straight[i - 1] + 1]
    if not apart:
        return points
    ends = np.array(apart)
    keep = np.ones(len(points), dtype=np.bool_)
    keep[ends[free(a[ends], c[ends])] + 1] = False
    return points[keep]
