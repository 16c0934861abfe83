"""What a plan returns: the path, its legs, its measures and the settings used (immutable).

:class:`PlanResult` is what :meth:`rfvol.Planner.plan` answers; :meth:`PlanResult.as_dict`
is its JSON form, the body the service stores and the command line prints.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Leg", "PlanResult"]


@dataclass(frozen=True, eq=False)
class Leg:
    """One leg of a plan, between consecutive sites.

    Attributes
    ----------
    start, end : (3,) float64 ndarray
        The leg's sites.
    first, last : int
        Indices of the leg's ends in :attr:`PlanResult.path`.
    length : float
    bottleneck : float
        Widest weighted clearance any voxel path along this leg can keep (its bottleneck, on the grid).
        Without the clearance term (``shortest`` mode, ``clearance_weight=0``) the search does not
        look for it: then it is the voxel path's own narrowest weighted clearance.
    """

    start: NDArray[np.float64]
    end: NDArray[np.float64]
    first: int
    last: int
    length: float
    bottleneck: float


@dataclass(frozen=True, eq=False)
class PlanResult:
    """The answer to a path query (immutable).

    Attributes
    ----------
    path : (k, 3) float64 ndarray
        Smoothed path from start to goal through the via sites.
    voxel_path : (m, 3) float64 ndarray
        The raw search path: the sites and the voxel centres between them.
    length : float
        Length of ``path``.
    min_clearance : float
        Minimum exact clearance along ``path``, sampled at ≤ h/4 on every segment.
    zone_fraction : float
        Fraction of those samples inside the medial zone.
    legs : tuple of Leg
    timings : mapping of str to float
        Seconds per stage.
    mode, alpha, tau, radius : the settings used.
    pitch : float
    shape : tuple of int
    """

    path: NDArray[np.float64]
    voxel_path: NDArray[np.float64]
    length: float
    min_clearance: float
    zone_fraction: float
    legs: tuple[Leg, ...]
    timings: Mapping[str, float]
    mode: str
    alpha: float
    tau: float
    radius: float
    pitch: float
    shape: tuple[int, int, int]
    settings: Mapping[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dict (lists and floats only)."""
        return {
            "path": self.path.tolist(),
            "voxel_path": self.voxel_path.tolist(),
            "length": self.length,
            "min_clearance": self.min_clearance,
            "zone_fraction": self.zone_fraction,
            "legs": [
                {
                    "start": leg.start.tolist(),
                    "end": leg.end.tolist(),
                    "first": leg.first,
                    "last": leg.last,
                    "length": leg.length,
                    "bottleneck": leg.bottleneck,
                }
                for leg in self.legs
            ],
            "timings": dict(self.timings),
            "mode": self.mode,
            "alpha": self.alpha,
            "tau": self.tau,
            "radius": self.radius,
            "pitch": self.pitch,
            "shape": list(self.shape),
            "settings": dict(self.settings),
        }
