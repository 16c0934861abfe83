"""Compose the pipeline: prepare a scene once, then answer path queries on it.

``Planner(scene)`` computes the per-obstacle distance fields (the expensive,
query-independent part). ``Planner.plan(start, goal, ...)`` then:

1. folds the cached fields into ``F_alpha`` and finds the medial zone;
2. keeps the clearance region of the ball, ``d ≥ r + h·√3/2`` (every
   26-neighbour edge between two such voxels is collision-free);
3. attaches each site (start, via sites, goal) to a region voxel it can reach
   along a certified segment;
4. runs A* (:mod:`rfvol.search`) leg by leg on the voxel graph, with per-voxel cost
   ``c = (1 in the zone, else outside_penalty) · (1 + w · (m*/m)²)`` where
   ``m = F₁ − r`` is the voxel's margin in the weighted clearance
   ``F₁ = min(λ_B d_B, λ_i d_i)`` (the exact clearance when every λ = 1) and
   ``m*`` the leg's bottleneck margin (the widest margin any path can keep) —
   the clearance term keeps the path off the rims of medial sheets (DESIGN §3)
   and, through λ, towards attracting and away from repelling obstacles;
5. shortcuts the voxel path only along segments certified free for the ball
   (exact distances, covering balls) that also keep the weighted clearance
   the search achieved there, up to ``clearance_cap`` times the leg's
   bottleneck (certified on ``F₁ / max λ``, which is 1-Lipschitz), and pulls
   the stretches wider than that cap taut against it; in ``shortest`` mode it
   pulls the whole path taut against ``d ≥ r`` (:func:`rfvol.tighten.tighten`),
   which the voxel centres keep by up to ``h·√3/2`` more than needed;
6. reports length, minimum exact clearance (sampled at ≤ h/4), the fraction
   inside the zone, the legs and timings.

Modes: ``zone`` (default α < 1), ``skeleton`` (α = 1) and ``shortest`` (the
clearance region only: no zone, no clearance term, shortcuts keep ``d ≥ r``).
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rfvol.distance import Backend
from rfvol.errors import InvalidParameterError, NoPathError, PointBlockedError
from rfvol.field import Progress, SceneFields
from rfvol.graph import same_component
from rfvol.grid import DEFAULT_MAX_VOXELS, Grid, index_box
from rfvol.rfunctions import check_alpha
from rfvol.roadmap import Roadmap, build_roadmap
from rfvol.scene import Scene, check_tau
from rfvol.search import BottleneckTree, bottleneck_tree, least_cost_path
from rfvol.segments import polyline_length, sample_polyline, segments_are_free
from rfvol.slices import Slice, check_axis, check_quantity, take_slice
from rfvol.tighten import farthest_jumps, tighten
from rfvol.tolerance import TOL
from rfvol.zones import medial_zone, medial_zone_in

__all__ = [
    "Planner",
    "PlanResult",
    "Leg",
    "Mode",
    "MODES",
    "DEFAULT_OUTSIDE_PENALTY",
    "DEFAULT_CLEARANCE_WEIGHT",
    "DEFAULT_BOTTLENECK_FRACTION",
    "DEFAULT_CLEARANCE_CAP",
]

Mode = Literal["zone", "skeleton", "shortest"]
MODES: tuple[str, ...] = ("zone", "skeleton", "shortest")

DEFAULT_OUTSIDE_PENALTY = 30.0
"""Cost factor of a voxel outside the medial zone (DESIGN §3 prototype)."""

DEFAULT_CLEARANCE_WEIGHT = 1.0
"""Weight ``w`` of the clearance term ``(m*/m)²`` (DESIGN §3: ``1 + (r*/d)²``)."""

DEFAULT_BOTTLENECK_FRACTION = 0.8
"""Share of a leg's bottleneck clearance the search keeps by default: a path never gives up more than a fifth of the widest clearance possible."""

DEFAULT_CLEARANCE_CAP = 1.25
"""The shortcuts keep a zone path's clearance up to this many times its leg's bottleneck, not more.

Clearance beyond the bottleneck raises no path's minimum, only its length. On OMPL.app's scenes at
64 and 128 voxels, 1.25 in the shortcuts alone shortened the default paths by 0.3–4% (Abstract
1.22–1.24 → 1.19–1.20 of OMPL's ball length; with the pulling of :data:`_ZONE_SWEEPS`, 1.16) and
lowered no path's minimum clearance; 1 lowered it by up to 9% (a plateau at the cap is certified
only less ``h/8``), and 1.1 by up to 3%."""

