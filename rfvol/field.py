"""Fields over the voxel grid: per-obstacle distances, the boundary, F_alpha, clearance.

Per-obstacle distances do not depend on λ, α, the robot or the query, so
:class:`SceneFields` computes them once and keeps them; a new α or weight only
re-folds them. Each obstacle keeps its exact distance only in the blocks of voxels
where it can decide the clearance or ``F_alpha`` (``band``, docs/design.md §1.12),
a smooth interpolation of it a little farther out, and its bounding-box distance
elsewhere (:class:`rfvol.sparse.BlockField`),
so the cost and the memory grow with the voxels near obstacles, not with
obstacles × voxels. Fields are float32.

* ``d_B`` — distance to the faces of the bounds box, positive inside.
* ``d_i`` — distance to obstacle i (positive in free space, docs/design.md §1.2).
* ``F_alpha = r_and(λ_B d_B, λ_1 d_1, …, λ_n d_n; α)``: at each voxel the boundary's
  and the kept obstacles' terms folded from the smallest up (``r_and`` is not
  associative, and the order of the values, unlike that of the ids, is the scene's
  own; :mod:`rfvol.kept_fold`), then the obstacles stood in there through two sums of
  their box distances (:mod:`rfvol.far_field`), which a move changes only by its own
  terms. So a move folds anew only near the moved obstacle.
* clearance ``d = min(d_B, d_1, …, d_n)`` — exact, unweighted, α = 1.
"""

from __future__ import annotations

import math
import threading
import weakref
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from rfvol.block_choice import EXACT, ROUNDS, SMOOTH, BlockChoice, known_list
from rfvol.block_jobs import CHUNK, POINTS, BlockJob, CentreJob, JobRunner, MeshPayload
from rfvol.distance import Backend, MeshDistance
from rfvol.errors import InvalidParameterError
from rfvol.far_field import FarSums, updated_sums, with_far
from rfvol.grid import Grid, check_points
from rfvol.kept_fold import GatherInputs, block_corners, box_corners, gather_fold
from rfvol.lattice import BLOCK, block_distance, tree_distance
from rfvol.rfunctions import check_alpha
from rfvol.scene import Obstacle, check_bounds_mode, check_weight
from rfvol.sparse import SMOOTH_ERROR, BlockField, block_shape, copy_blocks, marked_blocks
from rfvol.tolerance import TOL

__all__ = ["DEFAULT_BAND", "DEFAULT_EXACT_BAND", "Progress", "SceneFields", "boundary_distance", "check_band"]

DEFAULT_BAND = 4.0
"""An obstacle's distance is kept where it may be below this many times the clearance of everything else."""
DEFAULT_EXACT_BAND = 1.5
"""Within this many times (and ``SMOOTH_ERROR`` voxels more, but for a convex obstacle off the grid's border) it is exact; out to ``band`` it is smooth."""

Lams = Mapping[str, "float | np.floating[Any]"]
"""λ per obstacle id (Python or numpy floats)."""

_FAR_KEPT = 1
"""Far sums a version keeps (16 bytes a voxel each), by weights: a plan with other weights makes its own."""

Progress = Callable[[float, str], None]
"""Progress callback: fraction done in [0, 1] and a short label of the stage."""


def boundary_distance(points: ArrayLike, bounds: ArrayLike) -> NDArray[np.float64]:
    """Signed distance to the faces of the bounds box, positive inside.

    Parameters
    ----------
    points : (n, 3) array_like
    bounds : (2, 3) array_like

    Returns
    -------
    (n,) float64 ndarray
        ``min`` over the six half-spaces (exact inside the box).
    """
    pts = check_points(points)
    box = np.asarray(bounds, dtype=np.float64)
    return np.minimum((pts - box[0]).min(axis=1), (box[1] - pts).min(axis=1))


def _boundary_grid(grid: Grid) -> NDArray[np.float32]:
    # Strategy: the box distance is separable, min over axes of min(x − lo, hi − x);
    # each axis contributes a 1-D profile broadcast over the other two.
    profiles = [np.minimum(axis - grid.bounds[0, a], grid.bounds[1, a] - axis) for a, axis in enumerate(grid.axes())]
    field = np.minimum(profiles[0][:, None, None], profiles[1][None, :, None])
    return np.minimum(field, profiles[2][None, None, :]).astype(np.float32)


def _same_geometry(a: Obstacle, b: Obstacle) -> bool:
    """Same mesh in its own frame (the transform may differ)."""
    return (
        a.watertight == b.watertight
        and a.vertices.shape == b.vertices.shape
        and a.faces.shape == b.faces.shape
        and np.array_equal(a.vertices, b.vertices)
        and np.array_equal(a.faces, b.faces)
    )


def check_band(band: float | None, *, parameter: str = "band") -> float | None:
    """``band`` after checking it is None (exact everywhere) or a finite number ``>= 1``."""
    if band is not None and (
        isinstance(band, bool) or not (isinstance(band, int | float) and math.isfinite(band) and band >= 1)
    ):
        # below 1 a stand-in could be the nearest and the clearance would no longer be exact
        raise InvalidParameterError(
            f"{parameter} must be a finite number >= 1, got {band!r}", parameter=parameter, value=band
        )
    return None if band is None else float(band)


