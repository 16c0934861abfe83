"""Numerical tolerances used across rfvol, in one immutable object.

Lengths are relative to the scene size (the diagonal of the planning bounds)
unless a name says otherwise, so the same settings work for scenes in metres
or in millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["TOL", "Tolerance"]


@dataclass(frozen=True)
class Tolerance:
    """Tolerances, documented once.

    Attributes
    ----------
    face_area : float
        Triangles whose area is below ``face_area * scale**2`` are dropped before
        point-to-triangle distances (they would divide by zero).
    rigid : float
        Largest entry of ``R.T @ R - I`` for a transform still called rigid.
    segment : float
        A segment check gives up (calls the segment blocked) when an uncovered
        piece is shorter than ``segment * scale``: the ball would have to pass a
        gap thinner than that.
    clearance : float
        Slack, relative to the scene size, allowed when a shortcut must keep the
        clearance the search achieved (absorbs float32 rounding of the field).
    backend_agreement : float
        The reference and the fast distance agree to ``backend_agreement * scale``.
    """

    face_area: float = 1e-14
    rigid: float = 1e-6
    segment: float = 1e-7
    clearance: float = 1e-6
    backend_agreement: float = 1e-6


TOL = Tolerance()
