"""The search's cost factors (:mod:`rfvol.costs`) against numpy's float32 operations, bit for bit."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rfvol.costs import search_costs


def reference(
    region: np.ndarray,
    zone: np.ndarray | None,
    weighted: np.ndarray | None,
    radius: float,
    penalty: float,
    pitch: float,
) -> tuple[np.ndarray, np.ndarray | None, tuple[float, float]]:
    """``base``, ``clearance_part`` and their floors over the region, in numpy."""
    one = np.float32(1.0)
    base = np.ones(region.shape, dtype=np.float32) if zone is None else np.where(zone, one, np.float32(penalty))
    if not region.any():
        return base, None, (1.0, 0.0)
    if weighted is None:
        return base, None, (float(base[region].min()), 0.0)
    margin = np.maximum(weighted - np.float32(radius), np.float32(pitch / 4))
    part = base / (margin * margin)
    return base, part, (float(base[region].min()), float(part[region].min()))


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    shape=st.tuples(st.integers(1, 9), st.integers(1, 9), st.integers(1, 7)),
    density=st.sampled_from([0.0, 0.3, 1.0]),
    with_zone=st.booleans(),
    with_clearance=st.booleans(),
    radius=st.floats(0.0, 1.0),
    penalty=st.floats(1.0, 100.0),
    margin=st.floats(0.0, 5.0),
)
def test_the_factors_their_floors_and_their_sum_are_numpy_s(
    seed: int,
    shape: tuple[int, int, int],
    density: float,
    with_zone: bool,
    with_clearance: bool,
    radius: float,
    penalty: float,
    margin: float,
) -> None:
    rng = np.random.default_rng(seed)
    region = rng.random(shape) < density
    zone = rng.random(shape) < 0.5 if with_zone else None
    weighted = rng.uniform(-0.5, 3.0, size=shape).astype(np.float32) if with_clearance else None
    pitch = 0.1
    costs = search_costs(region, zone, weighted, radius=radius, outside_penalty=penalty, pitch=pitch)
    base, part, floors = reference(region, zone, weighted, radius, penalty, pitch)
    assert np.array_equal(costs.base, base)
    assert (costs.clearance_part is None) == (part is None)
    if part is not None:
        assert costs.clearance_part is not None and np.array_equal(costs.clearance_part, part)
    assert costs.floors == floors
    cost, floor = costs.with_reference(2.0, margin)
    scale = 2.0 * margin * margin
    if part is None or scale == 0:
        assert cost is costs.base and floor == floors[0]
    else:
        expected = base + np.float32(scale) * part
        assert np.array_equal(cost, expected)
        assert floor == min(floors[0] + scale * floors[1], float(expected.min()))
