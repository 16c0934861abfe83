"""Fields over the voxel grid: per-obstacle distances, the boundary, F_alpha, clearance.

Per-obstacle distance fields do not depend on λ, α, the robot or the query,
so :class:`SceneFields` computes each once and keeps it; a new α or weight
only re-folds the cached arrays. Fields are float32 (4 bytes per voxel each).

* ``d_B`` — distance to the faces of the bounds box, positive inside.
* ``d_i`` — distance to obstacle i (positive in free space, docs/design.md §1.2).
* ``F_alpha = r_and(λ_B d_B, λ_1 d_1, …, λ_n d_n; α)`` folded boundary first,
  then obstacles by id (the canonical order; ``r_and`` is not associative).
* clearance ``d = min(d_B, d_1, …, d_n)`` — exact, unweighted, α = 1.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from rfvol.distance import Backend, MeshDistance
from rfvol.errors import InvalidParameterError
from rfvol.grid import Grid, check_points, index_box
from rfvol.lattice import BLOCK, GROUP, grouped_distance, lattice_distance
from rfvol.rfunctions import check_alpha, fold_and
from rfvol.scene import Obstacle, check_weight
from rfvol.tolerance import TOL

__all__ = ["Progress", "SceneFields", "boundary_distance"]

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


def _box_distance(obstacle: Obstacle, grid: Grid) -> NDArray[np.float32]:
    """Distance from every voxel centre to the obstacle's world bounding box (a lower bound of its distance)."""
    box = obstacle.world_bounds()
    gaps = [np.maximum(np.maximum(box[0, a] - axis, axis - box[1, a]), 0.0) ** 2 for a, axis in enumerate(grid.axes())]
    squared = gaps[0][:, None, None] + gaps[1][None, :, None] + gaps[2][None, None, :]
    return np.sqrt(squared).astype(np.float32)


