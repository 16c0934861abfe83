"""Tests of the scene model and its checks (rfvol.scene): rigid transforms, moving and reweighting obstacles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import one_obstacle
from scenes import translate

from rfvol.errors import InvalidParameterError
from rfvol.scene import check_transform
from rfvol.scene_file import scene_from_dict

# --- check_transform -------------------------------------------------------------------------


def test_check_transform_accepts_a_rotation_and_translation() -> None:
    c, s = math.cos(0.3), math.sin(0.3)
    transform: list[list[float]] = [[c, -s, 0, 1.5], [s, c, 0, -2], [0, 0, 1, 7], [0, 0, 0, 1]]
    result = check_transform(transform)
    assert result.dtype == np.float64 and result.shape == (4, 4)
    np.testing.assert_array_equal(result, transform)


@pytest.mark.parametrize(
    ("transform", "message"),
    [
        (
            np.diag([2.0, 2.0, 2.0, 1.0]),
            r"^pose must be rigid \(an orthonormal rotation with det \+1 and last row \[0, 0, 0, 1\]\)",
        ),
        (np.diag([1.0, 1.0, 1.001, 1.0]), r"^pose must be rigid"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), r"^pose must be rigid"),  # a mirror: det −1
        ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0.5, 1]], r"^pose must be rigid"),  # projective
        ([[1, 0.1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], r"^pose must be rigid"),  # a shear
        (np.eye(3), r"^pose must have shape \(4, 4\), got shape \(3, 3\)$"),
        ([[1, 0, 0, np.inf], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], r"^pose must be finite, got "),
        ([[1, 0, 0, np.nan], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], r"^pose must be finite, got "),
        ("identity", r"^pose must be a 4×4 matrix of numbers, got 'identity'$"),
    ],
)
def test_check_transform_rejects(transform: object, message: str) -> None:
    with pytest.raises(InvalidParameterError, match=message) as info:
        check_transform(transform, parameter="pose")  # type: ignore[arg-type]
    assert info.value.parameter == "pose"


def test_moved_and_reweighted_check_their_arguments() -> None:
    obstacle = scene_from_dict(one_obstacle()).obstacles[0]
    moved = obstacle.moved(translate(1, 1, 1))
    np.testing.assert_allclose(moved.world_bounds(), [[0.5] * 3, [1.5] * 3], rtol=0, atol=1e-15)
    assert obstacle.reweighted(3.0).weight == 3.0
    with pytest.raises(InvalidParameterError, match=r"^transform must be rigid"):
        obstacle.moved(np.diag([1.0, 2.0, 1.0, 1.0]))
    with pytest.raises(InvalidParameterError, match=r"^weight must be a number > 0 \(from 1e-06 to 1e\+06\), got -2$"):
        obstacle.reweighted(-2)
