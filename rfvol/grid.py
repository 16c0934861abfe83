"""The voxel grid: bounds → pitch and shape, with a voxel limit checked first.

Voxel ``(i, j, k)`` has its centre at ``origin + (i, j, k) * pitch``; the
origin is the centre of the first voxel, half a pitch inside the lower bound.
The pitch is the same along all three axes. Grids are C-ordered: ``x`` is the
slowest axis, ``z`` the fastest.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rfvol.errors import GridTooLargeError, InvalidParameterError, PointOutsideBoundsError

__all__ = ["DEFAULT_MAX_VOXELS", "Grid", "check_bounds", "check_points", "index_box"]

DEFAULT_MAX_VOXELS = 32_000_000
"""Default voxel limit: a build peaks at 12–60 bytes per voxel (docs/benchmarks.md), about 2 GB here."""


def index_box(mask: NDArray[np.bool_], *, margin: int = 1) -> tuple[slice, ...] | None:
    """Index box around the True voxels of ``mask``, grown by ``margin`` and clipped to it; None if none is True."""
    hits = np.argwhere(mask)
    if not len(hits):
        return None
    lo = np.maximum(hits.min(axis=0) - margin, 0)
    hi = np.minimum(hits.max(axis=0) + 1 + margin, mask.shape)
    return tuple(slice(int(a), int(b)) for a, b in zip(lo, hi, strict=True))


BOUNDS_RANGE = (1e-6, 1e9)
"""Shortest side and largest coordinate magnitude of planning bounds: pitches, their squares
and float32 distances stay finite and non-zero in between."""


def check_bounds(bounds: ArrayLike) -> NDArray[np.float64]:
    """Validate planning bounds.

    Parameters
    ----------
    bounds : (2, 3) array_like
        ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]``.

    Returns
    -------
    (2, 3) float64 ndarray
    """
    try:
        arr = np.asarray(bounds, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"bounds must be [[xmin, ymin, zmin], [xmax, ymax, zmax]], got {bounds!r}",
            parameter="bounds",
            value=bounds,
        ) from None
    if arr.shape != (2, 3):
        raise InvalidParameterError(
            f"bounds must have shape (2, 3), got shape {arr.shape}", parameter="bounds", value=bounds
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidParameterError(f"bounds must be finite, got {arr.tolist()}", parameter="bounds", value=bounds)
    if not np.all(arr[1] > arr[0]):
        raise InvalidParameterError(
            f"bounds must have max > min on every axis, got {arr.tolist()}",
            parameter="bounds",
            value=bounds,
        )
    low, high = BOUNDS_RANGE
    extent = arr[1] - arr[0]
    if np.abs(arr).max() > high or extent.min() < low:
        raise InvalidParameterError(
            f"bounds must lie within ±{high:g} with every side at least {low:g} long, got {arr.tolist()}",
            parameter="bounds",
            value=bounds,
        )
    return arr


def check_points(points: ArrayLike, *, parameter: str = "points") -> NDArray[np.float64]:
    """Validate an ``(n, 3)`` array of finite points (a single ``(3,)`` point is promoted)."""
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"{parameter} must be numbers [x, y, z], got {points!r}", parameter=parameter, value=points
        ) from None
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidParameterError(
            f"{parameter} must have shape (n, 3), got shape {arr.shape}",
            parameter=parameter,
            value=points,
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidParameterError(
            f"{parameter} must be finite, got {arr.tolist()}", parameter=parameter, value=points
        )
    return arr


@dataclass(frozen=True, eq=False)
class Grid:
    """A regular voxel grid over the planning bounds.

    Attributes
    ----------
    bounds : (2, 3) float ndarray
        The planning volume.
    pitch : float
        Voxel edge length ``h``.
    shape : tuple of 3 int
        Voxels along x, y, z.
    """

    bounds: NDArray[np.float64]
    pitch: float
    shape: tuple[int, int, int]

    @classmethod
    def from_bounds(
        cls,
        bounds: ArrayLike,
        *,
        resolution: int | np.integer | None = None,
        pitch: float | None = None,
        max_voxels: int = DEFAULT_MAX_VOXELS,
    ) -> Grid:
        """Make a grid from bounds and a resolution or a pitch (exactly one).

        Parameters
        ----------
        bounds : (2, 3) array_like
            Planning volume.
        resolution : int, optional
            Voxels along the longest side of the bounds.
        pitch : float, optional
            Voxel edge length.
        max_voxels : int
            Limit checked before anything is allocated.

        Raises
        ------
        GridTooLargeError
            When the grid would hold more than ``max_voxels`` voxels.
        InvalidParameterError
            For bad bounds, or when both or neither of resolution and pitch are given.
        """
        box = check_bounds(bounds)
        extent = box[1] - box[0]
        if (resolution is None) == (pitch is None):
            raise InvalidParameterError(
                f"give exactly one of resolution and pitch, got resolution={resolution!r}, pitch={pitch!r}",
                parameter="resolution",
                value=resolution,
            )
        if resolution is not None:
            if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)):
                raise InvalidParameterError(
                    f"resolution must be an integer voxel count, got {resolution!r}",
                    parameter="resolution",
                    value=resolution,
                )
            if not 2 <= resolution <= 100_000:
                raise InvalidParameterError(
                    f"resolution must be between 2 and 100000 voxels, got {resolution!r}",
                    parameter="resolution",
                    value=resolution,
                )
            step = float(extent.max()) / int(resolution)
            param, given = "resolution", resolution
        else:
            try:
                if isinstance(pitch, (bool, str, bytes)):
                    raise TypeError
                step = float(pitch)  # type: ignore[arg-type]
            except (TypeError, ValueError):
                step = math.nan
            if not math.isfinite(step) or step <= 0:
                raise InvalidParameterError(
                    f"pitch must be a positive number, got {pitch!r}", parameter="pitch", value=pitch
                )
            param, given = "pitch", pitch  # type: ignore[assignment]
        with np.errstate(over="ignore"):
            counts = np.maximum(1, np.ceil(extent / step - 1e-9)).astype(np.float64)
            total = float(np.prod(counts))
        if not math.isfinite(total) or total > max_voxels:
            if not np.all(counts <= max_voxels):
                raise GridTooLargeError(
                    f"{param}={given!r} gives more than {max_voxels} voxels along one axis alone, "
                    f"over the limit of {max_voxels}",
                    parameter=param,
                    value=given,
                )
            raise GridTooLargeError(
                f"{param}={given!r} gives a grid of {int(counts[0])}×{int(counts[1])}×"
                f"{int(counts[2])} = {total:.0f} voxels, over the limit of {max_voxels}",
                parameter=param,
                value=given,
            )
        shape = (int(counts[0]), int(counts[1]), int(counts[2]))
        return cls(bounds=box, pitch=step, shape=shape)

    def same_as(self, other: Grid) -> bool:
        """Whether ``other`` has the same bounds, pitch and shape (voxel for voxel the same grid)."""
        return (
            self.shape == other.shape and self.pitch == other.pitch and bool(np.array_equal(self.bounds, other.bounds))
        )

    @property
    def origin(self) -> NDArray[np.float64]:
        """(3,) centre of voxel (0, 0, 0)."""
        return self.bounds[0] + 0.5 * self.pitch

    @property
    def size(self) -> int:
        """Number of voxels."""
        return int(np.prod(self.shape))

    @property
    def scale(self) -> float:
        """Diagonal of the bounds: the length tolerances are relative to."""
        return float(np.linalg.norm(self.bounds[1] - self.bounds[0]))

    def axes(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Voxel-centre coordinates along x, y and z: arrays of length ``shape[a]``."""
        o = self.origin
        return tuple(o[a] + self.pitch * np.arange(self.shape[a]) for a in range(3))

    def slab_points(self, start: int, stop: int) -> NDArray[np.float64]:
        """Centres of the voxels with ``start <= i < stop``, C-ordered.

        Returns
        -------
        ((stop − start) · ny · nz, 3) float64 ndarray
        """
        x, y, z = self.axes()
        gx, gy, gz = np.meshgrid(x[start:stop], y, z, indexing="ij")
        return np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)

    def slabs(self, max_points: int = 1 << 18) -> Iterator[tuple[int, int]]:
        """Split the x axis into slabs of at most ``max_points`` voxels each."""
        per_slab = self.shape[1] * self.shape[2]
        step = max(1, max_points // per_slab)
        for start in range(0, self.shape[0], step):
            yield start, min(self.shape[0], start + step)

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """(n,) mask of the points inside the closed bounds."""
        pts = check_points(points)
        return np.all((pts >= self.bounds[0]) & (pts <= self.bounds[1]), axis=1)

    def index_of(self, points: ArrayLike) -> NDArray[np.intp]:
        """(n, 3) index of the voxel whose centre is nearest, clipped into the grid."""
        pts = check_points(points)
        ijk = np.rint((pts - self.origin) / self.pitch).astype(np.intp)
        return np.clip(ijk, 0, np.asarray(self.shape) - 1)

    def nearest_values(
        self, values: NDArray[np.floating], points: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The value at the voxel :meth:`index_of` picks for each point, and the point's distance from that voxel's centre.

        Parameters
        ----------
        values : (nx, ny, nz) float32 or float64 ndarray
            A field on this grid (the warm-up compiles the kernel for writeable arrays of
            these two types; others compile on first use).
        points : (n, 3) array_like
            World points, inside the grid or not (outside, the nearest voxel on its faces).

        Returns
        -------
        value : (n,) float64 ndarray
        away : (n,) float64 ndarray
            ``|p − c|`` for the voxel centre ``c``.

        Raises
        ------
        InvalidParameterError
            On points that are not finite (n, 3), or ``values`` of another shape.
        """
        pts = np.ascontiguousarray(check_points(points))
        field = np.ascontiguousarray(values)
        if field.shape != self.shape:
            raise InvalidParameterError(
                f"values must have the grid's shape {self.shape}, got {field.shape}",
                parameter="values",
                value=field.shape,
            )
        return _nearest_values(pts, self.origin, float(self.pitch), field)

    def centres(self, ijk: ArrayLike) -> NDArray[np.float64]:
        """(n, 3) world coordinates of voxel centres for integer indices ``ijk`` (n, 3)."""
        return self.origin + self.pitch * np.asarray(ijk, dtype=np.float64)

    def require_inside(self, point: ArrayLike, *, parameter: str) -> NDArray[np.float64]:
        """Return ``point`` as a (3,) array, raising if it lies outside the bounds."""
        pts = check_points(point, parameter=parameter)
        if pts.shape[0] != 1:
            raise InvalidParameterError(
                f"{parameter} must be one point [x, y, z], got shape {pts.shape}",
                parameter=parameter,
                value=point,
            )
        if not self.contains(pts)[0]:
            raise PointOutsideBoundsError(
                f"{parameter} {pts[0].tolist()} lies outside the bounds {self.bounds.tolist()}",
                parameter=parameter,
                value=pts[0].tolist(),
            )
        return pts[0]


@numba.njit(cache=True, nogil=True, inline="always")
def _nearest_index(x, origin, pitch, count):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The index along one axis whose centre is nearest ``x`` (clipped into ``count``), and ``x`` less that centre."""
    i = min(max(int(np.rint((x - origin) / pitch)), 0), count - 1)
    return i, x - (origin + pitch * i)


@numba.njit(cache=True, nogil=True)
def _nearest_values(points, origin, pitch, values):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """:meth:`Grid.nearest_values` in one pass: the same rounding and clipping as :meth:`Grid.index_of`."""
    shape = values.shape
    value = np.empty(len(points))
    away = np.empty(len(points))
    for m in range(len(points)):
        i, gi = _nearest_index(points[m, 0], origin[0], pitch, shape[0])
        j, gj = _nearest_index(points[m, 1], origin[1], pitch, shape[1])
        k, gk = _nearest_index(points[m, 2], origin[2], pitch, shape[2])
        value[m] = values[i, j, k]
        away[m] = np.sqrt(gi * gi + gj * gj + gk * gk)
    return value, away


def compile_kernel() -> None:
    """Compile (or load from numba's disk cache) :meth:`Grid.nearest_values`' kernel for the fields' float32 and float64."""
    for dtype in (np.float32, np.float64):
        for writeable in (True, False):  # a read-only array is a type of its own to numba
            values = np.zeros((1, 1, 1), dtype=dtype)
            values.flags.writeable = writeable
            _nearest_values(np.zeros((1, 3)), np.zeros(3), 1.0, values)