def _carried(
    old: NDArray[np.float32], before: Obstacle, after: Obstacle, grid: Grid
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """The old field moved with the obstacle: at each voxel, the old value where that point sat before the motion.

    Returns the trilinear interpolation of the old grid (never below the distance to
    the new bounding box) and the mask of voxels it can be trusted at: those whose
    point sat inside the old grid (the others must be queried).
    """
    field = np.empty(grid.shape, dtype=np.float32)
    trusted = np.empty(grid.shape, dtype=bool)
    top = np.array(grid.shape) - 1
    for start, stop in grid.slabs():
        points = grid.slab_points(start, stop)
        then = after.to_local(points) @ before.transform[:3, :3].T + before.transform[:3, 3]
        coords = (then - grid.origin) / grid.pitch
        values = ndimage.map_coordinates(old, coords.T, order=1, mode="nearest")
        field[start:stop] = values.reshape(stop - start, *grid.shape[1:])
        inside = np.all((coords >= 0) & (coords <= top), axis=1)
        trusted[start:stop] = inside.reshape(stop - start, *grid.shape[1:])
    field = np.maximum(field, _box_distance(after, grid))
    return field, trusted


def _same_geometry(a: Obstacle, b: Obstacle) -> bool:
    """Same mesh in its own frame (the transform may differ)."""
    return (
        a.watertight == b.watertight
        and a.vertices.shape == b.vertices.shape
        and a.faces.shape == b.faces.shape
        and np.array_equal(a.vertices, b.vertices)
        and np.array_equal(a.faces, b.faces)
    )


class SceneFields:
    """Cached fields of a set of obstacles over one grid.

    Parameters
    ----------
    grid : Grid
    obstacles : sequence of Obstacle
    backend : {'auto', 'open3d', 'reference'}
        Distance implementation (see :mod:`rfvol.distance`).
    progress : callable, optional
        Called with (fraction, label) while the distance fields are computed.

    The fields of a later version of the scene are made from these by
    :meth:`updated`, which reuses what did not change.

    Attributes
    ----------
    provenance : dict of str to str
        Per obstacle id: ``'computed'`` (new geometry), ``'moved'`` (same
        acceleration structure, re-queried) or ``'reused'`` (array shared).
    """

    def __init__(
        self,
        grid: Grid,
        obstacles: tuple[Obstacle, ...] | list[Obstacle],
        *,
        backend: Backend = "auto",
        progress: Progress | None = None,
    ) -> None:
        self._build(grid, obstacles, backend=backend, progress=progress, previous=None, band=None)

    def updated(
        self,
        grid: Grid,
        obstacles: tuple[Obstacle, ...] | list[Obstacle],
        *,
        backend: Backend = "auto",
        progress: Progress | None = None,
        band: float | None = None,
    ) -> SceneFields:
        """The fields of a later version of the scene, reusing these where nothing changed.

        On the same grid and backend, an obstacle with the same id and geometry keeps
        its acceleration structure (its distances are re-queried in its own frame when
        it moved) and, when it did not move, its distance array; weights never touch
        distances. On another grid everything is computed anew. The result equals a
        fresh build (with ``band``, within the bound below).

        Parameters
        ----------
        grid : Grid
        obstacles : sequence of Obstacle
        backend : {'auto', 'open3d', 'reference'}
        progress : callable, optional
        band : float, optional
            ``>= 1``: query a moved obstacle exactly only where it can matter, the
            voxels whose distance to its bounding box is below ``band × (c + h)`` with
            ``c`` the clearance of everything else; elsewhere its old field, carried
            along by the motion (trilinear), stands in. Where a move or removal raises
            the clearance, other carried fields are made exact again. The clearance
            stays exact; ``F_alpha`` differs from a full build by at most about
            ``(1 − α) / (2·band) · λ_max / λ_i`` of the clearance per carried obstacle
            i (docs/design.md §1.1), and the α = 1 field not at all while
            ``λ_max / λ_i ≤ band``.

        Returns
        -------
        SceneFields
        """
        fields = SceneFields.__new__(SceneFields)
        fields._build(grid, obstacles, backend=backend, progress=progress, previous=self, band=band)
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
    ) -> None:
        """Compute (or, from ``previous``, carry) every obstacle's field: the one body of a fresh build and an update."""
        if band is not None and (
            isinstance(band, bool) or not (isinstance(band, int | float) and math.isfinite(band) and band >= 1)
        ):
            # below 1 a carried field could be the nearest and the clearance would no longer be exact
            raise InvalidParameterError(
                f"band must be a finite number >= 1, got {band!r}", parameter="band", value=band
            )
        self.grid = grid
        self.backend = backend
        self.obstacles: dict[str, Obstacle] = {o.id: o for o in sorted(obstacles, key=lambda o: o.id)}
        self.meshes: dict[str, MeshDistance] = {}
        self.culled: dict[str, bool] = {}
        """Per obstacle: its distances come from the block-culled kernel (rfvol.lattice), else point by point."""
        self.distances: dict[str, NDArray[np.float32]] = {}
        self.provenance: dict[str, str] = {}
        self.exact: dict[str, NDArray[np.bool_] | None] = {}
        """Per obstacle: mask of the voxels holding its exact distance (None: all of them)."""
        same_grid = previous is not None and previous.grid.same_as(grid) and previous.backend == backend
        self.boundary: NDArray[np.float32] = (
            previous.boundary if same_grid and previous is not None else _boundary_grid(grid)
        )
        self._clearance: NDArray[np.float32] | None = None
        self._distance_scale: float | None = None
        self._box_corners: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        total = max(1, len(self.obstacles))
        for n, obstacle in enumerate(self.obstacles.values()):

            def report(fraction: float, n: int = n, oid: str = obstacle.id) -> None:
                if progress is not None:
                    progress((n + fraction) / total, f"distance to {oid}")

            before = previous.obstacles.get(obstacle.id) if same_grid and previous is not None else None
            self.exact[obstacle.id] = None
            if before is not None and previous is not None and _same_geometry(before, obstacle):
                self.meshes[obstacle.id] = previous.meshes[obstacle.id]
                self.culled[obstacle.id] = previous.culled[obstacle.id]  # as its first build chose: the same values
                carried_before = previous.exact.get(obstacle.id) is not None
                if np.array_equal(before.transform, obstacle.transform) and (band is not None or not carried_before):
                    self.distances[obstacle.id] = previous.distances[obstacle.id]
                    self.exact[obstacle.id] = previous.exact.get(obstacle.id)
                    self.provenance[obstacle.id] = "reused"
                    report(1.0)
                    continue
                self.provenance[obstacle.id] = "moved"  # or, without a band, made exact again everywhere
                if band is not None:
                    # carried along for now; made exact near the obstacle below, once every field is placed
                    field, trusted = _carried(previous.distances[obstacle.id], before, obstacle, grid)
                    # where the motion brings in points from off the grid there is nothing to carry: query them
                    self._query(obstacle.id, field, ~trusted)
                    self.exact[obstacle.id] = ~trusted
                    report(1.0)
                    continue
            else:
                self.meshes[obstacle.id] = MeshDistance(
                    obstacle.vertices, obstacle.faces, watertight=obstacle.watertight, backend=backend
                )
                self.provenance[obstacle.id] = "computed"
            self.distances[obstacle.id] = self._distance_grid(obstacle, report)
        if band is not None and previous is not None and same_grid:
            self._restore_band(previous, band)
        if progress is not None:
            progress(1.0, "distances done")

    def _restore_band(self, previous: SceneFields, band: float) -> None:
        """Make moved and carried fields exact wherever they could be within ``band`` of mattering.

        Strategy: an obstacle's field may be approximate at a voxel only if its
        distance there is at least ``band`` times the clearance ``c`` of everything
        else; its bounding-box distance is a lower bound of that distance, so every
        voxel with ``box < band·(c + h)`` gets an exact query (``h`` absorbs the
        carried fields' own error in ``c``). A moved obstacle keeps its old values
        where neither its old nor its new place reaches (both are beyond
        ``band·(c + h)`` there), so the fields change only in a box around the move;
        inside that box its carried field stands in away from the new place. An
        obstacle carried from an earlier version is made exact where a move or a
        removal raised some field (its ``c`` may have grown).
        """
        grid = self.grid
        h = grid.pitch
        # lowest and second-lowest field at each voxel (and who is lowest) give "everything but k"
        lowest = self.boundary.copy()
        second = np.full(grid.shape, np.inf, dtype=np.float32)
        nearest = np.zeros(grid.shape, dtype=np.int16)
        for k, field in enumerate(self.distances.values(), start=1):
            below = field < lowest
            second = np.where(below, lowest, np.minimum(second, field))
            lowest = np.where(below, field, lowest)
            nearest[below] = k
        boxes = {oid: _box_distance(o, grid) for oid, o in self.obstacles.items() if self.exact[oid] is not None}

        def reach(k: int) -> NDArray[np.floating[Any]]:
            """``band·(c + h)`` for field k, ``c`` the clearance of everything else (0 inside another obstacle)."""
            return band * (np.maximum(np.where(nearest == k, second, lowest), 0) + h)

        for k, oid in enumerate(self.distances, start=1):
            if self.provenance[oid] != "moved" or oid not in boxes:
                continue
            limit = reach(k)
            queried = self.exact[oid]
            near = boxes[oid] < limit
            old = previous.distances[oid]
            field = np.array(old)  # beyond both places' reach the old values stand
            box = index_box(near | (old < limit), margin=1)
            if box is not None:
                field[box] = self.distances[oid][box]
            assert queried is not None
            exact = near | queried
            field[queried] = self.distances[oid][queried]  # exact already (brought in from off the grid)
            self._query(oid, field, near & ~queried)
            self.exact[oid] = None if exact.all() else exact
        raised = np.zeros(grid.shape, dtype=bool)
        for oid, old in previous.distances.items():
            new = self.distances.get(oid)
            if new is None:
                raised[...] = True  # a removed field rose to infinity everywhere
            elif self.provenance.get(oid) in ("moved", "computed"):
                raised |= new > old
        for k, oid in enumerate(self.distances, start=1):
            mask = self.exact[oid]
            if mask is None or self.provenance[oid] == "moved":
                continue
            todo = (boxes[oid] < reach(k)) & ~mask & raised
            if todo.any():
                self._query(oid, np.array(self.distances[oid]), todo)  # a copy: the array may be shared
                exact = mask | todo
                self.exact[oid] = None if exact.all() else exact

    def _query(self, oid: str, field: NDArray[np.float32], where: NDArray[np.bool_]) -> None:
        """Exact distances of obstacle ``oid`` at the voxels ``where`` into ``field``, which becomes its field."""
        ijk = np.argwhere(where)
        if len(ijk):
            mesh, points = self.meshes[oid], self.obstacles[oid].to_local(self.grid.centres(ijk))
            # the same value at a voxel as a full build gives it (rfvol.lattice)
            field[tuple(ijk.T)] = grouped_distance(mesh, points, ijk) if self.culled[oid] else mesh.distance(points)
        field.flags.writeable = False
        self.distances[oid] = field

    @property
    def ids(self) -> list[str]:
        """Obstacle ids in canonical (sorted) order."""
        return list(self.obstacles)

    def _distance_grid(self, obstacle: Obstacle, report: Callable[[float], None]) -> NDArray[np.float32]:
        field = np.empty(self.grid.shape, dtype=np.float32)
        mesh = self.meshes[obstacle.id]
        layer = self.grid.shape[1:]
        # exact, with triangles culled per block of voxels (rfvol.lattice) where it pays: open3d's own
        # query for the reference backend, and for a mesh whose first slab is mostly crowded blocks
        deciding = obstacle.id not in self.culled  # a mesh kept from an earlier version keeps its choice
        culled = self.culled.setdefault(obstacle.id, mesh.backend == "open3d")
        # slabs a parent of blocks thick, after a first one a block thick that decides (and wastes no more)
        nx = self.grid.shape[0]
        slabs = [(0, min(BLOCK, nx))] + [(a, min(a + BLOCK * GROUP, nx)) for a in range(BLOCK, nx, BLOCK * GROUP)]
        for start, stop in slabs:
            points = obstacle.to_local(self.grid.slab_points(start, stop))
            if culled:
                counts: dict[str, int] = {}
                field[start:stop] = lattice_distance(mesh, points.reshape(stop - start, *layer, 3), counts=counts)
                if deciding:
                    culled = self.culled[obstacle.id] = counts["crowded"] <= counts["points"] // 2
                    deciding = False
            if not culled:  # (the probe slab too, if it turned culling off: one method per obstacle, as re-queries use)
                field[start:stop] = mesh.distance(points).reshape(stop - start, *layer)
            report(stop / self.grid.shape[0])
        field.flags.writeable = False  # shared with later versions of the scene
        return field

    def combined(
        self,
        *,
        alpha: float,
        weights: Mapping[str, float] | None = None,
        boundary_weight: float = 1.0,
        box: tuple[slice, ...] | None = None,
    ) -> NDArray[np.float32]:
        """``F_alpha``: weighted fields folded with ``r_and``, boundary first, then by id.

        Parameters
        ----------
        alpha : float
        weights : mapping of obstacle id to λ, optional
            Overrides of the obstacles' own weights.
        boundary_weight : float
        box : tuple of 3 slice, optional
            Compute only this index box (the fold is elementwise, so the values
            equal those of the whole grid there, bit for bit).

        Returns
        -------
        float32 ndarray
            Grid-shaped, or the box's shape.
        """
        alpha = check_alpha(alpha)
        weights = dict(weights or {})
        unknown = sorted(set(weights) - set(self.obstacles))
        if unknown:
            raise InvalidParameterError(
                f"weights name unknown obstacles {unknown}; ids are {self.ids}", parameter="weights", value=unknown
            )
        lam_b = np.float32(check_weight(boundary_weight, parameter="boundary_weight"))
        lams = [
            np.float32(check_weight(weights.get(oid, o.weight), parameter=f"weights[{oid!r}]"))
            for oid, o in self.obstacles.items()
        ]
        if box is None:
            box = tuple(slice(0, n) for n in self.grid.shape)
        out = np.empty(tuple(b.stop - b.start for b in box), dtype=np.float32)
        # the fold is elementwise: done a slab of x at a time, its temporaries stay a slab's size
        step = max(1, (1 << 18) // max(1, out[0].size))
        for start in range(0, out.shape[0], step):
            stop = min(out.shape[0], start + step)
            where = (slice(box[0].start + start, box[0].start + stop), *box[1:])
            terms = [lam_b * self.boundary[where]] + [
                lam * self.distances[oid][where] for lam, oid in zip(lams, self.obstacles, strict=True)
            ]
            out[start:stop] = fold_and(terms, alpha=alpha)
        return out

    @property
    def clearance(self) -> NDArray[np.float32]:
        """Exact clearance at every voxel centre: min over the boundary and all obstacles."""
        if self._clearance is None:
            self._clearance = fold_and([self.boundary, *self.distances.values()], alpha=1.0).astype(np.float32)
        return self._clearance

    @property
    def distance_scale(self) -> float:
        """The length the backends' agreement (``TOL.backend_agreement``) is relative to.

        open3d answers in float32 in each mesh's own recentred frame, so its error
        grows with the coordinates it sees there: the mesh's reach from its centre
        plus the farthest grid point's. That is the bounds' diagonal unless a mesh
        reaches far beyond them.
        """
        if self._distance_scale is None:
            corners = np.array(np.meshgrid(*self.grid.bounds.T, indexing="ij")).reshape(3, -1).T
            scale = self.grid.scale
            for oid, obstacle in self.obstacles.items():
                mesh = self.meshes[oid]
                local = obstacle.to_local(corners) - mesh.centre
                reach = float(np.abs(mesh.vertices - mesh.centre).max()) + float(np.linalg.norm(local, axis=1).max())
                scale = max(scale, reach)
            self._distance_scale = scale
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
        stack[0] = lam[0] * boundary_distance(pts, self.grid.bounds)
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
