"""Distances from points to one triangle mesh: a numpy reference and a fast path.

Sign convention (stated once, converted here where a library's value enters
rfvol): positive in free space, i.e. outside the obstacle. A watertight mesh
is negative inside; a mesh that is not watertight gets the unsigned distance
(a ball of radius r > 0 never crosses the band ``d < r``, so planning needs
no inside test). open3d's signed distance is already negative inside, so it is
used as it comes; trimesh's (positive inside) is never used.

Two implementations must agree to ``TOL.backend_agreement * scale``:

* the reference — vectorised point-to-triangle distances for every face,
  folded with ``r_and`` at ``alpha = 1`` (that is, ``min``), signed by the
  generalised winding number;
* the fast path — ``open3d.t.geometry.RaycastingScene`` (an Embree BVH).

open3d computes in float32 (docs/design.md §6.5), so both the mesh and the queries
are recentred on the mesh's bounding-box centre before they reach it.
"""

from __future__ import annotations

import functools
import importlib
import warnings
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rfvol.convex_walk import ConvexWalk, convex_walk
from rfvol.errors import InvalidParameterError, MeshError
from rfvol.grid import check_points
from rfvol.rfunctions import r_and
from rfvol.triangle_tree import TriangleTree, behind_every_face, triangle_tree

__all__ = [
    "Backend",
    "MeshDistance",
    "open3d_module",
    "point_triangle_distance",
    "resolve_backend",
    "winding_number",
]

Backend = Literal["auto", "open3d", "reference"]

# Point–face pairs evaluated at once by the reference (bounds its memory to ~100 MB).
_PAIR_BLOCK = 1 << 18
CONVEX_PAIRS = 1 << 26
"""A mesh is checked for convexity (:attr:`MeshDistance.convex`) up to this many face-vertex pairs; a larger one counts as not convex."""


@functools.cache
def open3d_module() -> Any | None:
    """Import open3d once; return the module, or ``None`` with a warning if it cannot load.

    The warning names the missing system library when the import failed on one
    (open3d needs ``libusb-1.0-0``; on Debian: ``apt-get install libusb-1.0-0``).
    """
    try:
        return importlib.import_module("open3d")
    except ImportError as exc:
        text = str(exc)
        hint = ""
        if "libusb" in text:
            hint = " Install the system library libusb-1.0-0 (Debian: apt-get install libusb-1.0-0)."
        elif ".so" in text:
            hint = f" A system library is missing ({text.split(':')[0]})."
        warnings.warn(
            f"open3d could not be imported ({text}); rfvol falls back to the slower numpy reference distance.{hint}",
            RuntimeWarning,
            stacklevel=2,
        )
        return None


def resolve_backend(backend: str) -> Literal["open3d", "reference"]:
    """Turn ``auto`` into the backend that will run; check the name."""
    if backend not in ("auto", "open3d", "reference"):
        raise InvalidParameterError(
            f"backend must be 'auto', 'open3d' or 'reference', got {backend!r}",
            parameter="backend",
            value=backend,
        )
    if backend == "reference":
        return "reference"
    if open3d_module() is None:
        if backend == "open3d":
            raise InvalidParameterError(
                "backend='open3d' was asked for but open3d cannot be imported",
                parameter="backend",
                value=backend,
            )
        return "reference"
    return "open3d"


