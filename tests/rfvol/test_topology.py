"""Betti numbers and homotopic thinning (:mod:`rfvol.topology`), on shapes whose topology is known."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import ndimage

from rfvol.topology import betti, euler_characteristic, thin

CENTRE = np.indices((16, 16, 16)).astype(float) - 7.5
RADIUS = np.sqrt((CENTRE**2).sum(axis=0))
AXIS = np.sqrt(CENTRE[0] ** 2 + CENTRE[1] ** 2)


def _box(lo: tuple[int, int, int], hi: tuple[int, int, int], shape: tuple[int, int, int] = (16, 16, 16)) -> np.ndarray:
    mask = np.zeros(shape, dtype=bool)
    mask[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]] = True
    return mask


SHAPES = {
    "a voxel": (_box((3, 3, 3), (4, 4, 4)), (1, 0, 0), 1),
    "a solid ball": (RADIUS < 6, (1, 0, 0), 1),
    "a hollow ball": ((RADIUS < 7) & (RADIUS > 4), (1, 0, 1), 2),
    "a torus": ((AXIS - 5) ** 2 + CENTRE[2] ** 2 < 3, (1, 1, 0), 0),
    "two blocks": (_box((1, 1, 1), (4, 4, 4)) | _box((8, 8, 8), (12, 12, 12)), (2, 0, 0), 2),
    "blocks touching at a corner": (_box((1, 1, 1), (4, 4, 4)) | _box((4, 4, 4), (7, 7, 7)), (1, 0, 0), 1),
    "a square ring of voxels": (_box((2, 2, 5), (5, 5, 6)) & ~_box((3, 3, 5), (4, 4, 6)), (1, 1, 0), 0),
    "a slab with two holes": (
        _box((1, 1, 4), (14, 8, 6)) & ~_box((3, 3, 4), (5, 5, 6)) & ~_box((9, 3, 4), (11, 5, 6)),
        (1, 2, 0),
        -1,
    ),
}


def test_betti_numbers_and_euler_characteristic_of_known_shapes() -> None:
    for name, (mask, numbers, chi) in SHAPES.items():
        assert betti(mask) == numbers, name
        assert euler_characteristic(mask) == chi, name


def test_thinning_keeps_the_topology_and_shrinks_what_it_can() -> None:
    for name, (mask, numbers, _) in SHAPES.items():
        thinned = thin(mask, np.zeros_like(mask), RADIUS)
        assert betti(thinned) == numbers, name
        assert not (thinned & ~mask).any(), name
    solid = thin(RADIUS < 6, np.zeros((16, 16, 16), dtype=bool), RADIUS)
    assert solid.sum() == 1  # a contractible set thins to one voxel
    shell = thin((RADIUS < 7) & (RADIUS > 4), np.zeros((16, 16, 16), dtype=bool), -RADIUS)
    assert 0 < shell.sum() < ((RADIUS < 7) & (RADIUS > 4)).sum()  # a closed surface, no thicker than needed


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), fill=st.floats(0.3, 0.7), guard=st.floats(0.0, 0.1))
def test_thinning_random_sets_keeps_their_topology_and_their_protected_voxels(
    seed: int, fill: float, guard: float
) -> None:
    rng = np.random.default_rng(seed)
    blobs = ndimage.gaussian_filter(rng.random((12, 12, 12)), 1.0)
    mask = blobs > np.quantile(blobs, 1 - fill)
    protected = mask & (rng.random(mask.shape) < guard)
    thinned = thin(mask, protected, rng.random(mask.shape))
    assert betti(thinned) == betti(mask)
    assert not (thinned & ~mask).any() and not (protected & ~thinned).any()
    again = thin(thinned, protected, rng.random(mask.shape))
    assert np.array_equal(again, thinned)  # nothing simple is left to take