_ATTACH_WINDOW = (1, 2, 4, 8)
"""Half-widths (voxels) of the windows searched, in turn, to attach a site to the region."""

_CACHE_SIZE = 4

_TIGHTEN_PIECE = 4.0
"""Longest piece (voxels) of a ``shortest`` path before it is pulled taut. On OMPL's scenes, pieces of
8 voxels left the paths 0.3–1% longer than 4, and 2 gained under 0.3% more for up to twice the time."""

_EXACT_BAND = 0.25
"""Segment checks query exact distances where the grid's lower bound of the clearance is less than this many
voxels above the ball's radius. Nearer the radius the grid's balls are small and their bisection costs more than
the queries; above it they cover the segment cheaply. On OMPL.app's scenes at 128 voxels a quarter voxel smoothed
the default paths 4–10% faster than a whole one, and 0 slower again; the paths came out the same."""

_ZONE_SWEEPS = 2
"""Sweeps of one round (:func:`rfvol.tighten.tighten`) that pull zone and skeleton paths taut where they run
wider than the clearance cap. On OMPL.app's scenes at 128 voxels they shortened the default paths by up to 4%
(Abstract 1.19 → 1.16 of OMPL's ball length, cubicles 1.08 → 1.04; Twistycooler's runs are narrower than its
cap) for 10–50 ms, and lowered no path's minimum clearance; four sweeps gained under 0.3% more for up to
twice the time."""

_WeightsKey = tuple[tuple[str, float], ...]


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


