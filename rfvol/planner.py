"""Compose the pipeline: prepare a scene once, then answer path queries on it.

``Planner(scene)`` computes the per-obstacle distance fields (the expensive,
query-independent part). ``Planner.plan(start, goal, ...)`` then:

1. folds the cached fields into ``F_alpha`` and finds the medial zone;
2. keeps the clearance region of the ball, ``d ≥ r + h·√3/2`` (every
   26-neighbour edge between two such voxels is collision-free), and in the
   gaps the shell, nodes that keep ``d ≥ r + h/8`` (voxel centres, or points
   their clearance climbs to inside the voxel), whose edges are certified lazily
   as the searches meet them (:mod:`rfvol.shell`; ``certified_shell``);
3. attaches each site (start, via sites, goal) to a region voxel it can reach
   along a certified segment;
4. runs A* (:mod:`rfvol.search`) leg by leg on the voxel graph, with per-voxel cost
   ``c = (1 in the zone, else outside_penalty) · (1 + w · (m*/m)²)`` where
   ``m = F₁ − r`` is the voxel's margin in the weighted clearance
   ``F₁ = min(λ_B d_B, λ_i d_i)`` (the exact clearance when every λ = 1) and
   ``m*`` the leg's bottleneck margin (the widest margin any path can keep) —
   the clearance term keeps the path off the rims of medial sheets (docs/design.md §3)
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

import dataclasses
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any, Generic, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from rfvol.alternatives import Alternative, branch_graph
from rfvol.bottleneck import BottleneckTree, bottleneck_tree, joined_above
from rfvol.certify import Certifier
from rfvol.costs import SearchCosts, search_costs
from rfvol.distance import Backend
from rfvol.errors import InvalidParameterError, NoPathError, PointBlockedError
from rfvol.field import DEFAULT_BAND, Progress, SceneFields, check_band
from rfvol.graph import same_component
from rfvol.grid import DEFAULT_MAX_VOXELS, Grid
from rfvol.options import MODES, Mode, PlanOptions, Weights, weights_key
from rfvol.results import Leg, PlanResult
from rfvol.rfunctions import check_alpha
from rfvol.roadmap import Roadmap, build_roadmap
from rfvol.scene import Scene, check_tau
from rfvol.search import COARSE_VOXELS, CoarseGrid, SearchResult, SearchWorkspaces, least_cost_path
from rfvol.segments import polyline_length, sample_polyline
from rfvol.shell import ShellEdges, lazy_least_cost_path, shell_floor, shell_margin
from rfvol.slices import Slice, check_axis, check_quantity, take_slice
from rfvol.smoothing import PathSimplifier, join_legs
from rfvol.topology import betti, curve_skeleton, thin
from rfvol.voxel_walk import walked_voxels
from rfvol.zones import FAMILY_LADDER, medial_zone

__all__ = [
    "CORRIDOR_VOXELS",
    "MAX_ALTERNATIVES",
    "MODES",
    "Alternative",
    "Leg",
    "Mode",
    "PlanOptions",
    "PlanResult",
    "Planner",
    "PlannerCaches",
]


def _plan_options(options: PlanOptions | None, keywords: Mapping[str, Any]) -> PlanOptions:
    """The options of a plan, given whole or by keyword (not both); a point robot plans without the shell (docs/method.md, step 4)."""
    if options is not None and keywords:
        raise InvalidParameterError(
            f"give options or keywords, not both (got {sorted(keywords)})", parameter="options", value=sorted(keywords)
        )
    opts = options if options is not None else PlanOptions(**keywords)
    if opts.radius == 0 and opts.certified_shell:
        opts = dataclasses.replace(opts, certified_shell=False)
    return opts


def _kept_to(zone: NDArray[np.bool_] | None, within: NDArray[np.bool_] | None) -> NDArray[np.bool_] | None:
    """The mask the smoothing keeps to: the zone, the corridor, both, or neither."""
    if within is None:
        return zone
    return within if zone is None else zone & within


class _ShellGaveUp(Exception):
    """A leg's lazy search ran out of rounds (:data:`rfvol.shell.LAZY_ROUNDS`): the plan is made again without the shell."""


_ATTACH_WINDOW = (1, 2, 4, 8)
"""Half-widths (voxels) of the windows searched, in turn, to attach a site to the region."""

_CACHE_SIZE = 4

MAX_ALTERNATIVES = 8
"""The most alternatives one request may ask for."""
CORRIDOR_VOXELS = 3
"""How far (voxels, per axis) an alternative's corridor reaches round its route where its retraction set would hold a loop."""

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")

FieldKey = tuple[float, Weights]
"""``(α, weights)`` of an ``F_alpha``."""
ZoneKey = tuple[float, float, Weights]
"""``(α, τ, weights)`` of a zone."""
CostKey = tuple[float, str, float, float, Weights, float, bool, bool, bool]
"""``(radius, mode, α, τ, weights, outside_penalty, clearance term on, topology kept, shell used)`` of the search's cost parts."""
SumKey = tuple[CostKey, float, float]
"""A cost key with the clearance weight and the leg's bottleneck margin: one leg's cost factor."""
CoarseKey = tuple[SumKey, float | None]
"""A leg's cost key with its region's bottleneck fraction (``None``: the whole region): the bricks of a leg."""
TreeKey = tuple[float, Weights, bool]
"""``(radius, weights, shell used)`` of a bottleneck tree."""
JoinedKey = tuple[TreeKey, tuple[int, int, int], tuple[int, int, int]]
"""A bottleneck tree's key with a leg's two end voxels."""


