"""The best point of a voxel for a ball: its clearance climbed from the centre, staying in the voxel's cube.

A gap whose middle runs between two rows of voxel centres keeps at every centre
up to half a voxel less than at its middle, so a graph whose nodes are the
centres loses that much of the gap. :func:`climb_clearance` moves each node to a
point of its own voxel that keeps more: along the clearance's gradient (from
differences of exact distances) to the best point of that line inside the cube,
three times. Across a gap the clearance along the gradient rises and then falls
as a tent does, so the first pass asks where the tent peaks (:func:`_kink_line`,
three distances). On the middle of a gap the nearest surface flips side, so
central differences there average the two sides' gradients and point along the
middle, where the later passes search the line (golden section); on a face of
the cube it climbs along the face. Every value it returns is an exact clearance
at the point it returns, whatever the search found.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["CLIMB_PASSES", "CUBE_SHARE", "LINE_STEPS", "climb_clearance"]

CLIMB_PASSES = 3
"""Line searches per point: across a gap onto its middle (the tent's peak), then along the middle or a face of the cube, then along an edge (golden sections).

The best point of a cube beside a plane gap that misses it is a vertex: over random planes two passes fell up to
0.08 h short of it, three 0.002 h."""
LINE_STEPS = 10
"""Golden-section steps of one line search: its best point within ``0.618¹⁰ ≈ 1/120`` of the line's length in the cube."""
CUBE_SHARE = 0.49
"""A point stays within this many voxels of its centre along each axis: inside its own voxel, off the faces it shares,
so the voxel it lies in is the one it stands for."""

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
_AXES = np.concatenate([np.eye(3), -np.eye(3)])  # +x, +y, +z, −x, −y, −z


def climb_clearance(
    clearance: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    centres: NDArray[np.float64],
    *,
    pitch: float,
    enough: float = np.inf,
    passes: int = CLIMB_PASSES,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Points of each voxel's cube that keep more clearance than its centre, and their clearance.

    Parameters
    ----------
    clearance : callable
        ``clearance(points)``: (n,) exact clearance at (n, 3) world points.
    centres : (k, 3) float64 ndarray
        Voxel centres.
    pitch : float
        The voxels' side ``h``; a point stays within ``CUBE_SHARE·h`` of its centre along each axis.
    enough : float
        A point that keeps this much clearance climbs no further.
    passes : int
        Line searches per point.

    Returns
    -------
    points : (k, 3) float64 ndarray
        The best point found for each voxel (its centre where nothing keeps more).
    values : (k,) float64 ndarray
        ``clearance(points)``: at least the centre's.
    """
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    points = centres.copy()
    values = clearance(points) if len(points) else np.empty(0)
    half = CUBE_SHARE * pitch
    step = pitch / 16
    climbing = np.arange(len(points))
    for done in range(passes):
        climbing = climbing[values[climbing] < enough]
        if len(climbing) == 0:
            break
        found, best = _climb_once(
            clearance, points[climbing], values[climbing], centres[climbing], half, step, central=done > 0
        )
        gained = best - values[climbing]
        points[climbing], values[climbing] = found, best
        if done > 0:
            # after the first pass, a point that a pass did not raise at all is at its top: on OMPL.app's
            # Abstract at 128 voxels 40,000 points climbed onto the middle of a slab in the first pass and
            # gained nothing in the second (the float32 distances' noise, not a slope, set its direction).
            # The first pass is exempt: on a row of centres along a gap's middle its forward differences
            # point back across the middle, the second pass's central ones along it.
            climbing = climbing[gained > 0]
    return points, values


def _climb_once(
    clearance: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    points: NDArray[np.float64],
    values: NDArray[np.float64],
    centres: NDArray[np.float64],
    half: float,
    step: float,
    *,
    central: bool,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One pass of :func:`climb_clearance` from ``points`` (m, 3) of clearance ``values`` (m,) in the cubes round ``centres``.

    ``central``: the gradient from central differences (6 probes a point), which on a
    gap's middle point along it; else forward ones (3 probes), enough off the middle.
    """
    points, values = points.copy(), values.copy()
    # Strategy: the gradient from differences of the exact clearance at each point, a unit
    # direction where it does not vanish, and the longest step along it that stays in the
    # voxel's cube; then a search of that segment: for the tent's peak in the first pass,
    # golden-section after. On OMPL.app's Abstract at 128 voxels a golden section in the
    # first pass too cost 16 distances a voxel against the tent's 6, and the shell 1.48 s
    # against 0.90, with as many climbed nodes within 0.5% (Home, bugtrap alike).
    axes = _AXES if central else _AXES[:3]
    probes = clearance((points[:, None, :] + step * axes[None]).reshape(-1, 3)).reshape(len(points), -1)
    if central:
        gradient = (probes[:, :3] - probes[:, 3:]) / (2 * step)
    else:
        gradient = (probes - values[:, None]) / step
    # on a face of its cube a point climbs along the face: the part of the gradient out of it is dropped
    offset = points - centres
    gradient[((offset >= half * (1 - 1e-9)) & (gradient > 0)) | ((offset <= -half * (1 - 1e-9)) & (gradient < 0))] = 0
    norm = np.linalg.norm(gradient, axis=1)
    moving = np.flatnonzero(norm > 1e-3)
    if len(moving) == 0:
        return points, values
    direction = gradient[moving] / norm[moving, None]
    start = points[moving]
    # per axis, how far the point may go along the direction before it leaves the cube
    room = np.where(direction > 0, centres[moving] + half - start, centres[moving] - half - start)
    with np.errstate(divide="ignore", invalid="ignore"):
        reach = np.where(np.abs(direction) > 1e-12, room / direction, np.inf)
    length = np.maximum(reach.min(axis=1), 0.0)
    if central:
        found, best = _golden_line(clearance, start, direction, length, values[moving])
    else:
        found, best = _kink_line(clearance, start, direction, length, values[moving], norm[moving])
    better = best > values[moving]
    points[moving[better]] = found[better]
    values[moving[better]] = best[better]
    return points, values


def _kink_line(
    clearance: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    start: NDArray[np.float64],
    direction: NDArray[np.float64],
    length: NDArray[np.float64],
    here: NDArray[np.float64],
    slope: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The best of four points of ``start + t·direction``, ``0 ≤ t ≤ length`` ((m, 3), (m, 3), (m,)), and its clearance: a gap's middle in two steps.

    Across a gap the clearance along the line rises at ``slope`` (m,) from ``here`` (m,)
    and falls beyond the middle: the far end is asked, then where the rising line meets
    a line falling as steeply through the far end's value, then where the rising line
    meets the falling one through the last two answers. Between two planes it lands on
    the middle; elsewhere the passes after refine it.
    """

    def at(t: NDArray[np.float64]) -> NDArray[np.float64]:
        return clearance(start + t[:, None] * direction)

    far = at(length)
    with np.errstate(divide="ignore", invalid="ignore"):
        first = np.clip((far - here + slope * length) / (2 * slope), 0.0, length)
        value = at(first)
        # past the middle when below the rising line: the falling line through (first, value) and the far end
        falling = np.where(length - first > 0, (value - far) / (length - first), slope)
        falling = np.where(falling > 0, falling, slope)
        second = np.clip((value + falling * first - here) / (slope + falling), 0.0, length)
    second = np.where(value < here + slope * first - 1e-12, second, first)
    second_value = at(second)
    # Strategy: the four (t, clearance) pairs per point, and the best of them
    ts = np.stack([np.zeros(len(start)), length, first, second], axis=1)
    values = np.stack([here, far, value, second_value], axis=1)
    best = np.argmax(values, axis=1)
    rows = np.arange(len(start))
    return start + ts[rows, best][:, None] * direction, values[rows, best]


def _golden_line(
    clearance: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    start: NDArray[np.float64],
    direction: NDArray[np.float64],
    length: NDArray[np.float64],
    here: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The best point seen of a golden-section search of ``start + t·direction``, ``0 ≤ t ≤ length`` ((m, 3), (m, 3), (m,)), and its clearance.

    The far end is asked first (the best point of a gap's middle often lies on the
    cube's face); ``here`` is the clearance at ``start``.
    """

    def at(t: NDArray[np.float64]) -> NDArray[np.float64]:
        return clearance(start + t[:, None] * direction)

    best_t = np.zeros(len(start))
    best = here.copy()

    def seen(t: NDArray[np.float64], value: NDArray[np.float64]) -> None:
        better = value > best
        best_t[better] = t[better]
        best[better] = value[better]

    seen(length, at(length))
    low, high = np.zeros(len(start)), length.copy()
    inner_low, inner_high = high - _GOLDEN * high, low + _GOLDEN * high
    value_low, value_high = at(inner_low), at(inner_high)
    seen(inner_low, value_low)
    seen(inner_high, value_high)
    for _ in range(LINE_STEPS):
        # keep the bracket round the higher inner point; the other inner point of the new
        # bracket is the old one kept, and one new point is asked
        left = value_low > value_high
        high = np.where(left, inner_high, high)
        low = np.where(left, low, inner_low)
        asked = np.where(left, high - _GOLDEN * (high - low), low + _GOLDEN * (high - low))
        value = at(asked)
        seen(asked, value)
        inner_low, inner_high, value_low, value_high = (
            np.where(left, asked, inner_high),
            np.where(left, inner_low, asked),
            np.where(left, value, value_high),
            np.where(left, value_low, value),
        )
    return start + best_t[:, None] * direction, best
