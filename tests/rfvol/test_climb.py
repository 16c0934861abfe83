"""The climb of a node's clearance inside its voxel, against closed forms and a brute-force search of the cube."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from scenes import narrow_slot_scene

from rfvol.climb import CUBE_SHARE, climb_clearance
from rfvol.planner import Planner

PITCH = 0.2


@given(
    normal=st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1),
    offset=st.floats(-2 * PITCH, 2 * PITCH),
)
def test_beside_a_plane_gap_the_climb_reaches_the_best_point_of_the_cube(
    normal: tuple[float, float, float], offset: float
) -> None:
    """A gap of half-width 1 round the plane ``n·p = offset``: the best clearance in the cube is ``1 − max(0, |offset| − half·|n|₁)``."""
    n = np.array(normal) / np.linalg.norm(normal)

    def clearance(points: np.ndarray) -> np.ndarray:
        return 1.0 - np.abs(points @ n - offset)

    points, values = climb_clearance(clearance, np.zeros((1, 3)), pitch=PITCH)
    best = 1.0 - max(0.0, abs(offset) - CUBE_SHARE * PITCH * np.abs(n).sum())
    assert values[0] <= best + 1e-12
    assert values[0] >= best - 5e-3 * PITCH
    assert values[0] == clearance(points)[0]
    assert np.abs(points).max() <= CUBE_SHARE * PITCH + 1e-12


def test_on_a_mesh_the_climb_beats_a_search_of_every_cube_and_reports_the_clearance_at_its_points() -> None:
    """The slot's voxels with their middle half a pitch off: each climbed value at least the best of 11³ points of the cube."""
    planner = Planner(narrow_slot_scene(2.6))
    grid, clearance = planner.grid, planner.certifier.clearance
    ijk = np.argwhere(np.ones(grid.shape, dtype=bool))
    centres = grid.centres(ijk)
    near = centres[(np.abs(centres[:, 0] - 5.0) < 0.5) & (np.abs(centres[:, 1] - 2.6) < 0.6) & (centres[:, 2] < 0.8)]
    points, values = climb_clearance(clearance, near, pitch=grid.pitch)
    np.testing.assert_array_equal(values, clearance(points))
    assert np.all(values >= clearance(near))
    assert np.abs(points - near).max() <= CUBE_SHARE * grid.pitch + 1e-12
    # Strategy: every cube sampled on an 11 × 11 × 11 lattice of offsets; the best sample per cube
    steps = np.linspace(-CUBE_SHARE, CUBE_SHARE, 11) * grid.pitch
    lattice = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), axis=-1).reshape(-1, 3)
    sampled = clearance((near[:, None, :] + lattice[None]).reshape(-1, 3)).reshape(len(near), -1).max(axis=1)
    assert np.all(values >= sampled - 5e-3 * grid.pitch)
    assert (values > clearance(near) + 0.05).sum() >= 8  # the rows beside the middle gained half a pitch


@given(
    normal=st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1),
    share=st.floats(0.15, 0.99),
    side=st.sampled_from([-1.0, 1.0]),
)
def test_the_first_pass_lands_on_the_middle_of_a_plane_gap_that_crosses_the_cube(
    normal: tuple[float, float, float], share: float, side: float
) -> None:
    """Where the gap's middle crosses the cube beyond the probes' step (h/16), one pass (three distances after the probes) finds it.

    Nearer, a forward probe steps across the middle and the direction is off; the later passes correct it.
    """
    n = np.array(normal) / np.linalg.norm(normal)
    offset = side * share * CUBE_SHARE * PITCH  # the middle's distance from the centre: within the cube's half-width

    def clearance(points: np.ndarray) -> np.ndarray:
        return 1.0 - np.abs(points @ n - offset)

    points, values = climb_clearance(clearance, np.zeros((1, 3)), pitch=PITCH, passes=1)
    assert values[0] >= 1.0 - 1e-9
    assert values[0] == clearance(points)[0]
