"""Laplacian of a field and the medial-zone masks (paper §3, docs/design.md §1.6).

The medial zone is the set of free voxels near the crest of ``F_alpha``::

    zone = (F > 0) & (−ΔF · F ≥ τ)

``ΔF`` is the 7-point finite-difference Laplacian divided by ``h²``, so
``−ΔF · F`` is dimensionless and the zone does not thin out as the grid is
refined (a threshold on ``−ΔF · h`` does, docs/design.md §6.7). At ``alpha = 1`` the
zone is the thin skeleton (the medial axis, where the distance function has a
kink); as ``alpha`` falls it thickens.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from rfvol.errors import InvalidParameterError
from rfvol.lattice import on_threads, thread_ranges

__all__ = ["FAMILY_LADDER", "compile_kernels", "crest_measure", "laplacian", "medial_zone"]

FAMILY_LADDER = (1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1)
"""The α a nested, topology-safe zone is built down from (``Planner.family_zone``): each member holds the one before."""


def laplacian(field: NDArray[np.floating], *, pitch: float) -> NDArray[np.float32]:
    """7-point Laplacian ``ΔF`` of a grid field, divided by ``pitch²``.

    Parameters
    ----------
    field : (nx, ny, nz) float ndarray
    pitch : float, keyword-only
        Voxel edge length ``h``.

    Returns
    -------
    (nx, ny, nz) float32 ndarray
        Edge voxels use a replicated (``nearest``) neighbour.
    """
    _check_grid(field, pitch)
    return (ndimage.laplace(field.astype(np.float32, copy=False), mode="nearest") / np.float32(pitch**2)).astype(
        np.float32, copy=False
    )


def _check_grid(field: NDArray[np.floating], pitch: float) -> None:
    """Refuse a field that is not 3-D and a pitch that is not positive."""
    if field.ndim != 3:
        raise InvalidParameterError(f"field must be 3-D, got shape {field.shape}", parameter="field", value=field.shape)
    if not pitch > 0:
        raise InvalidParameterError(f"pitch must be > 0, got {pitch!r}", parameter="pitch", value=pitch)


def crest_measure(field: NDArray[np.floating], *, pitch: float) -> NDArray[np.float32]:
    """``−ΔF · F``: the dimensionless crest measure the zone thresholds."""
    return -laplacian(field, pitch=pitch) * field.astype(np.float32, copy=False)


def medial_zone(field: NDArray[np.floating], *, pitch: float, tau: float) -> NDArray[np.bool_]:
    """Mask of the medial zone of ``field``: free voxels with ``−ΔF · F ≥ tau``.

    The same mask as ``(field > 0) & (crest_measure(field) >= tau)`` bit for bit (tested),
    in one compiled pass over the voxels on the kernels' threads. The field is read as
    float32, as :func:`crest_measure` reads it, ``F > 0`` included (a float64 value below
    float32's smallest is 0 here).

    Parameters
    ----------
    field : (nx, ny, nz) float ndarray
        ``F_alpha``, positive in free space.
    pitch : float, keyword-only
    tau : float, keyword-only
        Threshold, ``>= 0``; 0.5 is the measured default.

    Returns
    -------
    (nx, ny, nz) bool ndarray
    """
    if not tau >= 0:
        raise InvalidParameterError(f"tau must be >= 0, got {tau!r}", parameter="tau", value=tau)
    _check_grid(field, pitch)
    values = np.ascontiguousarray(field, dtype=np.float32).view()
    if values.size == 0:
        return np.zeros(values.shape, dtype=np.bool_)
    values.flags.writeable = False  # one compiled variant, whatever the caller's flags
    out = np.empty(values.shape, dtype=np.bool_)
    scale = np.float32(pitch**2)
    # compared in float64: a tau beyond float32's range must not overflow, it just selects nothing
    on_threads(lambda r: _zone(values, scale, np.float64(tau), r[0], r[1], out), thread_ranges(values.shape[0]))
    return out


@numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _second(before, here, after):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """One axis's second difference as ``ndimage.correlate1d`` makes it for ``[1, −2, 1]``: in float64, stored as float32."""
    return np.float32(np.float64(here) * -2.0 + (np.float64(before) + np.float64(after)) * 1.0)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _zone(field, scale, tau, first, last, out):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``out = (F > 0) & (−(ΔF / scale) · F ≥ tau)`` over x rows ``first … last − 1``, the edges' neighbours replicated.

    ``ΔF`` sums the axes' second differences in float32, x then y then z, as
    ``ndimage.laplace`` does, so the mask is :func:`crest_measure`'s bit for bit.
    """
    nx, ny, nz = field.shape
    for i in range(first, last):
        i0, i1 = max(i - 1, 0), min(i + 1, nx - 1)
        for j in range(ny):
            j0, j1 = max(j - 1, 0), min(j + 1, ny - 1)
            for k in range(nz):
                here = field[i, j, k]
                if not here > 0:
                    out[i, j, k] = False
                    continue
                k0, k1 = max(k - 1, 0), min(k + 1, nz - 1)
                total = _second(field[i0, j, k], here, field[i1, j, k])
                total += _second(field[i, j0, k], here, field[i, j1, k])
                total += _second(field[i, j, k0], here, field[i, j, k1])
                crest = -(total / scale) * here
                out[i, j, k] = np.float64(crest) >= tau


def compile_kernels() -> None:
    """Compile (or load from numba's cache) the zone's kernel on a tiny read-only field."""
    medial_zone(np.ones((2, 2, 2), dtype=np.float32), pitch=1.0, tau=0.5)