class Lru(Generic[K, V]):
    """A small thread-safe least-recently-used cache.

    Parameters
    ----------
    size : int
        Entries kept.
    """

    def __init__(self, size: int) -> None:
        self.size = size
        self._items: OrderedDict[K, V] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: K, make: Callable[[], V]) -> V:
        """The value under ``key``, made by ``make()`` and kept if absent."""
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key]
        value = make()
        self.put(key, value)
        return value

    def peek(self, key: K) -> V | None:
        """The value under ``key`` if kept (it becomes the most recent), else None; nothing is made."""
        with self._lock:
            if key not in self._items:
                return None
            self._items.move_to_end(key)
            return self._items[key]

    def put(self, key: K, value: V) -> None:
        """Keep ``value`` under ``key`` (the oldest entries beyond ``size`` go)."""
        with self._lock:
            self._items[key] = value
            while len(self._items) > self.size:
                self._items.popitem(last=False)

    def items(self) -> list[tuple[K, V]]:
        """A snapshot of the entries, oldest first."""
        with self._lock:
            return list(self._items.items())


@dataclass(eq=False)
class PlannerCaches:
    """What a planner keeps between plans, by typed key (every entry depends only on its key and the fields).

    Attributes
    ----------
    fields : Lru of FieldKey to (grid) float32 ndarray
        ``F_alpha``.
    kept : Lru of FieldKey to (grid) float32 ndarray
        The folds of the kept terms ``F_alpha`` is made from (:meth:`SceneFields.kept_fold`):
        what a later version of the scene folds anew only where its obstacles changed.
    zones : Lru of ZoneKey to (grid) bool ndarray
    costs : Lru of CostKey to SearchCosts
    sums : Lru of SumKey to (cost factor, its floor)
        The last leg's cost factor: a new 8 MB array at 2M voxels for every plan cost more
        than making it, as the search reads it at random and fresh pages made its time vary
        by a third from plan to plan.
    trees : Lru of TreeKey to BottleneckTree
    joined : Lru of JoinedKey to float
        The legs whose ends were joined at the lower of their own values
        (:func:`rfvol.bottleneck.joined_above`), with that value: their bottleneck,
        known again without searching the grid (where the ends' search gives up, a
        labelling of it: 0.25 s at 16.8M voxels).
    coarse : Lru of CoarseKey to CoarseGrid
        On grids searched coarse to fine, the bricks of the last legs' regions (the whole
        region, and its voxels that keep the bottleneck fraction) and cost factors: two
        per leg, four kept (a plan of more legs makes those of its first legs again).
    shells : Lru of float to ShellEdges
        By radius, the ball's region with its shell, and the shell edges certified and found blocked (:mod:`rfvol.shell`).
    """

    fields: Lru[FieldKey, NDArray[np.float32]] = field(default_factory=lambda: Lru(_CACHE_SIZE))
    kept: Lru[FieldKey, NDArray[np.float32]] = field(default_factory=lambda: Lru(_CACHE_SIZE))
    zones: Lru[ZoneKey, NDArray[np.bool_]] = field(default_factory=lambda: Lru(_CACHE_SIZE))
    family: Lru[ZoneKey, NDArray[np.bool_]] = field(default_factory=lambda: Lru(len(FAMILY_LADDER) + _CACHE_SIZE))
    costs: Lru[CostKey, SearchCosts] = field(default_factory=lambda: Lru(2))
    sums: Lru[SumKey, tuple[NDArray[np.float32], float]] = field(default_factory=lambda: Lru(1))
    trees: Lru[TreeKey, BottleneckTree] = field(default_factory=lambda: Lru(2))
    joined: Lru[JoinedKey, float] = field(default_factory=lambda: Lru(16))
    coarse: Lru[CoarseKey, CoarseGrid] = field(default_factory=lambda: Lru(4))
    shells: Lru[float, ShellEdges] = field(default_factory=lambda: Lru(2))

    def carried(self, old: SceneFields, new: SceneFields, *, boundary_weight: tuple[float, float]) -> PlannerCaches:
        """These caches (of fields ``old``) for fields ``new`` of the next version on the same grid, where they still hold.

        With the same obstacles, none moved, and the same weights, every voxel's terms
        are the previous ones bit for bit, so ``F_alpha`` and the zones are carried
        whole. When obstacles moved, came or went (the others' weights the same), the
        folds of the kept terms are carried and folded anew only in the blocks where a
        kept term may have changed (:meth:`SceneFields.changed_blocks`); ``F_alpha``
        follows from them and the far sums, which the fields update by the changed
        terms alone (:mod:`rfvol.far_field`), and the zones from ``F_alpha``. Each equals
        a fresh build's bit for bit.

        Parameters
        ----------
        old, new : SceneFields
        boundary_weight : (float, float)
            λ of the bounds in the old and the new version.
        """
        caches = PlannerCaches()
        if boundary_weight[0] != boundary_weight[1] or new.boundary is not old.boundary:
            return caches  # (the fields were made afresh: another band or bounds mode)
        if any(old.obstacles[oid].weight != new.obstacles[oid].weight for oid in set(old.ids) & set(new.ids)):
            return caches
        if old.ids == new.ids and all(new.provenance[oid] == "reused" for oid in new.ids):
            # the same obstacles, unmoved: the same exact blocks and values (SceneFields.updated), so the same fields
            for key, value in self.fields.items():
                caches.fields.put(key, value)
            for key, kept in self.kept.items():
                caches.kept.put(key, kept)
            for zkey, mask in self.zones.items():
                caches.zones.put(zkey, mask)
            for zkey, mask in self.family.items():
                caches.family.put(zkey, mask)
            return caches
        changed = new.changed_blocks(old)
        for key, kept in self.kept.items():
            (alpha, weights) = key
            if not set(dict(weights)) <= set(new.ids):
                continue
            refolded = new.refold(kept, changed, alpha=alpha, weights=dict(weights), boundary_weight=boundary_weight[1])
            caches.kept.put(key, refolded)
        return caches


