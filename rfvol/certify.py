"""Certification: the one object a plan asks whether a site, a segment or a run keeps its clearance.

The way OMPL's planners ask a state-validity checker, every step of a plan —
attaching the sites, the shortcuts, pulling taut, the report — asks a
:class:`Certifier` built on the scene's fields. It answers from the grid alone
where the grid decides (the clearance at a voxel centre is exact and 1-Lipschitz
around it) and from exact distances elsewhere, and it never calls back into the
planner.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from rfvol.errors import PointBlockedError
from rfvol.field import SceneFields
from rfvol.grid import Grid
from rfvol.segments import segments_are_free
from rfvol.tolerance import TOL

__all__ = ["EXACT_BAND", "Certifier", "KeepsFn"]

KeepsFn = Callable[[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]], NDArray[np.bool_]]
"""``keeps(p, q, level)``: which of the segments ``p[k] → q[k]`` ((n, 3) each) are free for the ball and keep ``F₁ ≥ level[k]``."""

EXACT_BAND = 0.25
"""Segment checks query exact distances where the grid's lower bound of the clearance is less than this many
voxels above the ball's radius. Nearer the radius the grid's balls are small and their bisection costs more than
the queries; above it they cover the segment cheaply. On OMPL.app's scenes at 128 voxels a quarter voxel smoothed
the default paths 4–10% faster than a whole one, and 0 slower again; the paths came out the same."""


class Certifier:
    """Clearance checks of points, sites and segments on one scene's fields.

    Parameters
    ----------
    fields : SceneFields
    grid : Grid
        The fields' grid.
    """

    def __init__(self, fields: SceneFields, grid: Grid) -> None:
        self.fields = fields
        self.grid = grid

    @property
    def distance_error(self) -> float:
        """How far an exact distance may be off: the backends' agreement, at the meshes' own scale (open3d is float32)."""
        return TOL.backend_agreement * self.fields.distance_scale

    @property
    def give_up(self) -> float:
        """The shortest piece a segment check bisects to before it calls the segment blocked."""
        return TOL.segment * self.grid.scale

    def clearance(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """(n,) exact clearance at (n, 3) world points."""
        return self.fields.exact_clearance(points)[0]

    def grid_bounds(self, points: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(n,) lower and upper bounds of the clearance at (n, 3) points from the grid alone: no distance query.

        The grid clearance is exact at voxel centres and the clearance is
        1-Lipschitz, so ``d(c) − |p − c| ≤ d(p) ≤ d(c) + |p − c|`` for the nearest
        centre ``c``, widened by a slack for float32 rounding and the backends' agreement.
        """
        slack = TOL.clearance * self.grid.scale + self.distance_error
        centre, away = self.grid.nearest_values(self.fields.clearance, points)
        away += slack
        return centre - away, centre + away

    def segment_is_free(self, p: NDArray[np.float64], q: NDArray[np.float64], radius: float) -> bool:
        """Whether the (3,) segment ``p → q`` is free for a ball of ``radius`` (one segment of :meth:`segments_are_free`)."""
        return bool(self.segments_are_free(p[None], q[None], np.array([radius]))[0])

    def segments_are_free(
        self, p: NDArray[np.float64], q: NDArray[np.float64], radius: NDArray[np.float64]
    ) -> NDArray[np.bool_]:
        """Which (n, 3) segments ``p → q`` are free for balls of (n,) ``radius``, exact distances queried only where the grid cannot decide.

        The check runs on the grid's lower bound of the clearance wherever that is at
        least ``radius + EXACT_BAND·h`` and on exact distances less their error bound elsewhere:
        both are below the clearance, so a cover by their balls proves the segment
        free (balls that merely touch, as on either side of a sheet crossed square on,
        do not cover), and a sample is called blocked only on an exact value or on a
        grid upper bound already below ``radius`` (no query). (A piece of ``h/2``
        between two samples the grid answers for is covered by them, up to rounding,
        so where the grid answers both ends it costs no bisection.)
        """
        # an exact query less its error is a lower bound. Without it, balls that only touch — a segment
        # crossing a sheet square on — would count as a cover.
        error = self.distance_error
        pitch = self.grid.pitch

        def clearance(points: NDArray[np.float64], ball: NDArray[np.float64]) -> NDArray[np.float64]:
            lower, upper = self.grid_bounds(points)
            values = lower
            blocked = upper < ball
            values[blocked] = upper[blocked]  # below the radius, as the clearance is
            near = (lower < ball + EXACT_BAND * pitch) & ~blocked
            if near.any():
                values[near] = self.clearance(points[near]) - error
            return values

        # the grid alone rejects the segments with a first sample inside the ball, before any query
        return segments_are_free(
            p,
            q,
            radius,
            clearance,
            spacing=pitch / 2,
            give_up=self.give_up,
            upper=lambda points: self.grid_bounds(points)[1],
        )

    def kept_level(self, lam: NDArray[np.float64]) -> Callable[[NDArray[np.float64]], NDArray[np.float64]]:
        """``F₁ / max λ`` at points, for the weights ``lam`` of :meth:`SceneFields.weights_of`: 1-Lipschitz, so covering balls certify it."""
        top = float(lam.max())
        return lambda pts: self.fields.exact_weighted_clearance(pts, lam) / top

    def keeps(self, radius: float, lam: NDArray[np.float64]) -> KeepsFn:
        """Segments free for a ball of ``radius`` that keep ``F₁ ≥ level`` (one level per segment), for the weights ``lam``.

        The level is certified on the 1-Lipschitz ``F₁ / max λ``. With every λ = 1, ``F₁`` is
        the clearance and one check does both.
        """
        top = float(lam.max())
        unweighted = bool(np.all(lam == 1))
        level_at = self.kept_level(lam)
        spacing = self.grid.pitch / 2

        def keeps(p: NDArray[np.float64], q: NDArray[np.float64], level: NDArray[np.float64]) -> NDArray[np.bool_]:
            ball = np.full(len(p), radius)
            if unweighted:
                return self.segments_are_free(p, q, np.maximum(ball, level))
            ok = self.segments_are_free(p, q, ball)
            if ok.any():
                ok[ok] = segments_are_free(
                    p[ok], q[ok], level[ok] / top, lambda pts, _: level_at(pts), spacing=spacing, give_up=self.give_up
                )
            return ok

        return keeps

    def check_sites(self, sites: list[NDArray[np.float64]], names: list[str], radius: float) -> list[float]:
        """The exact clearance of each (3,) site, once each is found to hold the ball.

        Raises
        ------
        PointBlockedError
            The first site closer than ``radius`` (plus the distances' error) to an obstacle or the bounds.
        """
        clearance, nearest = self.fields.exact_clearance(np.array(sites))
        # the segment checks take an exact value as good only to its error: a site closer than that is blocked too
        error = self.distance_error
        for site, name, value, owner in zip(sites, names, clearance, nearest, strict=True):
            if value - error < radius:
                obstacle = self.fields.obstacle_name(int(owner))
                where = f"obstacle {obstacle!r}" if obstacle is not None else "the bounds"
                inside = " (it lies inside the obstacle)" if value < 0 else ""
                within = f", less the distances' error {error:.2g}," if value >= radius else ""
                raise PointBlockedError(
                    f"{name} {site.tolist()} is blocked: its clearance {value:.6g} to {where}{within} is less than "
                    f"the robot radius {radius:.6g}{inside}",
                    parameter=name,
                    value=site.tolist(),
                    clearance=float(value),
                    radius=radius,
                    obstacle=obstacle,
                )
        return [float(v) for v in clearance]
