"""The ball's shell: voxels within ``h·√3/2`` of touching, used through edges certified one by one.

The clearance region of a ball of radius ``r`` is the voxels whose centre keeps
``d ≥ r + h·√3/2``: every point of a 26-neighbour edge between two of them lies
within ``h·√3/2`` of an end, so the edge is free without a check (the clearance is
1-Lipschitz). That margin costs gaps: a slot whose middle keeps ``d = r + 0.1 h``
holds the ball but no voxel of the region. The *shell* adds, in the gaps, the voxels
with a point that keeps ``d ≥ r + h/8``: the centre where it keeps ``r + h/4``, else
the best point of the voxel the clearance climbs to (:func:`rfvol.climb.climb_clearance`),
so that a gap between two rows of centres, which keeps up to half a voxel less at them,
passes as one on a row does. An edge with a shell end is free only if the certifier
proves the segment between its ends' points free
(:meth:`~rfvol.certify.Certifier.segments_are_free`: covering balls, exact distances
near the radius).

Certifying every shell edge up front would cost millions of segment checks per
radius, so they are certified lazily, as in Lazy PRM and LazySP (Bohlin & Kavraki
2000; Dellin & Srinivasa 2016): :func:`lazy_least_cost_path` searches with the
edges not yet found blocked, certifies the unchecked shell edges of the path it
gets, and searches again without the ones that failed, until a path's edges all
hold. Every graph it searches holds every free edge, so that path is a least-cost
one of the certified graph. :class:`ShellEdges` keeps what was learnt for one
radius, for the plans after.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from rfvol.certify import Certifier
from rfvol.climb import climb_clearance
from rfvol.graph import OFFSETS
from rfvol.implicit_graph import BlockedEdges
from rfvol.search import SearchResult

__all__ = [
    "APART",
    "CENTRE_FLOOR",
    "CLIMB_FROM",
    "FLOOD_EDGES",
    "GAP_REACH",
    "LAZY_ROUNDS",
    "SHELL_FLOOR",
    "SURFACE_SLOPE",
    "LazySearch",
    "ShellEdges",
    "climb_reach",
    "lazy_least_cost_path",
    "shell_floor",
    "shell_margin",
]

SHELL_FLOOR = 0.125
"""A shell node keeps ``d ≥ r + SHELL_FLOOR·h`` at its point: a gap passes a ball up to an eighth of a voxel below its clearance.

At 0 the shell reaches down to the radius and paths hug every surface: on OMPL.app's scenes at 128 voxels
``shortest`` point plans then met thousands of edges that dip into the mesh between two nodes that touch it, and
took 8–70 s to certify them instead of 0.2 s. A point robot now plans without the shell; for a ball, nodes an
eighth of a voxel off the radius keep the ends of its edges off the surface."""
CENTRE_FLOOR = 0.25
"""A shell voxel whose centre keeps ``d ≥ r + CENTRE_FLOOR·h`` is its own node; below, its node is the point of the voxel
the clearance climbs to (:func:`rfvol.climb.climb_clearance`), kept where that keeps :data:`SHELL_FLOOR`. On a row of
centres along a gap's middle the centres keep what the gap allows; between two rows they keep up to ``h/2`` less, and
the climb wins it back."""
CLIMB_FROM = 0.5
"""Voxels climb whose centre keeps at least ``r + (SHELL_FLOOR − CLIMB_FROM)·h``: half a voxel below a node's floor.

Across a plane gap whatever its direction, the voxels whose centres lie within ``h/2`` of its middle join
(a digital plane that thick is connected), so that is all a gap needs. Lower, the voxels that touch a thin wall
climb away from it on both sides: on OMPL.app's bugtrap at 128 voxels (``h`` = 0.5 > ``r``) the edges between
them crossed the wall by the thousand, and the lazy search of a ``shortest`` plan did not converge in 30 rounds."""
APART = 0.25
"""Edges whose climbed ends lie this many voxels farther apart than their centres are certified when the shell is made."""
LAZY_ROUNDS = 12
"""Searches one lazy search may run before it gives up on the shell (the caller then searches without it).

