"""Independent path checker for the tests.

It shares no code with rfvol: distances come from trimesh's proximity queries
(an rtree of triangles), the domain distance is computed here, and a segment
is accepted only when the balls of its samples provably cover it (bisection
until ``(d_a − r) + (d_b − r) ≥ |b − a|`` holds for every piece).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:  # for the annotation only: the checker runs no rfvol code
    from rfvol.planner import Planner


def _clearance(
    points: NDArray[np.float64],
    meshes: Sequence[trimesh.Trimesh],
    bounds: NDArray[np.float64],
    weights: Sequence[float] | None = None,
    boundary_weight: float = 1.0,
) -> NDArray[np.float64]:
    """``min(λ_B d_B, λ_k d_k)`` at points: every weight 1 unless given (one per mesh)."""
    inside_box = np.minimum((points - bounds[0]).min(axis=1), (bounds[1] - points).min(axis=1))
    values = [boundary_weight * inside_box]
    for mesh, weight in zip(meshes, [1.0] * len(meshes) if weights is None else weights, strict=True):
        _, distance, _ = trimesh.proximity.closest_point(mesh, points)
        values.append(weight * np.asarray(distance, dtype=np.float64))
    return np.min(np.stack(values), axis=0)


def world_meshes(planner: Planner) -> list[trimesh.Trimesh]:
    """The planner's obstacles as trimesh meshes placed in the world (rebuilt from raw arrays)."""
    return [trimesh.Trimesh(vertices=o.world_vertices(), faces=o.faces, process=False) for o in planner.scene.obstacles]


def check_path(
    path: ArrayLike,
    meshes: Sequence[trimesh.Trimesh],
    bounds: ArrayLike,
    radius: float,
    *,
    min_piece: float = 1e-9,
) -> float:
    """Assert every segment of ``path`` is free for a ball of ``radius``; return the min sampled clearance.

    Watertight meshes are also checked for the path's first vertex lying outside
    them (covering keeps the rest of the path in the same free component).
    """
    pts = np.asarray(path, dtype=np.float64)
    box = np.asarray(bounds, dtype=np.float64)
    assert pts.ndim == 2 and pts.shape[1] == 3 and len(pts) >= 2
    for mesh in meshes:
        if mesh.is_watertight:
            assert not mesh.contains(pts[:1])[0], "the path starts inside a watertight obstacle"
    lowest = np.inf
    for a, b in itertools.pairwise(pts):
        t0, t1 = np.array([0.0]), np.array([1.0])
        length = float(np.linalg.norm(b - a))
        d0, d1 = _clearance(a[None], meshes, box), _clearance(b[None], meshes, box)
        for _ in range(64):
            lowest = min(lowest, float(d0.min()), float(d1.min()))
            assert d0.min() >= radius and d1.min() >= radius, (
                f"segment {a} → {b} collides (clearance {lowest} < {radius})"
            )
            open_ = (d0 - radius) + (d1 - radius) < (t1 - t0) * length
            if not open_.any():
                break
            t0, t1, d0, d1 = t0[open_], t1[open_], d0[open_], d1[open_]
            assert np.all((t1 - t0) * length > min_piece), f"segment {a} → {b} passes a gap too thin to certify"
            tm = 0.5 * (t0 + t1)
            dm = _clearance(a + tm[:, None] * (b - a), meshes, box)
            t0, t1 = np.concatenate([t0, tm]), np.concatenate([tm, t1])
            d0, d1 = np.concatenate([d0, dm]), np.concatenate([dm, d1])
        else:
            raise AssertionError(f"segment {a} → {b} could not be certified")
    return lowest


def sampled_min_clearance(
    path: ArrayLike, meshes: Sequence[trimesh.Trimesh], bounds: ArrayLike, spacing: float
) -> float:
    """Minimum clearance at samples every ``spacing`` along ``path`` (vertices included)."""
    pts = np.asarray(path, dtype=np.float64)
    samples = [pts[:1]]
    for a, b in itertools.pairwise(pts):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        samples.append(a + (np.arange(1, n + 1) / n)[:, None] * (b - a))
    return float(_clearance(np.concatenate(samples), meshes, np.asarray(bounds, dtype=np.float64)).min())


def clearance_at(
    points: ArrayLike,
    meshes: Sequence[trimesh.Trimesh],
    bounds: ArrayLike,
    weights: Sequence[float] | None = None,
    boundary_weight: float = 1.0,
) -> NDArray[np.float64]:
    """Exact clearance (distance to the nearest mesh or the bounds' faces) at each of ``points``, shape (n,).

    With ``weights`` (one per mesh) and ``boundary_weight``, the weighted clearance ``min(λ_B d_B, λ_k d_k)``.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return _clearance(pts, meshes, np.asarray(bounds, dtype=np.float64), weights, boundary_weight)