class _Bounds:
    """Per block of the grid: bounds of the voxel centres it holds, and what the boundary allows there."""

    def __init__(self, grid: Grid, *, far: float | None = None) -> None:
        shape = block_shape(grid)
        self.shape = shape
        self.low: list[NDArray[np.float64]] = []
        self.high: list[NDArray[np.float64]] = []
        for a, n in enumerate(grid.shape):
            first = BLOCK * np.arange(shape[a])
            last = np.minimum(first + BLOCK - 1, n - 1)
            self.low.append(grid.origin[a] + first * grid.pitch)
            self.high.append(grid.origin[a] + last * grid.pitch)
        self.boundary_high = np.full(shape, far) if far is not None else self._walls_high(grid)
        """Upper bound of the boundary distance over each block (the constant ``far`` when the bounds are no wall)."""
        self.centres = [0.5 * (lo + hi) for lo, hi in zip(self.low, self.high, strict=True)]
        self.radius = float(np.sqrt(3) * (BLOCK - 1) / 2 * grid.pitch)
        """No voxel centre of a block is farther than this from the block's centre."""

    def _walls_high(self, grid: Grid) -> NDArray[np.float64]:
        """Largest distance to the bounds' faces over each block."""
        # the box distance min(x − lo, hi − x) per axis is concave: its largest value over a
        # block's range is at the point of the range nearest the bounds' middle
        profiles = []
        for a in range(3):
            middle = 0.5 * (grid.bounds[0, a] + grid.bounds[1, a])
            x = np.clip(middle, self.low[a], self.high[a])
            profiles.append(np.minimum(x - grid.bounds[0, a], grid.bounds[1, a] - x))
        return np.minimum(
            np.minimum(profiles[0][:, None, None], profiles[1][None, :, None]), profiles[2][None, None, :]
        )

    def centre_points(self, flat: NDArray[np.int64]) -> NDArray[np.float64]:
        """(n, 3) world centres of the blocks ``flat`` (indices into the block grid in C order)."""
        ijk = np.unravel_index(flat, self.shape)
        return np.stack([self.centres[a][ijk[a]] for a in range(3)], axis=1)


