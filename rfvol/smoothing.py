"""Smoothing: a voxel path made short and straight through certified segments, apart from the search.

As OMPL's ``PathSimplifier`` is apart from its planners, the :class:`PathSimplifier`
takes the voxel path of each leg and the certifier's answers and returns the
smoothed legs: in zone and skeleton modes greedy shortcuts that keep the weighted
clearance the search achieved (up to the clearance cap) and pulling taut where
the path runs wider than the cap, both through segments that stay in the medial
zone (every voxel they pass through is in it, or on the voxel path itself:
:mod:`rfvol.voxel_walk`); in ``shortest`` mode pulling the whole leg taut against
``d ≥ r`` (:func:`rfvol.tighten.tighten`). :func:`join_legs` makes one path of
the legs.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from rfvol.certify import Certifier, KeepsFn
from rfvol.results import Leg
from rfvol.segments import polyline_length
from rfvol.tighten import farthest_jumps, tighten
from rfvol.voxel_walk import segments_within, walked_voxels

__all__ = ["TIGHTEN_PIECE", "ZONE_SWEEPS", "PathSimplifier", "drop_repeats", "join_legs"]

TIGHTEN_PIECE = 4.0
"""Longest piece (voxels) of a ``shortest`` path before it is pulled taut. On OMPL's scenes, pieces of
8 voxels left the paths 0.3–1% longer than 4, and 2 gained under 0.3% more for up to twice the time."""

ZONE_SWEEPS = 2
"""Sweeps of one round (:func:`rfvol.tighten.tighten`) that pull zone and skeleton paths taut where they run
wider than the clearance cap. On OMPL.app's scenes at 128 voxels they shortened the default paths by up to 4%
(Abstract 1.19 → 1.16 of OMPL's ball length, cubicles 1.08 → 1.04; Twistycooler's runs are narrower than its
cap) for 10–50 ms, and lowered no path's minimum clearance; four sweeps gained under 0.3% more for up to
twice the time."""


class PathSimplifier:
    """Shortcuts and pulling taut of voxel paths, certified by a :class:`~rfvol.certify.Certifier`.

    Parameters
    ----------
    certifier : Certifier
    """

    def __init__(self, certifier: Certifier) -> None:
        self.certifier = certifier
        self.pitch = certifier.grid.pitch

    def zone_legs(
        self,
        legs: list[NDArray[np.float64]],
        clearance: list[NDArray[np.float64]],
        bottlenecks: list[float],
        *,
        clearance_cap: float,
        keeps: KeepsFn,
        zone: NDArray[np.bool_] | None = None,
    ) -> list[NDArray[np.float64]]:
        """Zone and skeleton legs: shortcuts keeping each vertex's clearance up to ``clearance_cap`` times the leg's bottleneck, then pulled taut where wider.

        Parameters
        ----------
        legs : list of (m, 3) float64 ndarray
            The voxel paths, sites included.
        clearance : list of (m,) float64 ndarray
            The weighted clearance the search achieved at each vertex.
        bottlenecks : list of float
        clearance_cap : float
        keeps : KeepsFn
            The certifier's check for the plan's ball and weights.
        zone : bool ndarray, optional
            Grid-shaped medial zone: every segment must also pass only through its
            voxels or the leg's own (its ends attach the sites, which may lie outside).
        """
        slack = self.pitch / 8
        out = []
        for p, c, b in zip(legs, clearance, bottlenecks, strict=True):
            leg_keeps = keeps if zone is None else self.within(zone, p, keeps)
            out.append(
                self.pull_wide(
                    self.shortcut(p, np.minimum(c, clearance_cap * b), leg_keeps), clearance_cap * b - slack, leg_keeps
                )
            )
        return out

    def within(self, zone: NDArray[np.bool_], leg: NDArray[np.float64], keeps: KeepsFn) -> KeepsFn:
        """``keeps`` for segments that also pass only through voxels of ``zone`` or of the polyline ``leg``.

        The zone test reads the grid alone, so it runs first and ``keeps`` (exact
        distances) sees only the segments it lets through.
        """
        return self._kept_in(zone, leg, keeps)

    def shortest_legs(
        self, legs: list[NDArray[np.float64]], radius: float, *, within: NDArray[np.bool_] | None = None
    ) -> list[NDArray[np.float64]]:
        """``shortest`` legs: each pulled taut against ``d ≥ radius`` (it shortcuts first), through voxels of ``within`` (or of the leg) if given."""

        def free(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.bool_]:
            return self.certifier.segments_are_free(p, q, np.full(len(p), radius))

        out = []
        for leg in legs:
            check = free if within is None else self._kept_in(within, leg, free)
            out.append(tighten(leg, check, piece=TIGHTEN_PIECE * self.pitch))
        return out

    def _kept_in(
        self, mask: NDArray[np.bool_], leg: NDArray[np.float64], test: Callable[..., NDArray[np.bool_]]
    ) -> Callable[..., NDArray[np.bool_]]:
        """``test(p, q, *per_segment)`` for segments that also pass only through voxels of ``mask`` or of the polyline ``leg`` (the grid test first)."""
        grid = self.certifier.grid
        own = walked_voxels(grid, leg)

        def kept(
            p: NDArray[np.float64], q: NDArray[np.float64], *per_segment: NDArray[np.float64]
        ) -> NDArray[np.bool_]:
            ok = segments_within(grid, mask, own, p, q)
            if ok.any():
                ok[ok] = test(p[ok], q[ok], *(values[ok] for values in per_segment))
            return ok

        return kept

    def shortcut(
        self, points: NDArray[np.float64], clearance: NDArray[np.float64], keeps: KeepsFn
    ) -> NDArray[np.float64]:
        """Greedy string pulling through certified segments.

        The jumps are :func:`rfvol.tighten.farthest_jumps`'s.
        The segment ``i → j`` must be free for the robot's ball and must keep
        ``F₁ ≥ min(clearance[i..j]) − h/8`` (``keeps``): not lower the weighted
        clearance the search achieved there (as capped by the caller) by more than
        an eighth of a voxel, the grid's own resolution of it. The slack matters:
        where the path runs along a plateau of clearance (midway between parallel
        walls) a segment that must keep the plateau's own value is certified only
        by bisecting it to the float32 rounding.
        """
        slack = self.pitch / 8

        def free(i: int, ends: NDArray[np.intp]) -> NDArray[np.bool_]:
            """Which of the segments ``i → j`` (``j ≥ i + 2`` in ``ends``) may replace the path between."""
            p = np.repeat(points[i][None], len(ends), axis=0)
            level = np.minimum.accumulate(clearance[i:])[ends - i] - slack
            return keeps(p, points[ends], level)

        return points[farthest_jumps(len(points), free)]

    def pull_wide(self, points: NDArray[np.float64], level: float, keeps: KeepsFn) -> NDArray[np.float64]:
        """Pull taut (:func:`rfvol.tighten.tighten`) each run of two or more segments that keep ``F₁ ≥ level``, and leave the rest.

        In zone and skeleton modes ``level`` is the clearance cap less ``h/8``: inside
        a run every segment keeps at least what the shortcuts asked of it, so the
        slides may not take the path below the cap. Segments narrower than the cap
        stay as the shortcuts left them.
        """
        if len(points) < 3:
            return points
        wide = keeps(points[:-1], points[1:], np.full(len(points) - 1, level))

        def free(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.bool_]:
            return keeps(p, q, np.full(len(p), level))

        out = [points[:1]]
        k = 0
        while k < len(wide):
            end = k
            while end < len(wide) and wide[end]:
                end += 1
            if end - k >= 2:  # segments k .. end-1: their inner vertices may slide
                run = points[k : end + 1]
                # the shortcuts have just pulled the run through segments at least as loose as these
                out.append(
                    tighten(
                        run, free, piece=TIGHTEN_PIECE * self.pitch, rounds=1, sweeps=ZONE_SWEEPS, shortcut_first=False
                    )[1:]
                )
                k = end
            else:
                out.append(points[k + 1 : k + 2])
                k += 1
        return np.concatenate(out)


def join_legs(
    pieces: list[NDArray[np.float64]], bottlenecks: list[float]
) -> tuple[NDArray[np.float64], tuple[Leg, ...]]:
    """Concatenate per-leg polylines (each leg's first point is the previous leg's last)."""
    pieces = [drop_repeats(p) for p in pieces]
    parts = [pieces[0]]
    legs = []
    first = 0
    for k, piece in enumerate(pieces):
        if k > 0:
            parts.append(piece[1:])
        last = first + len(piece) - 1
        legs.append(
            Leg(
                start=piece[0],
                end=piece[-1],
                first=first,
                last=last,
                length=polyline_length(piece),
                bottleneck=bottlenecks[k],
            )
        )
        first = last
    return np.vstack(parts), tuple(legs)


def drop_repeats(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Remove consecutive duplicate vertices (a site on a voxel centre), keeping both ends."""
    if len(points) < 2:
        return points
    keep = np.concatenate([[True], np.any(np.diff(points, axis=0) != 0, axis=1)])
    keep[-1] = True
    out = points[keep]
    if len(out) >= 2 and np.array_equal(out[-1], out[-2]):
        out = out[:-1]
    return out
