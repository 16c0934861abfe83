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

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from rfvol.errors import InvalidParameterError

__all__ = ["FAMILY_LADDER", "crest_measure", "laplacian", "medial_zone"]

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
    if field.ndim != 3:
        raise InvalidParameterError(f"field must be 3-D, got shape {field.shape}", parameter="field", value=field.shape)
    if not pitch > 0:
        raise InvalidParameterError(f"pitch must be > 0, got {pitch!r}", parameter="pitch", value=pitch)
    return (ndimage.laplace(field.astype(np.float32, copy=False), mode="nearest") / np.float32(pitch**2)).astype(
        np.float32, copy=False
    )


def crest_measure(field: NDArray[np.floating], *, pitch: float) -> NDArray[np.float32]:
    """``−ΔF · F``: the dimensionless crest measure the zone thresholds."""
    return -laplacian(field, pitch=pitch) * field.astype(np.float32, copy=False)


def medial_zone(field: NDArray[np.floating], *, pitch: float, tau: float) -> NDArray[np.bool_]:
    """Mask of the medial zone of ``field``: free voxels with ``−ΔF · F ≥ tau``.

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
    # compared in float64: a tau beyond float32's range must not overflow, it just selects nothing
    return (field > 0) & (crest_measure(field, pitch=pitch) >= np.float64(tau))
