"""The implicit 26-connected voxel graph the compiled searches walk, and the checks on what they read.

The graph is never stored: its nodes are the flat (C-order) indices of a grid's
voxels, and a voxel's neighbours are found by stepping from its index. The
searches over it (:mod:`rfvol.search`, :mod:`rfvol.bottleneck`) take their
steps from :func:`neighbour_steps`, in the order of :data:`rfvol.graph.OFFSETS`
(the stored reference graph's slots), and check their arrays here first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from rfvol.errors import InvalidParameterError

__all__ = [
    "MAX_NODES",
    "BlockedEdges",
    "blocked_bits",
    "check_ends",
    "check_grid",
    "check_node_count",
    "direction_of",
    "float_values",
    "neighbour_steps",
]

MAX_NODES = 2**31 - 1
"""The kernels index voxels with int32."""


@numba.njit(cache=True, nogil=True)
def neighbour_steps(ny, nz, pitch):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The 26 neighbour offsets in the order of :data:`rfvol.graph.OFFSETS`: (di, dj, dk, flat step, half length)."""
    di = np.empty(26, dtype=np.int64)
    dj = np.empty(26, dtype=np.int64)
    dk = np.empty(26, dtype=np.int64)
    half = np.empty(26, dtype=np.float64)
    m = 0
    for a in range(-1, 2):
        for b in range(-1, 2):
            for c in range(-1, 2):
                if a == 0 and b == 0 and c == 0:
                    continue
                di[m], dj[m], dk[m] = a, b, c
                half[m] = 0.5 * (pitch * np.sqrt(a * a + b * b + c * c))
                m += 1
    return di, dj, dk, di * (ny * nz) + dj * nz + dk, half


@numba.njit(cache=True, nogil=True, inline="always")
def blocked_bits(nodes, bits, v):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The directions blocked at voxel ``v`` (bit ``e`` for neighbour slot ``e``): a binary search of the sorted ``nodes``; 0 if absent."""
    lo = 0
    hi = len(nodes)
    while lo < hi:
        mid = (lo + hi) // 2
        if nodes[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    if lo < len(nodes) and nodes[lo] == v:
        return bits[lo]
    return 0


def direction_of(offset: NDArray[np.intp]) -> NDArray[np.intp]:
    """(n,) neighbour slot (the index into :data:`rfvol.graph.OFFSETS`) of (n, 3) offsets in {−1, 0, 1}³ other than 0.

    The slots run over the offsets in C order without the centre, so the opposite
    of slot ``e`` is slot ``25 − e``.
    """
    flat = (offset[:, 0] + 1) * 9 + (offset[:, 1] + 1) * 3 + (offset[:, 2] + 1)
    return np.asarray(flat - (flat > 13), dtype=np.intp)


@dataclass(frozen=True, eq=False)
class BlockedEdges:
    """Edges taken out of the implicit graph: for each voxel with one, the bits of its blocked slots.

    Both ends of an edge carry it (slot ``e`` at one, ``25 − e`` at the other), so a
    search reads only the bits of the voxel it expands.

    Attributes
    ----------
    nodes : (k,) int64 ndarray
        Flat voxel indices, sorted and distinct.
    bits : (k,) int64 ndarray
        Bit ``e`` set where the edge in neighbour slot ``e`` is blocked.
    """

    nodes: NDArray[np.int64]
    bits: NDArray[np.int64]

    @classmethod
    def none(cls) -> BlockedEdges:
        """No edge blocked."""
        return cls(np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64))

    @classmethod
    def of(cls, shape: tuple[int, int, int], u: NDArray[np.intp], v: NDArray[np.intp]) -> BlockedEdges:
        """The edges between the 26-neighbours (n, 3) ``u[k]`` and ``v[k]`` of a grid of ``shape``, at both ends."""
        u = np.asarray(u, dtype=np.intp).reshape(-1, 3)
        v = np.asarray(v, dtype=np.intp).reshape(-1, 3)
        if len(u) == 0:
            return cls.none()
        slot = direction_of(v - u)
        ends = np.concatenate([np.ravel_multi_index(tuple(u.T), shape), np.ravel_multi_index(tuple(v.T), shape)])
        bit = np.left_shift(np.int64(1), np.concatenate([slot, 25 - slot]).astype(np.int64))
        nodes, inverse = np.unique(ends.astype(np.int64), return_inverse=True)
        bits = np.zeros(len(nodes), dtype=np.int64)
        np.bitwise_or.at(bits, inverse, bit)
        return cls(nodes, bits)

    def __len__(self) -> int:
        """Voxels with a blocked edge."""
        return len(self.nodes)


def check_node_count(region: NDArray[np.bool_]) -> None:
    """Refuse a grid of more voxels than the kernels index (:data:`MAX_NODES`)."""
    if region.size > MAX_NODES:
        raise InvalidParameterError(
            f"the search handles grids of at most {MAX_NODES} voxels, got {region.size}",
            parameter="region",
            value=region.shape,
        )


def float_values(values: NDArray[np.floating]) -> NDArray[np.floating]:
    """``values`` as a contiguous float32 or float64 array (no copy when it is one already)."""
    array = np.ascontiguousarray(values)
    return array if array.dtype in (np.float32, np.float64) else array.astype(np.float64)


def check_grid(
    region: NDArray[np.bool_], values: NDArray[np.floating], *, parameter: str
) -> tuple[NDArray[np.bool_], NDArray[np.floating]]:
    """Contiguous region and float values, after checking they are 3-D arrays of one shape with few enough voxels.

    Parameters
    ----------
    region : (nx, ny, nz) bool ndarray
    values : (nx, ny, nz) float ndarray
    parameter : str
        The name of ``values`` in the error.

    Returns
    -------
    region : (nx, ny, nz) bool ndarray, C-contiguous
    values : (nx, ny, nz) float32 or float64 ndarray, C-contiguous
    """
    region = np.ascontiguousarray(region, dtype=np.bool_)
    checked = float_values(values)
    if region.ndim != 3 or checked.shape != region.shape:
        raise InvalidParameterError(
            f"region and {parameter} must be 3-D arrays of one shape, got {region.shape} and {checked.shape}",
            parameter=parameter,
            value=checked.shape,
        )
    check_node_count(region)
    return region, checked


def check_ends(
    region: NDArray[np.bool_], values: NDArray[np.floating], source: tuple[int, int, int], target: tuple[int, int, int]
) -> tuple[NDArray[np.bool_], NDArray[np.floating]]:
    """Contiguous region and float values, after checking shapes and that the ends are region voxels.

    Parameters
    ----------
    region : (nx, ny, nz) bool ndarray
    values : (nx, ny, nz) float ndarray
        The search's cost factors (or values).
    source, target : tuple of 3 int

    Returns
    -------
    region : (nx, ny, nz) bool ndarray, C-contiguous
    values : (nx, ny, nz) float32 or float64 ndarray, C-contiguous
    """
    region, checked = check_grid(region, values, parameter="cost")
    for name, voxel in (("source", source), ("target", target)):
        inside = len(voxel) == 3 and all(0 <= int(v) < n for v, n in zip(voxel, region.shape, strict=True))
        if not inside or not region[tuple(voxel)]:
            raise InvalidParameterError(
                f"{name} {tuple(voxel)} is not a voxel of the region", parameter=name, value=tuple(voxel)
            )
    return region, checked
