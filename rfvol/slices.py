"""Axis-aligned slices of a scene's grids, as numbers and as colours.

A slice is one layer of a grid-shaped quantity — the combined field ``F_alpha``,
the exact clearance or the medial-zone mask — at a fixed index along one axis,
so a user can look at what the planner sees. :func:`take_slice` cuts it and
:func:`colourise` maps it to an RGB picture (no file formats here: encoding is
the caller's business).
"""

from __future__ import annotations

import operator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rfvol.errors import InvalidParameterError
from rfvol.grid import Grid

__all__ = ["AXES", "QUANTITIES", "Slice", "check_axis", "check_quantity", "colourise", "take_slice"]

AXES: tuple[str, ...] = ("x", "y", "z")
QUANTITIES: tuple[str, ...] = ("field", "clearance", "zone")


@dataclass(frozen=True, eq=False)
class Slice:
    """One layer of a grid quantity.

    Attributes
    ----------
    quantity : {'field', 'clearance', 'zone'}
    axis : {'x', 'y', 'z'}
        The axis held fixed.
    index : int
        Layer index along ``axis``.
    coordinate : float
        World coordinate of the layer's voxel centres along ``axis``.
    axes : tuple of str
        The two in-plane axes, in the order of ``values``' dimensions.
    values : (n, m) float64 ndarray
        The quantity on the layer (the zone as 0.0 / 1.0).
    lower, upper : (2,) float64 ndarray
        World coordinates of the first and last voxel centres in the plane.
    """

    quantity: str
    axis: str
    index: int
    coordinate: float
    axes: tuple[str, str]
    values: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]


def check_quantity(quantity: object) -> str:
    """Check ``quantity`` is one of :data:`QUANTITIES`."""
    if quantity not in QUANTITIES:
        raise InvalidParameterError(
            f"quantity must be one of {list(QUANTITIES)}, got {quantity!r}", parameter="quantity", value=quantity
        )
    return str(quantity)


def check_axis(axis: object) -> int:
    """Index (0, 1, 2) of an axis name ``'x'``, ``'y'`` or ``'z'``."""
    if axis not in AXES:
        raise InvalidParameterError(f"axis must be one of {list(AXES)}, got {axis!r}", parameter="axis", value=axis)
    return AXES.index(str(axis))


def take_slice(volume: NDArray[np.generic], grid: Grid, *, quantity: str, axis: str, index: int) -> Slice:
    """Cut layer ``index`` along ``axis`` out of a grid-shaped ``volume``.

    Parameters
    ----------
    volume : grid-shaped ndarray
        The quantity (float field or boolean mask), shape ``grid.shape``.
    grid : Grid
    quantity : str
        Name recorded in the slice.
    axis : {'x', 'y', 'z'}
    index : int
        ``0 <= index < grid.shape[axis]``.

    Raises
    ------
    InvalidParameterError
        For an unknown axis or an index outside the grid.
    """
    check_quantity(quantity)
    a = check_axis(axis)
    size = grid.shape[a]
    try:
        k = operator.index(index)
    except TypeError:
        raise InvalidParameterError(
            f"index must be an integer, got {index!r}", parameter="index", value=index
        ) from None
    if isinstance(index, bool) or not 0 <= k < size:
        raise InvalidParameterError(
            f"index along {axis} must be in [0, {size - 1}], got {index!r}", parameter="index", value=index
        )
    if volume.shape != grid.shape:
        raise InvalidParameterError(
            f"volume must have the grid's shape {grid.shape}, got {volume.shape}", parameter="volume", value=None
        )
    in_plane = [d for d in range(3) if d != a]
    top = np.array(grid.shape) - 1
    return Slice(
        quantity=quantity,
        axis=AXES[a],
        index=k,
        coordinate=float(grid.origin[a] + k * grid.pitch),
        axes=(AXES[in_plane[0]], AXES[in_plane[1]]),
        values=np.take(volume, k, axis=a).astype(np.float64),
        lower=grid.origin[in_plane].copy(),
        upper=(grid.origin + top * grid.pitch)[in_plane],
    )


def colourise(layer: Slice) -> NDArray[np.uint8]:
    """RGB picture of a slice: first in-plane axis to the right, second upwards.

    Fields and clearances use a diverging map — blue inside obstacles (< 0),
    white on the surface, red far away, scaled by the largest magnitude on the
    layer; the zone is dark blue on white.

    Returns
    -------
    (m, n, 3) uint8 ndarray
        Rows run from the top of the picture (largest second coordinate).
    """
    values = layer.values
    # Strategy: map every value to t in [-1, 1] (sign kept, scaled by the layer's
    # largest magnitude), then blend white towards blue (t < 0) or red (t > 0).
    if layer.quantity == "zone":
        t = -values  # zone voxels (1.0) come out dark blue, the rest white
    else:
        scale = float(np.max(np.abs(values))) or 1.0
        t = np.clip(values / scale, -1.0, 1.0)
    white = np.array([255.0, 255.0, 255.0])
    blue = np.array([33.0, 72.0, 168.0])
    red = np.array([178.0, 24.0, 43.0])
    # weight of the end colour at each pixel, and which end it is
    amount = np.abs(t)[..., None]
    end = np.where((t < 0)[..., None], blue, red)
    rgb = white * (1.0 - amount) + end * amount
    # values[u, v] → picture row (top = largest v), column u
    picture = np.transpose(rgb, (1, 0, 2))[::-1]
    return np.ascontiguousarray(np.rint(picture).astype(np.uint8))