class Planner:
    """A scene prepared for planning: grid, per-obstacle fields and the caches of its plans.

    ``Planner`` composes the steps, each of its own module: the fields
    (:class:`~rfvol.field.SceneFields`), the zone (:mod:`rfvol.zones`), the search
    (:mod:`rfvol.search`, :mod:`rfvol.bottleneck`), certification
    (:class:`~rfvol.certify.Certifier`) and smoothing (:class:`~rfvol.smoothing.PathSimplifier`).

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
        A planner of an earlier version of the scene: on the same grid and band,
        unchanged obstacles keep their exact blocks, moved ones keep their
        acceleration structure and are re-queried in their own frame, a change
        of weight recomputes no distance (see :meth:`SceneFields.updated`), and
        the cached fields and zones are carried over where they still hold, the
        folds of ``F_alpha`` folded anew only near what changed
        (:meth:`PlannerCaches.carried`). The result equals a planner built from scratch.
    band : float or None
        Each obstacle's distance is kept only where it may be below ``band`` times
        the clearance of everything else, exact within ``DEFAULT_EXACT_BAND`` times and
        smooth (within 3.35 voxels of exact) farther (see :class:`SceneFields`;
        default ``DEFAULT_BAND``); the clearance is exact everywhere and ``F_alpha``
        is within about ``(1 − α) / (2·t) · λ_max / λ_i`` of the clearance per
        obstacle not exact at a voxel, ``t`` the band or ``DEFAULT_EXACT_BAND`` (docs/design.md §1.12).
        ``None``: every obstacle exact at every voxel.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Where the build's distance queries are computed — the blocks' centres and
        the exact blocks (:mod:`rfvol.block_jobs`; the same values bit for bit);
        ``None``: here, on the kernels' threads.
    fallback : bool
        With an executor that fails mid-build, compute its remaining jobs and later
        rounds here (with a warning) instead of raising.
    coarse_from : int
        Grids of at least this many voxels are searched coarse to fine (over bricks
        of 2³ voxels first, then in a corridor around that path: ``coarse`` of
        :func:`rfvol.search.least_cost_path`); default ``COARSE_VOXELS`` (8M).

    Attributes
    ----------
    fields : SceneFields
        The per-obstacle distance fields.
    certifier : Certifier
    simplifier : PathSimplifier
    caches : PlannerCaches
    workspaces : SearchWorkspaces
        The search's per-voxel arrays, kept between plans.
    """

    def __init__(
        self,
        scene: Scene,
        *,
        backend: Backend = "auto",
        max_voxels: int = DEFAULT_MAX_VOXELS,
        progress: Progress | None = None,
        previous: Planner | None = None,
        band: float | None = DEFAULT_BAND,
        executor: Any = None,
        fallback: bool = True,
        coarse_from: int = COARSE_VOXELS,
    ) -> None:
        started = time.perf_counter()
        if isinstance(coarse_from, bool) or not isinstance(coarse_from, (int, np.integer)) or coarse_from < 1:
            raise InvalidParameterError(
                f"coarse_from must be an integer >= 1, got {coarse_from!r}", parameter="coarse_from", value=coarse_from
            )
        self.coarse_from: int = int(coarse_from)
        band = check_band(band)
        self.scene = scene
        self.grid: Grid = scene.grid(max_voxels=max_voxels)
        self.fields: SceneFields
        if previous is not None and previous.fields.band == band and previous.fields.bounds_mode == scene.bounds_mode:
            self.fields = previous.fields.updated(
                self.grid, scene.obstacles, backend=backend, progress=progress, executor=executor, fallback=fallback
            )
        else:
            self.fields = SceneFields(
                self.grid,
                scene.obstacles,
                backend=backend,
                progress=progress,
                band=band,
                executor=executor,
                fallback=fallback,
                bounds_mode=scene.bounds_mode,
            )
        self.build_seconds = time.perf_counter() - started
        self.certifier = Certifier(self.fields, self.grid)
        self.simplifier = PathSimplifier(self.certifier)
        self.workspaces = SearchWorkspaces(kept=3)  # a fine and a brick workspace per plan, and one spare
        self.caches = PlannerCaches()
        if previous is not None and previous.grid.same_as(self.grid):
            self.caches = previous.caches.carried(
                previous.fields,
                self.fields,
                boundary_weight=(previous.scene.boundary_weight, scene.boundary_weight),
            )

    # ----------------------------------------------------------------- fields
    def combined_field(
        self, *, alpha: float, weights: Mapping[str, float] | Weights | None = None
    ) -> NDArray[np.float32]:
        """``F_alpha`` for these settings (cached)."""
        key = weights_key(weights)
        overrides, boundary = dict(key), self.scene.boundary_weight

        def make() -> NDArray[np.float32]:
            kept = self.caches.kept.get(
                (alpha, key),
                lambda: self.fields.kept_fold(alpha=alpha, weights=overrides, boundary_weight=boundary),
            )
            return self.fields.with_far(kept, alpha=alpha, weights=overrides, boundary_weight=boundary)

        return self.caches.fields.get((alpha, key), make)

    def zone(
        self, *, alpha: float, tau: float, weights: Mapping[str, float] | Weights | None = None
    ) -> NDArray[np.bool_]:
        """Medial-zone mask for these settings (cached)."""
        key = weights_key(weights)
        return self.caches.zones.get(
            (alpha, tau, key),
            lambda: medial_zone(self.combined_field(alpha=alpha, weights=key), pitch=self.grid.pitch, tau=tau),
        )

    def family_zone(
        self, *, alpha: float, tau: float, weights: Mapping[str, float] | Weights | None = None
    ) -> NDArray[np.bool_]:
        """The zone of the nested, topology-safe family (cached): free space thinned down to the zones from α = 1 to ``alpha``.

        Down a ladder of α from 1 (:data:`rfvol.zones.FAMILY_LADDER`, then ``alpha``),
        each member is the free space (clearance > 0) thinned, lowest clearance first,
        keeping every voxel of its own α's zone and of the member before it
        (:func:`rfvol.topology.thin`): so the ladder's members are nested, the one for
        ``alpha`` holds every ladder member above it, each holds its zone, and each has
        the free space's components, loops and cavities. (Two α between the same two
        steps of the ladder are each built from the step above, not from each other.)
        """
        key = weights_key(weights)
        cached = self.caches.family.peek((alpha, tau, key))
        if cached is not None:
            return cached
        free = self.fields.clearance > 0
        member = np.zeros(self.grid.shape, dtype=bool)
        for a in [a for a in FAMILY_LADDER if a > alpha] + [alpha]:

            def make(a: float = a, kept: NDArray[np.bool_] = member) -> NDArray[np.bool_]:
                protected = (self.zone(alpha=a, tau=tau, weights=key) | kept) & free
                return thin(free, protected, self.fields.clearance)

            member = self.caches.family.get((a, tau, key), make)
        return member

    def region(self, radius: float) -> NDArray[np.bool_]:
        """Voxels whose every edge is free for a ball of ``radius``: ``d ≥ r + h·√3/2``."""
        return self.fields.clearance >= radius + shell_margin(self.grid.pitch)

    def ball_region(self, radius: float, *, shell: bool) -> NDArray[np.bool_]:
        """Voxels a ball of ``radius`` may use: with the ``shell``, :meth:`region` and the shell in its gaps (:class:`~rfvol.shell.ShellEdges`), else :meth:`region`."""
        return self.shell_edges(radius).region if shell else self.region(radius)

    def shell_edges(self, radius: float) -> ShellEdges:
        """The shell of a ball of ``radius``: its region and the edges certified so far (cached)."""
        return self.caches.shells.get(radius, partial(ShellEdges, self.certifier, radius))

    def roadmap(self, *, tau: float | None = None, weights: Mapping[str, float] | None = None) -> Roadmap:
        """The skeleton graph (paper §2.3, Fig. 6), with the free space's loops: junctions, ends and the branches between.

        The free space (``d ≥ h·√3/2``) is thinned to a curve skeleton that keeps its
        components and loops (:func:`rfvol.topology.curve_skeleton`, lowest clearance
        first), holding the ends of the α = 1 zone's widest spanning forest
        (:func:`rfvol.roadmap.build_roadmap`, its short spurs pruned) so the branches out
        to the medial axis's ends stay; its branches make the graph
        (:meth:`rfvol.alternatives.BranchGraph.roadmap`): a way round either side of an
        obstacle is two branches of it.
        """
        tau = check_tau(self.scene.tau if tau is None else tau)
        weights = dict(weights or {})
        free = self.region(0.0)
        weighted_at, labels = self._weighted_at(weights)
        forest = build_roadmap(
            self.zone(alpha=1.0, tau=tau, weights=weights) & free,
            grid=self.grid,
            weighted_at=weighted_at,
            labels=labels,
            clearance=self.fields.clearance,
        )
        kept = np.zeros(self.grid.shape, dtype=bool)
        ends = [data["position"] for _, data in forest.graph.nodes(data=True) if data["kind"] == "end"]
        if ends:
            kept[tuple(self.grid.index_of(np.array(ends)).T)] = True
        skeleton = curve_skeleton(free, kept & free, self.fields.clearance)
        branches = branch_graph(
            skeleton, grid=self.grid, clearance=self.fields.clearance, weighted_at=weighted_at, labels=labels
        )
        return branches.roadmap()

    def _weighted_at(
        self, weights: Mapping[str, float]
    ) -> tuple[Callable[[NDArray[np.intp]], NDArray[np.float64]], list[str]]:
        """``weighted_at(ijk)``: the (1 + obstacles, n) ``λ_k d_k`` at voxels (n, 3), the boundary first, then each obstacle by id; and the rows' labels."""
        lam = self.fields.weights_of(dict(weights), self.scene.boundary_weight)

        def weighted_at(ijk: NDArray[np.intp]) -> NDArray[np.float64]:
            rows = [self.fields.boundary[tuple(ijk.T)]] + [f.at(ijk) for f in self.fields.fields.values()]
            return lam[:, None] * np.stack(rows).astype(np.float64)

        return weighted_at, ["bounds", *self.fields.ids]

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
            volume = self.combined_field(alpha=alpha)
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
        options: PlanOptions | None = None,
        **keywords: Any,
    ) -> PlanResult:
        """Plan a collision-free path for a ball from ``start`` to ``goal`` through the ``via`` sites.

        Parameters
        ----------
        start, goal : (3,) array_like
        via : sequence of (3,) array_like
            Sites to visit, in order.
        options : PlanOptions, optional
            Every other setting (radius, mode, α, τ, weights, ...); see :class:`PlanOptions`.
        **keywords
            Instead of ``options``: its fields by name (``radius=0.2, mode="shortest"``).

        Returns
        -------
        PlanResult

        Raises
        ------
        PointOutsideBoundsError, PointBlockedError, NoPathError, InvalidParameterError
        """
        return self._plan_or_without_shell(start, goal, via, _plan_options(options, keywords), time.perf_counter())

    def _plan_or_without_shell(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        via: Sequence[ArrayLike],
        opts: PlanOptions,
        begun: float,
        within: NDArray[np.bool_] | None = None,
    ) -> PlanResult:
        """:meth:`_plan`, made again without the shell where a leg's lazy search finds no path whose shell edges hold in its rounds."""
        try:
            return self._plan(start, goal, via, opts, begun, within)
        except _ShellGaveUp:
            return self._plan(start, goal, via, dataclasses.replace(opts, certified_shell=False), begun, within)

    def _plan(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        via: Sequence[ArrayLike],
        opts: PlanOptions,
        begun: float,
        within: NDArray[np.bool_] | None = None,
    ) -> PlanResult:
        """:meth:`plan` with its options made; ``begun`` is when the call began (its total time counts from there).

        ``within``: a grid mask the path must keep to — its voxel path, and every
        shortcut and slide of the smoothing (a corridor of :meth:`alternatives`).
        """
        timings: dict[str, float] = {}
        clock = time.perf_counter()

        def lap(stage: str) -> None:
            nonlocal clock
            now = time.perf_counter()
            timings[stage] = timings.get(stage, 0.0) + now - clock
            clock = now

        mode, radius, weights, shell = opts.mode, opts.radius, opts.weights, opts.certified_shell
        alpha = 1.0 if mode == "skeleton" else check_alpha(self.scene.alpha if opts.alpha is None else opts.alpha)
        tau = check_tau(self.scene.tau if opts.tau is None else opts.tau)
        if not isinstance(via, Sequence) or isinstance(via, str):
            raise InvalidParameterError(f"via must be a list of points, got {via!r}", parameter="via", value=via)
        names = ["start", *[f"via[{k}]" for k in range(len(via))], "goal"]
        sites = [self.grid.require_inside(p, parameter=n) for p, n in zip([start, *via, goal], names, strict=True)]
        site_clearance = self.certifier.check_sites(sites, names, radius)
        lap("validate")

        zone_of = self.family_zone if opts.keep_topology and mode != "shortest" else self.zone
        zone = None if mode == "shortest" else zone_of(alpha=alpha, tau=tau, weights=weights)
        lap("zone")
        full = self.ball_region(radius, shell=shell)
        region = full if within is None else full & within
        edges = self.shell_edges(radius) if shell else None
        use_clearance = mode != "shortest" and opts.clearance_weight > 0
        lam = self.fields.weights_of(dict(weights), self.scene.boundary_weight)
        weighted = self._weighted(weights) if edges is None else edges.lifted(self._weighted(weights), lam)
        # the zone is the family's member where the topology is kept: another zone, other costs
        topology = opts.keep_topology and mode != "shortest"
        key: CostKey = (radius, mode, alpha, tau, weights, opts.outside_penalty, use_clearance, topology, shell)
        costs = self.caches.costs.get(
            key,
            lambda: search_costs(
                full,
                zone,
                weighted if use_clearance else None,
                radius=radius,
                outside_penalty=opts.outside_penalty,
                pitch=self.grid.pitch,
            ),
        )
        lap("costs")

        attach = [
            self._attach(site, name, clr, radius, region, edges)
            for site, name, clr in zip(sites, names, site_clearance, strict=True)
        ]
        lap("attach")

        keep_level = self.certifier.kept_level(lam)
        raw_legs: list[NDArray[np.float64]] = []
        raw_clearance: list[NDArray[np.float64]] = []
        bottlenecks: list[float] = []
        for leg in range(len(sites) - 1):
            a_ijk, b_ijk = attach[leg], attach[leg + 1]
            margin = 0.0
            if use_clearance:
                bottleneck = max(self._bottleneck(radius, weights, shell, weighted, full, a_ijk, b_ijk), radius)
                margin = bottleneck - radius
            lap("bottleneck")
            sum_key: SumKey = (key, opts.clearance_weight, margin)
            cost, floor = self.caches.sums.get(sum_key, partial(costs.with_reference, opts.clearance_weight, margin))
            search = partial(
                self._search,
                edges,
                cost=cost,
                source=a_ijk,
                target=b_ijk,
                pitch=self.grid.pitch,
                cost_floor=floor,
                suboptimality=opts.suboptimality,
                workspaces=self.workspaces,
            )
            found = None
            if margin > 0 and opts.bottleneck_fraction > 0:
                # the voxels that keep the fraction of the bottleneck still join the ends
                wide = region & (weighted >= np.float32(opts.bottleneck_fraction * bottleneck))
                # the ends vary by leg: not in the bricks; a corridor's are its own (not cached)
                coarse = self._bricks(sum_key, opts.bottleneck_fraction, wide, cost, cached=within is None)
                wide[a_ijk] = wide[b_ijk] = True
                found = search(wide, coarse=coarse)
            if found is None:
                found = search(region, coarse=self._bricks(sum_key, None, region, cost, cached=within is None))
            lap("search")
            if found is None:
                raise self._no_path(leg, names, region, a_ijk, b_ijk, radius)
            nodes = self.grid.centres(found.ijk) if edges is None else edges.points(found.ijk)
            voxel_clear = weighted[tuple(found.ijk.T)].astype(np.float64)
            raw_legs.append(np.vstack([sites[leg], nodes, sites[leg + 1]]))
            site_keep = keep_level(np.array([sites[leg], sites[leg + 1]])) * lam.max()
            raw_clearance.append(np.concatenate([[site_keep[0]], voxel_clear, [site_keep[1]]]))
            if not use_clearance:
                bottleneck = float(voxel_clear.min()) if len(voxel_clear) else radius
            bottlenecks.append(float(bottleneck))

        smoothed = raw_legs
        if opts.smooth and mode != "shortest":
            keeps = self.certifier.keeps(radius, lam)
            smoothed = self.simplifier.zone_legs(
                raw_legs,
                raw_clearance,
                bottlenecks,
                clearance_cap=opts.clearance_cap,
                keeps=keeps,
                zone=_kept_to(zone if opts.stay_in_zone else None, within),
            )
        elif opts.smooth:
            smoothed = self.simplifier.shortest_legs(raw_legs, radius, within=within)
        lap("smooth")

        path, legs = join_legs(smoothed, bottlenecks)
        voxel_path = join_legs(raw_legs, bottlenecks)[0]
        samples = sample_polyline(path, self.grid.pitch / 4)
        min_clearance = float(self.certifier.clearance(samples).min())
        report_zone = zone if zone is not None else zone_of(alpha=self.scene.alpha, tau=tau, weights=weights)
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
            settings=opts.settings(),
        )

    def alternatives(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        count: int,
        *,
        options: PlanOptions | None = None,
        **keywords: Any,
    ) -> list[Alternative]:
        """Up to ``count`` certified paths from ``start`` to ``goal``, each in a homotopy class of its own, shortest first.

        The ball's region (with its shell, as :meth:`plan` uses it) is thinned to a
        curve skeleton that keeps its loops, with the two ends kept
        (:func:`rfvol.topology.curve_skeleton`); its branches make a graph meant to have
        the free space's loops (:mod:`rfvol.alternatives`), whose shortest simple routes
        are the candidate classes. Each is planned as :meth:`plan` would,
        inside its corridor (the region that retracts onto the route,
        :meth:`_corridor`), the smoothing kept to the corridor too, so the path stays
        in its route's class; :meth:`plan`'s own path stands for the route whose
        corridor holds it. A route whose corridor holds no path is left out, and so is a
        path that a corridor found before holds without a new loop (:meth:`_holds_no_new_loop`).

        Parameters
        ----------
        start, goal : (3,) array_like
        count : int
            ``1 <= count <= MAX_ALTERNATIVES``.
        options, **keywords
            As for :meth:`plan`.

        Returns
        -------
        list of Alternative
            At least one, ordered by length.

        Raises
        ------
        PointOutsideBoundsError, PointBlockedError, NoPathError, InvalidParameterError
        """
        begun = time.perf_counter()
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 1 <= count <= MAX_ALTERNATIVES:
            raise InvalidParameterError(
                f"alternatives must be an integer from 1 to {MAX_ALTERNATIVES}, got {count!r}",
                parameter="alternatives",
                value=count,
            )
        opts = _plan_options(options, keywords)
        sites = [self.grid.require_inside(p, parameter=n) for p, n in ((start, "start"), (goal, "goal"))]
        clearances = self.certifier.check_sites(sites, ["start", "goal"], opts.radius)
        region = self.ball_region(opts.radius, shell=opts.certified_shell)
        edges = self.shell_edges(opts.radius) if opts.certified_shell else None
        ends = [
            self._attach(site, name, clr, opts.radius, region, edges)
            for site, name, clr in zip(sites, ["start", "goal"], clearances, strict=True)
        ]
        kept = np.zeros(self.grid.shape, dtype=bool)
        for end in ends:
            kept[end] = True
        skeleton = curve_skeleton(region, kept, self.fields.clearance)
        source, target = (int(np.ravel_multi_index(end, self.grid.shape)) for end in ends)
        weighted_at, labels = self._weighted_at(dict(opts.weights))
        branches = branch_graph(
            skeleton,
            grid=self.grid,
            clearance=self.fields.clearance,
            weighted_at=weighted_at,
            labels=labels,
            sites=(source, target),
        )
        found: list[Alternative] = []
        nearest = self._nearest_skeleton_voxel(skeleton)
        # the plan's own path, as plan() gives it, stands for the class of the route whose corridor holds it
        own: PlanResult | None = None
        try:
            own = self._plan_or_without_shell(start, goal, (), opts, begun)
        except NoPathError:
            pass
        walked = walked_voxels(self.grid, own.path) if own is not None else None
        spurs = sorted(branches.off_loops())
        corridors: list[NDArray[np.bool_]] = []
        # twice the routes asked for: where the roadmap keeps a loop the free space lacks, two routes may share a class
        for route in branches.routes(source, target, 2 * count):
            if len(found) == count:
                break
            # the route's branches and every branch on no loop: the set retracts onto the route still
            corridor = self._corridor(
                branches.voxels(route),
                branches.voxels(spurs),
                ends,
                nearest,
                region,
            )
            if corridor is None:
                continue
            if own is not None and walked is not None and self._holds_no_new_loop(corridor, walked):
                result, own = own, None  # corridors of two classes cannot both hold one path
            else:
                try:  # each result's timings are its own plan's; without the shell, the corridor's core voxels
                    result = self._plan_or_without_shell(start, goal, (), opts, time.perf_counter(), corridor)
                except (NoPathError, PointBlockedError):
                    continue
            path_voxels = walked_voxels(self.grid, result.path)
            if any(self._holds_no_new_loop(earlier, path_voxels) for earlier in corridors):
                continue  # in the class of one found already
            corridors.append(corridor)
            found.append(Alternative(result, tuple(route), branches.passes(route)))
        if not found:
            raise NoPathError(
                f"no path from start to goal for radius {opts.radius:.6g}: they are not joined in the roadmap of "
                f"the clearance region at pitch {self.grid.pitch:.6g}",
                leg=0,
                separated=True,
            )
        return sorted(found, key=lambda alternative: alternative.result.length)

    # --------------------------------------------------------------- helpers
    def _nearest_skeleton_voxel(self, skeleton: NDArray[np.bool_]) -> NDArray[np.intp]:
        """(grid) the flat index of the skeleton voxel nearest each voxel (Euclidean)."""
        indices = ndimage.distance_transform_edt(~skeleton, return_distances=False, return_indices=True)
        return np.asarray(np.ravel_multi_index(tuple(indices), self.grid.shape), dtype=np.intp)

    def _corridor(
        self,
        route: NDArray[np.intp],
        spurs: NDArray[np.intp],
        ends: Sequence[tuple[int, int, int]],
        nearest: NDArray[np.intp],
        region: NDArray[np.bool_],
    ) -> NDArray[np.bool_] | None:
        """The voxels of ``region`` a route's path may use: those nearest its skeleton voxels or its ``spurs``', if that holds no loop.

        That is the free space that retracts onto the route and the branches on no
        loop: the full width of its passages, and the dead ends beside them. Where a
        thin obstacle lets the nearest skeleton voxel lie across it, that set may close
        a loop; then the region within :data:`CORRIDOR_VOXELS` of the route is used
        instead (in both, the 26-component that holds the route). None where neither
        holds both ends without a loop: the route is not tried.
        """
        cube = np.ones((3, 3, 3), dtype=bool)
        tube = np.zeros(self.grid.shape, dtype=bool)
        tube[tuple(route.T)] = True
        for end in ends:
            tube[end] = True
        owners = tube.copy()
        owners[tuple(spurs.T)] = True
        flat = np.ravel_multi_index(tuple(np.argwhere(owners).T), self.grid.shape)
        narrow = ndimage.binary_dilation(tube, structure=cube, iterations=CORRIDOR_VOXELS) & region
        for corridor in (region & (np.isin(nearest, flat) | narrow), narrow):
            labels, _ = ndimage.label(corridor, structure=cube)
            kept = labels == labels[ends[0]]
            if labels[ends[0]] and labels[ends[0]] == labels[ends[1]] and betti(kept)[1] == 0:
                return kept
        return None

    @staticmethod
    def _holds_no_new_loop(corridor: NDArray[np.bool_], walked: NDArray[np.int64]) -> bool:
        """Whether a path through the voxels ``walked`` (flat) is in the class of a corridor's route: with them, the corridor has no loop.

        Both paths join the same ends inside the union, which then holds no loop
        between them.
        """
        union = corridor.copy()
        union.reshape(-1)[walked] = True
        return betti(union)[1] == 0

    def _search(self, edges: ShellEdges | None, region: NDArray[np.bool_], **arguments: Any) -> SearchResult | None:
        """:func:`least_cost_path` in ``region``; with a shell's ``edges``, lazily, through certified shell edges only.

        Raises
        ------
        _ShellGaveUp
            The lazy search found no path whose shell edges hold in its rounds.
        """
        if edges is None:
            return least_cost_path(region, **arguments)
        outcome = lazy_least_cost_path(lambda cut: least_cost_path(region, blocked=cut, **arguments), edges)
        if not outcome.complete:
            raise _ShellGaveUp
        return outcome.found

    def _bottleneck(
        self,
        radius: float,
        weights: Weights,
        shell: bool,
        weighted: NDArray[np.float32],
        region: NDArray[np.bool_],
        source: tuple[int, int, int],
        target: tuple[int, int, int],
    ) -> float:
        """A leg's widest-path value of ``F₁`` over the ball's region: at most its ends' own values.

        Where the ends are joined through voxels that keep the lower of their own values
        (:func:`~rfvol.bottleneck.joined_above`, a search of those voxels from both ends), that
        value is the answer, kept for the same leg again; otherwise the merge tree
        answers (cached: one pass answers every leg and query). Both give the same
        value, so the plan does not depend on which did.

        With the shell, ``weighted`` holds the climbed nodes' own values
        (:meth:`~rfvol.shell.ShellEdges.lifted`) and both read every edge of its voxels
        as free, so the answer bounds the certified graph's from above (a search kept to
        the voxels above a share of it may then fail, and the whole region is searched).
        """
        key = (radius, weights, shell)
        known = self.caches.joined.peek((key, source, target))
        if known is not None:
            return known
        if self.caches.trees.peek(key) is None and region[source] and region[target]:
            ends = float(min(weighted[source], weighted[target]))
            if joined_above(weighted, region, source, target, ends):
                self.caches.joined.put((key, source, target), ends)
                return ends
        return self.caches.trees.get(key, lambda: bottleneck_tree(weighted, region))(source, target)

    def _weighted(self, weights: Weights) -> NDArray[np.float32]:
        """``F₁ = min(λ_B d_B, λ_i d_i)`` on the grid (cached with the fields)."""
        return self.combined_field(alpha=1.0, weights=weights)

    def _attach(
        self,
        site: NDArray[np.float64],
        name: str,
        clearance: float,
        radius: float,
        region: NDArray[np.bool_],
        edges: ShellEdges | None,
    ) -> tuple[int, int, int]:
        """The nearest voxel of the ball's ``region`` whose node ``site`` reaches along a certified segment (with a shell's ``edges``: its nodes' points, else the centres)."""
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
            points = self.grid.centres(ijk) if edges is None else edges.points(ijk)
            order = np.argsort(np.linalg.norm(points - site, axis=1))
            for k in order[:64]:
                tried += 1
                if self.certifier.segment_is_free(site, points[k], radius):
                    x, y, z = ijk[k]
                    return int(x), int(y), int(z)
        level = (
            f"r + h/8 = {radius + shell_floor(self.grid.pitch):.6g}"
            if edges is not None
            else f"r + h·√3/2 = {radius + shell_margin(self.grid.pitch):.6g}"
        )
        raise PointBlockedError(
            f"{name} {site.tolist()} has clearance {clearance:.6g} (radius {radius:.6g}) but reaches no grid voxel "
            f"with clearance ≥ {level} within {_ATTACH_WINDOW[-1]} voxels ({tried} tried); use a finer resolution",
            parameter=name,
            value=site.tolist(),
            clearance=clearance,
            radius=radius,
            obstacle=None,
        )

    def _bricks(
        self,
        key: SumKey,
        fraction: float | None,
        mask: NDArray[np.bool_],
        cost: NDArray[np.float32],
        *,
        cached: bool = True,
    ) -> CoarseGrid | None:
        """The bricks of a leg's ``mask`` (the region, or its bottleneck ``fraction``) and cost, where the grid is searched coarse to fine."""
        if self.grid.size < self.coarse_from:
            return None
        if not cached:
            return CoarseGrid.of(mask, cost)
        return self.caches.coarse.get((key, fraction), lambda: CoarseGrid.of(mask, cost))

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
        point_region = self.region(0.0)  # a point robot plans without the shell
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