What a search learns is kept for the radius, so a plan that gave up can succeed when asked again. On OMPL.app's
bugtrap at 64 voxels (h = 1.0 against r = 0.422) the ball's first ``zone`` plan needs 7 searches, and with 4 (the
budget before) it gave up and found no path, where a plan made after others held. Twelve covers every row of
``bench/compare.py`` at 64 and 128 voxels that has a path through the shell; bugtrap's ``shortest`` rows at 64
have none and give up after 12 searches in 1.0 s (0.8 s after 4)."""
SURFACE_SLOPE = 0.5
"""A shell voxel from which a neighbour's clearance rises at least this fast (per unit of length) lies by an open surface.

Straight off a plane the clearance rises at slope 1 (at least 0.89 along the nearest of the 26 directions), out
of a concave edge of two planes at right angles at 0.71 and out of a corner of three at 0.58, so those are
surfaces too; a wedge narrower than 60° (slope ``sin(θ/2)``) and the middle of a slot are gaps."""
GAP_REACH = 2
"""Steps (voxels, through the shell) the shell reaches from the voxels of a gap, to join it to the core at its mouths."""
FLOOD_EDGES = 200_000
"""Edges one check certifies at most while it spreads from an edge that fails (:meth:`ShellEdges.check`)."""


def shell_margin(pitch: float) -> float:
    """``h·√3/2``: how far above the radius a voxel centre's clearance frees every edge it has."""
    return pitch * math.sqrt(3) / 2


def shell_floor(pitch: float) -> float:
    """``SHELL_FLOOR·h``: how far above the radius a shell node keeps its clearance."""
    return SHELL_FLOOR * pitch


def climb_reach(pitch: float) -> float:
    """``CLIMB_FROM·h``: how far below :func:`shell_floor` a voxel centre's clearance may lie for its voxel to climb."""
    return CLIMB_FROM * pitch


def _steepest_rise(clearance: NDArray[np.float32], voxels: NDArray[np.intp], pitch: float) -> NDArray[np.float64]:
    """(k,) the largest ``(d_v − d_u) / |v − u|`` over the 26 neighbours ``v`` of each flat voxel ``u`` of ``voxels`` (k,)."""
    shape = clearance.shape
    ijk = np.stack(np.unravel_index(voxels, shape), axis=1)
    here = clearance.reshape(-1)[voxels].astype(np.float64)
    steepest = np.full(len(voxels), -np.inf)
    for offset in OFFSETS:
        there = ijk + offset
        inside = np.all((there >= 0) & (there < np.array(shape)), axis=1)
        rise = (clearance[tuple(there[inside].T)] - here[inside]) / (pitch * float(np.linalg.norm(offset)))
        steepest[inside] = np.maximum(steepest[inside], rise)
    return steepest