def point_triangle_distance(points: ArrayLike, triangles: ArrayLike) -> NDArray[np.float64]:
    """Exact unsigned distance from each point to the nearest of the triangles.

    Parameters
    ----------
    points : (n, 3) array_like
        Query points.
    triangles : (m, 3, 3) array_like
        Triangle corners; triangles must have non-zero area.

    Returns
    -------
    (n,) float64 ndarray
        ``min`` over faces (``r_and`` at ``alpha = 1``) of the point-to-face distance.
    """
    pts = check_points(points)
    tri = np.asarray(triangles, dtype=np.float64)
    if tri.ndim != 3 or tri.shape[1:] != (3, 3):
        raise InvalidParameterError(
            f"triangles must have shape (m, 3, 3), got shape {tri.shape}",
            parameter="triangles",
            value=tri.shape,
        )
    result = np.full(len(pts), np.inf)
    if len(tri) == 0:
        return result
    face_block = max(1, min(len(tri), _PAIR_BLOCK // max(1, min(len(pts), 4096))))
    point_block = max(1, _PAIR_BLOCK // face_block)
    for f0 in range(0, len(tri), face_block):
        block = tri[f0 : f0 + face_block]
        for p0 in range(0, len(pts), point_block):
            sl = slice(p0, p0 + point_block)
            nearest = np.sqrt(_squared_distance_block(pts[sl], block).min(axis=1))
            result[sl] = r_and(result[sl], nearest, alpha=1.0)
    return result


def _squared_distance_block(points: NDArray[np.float64], tri: NDArray[np.float64]) -> NDArray[np.float64]:
    """(p, f) squared distances from ``points`` (p, 3) to triangles ``tri`` (f, 3, 3)."""
    # Strategy: Ericson's closest-point-on-triangle (Real-Time Collision Detection
    # §5.1.5), evaluated for every point–face pair at once. Each of the seven
    # Voronoi regions of a triangle (3 vertices, 3 edges, the face) gives the
    # closest point as a + s·ab + t·ac; np.select picks the first region whose
    # test holds, in Ericson's order, and the distance is |ap − s·ab − t·ac|.
    a = tri[None, :, 0, :]
    ab = (tri[:, 1, :] - tri[:, 0, :])[None]
    ac = (tri[:, 2, :] - tri[:, 0, :])[None]
    ap = points[:, None, :] - a
    # projections of the point, relative to each corner, on the two edge directions
    d1 = np.einsum("pfk,pfk->pf", np.broadcast_to(ab, ap.shape), ap)
    d2 = np.einsum("pfk,pfk->pf", np.broadcast_to(ac, ap.shape), ap)
    ab_ab = np.einsum("fk,fk->f", ab[0], ab[0])[None]
    ab_ac = np.einsum("fk,fk->f", ab[0], ac[0])[None]
    ac_ac = np.einsum("fk,fk->f", ac[0], ac[0])[None]
    d3 = d1 - ab_ab  # ab · (p − b)
    d4 = d2 - ab_ac  # ac · (p − b)
    d5 = d1 - ab_ac  # ab · (p − c)
    d6 = d2 - ac_ac  # ac · (p − c)
    # signed areas that decide the edge regions
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    with np.errstate(divide="ignore", invalid="ignore"):
        v_ab = d1 / (d1 - d3)
        w_ac = d2 / (d2 - d6)
        w_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        denom = va + vb + vc
        v_in = vb / denom
        w_in = vc / denom
    regions = [
        (d1 <= 0) & (d2 <= 0),  # vertex a
        (d3 >= 0) & (d4 <= d3),  # vertex b
        (vc <= 0) & (d1 >= 0) & (d3 <= 0),  # edge ab
        (d6 >= 0) & (d5 <= d6),  # vertex c
        (vb <= 0) & (d2 >= 0) & (d6 <= 0),  # edge ac
        (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),  # edge bc
    ]
    zero = np.zeros_like(d1)
    one = np.ones_like(d1)
    s = np.select(regions, [zero, one, v_ab, zero, zero, 1.0 - w_bc], default=v_in)
    t = np.select(regions, [zero, zero, zero, one, w_ac, w_bc], default=w_in)
    diff = ap - s[..., None] * ab - t[..., None] * ac
    return np.einsum("pfk,pfk->pf", diff, diff)


def winding_number(points: ArrayLike, triangles: ArrayLike) -> NDArray[np.float64]:
    """Generalised winding number of a closed triangle mesh at each point.

    Parameters
    ----------
    points : (n, 3) array_like
    triangles : (m, 3, 3) array_like

    Returns
    -------
    (n,) float64 ndarray
        About ±1 inside a watertight mesh (sign from its orientation), 0 outside.
    """
    pts = check_points(points)
    tri = np.asarray(triangles, dtype=np.float64)
    total = np.zeros(len(pts))
    face_block = max(1, _PAIR_BLOCK // max(1, len(pts)))
    # Strategy: Van Oosterom–Strackee solid angle of each triangle seen from each
    # point, Ω = 2·atan2(a·(b×c), |a||b||c| + (a·b)|c| + (a·c)|b| + (b·c)|a|),
    # with a, b, c the corners relative to the point; the sum over faces is 4π
    # times the winding number.
    for f0 in range(0, len(tri), face_block):
        corners = tri[None, f0 : f0 + face_block] - pts[:, None, None, :]
        a, b, c = corners[:, :, 0], corners[:, :, 1], corners[:, :, 2]
        la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
        det = np.einsum("pfk,pfk->pf", a, np.cross(b, c))
        dot_ab = np.einsum("pfk,pfk->pf", a, b)
        dot_ac = np.einsum("pfk,pfk->pf", a, c)
        dot_bc = np.einsum("pfk,pfk->pf", b, c)
        denom = la * lb * lc + dot_ab * lc + dot_ac * lb + dot_bc * la
        total += (2.0 * np.arctan2(det, denom)).sum(axis=1)
    return total / (4.0 * np.pi)


class MeshDistance:
    """Distance from points (in the mesh's own frame) to one triangle mesh.

    The acceleration structure is built once and reused for every query, so a
    rigidly moved obstacle is answered by mapping the query points into its
    frame instead of rebuilding anything.

    Parameters
    ----------
    vertices : (v, 3) array_like
    faces : (f, 3) array_like of int
        Triangles of non-zero area (see :func:`rfvol.mesh_io.clean_mesh`).
    watertight : bool
        Signed (negative inside) when True, unsigned otherwise.
    backend : {'auto', 'open3d', 'reference'}
    """

    def __init__(
        self,
        vertices: ArrayLike,
        faces: ArrayLike,
        *,
        watertight: bool,
        backend: Backend = "auto",
    ) -> None:
        verts = np.asarray(vertices, dtype=np.float64)
        tris = np.asarray(faces, dtype=np.int64)
        if verts.ndim != 2 or verts.shape[1] != 3 or tris.ndim != 2 or tris.shape[1] != 3:
            raise MeshError(
                f"a mesh needs vertices (v, 3) and faces (f, 3), got {verts.shape} and {tris.shape}",
                parameter="mesh",
                value=(verts.shape, tris.shape),
            )
        if len(tris) == 0:
            raise MeshError("a mesh needs at least one triangle", parameter="mesh", value=0)
        self.vertices = verts
        self.faces = tris
        self.watertight = bool(watertight)
        self.backend = resolve_backend(backend)
        self.centre = 0.5 * (verts.min(axis=0) + verts.max(axis=0))
        self._scene: Any = None
        if self.backend == "open3d":
            o3d: Any = open3d_module()
            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(
                o3d.core.Tensor((verts - self.centre).astype(np.float32)),
                o3d.core.Tensor(tris.astype(np.uint32)),
            )
            self._scene = scene

    @property
    def triangles(self) -> NDArray[np.float64]:
        """(f, 3, 3) corners of every face."""
        return self.vertices[self.faces]

    @functools.cached_property
    def convex(self) -> bool:
        """Whether the mesh is the boundary of a convex body, so that its signed distance is a convex function.

        True when it is watertight, every vertex lies on or behind every face's plane
        (within ``1e-9`` of its size: each face is outward, on the vertices' hull), it
        encloses a volume, and its winding number at the vertices' centroid (inside
        the hull) is 1: it covers the hull's boundary once. Checked for meshes of up
        to :data:`CONVEX_PAIRS` face-vertex pairs; a larger one counts as not convex.
        """
        if not self.watertight or len(self.faces) * len(self.vertices) > CONVEX_PAIRS or len(self.vertices) < 4:
            return False
        vertices = np.ascontiguousarray(self.vertices - self.centre)
        tri = vertices[self.faces]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area = np.linalg.norm(cross, axis=1)
        if (area <= 0).any():
            return False
        normal = np.ascontiguousarray(cross / area[:, None])
        offset = np.einsum("fa,fa->f", normal, tri[:, 0])
        size = float(np.abs(vertices).max())
        if not behind_every_face(vertices, normal, offset, 1e-9 * size):
            return False
        volume = float(np.einsum("fa,fa->", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))) / 6.0
        if volume <= 1e-9 * size**3:
            return False  # flat: no inside
        return bool(abs(winding_number(vertices.mean(axis=0)[None], tri)[0] - 1.0) <= 1e-6)

    @functools.cached_property
    def tree(self) -> TriangleTree:
        """The bounding-box tree of the faces, in the mesh's frame (:mod:`rfvol.triangle_tree`), built once."""
        return triangle_tree(self.triangles)

    @functools.cached_property
    def walk(self) -> ConvexWalk | None:
        """The vertices and edges that prove a convex mesh's distances by a plane (:mod:`rfvol.convex_walk`); None when not :attr:`convex`."""
        return convex_walk(self.vertices, self.faces, self.tree.order) if self.convex else None

    def distance(self, points: ArrayLike, threads: int = 0) -> NDArray[np.float64]:
        """Distance from ``points`` to the surface; negative inside a watertight mesh.

        Parameters
        ----------
        points : (n, 3) array_like
            Query points in the mesh's frame.
        threads : int
            Threads open3d may use (0: all the machine's); the values do not depend on it.

        Returns
        -------
        (n,) float64 ndarray
        """
        pts = check_points(points)
        if self.backend == "open3d":
            return self._distance_open3d(pts, threads)
        return self._distance_reference(pts)

    def _distance_reference(self, pts: NDArray[np.float64]) -> NDArray[np.float64]:
        tri = self.triangles - self.centre
        local = pts - self.centre
        dist = point_triangle_distance(local, tri)
        if self.watertight:
            inside = np.abs(winding_number(local, tri)) > 0.5
            dist[inside] *= -1.0
        return dist

    def _distance_open3d(self, pts: NDArray[np.float64], threads: int) -> NDArray[np.float64]:
        o3d: Any = open3d_module()
        query = o3d.core.Tensor((pts - self.centre).astype(np.float32))
        if self.watertight:
            # open3d: negative inside, as rfvol; three rays vote on the inside test
            values = self._scene.compute_signed_distance(query, nthreads=threads, nsamples=3)
        else:
            values = self._scene.compute_distance(query, nthreads=threads)
        return values.numpy().astype(np.float64)