class SceneFields:
    """The distance fields of a set of obstacles over one grid: exact wherever they can decide.

    Parameters
    ----------
    grid : Grid
    obstacles : sequence of Obstacle
    backend : {'auto', 'open3d', 'reference'}
        Distance implementation (see :mod:`rfvol.distance`).
    progress : callable, optional
        Called with (fraction, label) while the distance fields are computed.
    band : float or None
        ``>= 1``: obstacle i's distance is kept only in the blocks of voxels where
        it may be below ``band × (c + h)``, ``c`` the clearance of everything else
        (docs/design.md §1.12); elsewhere its bounding-box distance stands in, in
        the sums of :mod:`rfvol.far_field`. The clearance is exact at every voxel,
        and ``F_alpha`` is within about ``(1 − α) / (2·t) · λ_max / λ_i`` of the
        clearance per obstacle not exact there, ``t`` the band where it is stood in,
        ``exact_band`` where its smooth value is folded. ``None``: exact at every voxel.
    exact_band : float or None
        ``>= 1``: within the band, exact only where the obstacle may be below
        ``exact_band · (c + h) + SMOOTH_ERROR · h`` (a convex obstacle: below
        ``exact_band · (c + h)``, but on the grid's border blocks); the smooth value
        (within ``SMOOTH_ERROR · h`` of the exact one, :mod:`rfvol.sparse`) out to ``band``.
        ``None``, or at least ``band``: exact throughout the band.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Where the distance queries are computed — the three rounds at the blocks'
        centres, the exact blocks and the smooth blocks' nodes — as jobs of
        :mod:`rfvol.block_jobs` (the same values bit for bit); ``None``: here, on the
        kernels' threads.
    fallback : bool
        With an executor that fails, compute its remaining jobs and every later
        round here (with one warning) instead of raising.
    bounds_mode : {'walls', 'centre'}
        ``'walls'``: the boundary's term is the distance to the bounds' faces.
        ``'centre'``: the bounds are no wall, and the term is the constant :meth:`far`.

    The fields of a later version of the scene are made from these by
    :meth:`updated`, which reuses what did not change and equals a fresh build.

    Attributes
    ----------
    fields : dict of str to BlockField
        Per obstacle id, its exact blocks (:class:`rfvol.sparse.BlockField`).
    provenance : dict of str to str
        Per obstacle id: ``'computed'`` (new geometry), ``'moved'`` (same
        acceleration structure, re-queried) or ``'reused'`` (unmoved: its blocks
        kept, new ones computed).
    """

    def __init__(
        self,
        grid: Grid,
        obstacles: tuple[Obstacle, ...] | list[Obstacle],
        *,
        backend: Backend = "auto",
        progress: Progress | None = None,
        band: float | None = DEFAULT_BAND,
        exact_band: float | None = DEFAULT_EXACT_BAND,
        executor: Any = None,
        fallback: bool = True,
        bounds_mode: str = "walls",
    ) -> None:
        self.executor = executor
        self.fallback = fallback
        self.bounds_mode = check_bounds_mode(bounds_mode)
        self._build(
            grid, obstacles, backend=backend, progress=progress, previous=None, band=band, exact_band=exact_band
        )

    def updated(
        self,
        grid: Grid,
        obstacles: tuple[Obstacle, ...] | list[Obstacle],
        *,
        backend: Backend = "auto",
        progress: Progress | None = None,
        executor: Any = None,
        fallback: bool = True,
    ) -> SceneFields:
        """The fields of a later version of the scene (same bands), reusing these where nothing changed.

        On the same grid and backend, an obstacle with the same id and geometry keeps
        its acceleration structure (re-queried in its own frame when it moved) and,
        when it did not move, the values of the blocks it keeps; only blocks that became
        exact are computed. Every voxel's value depends on the voxel, its block and the
        obstacle alone (:mod:`rfvol.lattice`) and the exact blocks on the obstacles
        alone, so the result equals a fresh build bit for bit. On another grid
        everything is computed anew. ``executor`` and ``fallback`` are as for :class:`SceneFields`.

        Returns
        -------
        SceneFields
        """
        fields = SceneFields.__new__(SceneFields)
        fields.executor, fields.fallback, fields.bounds_mode = executor, fallback, self.bounds_mode
        fields._build(
            grid,
            obstacles,
            backend=backend,
            progress=progress,
            previous=self,
            band=self.band,
            exact_band=self.exact_band,
        )
        return fields

    def _build(
        self,
        grid: Grid,
        obstacles: tuple[Obstacle, ...] | list[Obstacle],
        *,
        backend: Backend,
        progress: Progress | None,
        previous: SceneFields | None,
        band: float | None,
        exact_band: float | None,
    ) -> None:
        """Choose every obstacle's exact and smooth blocks and compute (or, from ``previous``, keep) their values."""
        self.band = check_band(band)
        self.exact_band = check_band(exact_band, parameter="exact_band")
        self.grid = grid
        self.backend = backend
        self.obstacles: dict[str, Obstacle] = {o.id: o for o in sorted(obstacles, key=lambda o: o.id)}
        self.meshes: dict[str, MeshDistance] = {}
        self.fields: dict[str, BlockField] = {}
        self.provenance: dict[str, str] = {}
        self._centre_distance: dict[str, NDArray[np.float32]] = {}
        """Per obstacle: its distance at the centre of each block, NaN where not asked."""
        same_grid = previous is not None and previous.grid.same_as(grid) and previous.backend == backend
        self.boundary: NDArray[np.float32] = (
            previous.boundary if same_grid and previous is not None else self._boundary_grid(grid)
        )
        self._distance_scale: float | None = None
        self._box_corners: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        blocks = _Bounds(grid, far=None if self.bounds_mode == "walls" else self.far(grid))
        kept: dict[str, BlockField] = {}
        for oid, obstacle in self.obstacles.items():
            before = previous.obstacles.get(oid) if same_grid and previous is not None else None
            if before is not None and previous is not None and _same_geometry(before, obstacle):
                self.meshes[oid] = previous.meshes[oid]
                if np.array_equal(before.transform, obstacle.transform):
                    self.provenance[oid] = "reused"
                    kept[oid] = previous.fields[oid]
                    self._centre_distance[oid] = previous._centre_distance[oid]
                else:
                    self.provenance[oid] = "moved"
            else:
                self.meshes[oid] = MeshDistance(
                    obstacle.vertices, obstacle.faces, watertight=obstacle.watertight, backend=backend
                )
                self.provenance[oid] = "computed"
            self._centre_distance.setdefault(oid, np.full(blocks.shape, np.nan, dtype=np.float32))
        runner = None if self.executor is None else JobRunner(self.executor, fallback=self.fallback)
        payloads: dict[str, MeshPayload] = {}
        tiers = self._exact_blocks(blocks, runner, payloads)
        wanted: dict[str, NDArray[np.int64]] = {}
        values: dict[str, NDArray[np.float32]] = {}
        jobs: list[tuple[str, NDArray[np.intp]]] = []
        smooth: dict[str, NDArray[np.int64]] = {}
        for oid, tier in tiers.items():
            old = kept.get(oid)
            wanted[oid], smooth[oid] = self._tier_blocks(tier, old)
            if old is not None and wanted[oid] is old.blocks:
                values[oid] = old.values  # the same exact blocks: their values, shared
                continue
            values[oid] = np.empty((len(wanted[oid]), BLOCK, BLOCK, BLOCK), dtype=np.float32)
            todo = np.ones(len(wanted[oid]), dtype=bool)
            if old is not None and len(old.blocks) and len(wanted[oid]):
                slot = old.slots()[tuple(wanted[oid].T)]
                have = slot >= 0
                values[oid][have] = old.values[slot[have]]
                todo &= ~have
            rows = np.flatnonzero(todo)
            # a chunk at a time: the kernel's float64 temporaries stay small, and a chunk is a job
            jobs += [(oid, rows[first : first + CHUNK]) for first in range(0, len(rows), CHUNK)]
        total = max(1, sum(len(w) for w in wanted.values()))
        self._compute(jobs, wanted, values, self._nodes(tiers, kept), blocks, runner, payloads, progress, total)
        for oid, obstacle in self.obstacles.items():
            old = kept.get(oid)
            nodes = self._centre_distance[oid]
            if old is not None and wanted[oid] is old.blocks and smooth[oid] is old.smooth:
                self.fields[oid] = old.renewed(nodes)  # the same tiers: its values and tables carried
            else:
                self.fields[oid] = BlockField(
                    grid, obstacle.world_bounds(), wanted[oid], values[oid], smooth[oid], nodes
                )
        self._inputs: GatherInputs | None = None
        """The blocks as the fold's kernel reads them, made on the first fold."""
        self._inputs_before: weakref.ref[GatherInputs] | None = None
        """Those of the version before, of the same obstacles in the same order, while that version keeps them:
        the first fold rewrites only what changed (a weak reference, so a version that never folds holds no other's)."""
        if same_grid and previous is not None and previous.ids == self.ids and previous._inputs is not None:
            self._inputs_before = weakref.ref(previous._inputs)
        self._far: dict[tuple[tuple[str, float], ...], FarSums] = {}
        """The sums of the stood-in terms, by the λ they were made with (:meth:`far_sums`)."""
        self._far_lock = threading.Lock()
        """Held while ``_far`` is read or changed: plans of one version run on several threads."""
        if same_grid and previous is not None:
            self._carry_far(previous)
        self.clearance = self._clearance(previous if same_grid else None)
        """Exact clearance at every voxel centre: min over the boundary and all obstacles (float32, read-only)."""
        if progress is not None:
            progress(1.0, "distances done")

    def _clearance(self, previous: SceneFields | None) -> NDArray[np.float32]:
        """The least of the boundary and every obstacle's exact values at each voxel, from ``previous``'s where it can be.

        Each version's clearance is the exact least distance, and the obstacle that is
        nearest is exact where it is (:meth:`_exact_blocks`). Outside the blocks where an
        obstacle that moved, came or went is exact in either version, the nearest obstacle
        is an unmoved one, exact there in both versions with the same value: the previous
        minimum holds bit for bit, whatever tiers the unmoved ones changed. Inside them it
        is taken anew, in the order of a fresh build.
        """
        changed: NDArray[np.bool_] | None = None  # the blocks taken anew (None: all of them)
        if previous is None:
            clearance = self.boundary.copy()
        else:
            changed = np.zeros(block_shape(self.grid), dtype=bool)
            for oid in set(self.ids) | set(previous.ids):
                if self.provenance.get(oid) == "reused":
                    continue
                for version in (previous.fields.get(oid), self.fields.get(oid)):
                    if version is not None:
                        changed |= version.tiers == EXACT
            clearance = previous.clearance.copy()
            copy_blocks(clearance, self.boundary, marked_blocks(changed))
        for field in self.fields.values():
            field.min_into(clearance, where=changed)
        clearance.flags.writeable = False
        return clearance

    @staticmethod
    def _tier_blocks(tier: NDArray[np.int8], old: BlockField | None) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """The exact and the smooth blocks of ``tier`` (block-grid-shaped), ``old``'s own arrays where it has the same ones.

        An unmoved obstacle's field ``old`` with the same exact blocks has the same values
        (its blocks array is how :meth:`_build` knows to share them).
        """
        if old is not None and np.array_equal(old.tiers, tier):
            return old.blocks, old.smooth
        exact, smooth = tier == EXACT, tier == SMOOTH
        # sorted, x slowest; C-contiguous, as the scatter kernels were compiled for
        return (
            old.blocks if old is not None and np.array_equal(old.tiers == EXACT, exact) else marked_blocks(exact),
            old.smooth if old is not None and np.array_equal(old.tiers == SMOOTH, smooth) else marked_blocks(smooth),
        )

    def _carry_far(self, previous: SceneFields) -> None:
        """Update ``previous``'s far sums to these fields (:func:`rfvol.far_field.updated_sums`), λ by λ.

        An obstacle keeps the λ it had in the sums, unless that was its own weight (not
        an override) and the weight changed; a new one takes its own weight.
        """
        with previous._far_lock:
            carried = list(previous._far.items())
        for key, sums in carried:
            old = dict(key)
            lams = {}
            for oid, obstacle in self.obstacles.items():
                own = float(np.float32(obstacle.weight))
                before = previous.obstacles.get(oid)
                overridden = before is not None and oid in old and old[oid] != float(np.float32(before.weight))
                lams[oid] = old[oid] if overridden else own
            self._keep_far(lams, updated_sums(sums, previous.fields, self.fields, (old, lams)))

    def _compute(
        self,
        jobs: list[tuple[str, NDArray[np.intp]]],
        wanted: dict[str, NDArray[np.int64]],
        values: dict[str, NDArray[np.float32]],
        nodes: dict[str, NDArray[np.int64]],
        blocks: _Bounds,
        runner: JobRunner | None,
        payloads: dict[str, MeshPayload],
        progress: Progress | None,
        total: int,
    ) -> None:
        """Fill ``values[oid][rows]`` for each job (obstacle id, rows of its blocks ``wanted``), and know the ``nodes``' centres."""
        done = 0
        if runner is None:
            self._know_centres(blocks, nodes, None, payloads)
            for oid, chunk in jobs:
                if progress is not None:
                    progress(done / total, f"distance to {oid}")
                values[oid][chunk] = self._block_values(self.obstacles[oid], wanted[oid][chunk])
                done += len(chunk)
            return
        # the blocks and the smooth tier's nodes in one round: the workers never wait for this process
        block_jobs = [
            (self._payload(oid, payloads), self._job(self.obstacles[oid], wanted[oid][chunk])) for oid, chunk in jobs
        ]

        def answered(k: int) -> None:
            nonlocal done
            if k < len(block_jobs):
                done += len(jobs[k][1])
                if progress is not None:
                    progress(done / total, "distances on the executor")

        answers = self._know_centres(blocks, nodes, runner, payloads, before=block_jobs, progress=answered)
        for (oid, chunk), answer in zip(jobs, answers, strict=True):
            values[oid][chunk] = answer

    @staticmethod
    def far(grid: Grid) -> float:
        """The boundary's value when the bounds only confine the centre: the bounds' diagonal.

        A constant term farther than any point of the box is from an obstacle in it:
        never the nearest unless nothing is within the diagonal, flat (no crest for
        the zone), and it keeps the clearance finite in an empty box.
        """
        return float(np.linalg.norm(grid.bounds[1] - grid.bounds[0]))

    def _boundary_grid(self, grid: Grid) -> NDArray[np.float32]:
        """The boundary's term over the grid: the distance to the walls, or the constant :meth:`far`."""
        if self.bounds_mode == "walls":
            return _boundary_grid(grid)
        return np.full(grid.shape, self.far(grid), dtype=np.float32)

    def _boundary_at(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """The boundary's term at world points, as :meth:`_boundary_grid` has it at voxel centres."""
        if self.bounds_mode == "walls":
            return boundary_distance(points, self.grid.bounds)
        return np.full(len(points), float(np.float32(self.far(self.grid))))

    def _block_values(self, obstacle: Obstacle, wanted: NDArray[np.int64]) -> NDArray[np.float64]:
        """Exact distances of ``obstacle`` at every voxel of the blocks ``wanted`` (n, 3)."""
        job = self._job(obstacle, wanted)
        return block_distance(self.meshes[obstacle.id], job.origin, job.steps, job.blocks, scale=job.scale)

    def _job(self, obstacle: Obstacle, wanted: NDArray[np.int64]) -> BlockJob:
        """The blocks ``wanted`` (n, 3) of ``obstacle`` as a job: the grid's frame in the obstacle's coordinates."""
        rotation = obstacle.transform[:3, :3]
        origin = obstacle.to_local(self.grid.origin[None])[0]
        steps = self.grid.pitch * rotation  # row a: one voxel along grid axis a, in the obstacle's frame
        # the margins' scale: this obstacle's and the grid's alone, so a voxel's value is its own
        return BlockJob(origin, steps, np.ascontiguousarray(wanted), self._reach(obstacle.id))

    def _reach(self, oid: str) -> float:
        """The coordinates obstacle ``oid``'s mesh sees in its recentred frame: its own reach plus the farthest grid corner's."""
        mesh, obstacle = self.meshes[oid], self.obstacles[oid]
        corners = np.array(np.meshgrid(*self.grid.bounds.T, indexing="ij")).reshape(3, -1).T
        local = obstacle.to_local(corners) - mesh.centre
        return float(np.abs(mesh.vertices - mesh.centre).max()) + float(np.linalg.norm(local, axis=1).max())

    def _payload(self, oid: str, payloads: dict[str, MeshPayload]) -> MeshPayload:
        """Obstacle ``oid``'s mesh as jobs carry it (made once per build), with the backend it resolved here."""
        if oid not in payloads:
            payloads[oid] = MeshPayload.of(self.meshes[oid], self.meshes[oid].backend)
        return payloads[oid]

    def _exact_blocks(
        self, blocks: _Bounds, runner: JobRunner | None, payloads: dict[str, MeshPayload]
    ) -> dict[str, NDArray[np.int8]]:
        """Per obstacle, its tier at each block: 2 exact, 1 smooth, 0 stood in (all exact without a band).

        Strategy: an obstacle's box distance ``g`` and, once asked, its distance at a
        block's centre ``d_c`` bound its distance over the block: at least
        ``max(g, d_c − ρ)``, at most ``d_c + ρ``. The clearance of everything but
        obstacle i is below ``u_i``, the least upper bound of the others (and of the
        boundary); obstacle i is kept where its lower bound is below
        ``band · (u_i + h)``, and where ``g`` is (the box distance stands in only
        where it alone keeps to the band): exact where the lower bound is also below
        ``exact_band · (u_i + h) + SMOOTH_ERROR · h``, smooth (:mod:`rfvol.sparse`)
        in the rest. A convex obstacle (:attr:`rfvol.distance.MeshDistance.convex`)
        drops the ``SMOOTH_ERROR · h`` off the grid's border blocks: its signed distance
        is a convex function, and a trilinear interpolation between nodes weighs them
        to the voxel's own position, so it is never below the exact value (Jensen). The centres are asked in three rounds, each one batch of queries
        over every obstacle (jobs on ``runner``'s executor, when there is one): for
        each block the obstacle whose box is nearest; then every obstacle whose lower
        bound is below the least upper bound after the first round; then every one
        that may be within the band of the others after the second (each answer may
        save a block's queries). The blocks around every smooth one (its nodes) are
        asked afterwards (:meth:`_nodes`). The choice depends on the obstacles
        alone, never on an earlier version of the scene nor on where it is computed;
        its bookkeeping is :class:`rfvol.block_choice.BlockChoice`'s.
        """
        if self.band is None:
            every = np.full(blocks.shape, EXACT, dtype=np.int8)
            return {oid: every for oid in self.obstacles}
        ids = list(self.obstacles)
        boxes = np.array([o.world_bounds() for o in self.obstacles.values()], dtype=np.float64).reshape(-1, 2, 3)
        choice = BlockChoice.start(
            boxes, blocks.low, blocks.high, blocks.boundary_high, radius=blocks.radius, pitch=self.grid.pitch
        )
        if ids:
            for rule in ROUNDS:
                known = known_list([self._centre_distance[oid] for oid in ids])
                asked, missing = choice.wanted(rule, known, self.band)
                self._know_centres(blocks, dict(zip(ids, missing, strict=True)), runner, payloads)
                choice.tighten(asked, known_list([self._centre_distance[oid] for oid in ids]))
        # exact where the obstacle may be within exact_band of the others, or where its smooth
        # value, SMOOTH_ERROR·h off at most, might fall below exact_band times them; for a convex
        # obstacle it cannot fall below the exact value, but past the outermost nodes (the blocks
        # on the grid's border) it is the nearest node's
        near = self.band if self.exact_band is None else min(self.band, self.exact_band)
        # float32, as the bounds: the two rules agree on the border
        convex = np.array([self.meshes[oid].convex for oid in ids], dtype=np.bool_)
        tiers = choice.tiers(self.band, near, float(np.float32(SMOOTH_ERROR * self.grid.pitch)), convex)
        return {oid: tiers[k].reshape(blocks.shape) for k, oid in enumerate(ids)}

    def _nodes(
        self, tiers: dict[str, NDArray[np.int8]], kept: Mapping[str, BlockField]
    ) -> dict[str, NDArray[np.int64]]:
        """Per obstacle, the blocks whose centres its smooth ones interpolate and are not known (flat, ascending): each smooth block and the blocks around it.

        An unmoved obstacle (in ``kept``, its previous field) knows those of its smooth
        blocks of before already, so only the blocks around its new smooth ones are
        asked (what asking the others would have found).
        """
        nodes = {}
        for oid, tier in tiers.items():
            before = kept.get(oid)
            if before is not None and np.array_equal(before.tiers, tier):
                continue  # no new smooth block
            smooth = tier == SMOOTH
            around = _around(smooth if before is None else smooth & (before.tiers != SMOOTH))
            nodes[oid] = np.flatnonzero(around & np.isnan(self._centre_distance[oid]))
        return nodes

    def _know_centres(
        self,
        blocks: _Bounds,
        missing: dict[str, NDArray[np.int64]],
        runner: JobRunner | None,
        payloads: dict[str, MeshPayload],
        *,
        before: Sequence[tuple[MeshPayload, BlockJob]] = (),
        progress: Callable[[int], None] | None = None,
    ) -> list[NDArray[np.float32]]:
        """Know each obstacle's distance at the centres of its blocks ``missing`` (flat, ascending, not known yet), in one batch.

        Here without ``runner``; else as :class:`rfvol.block_jobs.CentreJob` s of up to
        ``POINTS`` centres on its executor, after the jobs ``before`` (sent in the same
        round; ``progress`` is called with each answered job's index).

        Returns
        -------
        list of (n, BLOCK, BLOCK, BLOCK) float32 ndarray
            The values of the jobs ``before``, in their order.
        """
        missing = {oid: flat for oid, flat in missing.items() if len(flat)}
        points = {oid: self.obstacles[oid].to_local(blocks.centre_points(flat)) for oid, flat in missing.items()}
        if runner is None:
            answers = [tree_distance(self.meshes[oid], p, signed=True) for oid, p in points.items()]
            extra: list[NDArray[np.float32]] = []
        else:
            parts = [(oid, first) for oid, p in points.items() for first in range(0, len(p), POINTS)]
            queries = [(self._payload(oid, payloads), CentreJob(points[oid][f : f + POINTS])) for oid, f in parts]
            values = runner.run([*before, *queries], progress=progress)
            extra, chunks = values[: len(before)], iter(values[len(before) :])
            # the chunks come back in the order of ``parts``: each obstacle's together, in order
            answers = [np.concatenate([next(chunks) for _ in range(0, len(p), POINTS)]) for p in points.values()]
        for (oid, flat), answer in zip(missing.items(), answers, strict=True):
            known = self._centre_distance[oid].copy()  # the one before may be shared with an earlier version
            known.reshape(-1)[flat] = answer
            self._centre_distance[oid] = known
        return extra

    @property
    def distances(self) -> Mapping[str, NDArray[np.float32]]:
        """Per obstacle id, its grid-shaped field (exact where kept, the box distance elsewhere), made on demand."""
        return _Dense(self.fields)

    def exact_mask(self, oid: str) -> NDArray[np.bool_]:
        """Grid-shaped mask of the voxels where obstacle ``oid``'s distance is exact."""
        return self.fields[oid].exact_mask()

    @property
    def nbytes(self) -> int:
        """Bytes held by the fields: the boundary, the clearance, every obstacle's exact blocks and the far sums."""
        held = self.boundary.nbytes + self.clearance.nbytes + sum(f.nbytes for f in self.fields.values())
        with self._far_lock:
            return int(held + sum(sums.nbytes for sums in self._far.values()))

    @property
    def ids(self) -> list[str]:
        """Obstacle ids in canonical (sorted) order."""
        return list(self.obstacles)

    def combined(
        self,
        *,
        alpha: float,
        weights: Mapping[str, float] | None = None,
        boundary_weight: float = 1.0,
        box: tuple[slice, ...] | None = None,
    ) -> NDArray[np.float32]:
        """``F_alpha``: the kept terms folded with ``r_and``, smallest first, and the stood-in ones through their sums.

        :meth:`kept_fold` carried through :meth:`far_sums` (:func:`rfvol.far_field.with_far`).

        Parameters
        ----------
        alpha : float
        weights : mapping of obstacle id to λ, optional
            Overrides of the obstacles' own weights.
        boundary_weight : float
        box : tuple of 3 slice, optional
            Compute only this index box (every step is elementwise, so the values
            equal those of the whole grid there, bit for bit).

        Returns
        -------
        float32 ndarray
            Grid-shaped, or the box's shape.
        """
        kept = self.kept_fold(alpha=alpha, weights=weights, boundary_weight=boundary_weight, box=box)
        return self.with_far(kept, alpha=alpha, weights=weights, boundary_weight=boundary_weight, box=box)

    def kept_fold(
        self,
        *,
        alpha: float,
        weights: Mapping[str, float] | None = None,
        boundary_weight: float = 1.0,
        box: tuple[slice, ...] | None = None,
    ) -> NDArray[np.float32]:
        """``F_k``: at each voxel the boundary's and the kept obstacles' weighted terms, sorted and folded with ``r_and``.

        An obstacle's term is kept where its block is exact or smooth (docs/design.md
        §1.12); elsewhere it enters :meth:`with_far` through the sums. Parameters as
        :meth:`combined`.

        Returns
        -------
        float32 ndarray
            Grid-shaped, or the box's shape.
        """
        alpha = check_alpha(alpha)
        lam_b, lams = self._lams(weights, boundary_weight)
        if box is None:
            box = tuple(slice(0, n) for n in self.grid.shape)
        if _is_clearance(alpha, lam_b, lams):
            return np.array(self.clearance[box], dtype=np.float32)
        whole = all(b.start == 0 and b.stop == n for b, n in zip(box, self.grid.shape, strict=True))
        with self._far_lock:
            known = _lams_key(lams) in self._far
        sums = alpha < 1 and self.band is not None and whole and not known
        return self._fold(alpha, lam_b, lams, box, sums=sums)

    def with_far(
        self,
        kept: NDArray[np.float32],
        *,
        alpha: float,
        weights: Mapping[str, float] | None = None,
        boundary_weight: float = 1.0,
        box: tuple[slice, ...] | None = None,
    ) -> NDArray[np.float32]:
        """``F_alpha`` from ``kept`` (:meth:`kept_fold` over ``box``, default the grid) and the sums of the stood-in terms.

        Returns
        -------
        float32 ndarray
            ``kept`` itself at α = 1 (the far terms do not change a minimum) and without a band.
        """
        alpha = check_alpha(alpha)
        if alpha == 1.0 or self.band is None or not self.obstacles:
            return kept
        _, lams = self._lams(weights, boundary_weight)
        sums = self.far_sums(lams)
        if box is None:
            box = tuple(slice(0, n) for n in self.grid.shape)
        out = np.empty_like(kept)
        # a slab of x at a time: where the box is not the whole grid, only a slab of its sums is
        # copied contiguous at once
        step = max(1, (1 << 22) // max(1, kept[0].size))
        for start in range(0, kept.shape[0], step):
            rows = slice(start, min(kept.shape[0], start + step))
            where = (slice(box[0].start + rows.start, box[0].start + rows.stop), *box[1:])
            out[rows] = with_far(kept[rows], sums.first[where], sums.second[where], alpha=alpha, pitch=self.grid.pitch)
        return out

    def far_sums(self, lams: Lams) -> FarSums:
        """The sums of the stood-in terms with these λ (:mod:`rfvol.far_field`; those of the last λ kept)."""
        with self._far_lock:
            sums = self._far.get(_lams_key(lams))
        if sums is None and not self.obstacles:
            return FarSums(np.zeros(self.grid.shape, dtype=np.int64), np.zeros(self.grid.shape, dtype=np.int64))
        if sums is None:
            whole = tuple(slice(0, n) for n in self.grid.shape)
            _, first, second = self._gather(1.0, np.float32(1.0), lams, box_corners([whole]), fold=False, sums=True)
            assert first is not None and second is not None
            sums = self._keep_far(lams, FarSums(first, second))
        return sums

    def _keep_far(self, lams: Lams, sums: FarSums) -> FarSums:
        """Keep ``sums`` as those of ``lams``, dropping the oldest beyond ``_FAR_KEPT``."""
        key = _lams_key(lams)
        with self._far_lock:
            self._far.pop(key, None)
            self._far[key] = sums
            while len(self._far) > _FAR_KEPT:
                del self._far[next(iter(self._far))]
        return sums

    def _lams(
        self, weights: Mapping[str, float] | None, boundary_weight: float
    ) -> tuple[np.float32, dict[str, np.float32]]:
        """λ of the boundary and of each obstacle (its own weight unless ``weights`` overrides it), checked."""
        weights = dict(weights or {})
        unknown = sorted(set(weights) - set(self.obstacles))
        if unknown:
            raise InvalidParameterError(
                f"weights name unknown obstacles {unknown}; ids are {self.ids}", parameter="weights", value=unknown
            )
        lam_b = np.float32(check_weight(boundary_weight, parameter="boundary_weight"))
        lams = {
            oid: np.float32(check_weight(weights.get(oid, o.weight), parameter=f"weights[{oid!r}]"))
            for oid, o in self.obstacles.items()
        }
        return lam_b, lams

    def _fold(
        self,
        alpha: float,
        lam_b: np.float32,
        lams: Mapping[str, np.float32],
        box: tuple[slice, ...],
        *,
        sums: bool = False,
    ) -> NDArray[np.float32]:
        """:meth:`kept_fold` over the index ``box`` (:func:`rfvol.kept_fold.gather_fold`); with ``sums``, the far sums of these λ too.

        Parameters
        ----------
        alpha : float
        lam_b : float32
            λ of the boundary.
        lams : mapping of obstacle id to float32
            λ of each obstacle.
        box : tuple of 3 slice
            The whole grid when ``sums`` is asked (the sums are kept, :meth:`far_sums`).

        Returns
        -------
        float32 ndarray
            The box's shape.
        """
        if not self.obstacles:
            return np.array(lam_b * self.boundary[box], dtype=np.float32)
        kept, first, second = self._gather(alpha, lam_b, lams, box_corners([box]), sums=sums)
        if first is not None and second is not None:
            self._keep_far(lams, FarSums(first, second))
        assert kept is not None
        return kept

    def refold(
        self,
        kept: NDArray[np.float32],
        blocks: NDArray[np.bool_],
        *,
        alpha: float,
        weights: Mapping[str, float] | None = None,
        boundary_weight: float = 1.0,
    ) -> NDArray[np.float32]:
        """A copy of the grid's ``kept`` fold, :meth:`kept_fold` anew at the voxels of the marked ``blocks`` (block-grid-shaped).

        Other parameters as :meth:`combined`; the copy is read-only (where the fold is the
        clearance, at α = 1 with every λ 1, it is :attr:`clearance` itself).
        """
        alpha = check_alpha(alpha)
        lam_b, lams = self._lams(weights, boundary_weight)
        if _is_clearance(alpha, lam_b, lams):
            return self.clearance  # read-only, as the copy below
        out = kept.copy()
        boxes = block_corners(blocks, self.grid.shape)
        if len(boxes) and self.obstacles:
            self._gather(alpha, lam_b, lams, boxes, out=out)
        elif len(boxes):
            for x0, x1, y0, y1, z0, z1 in boxes:
                out[x0:x1, y0:y1, z0:z1] = lam_b * self.boundary[x0:x1, y0:y1, z0:z1]
        out.flags.writeable = False
        return out

    def _gather(
        self,
        alpha: float,
        lam_b: np.float32,
        lams: Lams,
        boxes: NDArray[np.int64],
        *,
        out: NDArray[np.float32] | None = None,
        fold: bool = True,
        sums: bool = False,
    ) -> tuple[NDArray[np.float32] | None, NDArray[np.int64] | None, NDArray[np.int64] | None]:
        """:func:`rfvol.kept_fold.gather_fold` over ``boxes`` with these fields' blocks (read as the kernel wants them once)."""
        if self._inputs is None:
            before = None if self._inputs_before is None else self._inputs_before()
            self._inputs = GatherInputs.of([self.fields[oid] for oid in self.ids], before)
            self._inputs_before = None
        return gather_fold(
            boxes,
            self._inputs,
            boundary=self.boundary,
            lam_b=lam_b,
            lams=np.array([lams[oid] for oid in self.ids], dtype=np.float32),
            alpha=alpha,
            pitch=self.grid.pitch,
            out=out,
            fold=fold,
            sums=sums,
        )

    def changed_blocks(self, previous: SceneFields) -> NDArray[np.bool_]:
        """Block-grid-shaped: the blocks where an obstacle's kept term may differ from ``previous`` (on the same grid).

        An unmoved obstacle (``'reused'``) keeps its values in every block of the same
        tier; where its tier changed, or wherever a moved, new or removed obstacle is
        kept in either version, the kept fold may change.
        """
        changed = np.zeros(block_shape(self.grid), dtype=bool)
        for oid in set(self.ids) | set(previous.ids):
            old, new = previous.fields.get(oid), self.fields.get(oid)
            if old is not None and new is not None and self.provenance[oid] == "reused":
                changed |= old.tiers != new.tiers
                continue
            for field in (old, new):
                if field is not None:
                    changed |= field.kept_blocks
        return changed

    @property
    def distance_scale(self) -> float:
        """The length the backends' agreement (``TOL.backend_agreement``) is relative to.

        open3d answers in float32 in each mesh's own recentred frame, so its error
        grows with the coordinates it sees there: the mesh's reach from its centre
        plus the farthest grid point's. That is the bounds' diagonal unless a mesh
        reaches far beyond them.
        """
        if self._distance_scale is None:
            self._distance_scale = max([self.grid.scale, *(self._reach(oid) for oid in self.obstacles)])
        return self._distance_scale

    def exact_clearance(self, points: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Exact clearance at arbitrary world points, from the meshes themselves.

        Parameters
        ----------
        points : (n, 3) array_like

        Returns
        -------
        clearance : (n,) float64 ndarray
            min of the boundary distance and every obstacle's distance.
        nearest : (n,) int64 ndarray
            Index into :attr:`ids` of the nearest obstacle, −1 for the boundary.
        """
        stack = self._exact_distances(points, np.ones(1 + len(self.obstacles)))
        return stack.min(axis=0), np.argmin(stack, axis=0) - 1

    def _exact_distances(self, points: ArrayLike, lam: NDArray[np.float64]) -> NDArray[np.float64]:
        """(1 + obstacles, n) ``λ_k d_k`` at world points, the boundary first, then each obstacle in id order.

        Only the obstacles that can hold a point's minimum are queried; the others'
        entries are +inf. An obstacle is no nearer than its bounding box, so a point
        asks first the obstacle whose box is (weighted) nearest, then only those whose
        box is nearer than the minimum so far (or than 0 inside an obstacle, where
        every box holding the point is asked). With many obstacles a point asks one
        or two of them, not all: each asked one costs a BVH query.
        """
        pts = check_points(points)
        lam = np.asarray(lam, dtype=np.float64)
        stack = np.full((1 + len(self.obstacles), len(pts)), np.inf)
        stack[0] = lam[0] * self._boundary_at(pts)
        if not self.obstacles or len(pts) == 0:
            return stack
        if len(self.obstacles) == 1:  # nothing to choose between
            self._ask(pts, lam, np.ones((1, len(pts)), dtype=np.bool_), stack)
            return stack
        # Strategy: (k, n) weighted distances to the boxes bound the obstacles' from
        # below; the box-nearest obstacle answers first, then a second round asks each
        # obstacle at the points where its bound is below the minimum found (plus the
        # backends' error, so rounding cannot drop the nearest).
        low, high = self._boxes()
        outside = np.maximum(np.maximum(low[:, None, :] - pts[None], pts[None] - high[:, None, :]), 0.0)
        bound = lam[1:, None] * np.linalg.norm(outside, axis=2)
        first = np.argmin(bound, axis=0)
        asked = np.zeros(bound.shape, dtype=np.bool_)
        asked[first, np.arange(len(pts))] = True
        self._ask(pts, lam, asked, stack)
        margin = TOL.backend_agreement * self.distance_scale * float(lam[1:].max())
        asked = (bound <= np.maximum(stack.min(axis=0), 0.0) + margin) & ~asked
        self._ask(pts, lam, asked, stack)
        return stack

    def _ask(
        self, pts: NDArray[np.float64], lam: NDArray[np.float64], asked: NDArray[np.bool_], stack: NDArray[np.float64]
    ) -> None:
        """Fill ``stack[1 + k]`` with ``λ_k d_k`` where ``asked[k]``: one query per obstacle."""
        for k, (oid, obstacle) in enumerate(self.obstacles.items()):
            where = np.flatnonzero(asked[k])
            if len(where):
                stack[1 + k, where] = lam[1 + k] * self.meshes[oid].distance(obstacle.to_local(pts[where]))

    def _boxes(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(k, 3) low and high corners of each obstacle's world bounding box, in id order (cached)."""
        if self._box_corners is None:
            placed = [o.world_vertices() for o in self.obstacles.values()]
            self._box_corners = (np.array([v.min(axis=0) for v in placed]), np.array([v.max(axis=0) for v in placed]))
        return self._box_corners

    def weights_of(self, weights: Mapping[str, float] | None, boundary_weight: float) -> NDArray[np.float64]:
        """λ of the boundary then of each obstacle (in :attr:`ids` order), overrides applied."""
        weights = dict(weights or {})
        return np.array([boundary_weight, *[float(weights.get(oid, o.weight)) for oid, o in self.obstacles.items()]])

    def exact_weighted_clearance(self, points: ArrayLike, lam: NDArray[np.float64]) -> NDArray[np.float64]:
        """``min_k λ_k d_k`` at arbitrary points, ``lam`` from :meth:`weights_of`."""
        return self._exact_distances(points, np.asarray(lam, dtype=np.float64)).min(axis=0)

    def obstacle_name(self, index: int) -> str | None:
        """Id for an index from :meth:`exact_clearance` (``None`` for the boundary)."""
        return None if index < 0 else self.ids[index]


def _is_clearance(alpha: float, lam_b: np.float32, lams: Lams) -> bool:
    """Whether the kept fold is the clearance, bit for bit: at α = 1 with every weight 1.

    The nearest term is kept and exact, every other at least the clearance (band ≥ 1), so
    their minimum is the clearance.
    """
    return alpha == 1.0 and lam_b == 1 and all(lam == 1 for lam in lams.values())


def _around(blocks: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """The marked ``blocks`` and their 26 neighbours (a dilation, over the marked ones' bounding box alone)."""
    out = np.zeros_like(blocks)
    marked = marked_blocks(blocks)
    if not len(marked):
        return out
    low, high = np.maximum(marked.min(axis=0) - 1, 0), marked.max(axis=0) + 2
    box = tuple(slice(int(a), int(b)) for a, b in zip(low, high, strict=True))
    out[box] = ndimage.binary_dilation(blocks[box], np.ones((3, 3, 3), dtype=bool))
    return out


def _lams_key(lams: Lams) -> tuple[tuple[str, float], ...]:
    """A hashable key of per-obstacle λ."""
    return tuple(sorted((oid, float(lam)) for oid, lam in lams.items()))


class _Dense(Mapping[str, NDArray[np.float32]]):
    """A read-only mapping of obstacle id to its whole field, each made when it is read."""

    def __init__(self, fields: dict[str, BlockField]) -> None:
        self._fields = fields

    def __getitem__(self, oid: str) -> NDArray[np.float32]:
        field = self._fields[oid].window()
        field.flags.writeable = False
        return field

    def __iter__(self) -> Iterator[str]:
        return iter(self._fields)

    def __len__(self) -> int:
        return len(self._fields)
