"""Slices: the right layer, the right coordinates, colours that keep the sign."""

from __future__ import annotations

import numpy as np
import pytest

from rfvol.errors import InvalidParameterError
from rfvol.planner import Planner
from rfvol.slices import colourise, take_slice


@pytest.mark.parametrize(("axis", "dim"), [("x", 0), ("y", 1), ("z", 2)])
def test_slice_is_the_layer_of_the_volume(slot_planner: Planner, axis: str, dim: int) -> None:
    grid = slot_planner.grid
    volume = slot_planner.fields.clearance
    index = grid.shape[dim] // 3
    layer = take_slice(volume, grid, quantity="clearance", axis=axis, index=index)
    assert np.array_equal(layer.values, np.take(volume, index, axis=dim))
    assert layer.coordinate == pytest.approx(grid.origin[dim] + index * grid.pitch)
    others = [d for d in range(3) if d != dim]
    assert layer.axes == tuple("xyz"[d] for d in others)
    assert np.allclose(layer.lower, grid.origin[others])
    assert np.allclose(layer.upper, grid.origin[others] + (np.array(grid.shape)[others] - 1) * grid.pitch)


def test_planner_slice_defaults_to_the_middle_layer_of_the_field(slot_planner: Planner) -> None:
    layer = slot_planner.slice()
    assert layer.axis == "z" and layer.index == slot_planner.grid.shape[2] // 2
    assert np.array_equal(layer.values, slot_planner.combined_field(alpha=slot_planner.scene.alpha)[:, :, layer.index])
    zone = slot_planner.slice("zone", axis="x", index=3, alpha=1.0)
    expected = slot_planner.zone(alpha=1.0, tau=slot_planner.scene.tau) & slot_planner.region(0.0)
    assert np.array_equal(zone.values, expected[3].astype(float))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"quantity": "speed"}, r"^quantity must be one of \['field', 'clearance', 'zone'\], got 'speed'$"),
        ({"axis": "w"}, r"^axis must be one of \['x', 'y', 'z'\], got 'w'$"),
        ({"index": 99}, r"^index along z must be in \[0, \d+\], got 99$"),
        ({"index": -1}, r"^index along z must be in \[0, \d+\], got -1$"),
        ({"index": 1.5}, r"^index must be an integer, got 1.5$"),
        ({"index": True}, r"^index along z must be in"),
    ],
)
def test_slice_errors(slot_planner: Planner, kwargs: dict, message: str) -> None:
    with pytest.raises(InvalidParameterError, match=message):
        slot_planner.slice(**kwargs)


def test_colours_keep_the_sign_and_the_orientation(slot_planner: Planner) -> None:
    layer = slot_planner.slice("clearance", axis="z", index=3)
    picture = colourise(layer)
    nx, ny = layer.values.shape
    assert picture.shape == (ny, nx, 3) and picture.dtype == np.uint8
    # bottom-left pixel is voxel (0, 0); top-right is (nx-1, ny-1)
    inside = np.argwhere(layer.values < 0)
    i, j = inside[0]
    red, _green, blue = picture[ny - 1 - j, i].astype(int)
    assert blue > red  # inside an obstacle: blue
    far = np.unravel_index(np.argmax(layer.values), layer.values.shape)
    red, _green, blue = picture[ny - 1 - far[1], far[0]].astype(int)
    assert red > blue  # far from everything: red
