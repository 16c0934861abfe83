"""PNG encoding: the file decodes to the very pixels given, and a picture of another kind is refused."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from rfvol.errors import InvalidParameterError
from rfvol.png import encode_png


@pytest.mark.parametrize("shape, mode", [((7, 5, 3), "RGB"), ((7, 5), "L"), ((1, 1, 3), "RGB")])
def test_the_png_decodes_to_the_pixels(shape: tuple[int, ...], mode: str) -> None:
    pixels = np.random.default_rng(3).integers(0, 256, size=shape, dtype=np.uint8)
    data = encode_png(pixels)
    assert data.startswith(b"\x89PNG\r\n\x1a\n")
    with Image.open(io.BytesIO(data)) as picture:
        assert picture.format == "PNG" and picture.mode == mode and picture.size == (shape[1], shape[0])
        assert np.array_equal(np.asarray(picture), pixels)


def test_a_strided_view_is_encoded_as_its_pixels() -> None:
    pixels = np.arange(4 * 6 * 3, dtype=np.uint8).reshape(4, 6, 3)[:, ::2]
    with Image.open(io.BytesIO(encode_png(pixels))) as picture:
        assert np.array_equal(np.asarray(picture), pixels)


@pytest.mark.parametrize(
    "pixels",
    [
        np.zeros((4, 4, 3), dtype=np.float64),
        np.zeros((4, 4, 4), dtype=np.uint8),
        np.zeros((4,), dtype=np.uint8),
        np.zeros((0, 4, 3), dtype=np.uint8),
    ],
)
def test_other_pictures_are_refused(pixels: np.ndarray) -> None:
    with pytest.raises(
        InvalidParameterError, match=r"pixels must be a non-empty \(h, w, 3\) or \(h, w\) uint8 array, got"
    ):
        encode_png(pixels)
