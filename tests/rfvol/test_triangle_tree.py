"""The triangle tree: its nodes hold their triangles, and its nearest distance is the brute-force minimum."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from rfvol.distance import point_triangle_distance
from rfvol.errors import InvalidParameterError
from rfvol.triangle_tree import DEPTH, LEAF, TriangleTree, nearest, triangle_tree


def _soup(seed: int, count: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-2.0, 2.0, (count, 1, 3))
    return centres + rng.normal(scale=rng.uniform(0.01, 1.0), size=(count, 3, 3))


def _ask(tree: TriangleTree, point: np.ndarray, start: int) -> tuple[float, int, int]:
    """The tree's nearest distance and triangle at ``point``, and how many triangles it measured."""
    stack, gap, opened = np.empty(DEPTH, dtype=np.int64), np.empty(DEPTH), np.zeros(1, dtype=np.int64)
    x, y, z = (float(c) for c in point)
    value, best = nearest(x, y, z, *tree.arrays(), start, 1e-9 * 10, stack, gap, opened)
    return value, best, int(opened[0])


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), count=st.integers(1, 300))
def test_every_triangle_sits_in_one_leaf_and_every_box_holds_its_children(seed: int, count: int) -> None:
    tree = triangle_tree(_soup(seed, count))
    leaves = np.flatnonzero(tree.child[:, 0] < 0)
    held = np.concatenate([np.arange(tree.first[n], tree.first[n] + tree.count[n]) for n in leaves])
    assert np.array_equal(np.sort(held), np.arange(count))  # each once
    assert tree.count[leaves].max() <= LEAF
    for n in range(len(tree.low)):
        corners = tree.triangles[tree.first[n] : tree.first[n] + tree.count[n]].reshape(-1, 3)
        assert np.array_equal(tree.low[n], corners.min(axis=0)) and np.array_equal(tree.high[n], corners.max(axis=0))
        for c in tree.child[n]:
            if c >= 0:
                assert (tree.low[c] >= tree.low[n]).all() and (tree.high[c] <= tree.high[n]).all()
    spread = np.linalg.norm(tree.triangles - tree.centre[:, None, :], axis=2).max(axis=1)
    assert (spread <= tree.radius).all()


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), count=st.integers(1, 300))
def test_the_nearest_distance_is_the_minimum_over_all_triangles_from_any_start(seed: int, count: int) -> None:
    triangles = _soup(seed, count)
    tree = triangle_tree(triangles)
    rng = np.random.default_rng(seed + 1)
    points = rng.uniform(-6.0, 6.0, (20, 3))
    expected = point_triangle_distance(points, triangles)
    for point, want in zip(points, expected, strict=True):
        answers = {_ask(tree, point, start)[0] for start in [-1, *rng.integers(0, count, 3)]}
        assert len(answers) == 1  # the same float whatever the start
        (value,) = answers
        assert value == pytest.approx(want, abs=1e-12)


def test_a_tight_start_opens_few_triangles_far_from_a_fine_sphere() -> None:
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    tree = triangle_tree(sphere.vertices[sphere.faces])
    point = np.array([6.0, 0.5, -0.3])
    value, best, cold = _ask(tree, point, -1)
    again, same, warm = _ask(tree, point, best)
    assert value == again and best == same
    assert value == pytest.approx(point_triangle_distance(point[None], sphere.vertices[sphere.faces])[0], abs=1e-12)
    assert warm <= cold < 0.05 * len(sphere.faces)


def test_a_bad_shape_is_refused() -> None:
    with pytest.raises(
        InvalidParameterError, match=r"triangles must be \(f, 3, 3\) with f >= 1, got \(0, 3, 3\)"
    ) as caught:
        triangle_tree(np.zeros((0, 3, 3)))
    assert caught.value.parameter == "triangles"
