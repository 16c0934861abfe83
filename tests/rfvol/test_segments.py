"""Certified segment checks: the batched check against the one-segment check and against the geometry."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rfvol.segments import segment_is_free, segments_are_free

CENTRES = np.array([[0.0, 0.0, 0.0], [3.0, 1.0, 0.5], [-2.0, 2.5, -1.0]])
RADII = np.array([1.0, 0.7, 1.2])


def _clearance(points: np.ndarray) -> np.ndarray:
    """Exact clearance to three balls: the distance to the nearest sphere surface (negative inside)."""
    return (np.linalg.norm(points[:, None, :] - CENTRES[None], axis=2) - RADII).min(axis=1)


def _segment_clearance(p: np.ndarray, q: np.ndarray) -> float:
    """The least clearance along ``p → q``, in closed form: the segment's nearest point to each centre."""
    d = q - p
    t = np.clip(((CENTRES - p) @ d) / max(float(d @ d), 1e-300), 0.0, 1.0)
    nearest = p + t[:, None] * d
    return float((np.linalg.norm(nearest - CENTRES, axis=1) - RADII).min())


_point = st.tuples(*[st.floats(-4.0, 5.0)] * 3)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    segments=st.lists(st.tuples(_point, _point, st.floats(0.0, 1.0)), min_size=1, max_size=12),
    spacing=st.floats(0.05, 2.0),
)
def test_the_batch_answers_each_segment_as_the_one_segment_check(segments: list, spacing: float) -> None:
    p = np.array([s[0] for s in segments])
    q = np.array([s[1] for s in segments])
    radius = np.array([s[2] for s in segments])
    batch = segments_are_free(p, q, radius, lambda points, _r: _clearance(points), spacing=spacing, give_up=1e-6)
    alone = [
        segment_is_free(a, b, r, _clearance, spacing=spacing, give_up=1e-6)
        for a, b, r in zip(p, q, radius, strict=True)
    ]
    assert batch.tolist() == alone


@settings(max_examples=60, deadline=None, derandomize=True)
@given(segments=st.lists(st.tuples(_point, _point, st.floats(0.0, 1.0)), min_size=1, max_size=12))
def test_free_means_the_ball_clears_the_whole_segment_and_blocked_means_it_nearly_touches(segments: list) -> None:
    p = np.array([s[0] for s in segments])
    q = np.array([s[1] for s in segments])
    radius = np.array([s[2] for s in segments])
    give_up = 1e-6
    free = segments_are_free(p, q, radius, lambda points, _r: _clearance(points), spacing=0.5, give_up=give_up)
    for a, b, r, ok in zip(p, q, radius, free, strict=True):
        least = _segment_clearance(a, b)
        if ok:
            assert least >= r  # proved free: the closed-form minimum agrees
        else:
            assert least < r + give_up  # refused only where the ball touches, or a gap is thinner than give_up


def test_each_segment_is_judged_with_its_own_radius_and_bounds() -> None:
    # one segment passes 0.5 above the first sphere: free for a ball of 0.4, not of 0.6
    p = np.array([[0.0, -3.0, 1.5], [0.0, -3.0, 1.5], [-3.0, -3.0, 3.0]])
    q = np.array([[0.0, 1.5, 1.5], [0.0, 1.5, 1.5], [-3.0, -3.0, 3.0]])  # the last: a point segment
    radius = np.array([0.4, 0.6, 0.0])
    seen = []

    def bound(points: np.ndarray, ball: np.ndarray) -> np.ndarray:
        seen.append(ball.copy())
        return _clearance(points)

    assert abs(_segment_clearance(p[0], q[0]) - 0.5) < 1e-12
    assert segments_are_free(p, q, radius, bound, spacing=0.5, give_up=1e-9).tolist() == [True, False, True]
    assert set(np.concatenate(seen).tolist()) <= {0.4, 0.6, 0.0}  # every query names its segment's radius
    assert (
        segments_are_free(np.empty((0, 3)), np.empty((0, 3)), np.empty(0), bound, spacing=0.5, give_up=1e-9).tolist()
        == []
    )


def test_an_upper_bound_below_the_radius_blocks_a_segment_before_any_query() -> None:
    p = np.array([[-3.0, 0.0, 0.0], [0.0, -3.0, 1.5]])  # through the first ball; 0.5 above it
    q = np.array([[3.0, 0.0, 0.0], [0.0, 1.5, 1.5]])
    asked: list[np.ndarray] = []

    def bound(points: np.ndarray, _ball: np.ndarray) -> np.ndarray:
        asked.append(points.copy())
        return _clearance(points)

    free = segments_are_free(p, q, np.array([0.2, 0.2]), bound, spacing=0.5, give_up=1e-9, upper=_clearance)
    assert free.tolist() == [False, True]
    assert all(np.allclose(points[:, 2], 1.5) for points in asked)  # only the second segment was queried
    calls = len(asked)
    assert segments_are_free(
        p[:1], q[:1], np.array([0.2]), bound, spacing=0.5, give_up=1e-9, upper=_clearance
    ).tolist() == [False]
    assert len(asked) == calls  # a batch of blocked segments asks nothing at all
