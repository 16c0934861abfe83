"""PNG encoding of the pictures rfvol draws (scene snapshots, field slices), through Pillow."""

from __future__ import annotations

import io

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from rfvol.errors import InvalidParameterError

__all__ = ["encode_png"]


def encode_png(pixels: NDArray[np.uint8]) -> bytes:
    """The PNG file of a picture.

    Parameters
    ----------
    pixels : (h, w, 3) uint8 ndarray or (h, w) uint8 ndarray
        RGB rows from the top, or grey levels.

    Returns
    -------
    bytes
        An 8-bit RGB (or greyscale) PNG.

    Raises
    ------
    InvalidParameterError
        On another dtype or shape, or an empty picture.
    """
    array = np.asanyarray(pixels)
    if array.dtype != np.uint8 or not (array.ndim == 2 or (array.ndim == 3 and array.shape[2] == 3)) or array.size == 0:
        raise InvalidParameterError(
            f"pixels must be a non-empty (h, w, 3) or (h, w) uint8 array, got {array.dtype} of shape {array.shape}",
            parameter="pixels",
            value=array.shape,
        )
    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(array)).save(buffer, format="PNG")
    return buffer.getvalue()