class _Lru:
    """A small thread-safe least-recently-used cache."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.items: OrderedDict[Hashable, Any] = OrderedDict()
        self.lock = threading.Lock()

    def get(self, key: Hashable, make: Any) -> Any:
        with self.lock:
            if key in self.items:
                self.items.move_to_end(key)
                return self.items[key]
        value = make()
        with self.lock:
            self.items[key] = value
            while len(self.items) > self.size:
                self.items.popitem(last=False)
        return value


@dataclass(frozen=True, eq=False)
class _SearchCosts:
    """Per-voxel cost factors of the search, in two parts: ``c = base + w·m*² · clearance_part``.

    ``floors`` are the parts' minima over the region, so ``floors[0] + w·m*²·floors[1]``
    bounds ``c`` from below (the A* heuristic's scale).
    """

    base: NDArray[np.float32]
    clearance_part: NDArray[np.float32] | None
    floors: tuple[float, float]

    def with_reference(self, weight: float, margin: float) -> tuple[NDArray[np.float32], float]:
        """The cost factor for clearance weight ``w`` and bottleneck margin ``m*``, and its floor."""
        scale = weight * margin * margin
        if self.clearance_part is None or scale == 0:  # no term (and no 0 · inf)
            return self.base, self.floors[0]
        cost = self.base + np.float32(scale) * self.clearance_part
        # the floor of the sum, from the float32 values the search reads (compared as float64: against a
        # float32, the float would be rounded first and could win the tie while above the minimum)
        return cost, min(self.floors[0] + scale * self.floors[1], float(cost.min()))


class Planner:
    """A scene prepared for planning: grid and cached per-obstacle fields.

    Parameters
    ----------
    scene : Scene
    backend : {'auto', 'open3d', 'reference'}
        Distance implementation.
    max_voxels : int
        Voxel limit, checked before any field is allocated.
    progress : callable, optional
        ``progress(fraction, label)`` while the distance fields are computed.
    previous : Planner, optional
        A planner of an earlier version of the scene (same bounds and grid):
        unchanged obstacles keep their distance fields, moved ones keep their
        acceleration structure and are re-queried in their own frame, and a
        change of weight recomputes no distance (see :attr:`SceneFields.provenance`).
        The result equals a planner built from scratch.
    band : float, optional
        With ``previous``: query moved obstacles exactly only near where they
        matter (see :class:`SceneFields`); the clearance stays exact and
        ``F_alpha`` is within about ``(1 − α) / (2·band) · λ_max / λ_i`` of the
        clearance per carried obstacle i.
    """

    def __init__(
        self,
        scene: Scene,
        *,
        backend: Backend = "auto",
        max_voxels: int = DEFAULT_MAX_VOXELS,
        progress: Progress | None = None,
        previous: Planner | None = None,
        band: float | None = None,
    ) -> None:
        started = time.perf_counter()
        self.scene = scene
        self.grid: Grid = scene.grid(max_voxels=max_voxels)
        self.fields: SceneFields = SceneFields(
            self.grid,
            scene.obstacles,
            backend=backend,
            progress=progress,
            previous=previous.fields if previous is not None else None,
            band=band,
        )
        self.build_seconds = time.perf_counter() - started
        self._fields = _Lru(_CACHE_SIZE)
        self._zones = _Lru(_CACHE_SIZE)
        self._costs = _Lru(2)
        # the last leg's cost factor: a new 8 MB array at 2M voxels for every plan cost more than making it,
        # as the search reads it at random and fresh pages made its time vary by a third from plan to plan
        self._sums = _Lru(1)
        self._trees = _Lru(2)
        # the index box recomputed when the previous version's caches were carried over (None: nothing was)
        self.changed_box: tuple[slice, ...] | None = None
        if previous is not None and previous.grid.same_as(self.grid):
            self._inherit(previous)

    # ----------------------------------------------------------------- caches
    def _inherit(self, previous: Planner) -> None:
        """Carry the previous version's cached fields and zones over, recomputed only where they can differ.

        ``F_alpha`` folds the same terms in the same order at every voxel, so where
        no obstacle's distance changed it is the previous value bit for bit; the
        zone's stencil reaches one voxel further. With the same obstacles and
        weights, both are recomputed over the index box of the voxels whose
        distances changed (for a move with a band, the box the obstacle's old and
        new places reach; for the zone, that box grown by one voxel) and copied
        elsewhere: identical to computing them anew.
        Adding or removing an obstacle, or a new weight, changes ``F_alpha``
        everywhere (a little), so nothing is carried then.
        """
        old, new = previous.fields, self.fields
        if old.ids != new.ids or previous.scene.boundary_weight != self.scene.boundary_weight:
            return
        if any(old.obstacles[oid].weight != new.obstacles[oid].weight for oid in new.ids):
            return
        changed = np.zeros(self.grid.shape, dtype=bool)
        for oid in new.ids:
            before, after = old.distances[oid], new.distances[oid]
            if before is not after:  # unchanged obstacles share their array
                changed |= before != after
        box = index_box(changed, margin=0)
        # a zone voxel reads F at its six neighbours: one voxel more of the zone can change
        zone_box = index_box(changed, margin=1)
        self.changed_box = box
        with previous._fields.lock:
            fields = dict(previous._fields.items)
        with previous._zones.lock:
            zones = dict(previous._zones.items)
        carried: dict[Any, NDArray[np.float32]] = {}
        for key, value in fields.items():
            alpha, weights = cast(tuple[float, _WeightsKey], key)  # the keys of field()
            if box is not None:
                value = value.copy()
                value[box] = new.combined(alpha=alpha, weights=dict(weights), boundary_weight=self.scene.boundary_weight, box=box)
            carried[key] = value
        for key, value in carried.items():
            self._fields.items[key] = value
        for key, mask in zones.items():
            alpha, tau, weights = cast(tuple[float, float, _WeightsKey], key)  # the keys of zone()
            if (alpha, weights) not in carried:
                continue
            if zone_box is not None:
                mask = mask.copy()
                mask[zone_box] = medial_zone_in(carried[(alpha, weights)], zone_box, pitch=self.grid.pitch, tau=tau)
            self._zones.items[key] = mask

    def _weights_key(self, weights: Mapping[str, float] | None) -> _WeightsKey:
        return tuple(sorted((str(k), float(v)) for k, v in (weights or {}).items()))

    def field(self, *, alpha: float, weights: Mapping[str, float] | None = None) -> NDArray[np.float32]:
        """``F_alpha`` for these settings (cached)."""
        key = (alpha, self._weights_key(weights))
        return self._fields.get(
            key,
            lambda: self.fields.combined(alpha=alpha, weights=weights, boundary_weight=self.scene.boundary_weight),
        )

    def zone(self, *, alpha: float, tau: float, weights: Mapping[str, float] | None = None) -> NDArray[np.bool_]:
        """Medial-zone mask for these settings (cached)."""
        key = (alpha, tau, self._weights_key(weights))
        return self._zones.get(
            key, lambda: medial_zone(self.field(alpha=alpha, weights=weights), pitch=self.grid.pitch, tau=tau)
        )

    def region(self, radius: float) -> NDArray[np.bool_]:
        """Voxels a ball of ``radius`` may use: ``d ≥ r + h·√3/2``."""
        return self.fields.clearance >= radius + self.grid.pitch * math.sqrt(3) / 2

    def roadmap(self, *, tau: float | None = None, weights: Mapping[str, float] | None = None) -> Roadmap:
        """The skeleton graph (paper §2.3): the α = 1 zone thinned and segmented into branches."""
        tau = check_tau(self.scene.tau if tau is None else tau)
        weights = dict(weights or {})
        skeleton = self.zone(alpha=1.0, tau=tau, weights=weights) & self.region(0.0)
        terms = [self.scene.boundary_weight * self.fields.boundary]
        terms += [weights.get(oid, o.weight) * self.fields.distances[oid] for oid, o in self.fields.obstacles.items()]
        return build_roadmap(
            skeleton,
            grid=self.grid,
            weighted=terms,
            labels=["bounds", *self.fields.ids],
            clearance=self.fields.clearance,
        )

    def slice(
        self,
        quantity: str = "field",
        *,
        axis: str = "z",
        index: int | None = None,
        alpha: float | None = None,
        tau: float | None = None,
    ) -> Slice:
        """One layer of ``F_alpha`` (``'field'``), the exact clearance or the zone mask.

        Parameters
        ----------
        quantity : {'field', 'clearance', 'zone'}
        axis : {'x', 'y', 'z'}
        index : int, optional
            Layer along ``axis`` (default the middle one).
        alpha, tau : float, optional
            Zone settings (default the scene's); ignored for the clearance.
        """
        alpha = check_alpha(self.scene.alpha if alpha is None else alpha)
        tau = check_tau(self.scene.tau if tau is None else tau)
        check_quantity(quantity)
        layer = self.grid.shape[check_axis(axis)] // 2 if index is None else index
        volume: NDArray[Any]
        if quantity == "field":
            volume = self.field(alpha=alpha)
        elif quantity == "clearance":
            volume = self.fields.clearance
        else:
            volume = self.zone(alpha=alpha, tau=tau) & self.region(0.0)
        return take_slice(volume, self.grid, quantity=quantity, axis=axis, index=layer)

    # ------------------------------------------------------------------ plan
    def plan(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        *,
        via: Sequence[ArrayLike] = (),
        radius: float = 0.0,
        mode: str = "zone",
        alpha: float | None = None,
        tau: float | None = None,
        weights: Mapping[str, float] | None = None,
        outside_penalty: float = DEFAULT_OUTSIDE_PENALTY,
        clearance_weight: float = DEFAULT_CLEARANCE_WEIGHT,
        bottleneck_fraction: float = DEFAULT_BOTTLENECK_FRACTION,
        suboptimality: float = 0.0,
        clearance_cap: float = DEFAULT_CLEARANCE_CAP,
        smooth: bool = True,
    ) -> PlanResult:
        """Plan a collision-free path for a ball of ``radius`` from ``start`` to ``goal``.

        Parameters
        ----------
        start, goal : (3,) array_like
        via : sequence of (3,) array_like
            Sites to visit, in order.
        radius : float
            Ball radius ``r >= 0`` (0: a point robot).
        mode : {'zone', 'skeleton', 'shortest'}
        alpha : float, optional
            R-function parameter (zone mode; default the scene's). Skeleton mode uses 1.
        tau : float, optional
            Zone threshold (default the scene's).
        weights : mapping of obstacle id to λ, optional
            Per-obstacle weight overrides.
        outside_penalty : float
            Cost factor outside the zone (``>= 1``).
        clearance_weight : float
            Weight of the clearance term (``>= 0``; 0 turns it off).
        bottleneck_fraction : float
            With the clearance term, search only the voxels whose weighted clearance
            keeps this fraction of the leg's bottleneck (the widest clearance a voxel
            path between its ends can keep; ``0 <= f <= 1``; 0: all of the clearance
            region). The ends are joined at ``f = 1`` already, so the search always
            succeeds inside; the shortcuts may give up ``h/8`` of it.
        suboptimality : float
            ``>= 0``: each leg's voxel path may cost up to ``1 + suboptimality``
            times the least cost (weighted A*), for a search of far fewer voxels.
        clearance_cap : float
            ``>= 1`` (zone and skeleton modes): the shortcuts keep the weighted clearance
            the voxel path had, up to ``clearance_cap`` times the leg's bottleneck. Where
            the path runs wider than that, it is pulled taut down to the cap. (Without the
            clearance term the bottleneck is the voxel path's narrowest clearance.)
        smooth : bool
            Shortcut the voxel path and pull it taut (in zone and skeleton modes, only
            where it runs wider than the clearance cap).

        Returns
        -------
        PlanResult

        Raises
        ------
        PointOutsideBoundsError, PointBlockedError, NoPathError, InvalidParameterError
        """
        timings: dict[str, float] = {}
        clock = time.perf_counter()

        def lap(stage: str) -> None:
            nonlocal clock
            now = time.perf_counter()
            timings[stage] = timings.get(stage, 0.0) + now - clock
            clock = now

        begun = clock
        if mode not in MODES:
            raise InvalidParameterError(f"mode must be one of {list(MODES)}, got {mode!r}", parameter="mode", value=mode)
        radius = _check_nonnegative(radius, "radius")
        outside_penalty = _check_nonnegative(outside_penalty, "outside_penalty")
        if outside_penalty < 1:
            raise InvalidParameterError(
                f"outside_penalty must be >= 1, got {outside_penalty!r}", parameter="outside_penalty", value=outside_penalty
            )
        clearance_weight = _check_nonnegative(clearance_weight, "clearance_weight")
        bottleneck_fraction = _check_nonnegative(bottleneck_fraction, "bottleneck_fraction")
        suboptimality = _check_nonnegative(suboptimality, "suboptimality")
        clearance_cap = _check_nonnegative(clearance_cap, "clearance_cap", low=1.0)
        if bottleneck_fraction > 1:
            raise InvalidParameterError(
                f"bottleneck_fraction must be <= 1, got {bottleneck_fraction!r}", parameter="bottleneck_fraction", value=bottleneck_fraction
            )
        alpha = 1.0 if mode == "skeleton" else check_alpha(self.scene.alpha if alpha is None else alpha)
        tau = check_tau(self.scene.tau if tau is None else tau)
        if weights is not None and not isinstance(weights, Mapping):
            raise InvalidParameterError(f"weights must map obstacle ids to λ, got {weights!r}", parameter="weights", value=weights)
        if not isinstance(via, Sequence) or isinstance(via, str):
            raise InvalidParameterError(f"via must be a list of points, got {via!r}", parameter="via", value=via)
        names = ["start", *[f"via[{k}]" for k in range(len(via))], "goal"]
        sites = [self.grid.require_inside(p, parameter=n) for p, n in zip([start, *via, goal], names, strict=True)]
        site_clearance = self._check_sites(sites, names, radius)
        lap("validate")

        zone = None if mode == "shortest" else self.zone(alpha=alpha, tau=tau, weights=weights)
        lap("zone")
        region = self.region(radius)
        use_clearance = mode != "shortest" and clearance_weight > 0
        weighted = self._weighted(weights)
        key = (radius, mode, alpha, tau, self._weights_key(weights), outside_penalty, use_clearance)
        costs = self._costs.get(
            key, lambda: self._search_costs(region, zone, weighted if use_clearance else None, radius, outside_penalty)
        )
        lap("costs")

        attach = [self._attach(site, name, clr, radius, region) for site, name, clr in zip(sites, names, site_clearance, strict=True)]
        lap("attach")

        lam = self.fields.weights_of(weights, self.scene.boundary_weight)
        clearance_fn = self._clearance_fn()
        keep_fn = self._keep_fn(lam)
        raw_legs: list[NDArray[np.float64]] = []
        raw_clearance: list[NDArray[np.float64]] = []
        bottlenecks: list[float] = []
        for leg in range(len(sites) - 1):
            a_ijk, b_ijk = attach[leg], attach[leg + 1]
            margin = 0.0
            if use_clearance:
                bottleneck = max(self._bottlenecks(radius, weights, weighted, region)(a_ijk, b_ijk), radius)
                margin = bottleneck - radius
            lap("bottleneck")
            cost, floor = self._sums.get((key, clearance_weight, margin), partial(costs.with_reference, clearance_weight, margin))
            found = None
            if margin > 0 and bottleneck_fraction > 0:
                # the voxels that keep the fraction of the bottleneck still join the ends
                wide = region & (weighted >= np.float32(bottleneck_fraction * bottleneck))
                wide[a_ijk] = wide[b_ijk] = True
                found = least_cost_path(wide, cost, a_ijk, b_ijk, pitch=self.grid.pitch, cost_floor=floor, suboptimality=suboptimality)
            if found is None:
                found = least_cost_path(region, cost, a_ijk, b_ijk, pitch=self.grid.pitch, cost_floor=floor, suboptimality=suboptimality)
            lap("search")
            if found is None:
                raise self._no_path(leg, names, region, a_ijk, b_ijk, radius)
            centres = self.grid.centres(found.ijk)
            voxel_clear = weighted[tuple(found.ijk.T)].astype(np.float64)
            raw_legs.append(np.vstack([sites[leg], centres, sites[leg + 1]]))
            site_keep = keep_fn(np.array([sites[leg], sites[leg + 1]])) * lam.max()
            raw_clearance.append(np.concatenate([[site_keep[0]], voxel_clear, [site_keep[1]]]))
            if not use_clearance:
                bottleneck = float(voxel_clear.min()) if len(voxel_clear) else radius
            bottlenecks.append(float(bottleneck))

        smoothed = raw_legs
        if smooth and mode != "shortest":
            keeps = self._keeps_fn(radius, keep_fn, float(lam.max()), bool(np.all(lam == 1)))
            slack = self.grid.pitch / 8
            smoothed = [
                self._pull_wide(self._shortcut(p, np.minimum(c, clearance_cap * b), keeps), clearance_cap * b - slack, keeps)
                for p, c, b in zip(raw_legs, raw_clearance, bottlenecks, strict=True)
            ]
        elif smooth:

            def free(p: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.bool_]:
                return self._segments_are_free(p, q, np.full(len(p), radius))

            smoothed = [tighten(p, free, piece=_TIGHTEN_PIECE * self.grid.pitch) for p in raw_legs]  # it shortcuts first
        lap("smooth")

        path, legs = _join_legs(smoothed, bottlenecks)
        voxel_path = _join_legs(raw_legs, bottlenecks)[0]
        samples = sample_polyline(path, self.grid.pitch / 4)
        min_clearance = float(clearance_fn(samples).min())
        report_zone = zone if zone is not None else self.zone(alpha=self.scene.alpha, tau=tau, weights=weights)
        in_zone = report_zone[tuple(self.grid.index_of(samples).T)]
        lap("report")
        timings["total"] = time.perf_counter() - begun
        return PlanResult(
            path=path,
            voxel_path=voxel_path,
            length=polyline_length(path),
            min_clearance=min_clearance,
            zone_fraction=float(in_zone.mean()),
            legs=legs,
            timings=timings,
            mode=mode,
            alpha=alpha,
            tau=tau,
            radius=radius,
            pitch=self.grid.pitch,
            shape=self.grid.shape,
            settings={
                "outside_penalty": outside_penalty,
                "clearance_weight": clearance_weight,
                "bottleneck_fraction": bottleneck_fraction,
                "suboptimality": suboptimality,
                "clearance_cap": clearance_cap,
                "smooth": smooth,
                "weights": dict(self._weights_key(weights)),
            },
        )

    # --------------------------------------------------------------- helpers
    def _clearance_fn(self) -> Any:
        return lambda pts: self.fields.exact_clearance(pts)[0]

    @property
    def _distance_error(self) -> float:
        """How far an exact distance may be off: the backends' agreement, at the meshes' own scale (open3d is float32)."""
        return TOL.backend_agreement * self.fields.distance_scale

    def _grid_bounds_fn(self) -> Any:
        """Lower and upper bounds of the clearance at points from the grid alone: no distance query.

        The grid clearance is exact at voxel centres and the clearance is
        1-Lipschitz, so ``d(c) − |p − c| ≤ d(p) ≤ d(c) + |p − c|`` for the nearest
        centre ``c``, widened by a slack for float32 rounding and the backends' agreement.
        """
        slack = TOL.clearance * self.grid.scale + self._distance_error
        clearance = self.fields.clearance

        def bounds(points: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
            centre, away = self.grid.nearest_values(clearance, points)
            away += slack
            return centre - away, centre + away

        return bounds

    def _segment_is_free(self, p: NDArray[np.float64], q: NDArray[np.float64], radius: float) -> bool:
        """One segment of :meth:`_segments_are_free`."""
        return bool(self._segments_are_free(p[None], q[None], np.array([radius]))[0])

    def _segments_are_free(self, p: NDArray[np.float64], q: NDArray[np.float64], radius: NDArray[np.float64]) -> NDArray[np.bool_]:
        """:func:`segments_are_free` with exact distances queried only where the grid cannot decide.

        The check runs on the grid's lower bound of the clearance wherever that is at
        least ``radius + _EXACT_BAND·h`` and on exact distances less their error bound elsewhere:
        both are below the clearance, so a cover by their balls proves the segment
        free (balls that merely touch, as on either side of a sheet crossed square on,
        do not cover), and a sample is called blocked only on an exact value or on a
        grid upper bound already below ``radius`` (no query). (A piece of ``h/2``
        between two samples the grid answers for is covered by them, up to rounding,
        so where the grid answers both ends it costs no bisection.)
        """
        bounds = self._grid_bounds_fn()
        exact = self._clearance_fn()
        # an exact query less its error is a lower bound. Without it, balls that only touch — a segment
        # crossing a sheet square on — would count as a cover.
        error = self._distance_error
        pitch = self.grid.pitch

        def clearance(points: NDArray[np.float64], ball: NDArray[np.float64]) -> NDArray[np.float64]:
            lower, upper = bounds(points)
            values = lower
            blocked = upper < ball
            values[blocked] = upper[blocked]  # below the radius, as the clearance is
            near = (lower < ball + _EXACT_BAND * pitch) & ~blocked
            if near.any():
                values[near] = exact(points[near]) - error
            return values

        # the grid alone rejects the segments with a first sample inside the ball, before any query
        return segments_are_free(
            p, q, radius, clearance, spacing=pitch / 2, give_up=self._give_up(), upper=lambda points: bounds(points)[1]
        )

    def _keep_fn(self, lam: NDArray[np.float64]) -> Any:
        """``F₁ / max λ`` at points: 1-Lipschitz, so covering balls certify it."""
        top = float(lam.max())
        return lambda pts: self.fields.exact_weighted_clearance(pts, lam) / top

    def _bottlenecks(
        self, radius: float, weights: Mapping[str, float] | None, weighted: NDArray[np.float32], region: NDArray[np.bool_]
    ) -> BottleneckTree:
        """The widest-path answers of ``F₁`` over the ball's region (cached: one pass answers every leg and query)."""
        return self._trees.get((radius, self._weights_key(weights)), lambda: bottleneck_tree(weighted, region))  # type: ignore[no-any-return]

    def _weighted(self, weights: Mapping[str, float] | None) -> NDArray[np.float32]:
        """``F₁ = min(λ_B d_B, λ_i d_i)`` on the grid (cached with the fields)."""
        return self.field(alpha=1.0, weights=weights)

    def _check_sites(self, sites: list[NDArray[np.float64]], names: list[str], radius: float) -> list[float]:
        clearance, nearest = self.fields.exact_clearance(np.array(sites))
        # the segment checks take an exact value as good only to its error: a site closer than that is blocked too
        error = self._distance_error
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

    def _attach(
        self,
        site: NDArray[np.float64],
        name: str,
        clearance: float,
        radius: float,
        region: NDArray[np.bool_],
    ) -> tuple[int, int, int]:
        """The nearest region voxel that ``site`` reaches along a certified segment."""
        centre = self.grid.index_of(site)[0]
        shape = np.asarray(self.grid.shape)
        tried = 0
        for half in _ATTACH_WINDOW:
            lo = np.maximum(centre - half, 0)
            hi = np.minimum(centre + half + 1, shape)
            window = region[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]
            ijk = np.argwhere(window) + lo
            if len(ijk) == 0:
                continue
            points = self.grid.centres(ijk)
            order = np.argsort(np.linalg.norm(points - site, axis=1))
            for k in order[:64]:
                tried += 1
                if self._segment_is_free(site, points[k], radius):
                    x, y, z = ijk[k]
                    return int(x), int(y), int(z)
        raise PointBlockedError(
            f"{name} {site.tolist()} has clearance {clearance:.6g} (radius {radius:.6g}) but reaches no grid voxel "
            f"with clearance ≥ r + h·√3/2 = {radius + self.grid.pitch * math.sqrt(3) / 2:.6g} within "
            f"{_ATTACH_WINDOW[-1]} voxels ({tried} tried); use a finer resolution",
            parameter=name,
            value=site.tolist(),
            clearance=clearance,
            radius=radius,
            obstacle=None,
        )

    def _give_up(self) -> float:
        return TOL.segment * self.grid.scale

    def _search_costs(
        self,
        region: NDArray[np.bool_],
        zone: NDArray[np.bool_] | None,
        weighted: NDArray[np.float32] | None,
        radius: float,
        outside_penalty: float,
    ) -> _SearchCosts:
        # float32, as the fields: the search reads them as they are (4 bytes a voxel each)
        one, penalty = np.float32(1.0), np.float32(outside_penalty)
        base = np.ones(self.grid.shape, dtype=np.float32) if zone is None else np.where(zone, one, penalty)
        if not region.any():
            return _SearchCosts(base=base, clearance_part=None, floors=(1.0, 0.0))
        part = None
        floors = (float(base[region].min()), 0.0)
        if weighted is not None:
            # the margin is floored at a quarter voxel: a repelling λ < 1 can put F₁ below r
            margin = np.maximum(weighted - np.float32(radius), np.float32(self.grid.pitch / 4))
            part = base / (margin * margin)
            floors = (floors[0], float(part[region].min()))
        return _SearchCosts(base=base, clearance_part=part, floors=floors)

    def _no_path(
        self,
        leg: int,
        names: list[str],
        region: NDArray[np.bool_],
        a: tuple[int, ...],
        b: tuple[int, ...],
        radius: float,
    ) -> NoPathError:
        separated = not same_component(region, a, b)  # type: ignore[arg-type]
        point_region = self.region(0.0)
        hint = ""
        if radius > 0 and same_component(point_region, a, b):  # type: ignore[arg-type]
            hint = "; a point robot (radius 0) could pass, so the passage is narrower than the ball"
        reason = "lie in different free components of the clearance region" if separated else "are not connected"
        return NoPathError(
            f"no path on leg {leg} ({names[leg]} → {names[leg + 1]}) for radius {radius:.6g}: "
            f"they {reason} at pitch {self.grid.pitch:.6g}{hint}",
            leg=leg,
            separated=separated,
        )

    def _keeps_fn(self, radius: float, keep_fn: Any, top: float, unweighted: bool) -> Any:
        """``keeps(p, q, level)``: which segments are free for a ball of ``radius`` and keep ``F₁ ≥ level`` (one level per segment).

        The level is certified on the 1-Lipschitz ``F₁ / top``. With every λ = 1, ``F₁`` is
        the clearance and one check does both.
        """
        give_up = self._give_up()
        spacing = self.grid.pitch / 2

        def keeps(p: NDArray[np.float64], q: NDArray[np.float64], level: NDArray[np.float64]) -> NDArray[np.bool_]:
            ball = np.full(len(p), radius)
            if unweighted:
                return self._segments_are_free(p, q, np.maximum(ball, level))
            ok = self._segments_are_free(p, q, ball)
            if ok.any():
                ok[ok] = segments_are_free(p[ok], q[ok], level[ok] / top, lambda pts, _: keep_fn(pts), spacing=spacing, give_up=give_up)
            return ok

        return keeps

    def _shortcut(self, points: NDArray[np.float64], clearance: NDArray[np.float64], keeps: Any) -> NDArray[np.float64]:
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
        slack = self.grid.pitch / 8

        def free(i: int, ends: NDArray[np.intp]) -> NDArray[np.bool_]:
            """Which of the segments ``i → j`` (``j ≥ i + 2`` in ``ends``) may replace the path between."""
            p = np.repeat(points[i][None], len(ends), axis=0)
            level = np.minimum.accumulate(clearance[i:])[ends - i] - slack
            return keeps(p, points[ends], level)  # type: ignore[no-any-return]

        return points[farthest_jumps(len(points), free)]

    def _pull_wide(self, points: NDArray[np.float64], level: float, keeps: Any) -> NDArray[np.float64]:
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
            return keeps(p, q, np.full(len(p), level))  # type: ignore[no-any-return]

        out = [points[:1]]
        k = 0
        while k < len(wide):
            end = k
            while end < len(wide) and wide[end]:
                end += 1
            if end - k >= 2:  # segments k .. end-1: their inner vertices may slide
                run = points[k : end + 1]
                # the shortcuts have just pulled the run through segments at least as loose as these
                out.append(tighten(run, free, piece=_TIGHTEN_PIECE * self.grid.pitch, rounds=1, sweeps=_ZONE_SWEEPS, shortcut_first=False)[1:])
                k = end
            else:
                out.append(points[k + 1 : k + 2])
                k += 1
        return np.concatenate(out)


def _check_nonnegative(value: Any, name: str, *, low: float = 0.0) -> float:
    """``value`` as a float, if it is a finite number ``>= low`` (not a bool); else an error naming ``name``."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not math.isfinite(number) or number < low:
        raise InvalidParameterError(f"{name} must be a finite number >= {low:g}, got {value!r}", parameter=name, value=value)
    return number


def _join_legs(pieces: list[NDArray[np.float64]], bottlenecks: list[float]) -> tuple[NDArray[np.float64], tuple[Leg, ...]]:
    """Concatenate per-leg polylines (each leg's first point is the previous leg's last)."""
    pieces = [_drop_repeats(p) for p in pieces]
    parts = [pieces[0]]
    legs = []
    first = 0
    for k, piece in enumerate(pieces):
        if k > 0:
            parts.append(piece[1:])
        last = first + len(piece) - 1
        legs.append(
            Leg(start=piece[0], end=piece[-1], first=first, last=last, length=polyline_length(piece), bottleneck=bottlenecks[k])
        )
        first = last
    return np.vstack(parts), tuple(legs)


def _drop_repeats(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Remove consecutive duplicate vertices (a site on a voxel centre), keeping both ends."""
    if len(points) < 2:
        return points
    keep = np.concatenate([[True], np.any(np.diff(points, axis=0) != 0, axis=1)])
    keep[-1] = True
    out = points[keep]
    if len(out) >= 2 and np.array_equal(out[-1], out[-2]):
        out = out[:-1]
    return out