class ShellEdges:
    """One ball's region with its shell in the gaps, its nodes' points, and what is known of the shell's edges: certified free or found blocked.

    The shell is used only in the gaps: its voxels within :data:`GAP_REACH` steps
    (through the voxels that may join it) of one from which no neighbour's clearance rises as fast as
    :data:`SURFACE_SLOPE` per unit of length. Beside an open surface the clearance rises
    at slope 1 straight out of it (and at ``cos θ`` along a neighbour's direction θ off
    the normal; the 26 directions come within 27° of any), so the shell there is dropped:
    it would only let paths hug the surface, and beside a thin sheet (a fin, a wall thinner
    than a voxel) it would add a sheet of edges across it, every one of which fails its
    check. On the middle of a gap the clearance rises in no direction but slowly out of
    its mouths, so the shell is kept there and, through its reach, out to the core.

    A shell voxel's node is its centre where that keeps :data:`CENTRE_FLOOR`, else the
    point its clearance climbs to in the voxel; it is in the shell where its node keeps
    :data:`SHELL_FLOOR`. The voxels that climb are those whose centre keeps no less than
    :func:`climb_reach` below that floor.

    Thread-safe: plans of one radius on several threads share it.

    Parameters
    ----------
    certifier : Certifier
    radius : float

    Attributes
    ----------
    region : (nx, ny, nz) bool ndarray
        The voxels the ball may use: the core (``d ≥ r + h·√3/2``) and the shell in the gaps (shared: not to be changed).
    """

    def __init__(self, certifier: Certifier, radius: float) -> None:
        self.certifier = certifier
        self.radius = float(radius)
        grid = certifier.grid
        self.shape: tuple[int, int, int] = grid.shape
        self.core_level = np.float32(radius + shell_margin(grid.pitch))
        self.floor_level = float(radius + shell_floor(grid.pitch))
        clearance = certifier.fields.clearance
        core = clearance >= self.core_level
        candidates = (clearance >= np.float32(self.floor_level - climb_reach(grid.pitch))) & ~core
        # the gap seeds: the candidates the clearance rises from in no direction as it does off a
        # surface; the shell's candidates are the seeds grown GAP_REACH steps within them
        seeds = np.zeros(self.shape, dtype=bool)
        inner = np.flatnonzero(candidates)
        seeds.reshape(-1)[inner[_steepest_rise(clearance, inner, grid.pitch) < SURFACE_SLOPE]] = True
        cube = np.ones((3, 3, 3), dtype=bool)
        gaps = (
            ndimage.binary_dilation(seeds, structure=cube, iterations=GAP_REACH, mask=candidates)
            if seeds.any()
            else seeds
        )
        # Strategy: the gap voxels whose centre keeps CENTRE_FLOOR are their own nodes; the
        # others climb inside their voxel (one batch of exact queries a step for all of them)
        # and join where the point they reach keeps SHELL_FLOOR.
        centre_level = radius + CENTRE_FLOOR * grid.pitch
        low = clearance < np.float32(centre_level)
        climbers = np.flatnonzero(gaps & low)
        points, values = climb_clearance(
            certifier.clearance,
            grid.centres(np.stack(np.unravel_index(climbers, self.shape), axis=1)),
            pitch=grid.pitch,
            enough=centre_level,
        )
        kept = values >= self.floor_level
        self._climbed = climbers[kept]  # sorted flat ids of the voxels whose node is a climbed point
        self._points = points[kept]
        self._lifted: dict[tuple[float, ...], NDArray[np.float32]] = {}  # by λ: F₁ read at the nodes (:meth:`lifted`)
        gaps &= ~low
        gaps.reshape(-1)[self._climbed] = True
        self.region: NDArray[np.bool_] = core | gaps  # writeable: numba compiles read-only arrays apart
        self._known: set[int] = set()  # edges certified or found blocked, by :meth:`_keys`
        self._blocked_keys: set[int] = set()  # those found blocked
        self._blocked: list[NDArray[np.intp]] = []  # their (k, 2, 3) voxel pairs, for the snapshot
        self._snapshot = BlockedEdges.none()
        self._lock = threading.Lock()
        self._certify(*self._climbed_apart())

    def _climbed_apart(self) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """(k, 3) ends of the edges of climbed nodes whose points lie more than :data:`APART`·h farther apart than their centres.

        Two neighbours that climbed apart did so away from something between them: on
        OMPL.app's bugtrap at 128 voxels those were 11% of the climbed nodes' edges and
        held all but 2 of those that fail, so they are certified when the shell is made.
        """
        grid = self.certifier.grid
        u, v = self._region_edges(np.stack(np.unravel_index(self._climbed, self.shape), axis=1))
        spread = np.linalg.norm(self.points(u) - self.points(v), axis=1)
        apart = spread > np.linalg.norm(grid.centres(u) - grid.centres(v), axis=1) + APART * grid.pitch
        return u[apart], v[apart]

    def lifted(self, weighted: NDArray[np.float32], lam: NDArray[np.float64]) -> NDArray[np.float32]:
        """``weighted`` (``F₁`` on the grid, for weights ``lam``) with each climbed voxel's value read at its node: the graph's values.

        The bottleneck tree, the search's costs and a leg's clearance read a node's
        value; at a climbed voxel that is the exact weighted clearance at its point.
        The climb raised the unweighted clearance, up to half a voxel above the
        centre's; with weights other than 1 the weighted value there may be lower than
        the centre's. Kept for the last two ``lam``: a later call with the same ``lam``
        returns the array kept, so ``weighted`` must be ``F₁`` of those weights.

        Parameters
        ----------
        weighted : (nx, ny, nz) float32 ndarray
        lam : (1 + obstacles,) float64 ndarray
            λ of the boundary, then of each obstacle (``SceneFields.weights_of``).
        """
        if len(self._climbed) == 0:
            return weighted
        key = tuple(float(x) for x in lam)
        with self._lock:
            known = self._lifted.get(key)
        if known is not None:
            return known
        out = weighted.copy()
        node = self.certifier.fields.exact_weighted_clearance(self._points, lam)
        out.reshape(-1)[self._climbed] = node.astype(np.float32)
        with self._lock:
            if key in self._lifted:  # another thread made it meanwhile: the same values, one array kept
                return self._lifted[key]
            if len(self._lifted) >= 2:
                self._lifted.pop(next(iter(self._lifted)))
            self._lifted[key] = out
        return out

    def points(self, ijk: NDArray[np.intp]) -> NDArray[np.float64]:
        """(k, 3) the world points of the nodes of voxels ``ijk`` (k, 3): their centres, or the points their clearance climbed to."""
        points = self.certifier.grid.centres(ijk)
        if len(self._climbed) and len(ijk):
            flat = np.ravel_multi_index(tuple(np.asarray(ijk).T), self.shape)
            at = np.minimum(np.searchsorted(self._climbed, flat), len(self._climbed) - 1)
            climbed = self._climbed[at] == flat
            points[climbed] = self._points[at[climbed]]
        return points

    @property
    def blocked(self) -> BlockedEdges:
        """The edges found blocked so far."""
        with self._lock:
            return self._snapshot

    @property
    def counts(self) -> tuple[int, int]:
        """Shell edges certified free and found blocked so far."""
        with self._lock:
            return len(self._known) - len(self._blocked_keys), len(self._blocked_keys)

    def check(self, ijk: NDArray[np.intp]) -> int:
        """Certify the shell edges of the voxel path ``ijk`` (m, 3) not checked yet; the number of its edges known blocked (0: the path holds).

        Where one fails, the shell edges around it are certified too, spreading from
        the ends of every edge that fails until none does (see :meth:`_flood`): a
        thin obstacle with shell voxels on both sides blocks a whole sheet of edges,
        which the searches would otherwise find one crossing at a time. An edge that
        another plan found blocked after this one's search took its snapshot counts
        too: the path is searched again.
        """
        if len(ijk) < 2:
            return 0
        bad = self._certify(ijk[:-1], ijk[1:])
        if len(bad):
            self._flood(bad)
        keys = self._keys(ijk[:-1], ijk[1:])
        with self._lock:
            return sum(k in self._blocked_keys for k in keys.tolist())

    def _region_edges(self, ijk: NDArray[np.intp]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """(n, 3) ends ``u → v`` of the graph's edges from the voxels ``ijk`` (k, 3): each with its 26 neighbours in the region."""
        # Strategy: every voxel with each of its 26 neighbours, kept where the neighbour is on
        # the grid and in the ball's region (an edge of the graph).
        u = np.repeat(ijk, 26, axis=0)
        v = u + np.tile(OFFSETS, (len(ijk), 1))
        inside = np.all((v >= 0) & (v < np.array(self.shape)), axis=1)
        u, v = u[inside], v[inside]
        edge = self.region[tuple(v.T)]
        return u[edge], v[edge]

    def _keys(self, u: NDArray[np.intp], v: NDArray[np.intp]) -> NDArray[np.int64]:
        """(n,) one key per edge ``u[k] – v[k]`` whichever way it is walked: ``min · n + max`` of its flat ends."""
        fu = np.ravel_multi_index(tuple(u.T), self.shape)
        fv = np.ravel_multi_index(tuple(v.T), self.shape)
        return np.asarray(np.minimum(fu, fv) * np.int64(self.certifier.grid.size) + np.maximum(fu, fv), dtype=np.int64)

    def _certify(self, u: NDArray[np.intp], v: NDArray[np.intp]) -> NDArray[np.intp]:
        """Certify the edges ``u[k] → v[k]`` ((n, 3) neighbours) with a shell end not yet known; the (k, 3) ends of those that fail."""
        clearance = self.certifier.fields.clearance
        du, dv = clearance[tuple(u.T)], clearance[tuple(v.T)]
        # the edges with an end in the shell; two core ends need no check
        unsure = np.flatnonzero((du < self.core_level) | (dv < self.core_level))
        if len(unsure) == 0:
            return np.empty((0, 3), dtype=np.intp)
        keys, first = np.unique(self._keys(u[unsure], v[unsure]), return_index=True)
        with self._lock:
            todo = np.array([k not in self._known for k in keys.tolist()], dtype=bool)
        keys, picked = keys[todo], unsure[first[todo]]
        if len(picked) == 0:
            return np.empty((0, 3), dtype=np.intp)
        free = self.certifier.segments_are_free(
            self.points(u[picked]), self.points(v[picked]), np.full(len(picked), self.radius)
        )
        failed = picked[~free]
        with self._lock:
            self._known.update(keys.tolist())
            self._blocked_keys.update(keys[~free].tolist())
            if len(failed):
                self._blocked.append(np.stack([u[failed], v[failed]], axis=1))
                pairs = np.concatenate(self._blocked)
                self._snapshot = BlockedEdges.of(self.shape, pairs[:, 0], pairs[:, 1])
        return np.concatenate([u[failed], v[failed]])

    def _flood(self, seeds: NDArray[np.intp]) -> None:
        """Certify every shell edge of the voxels ``seeds`` (k, 3), then of the ends of those that fail, until none does or :data:`FLOOD_EDGES` are checked."""
        seen: set[int] = set()
        frontier = seeds
        checked = 0
        while len(frontier) and checked < FLOOD_EDGES:
            flat = np.unique(np.ravel_multi_index(tuple(frontier.T), self.shape))
            flat = np.array([f for f in flat.tolist() if f not in seen], dtype=np.intp)
            if len(flat) == 0:
                return
            seen.update(flat.tolist())
            u, v = self._region_edges(np.stack(np.unravel_index(flat, self.shape), axis=1))
            checked += len(u)
            frontier = self._certify(u, v)


@dataclass(frozen=True)
class LazySearch:
    """How a lazy search ended.

    Attributes
    ----------
    found : SearchResult or None
        A least-cost path of the certified graph, or None where none joins the ends (or ``complete`` is False).
    rounds : int
        Searches run.
    complete : bool
        False where it stopped after :data:`LAZY_ROUNDS` searches without a path that holds.
    """

    found: SearchResult | None
    rounds: int
    complete: bool


def lazy_least_cost_path(
    search: Callable[[BlockedEdges], SearchResult | None], edges: ShellEdges, *, rounds: int = LAZY_ROUNDS
) -> LazySearch:
    """Search with the shell edges not yet found blocked until the path found holds (see the module's note).

    Parameters
    ----------
    search : callable
        ``search(blocked)``: a least-cost path that avoids ``blocked`` edges, or None.
    edges : ShellEdges
        The radius's shell edges; what this search learns is kept there.
    rounds : int
        Searches allowed.
    """
    for done in range(1, rounds + 1):
        found = search(edges.blocked)
        if found is None or edges.check(found.ijk) == 0:
            return LazySearch(found, done, True)
    return LazySearch(None, rounds, False)
