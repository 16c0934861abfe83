"""The compiled A* against the slow reference: scipy's Dijkstra on the CSR voxel graph."""

from __future__ import annotations

import contextlib
import itertools
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.sparse import csgraph

from rfvol import search as search_module
from rfvol.errors import InvalidParameterError
from rfvol.graph import OFFSETS, build_voxel_graph
from rfvol.implicit_graph import BlockedEdges, direction_of
from rfvol.search import CoarseGrid, SearchWorkspaces, least_cost_path


def _reference_cost(
    region: np.ndarray, cost: np.ndarray, source: tuple[int, ...], target: tuple[int, ...], pitch: float
) -> float:
    graph, _ = build_voxel_graph(region, cost, pitch=pitch)
    dist = csgraph.dijkstra(graph.matrix, directed=True, indices=int(np.ravel_multi_index(source, region.shape)))
    return float(dist[int(np.ravel_multi_index(target, region.shape))])


def _random_search(
    seed: int, shape: tuple[int, int, int], density: float, spread: float
) -> tuple[np.ndarray, np.ndarray, tuple[int, int, int], tuple[int, int, int]] | None:
    """A random region (voxels free with probability ``density``), costs in [1, spread) and two of its voxels; None if empty."""
    rng = np.random.default_rng(seed)
    region = rng.random(shape) < density
    voxels = np.argwhere(region)
    if len(voxels) == 0:
        return None
    cost = rng.uniform(1.0, spread, size=shape)
    source = _voxel(voxels[rng.integers(len(voxels))])
    target = _voxel(voxels[rng.integers(len(voxels))])
    return region, cost, source, target


def _edge_cost(u: np.ndarray, v: np.ndarray, cost: np.ndarray, pitch: float) -> float:
    return 0.5 * (pitch * float(np.linalg.norm(v - u))) * (cost[tuple(u)] + cost[tuple(v)])


def _assert_is_a_path_of_cost(found, region: np.ndarray, cost: np.ndarray, source, target, pitch: float) -> None:  # type: ignore[no-untyped-def]
    ijk = found.ijk
    assert tuple(ijk[0]) == tuple(source) and tuple(ijk[-1]) == tuple(target)
    assert region[tuple(ijk.T)].all()  # every voxel in the region …
    steps = np.diff(ijk, axis=0)
    assert (np.abs(steps).max(axis=1) == 1).all()  # … each step to one of the 26 neighbours
    total = sum(_edge_cost(u, v, cost, pitch) for u, v in itertools.pairwise(ijk))
    assert found.cost == pytest.approx(total, rel=1e-12)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    shape=st.tuples(st.integers(1, 9), st.integers(1, 9), st.integers(1, 9)),
    density=st.floats(0.3, 1.0),
    spread=st.floats(1.0, 40.0),
    pitch=st.floats(0.01, 10.0),
)
def test_astar_cost_equals_dijkstra(
    seed: int, shape: tuple[int, int, int], density: float, spread: float, pitch: float
) -> None:
    problem = _random_search(seed, shape, density, spread)
    if problem is None:
        return
    region, cost, source, target = problem
    expected = _reference_cost(region, cost, source, target, pitch)
    found = least_cost_path(region, cost, source, target, pitch=pitch)
    if not np.isfinite(expected):
        assert found is None
        return
    assert found is not None
    assert found.cost == pytest.approx(expected, rel=1e-9)
    _assert_is_a_path_of_cost(found, region, cost, source, target, pitch)
    assert 1 <= found.expanded <= region.sum()


def _random_edges(rng: np.random.Generator, region: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` random 26-neighbour pairs (u, v) of region voxels, each (count', 3) (repeats possible)."""
    voxels = np.argwhere(region)
    u = voxels[rng.integers(len(voxels), size=count)]
    v = u + OFFSETS[rng.integers(26, size=count)]
    inside = np.all((v >= 0) & (v < np.array(region.shape)), axis=1)
    u, v = u[inside], v[inside]
    keep = region[tuple(v.T)]
    return u[keep], v[keep]


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    shape=st.tuples(st.integers(1, 8), st.integers(1, 8), st.integers(1, 8)),
    density=st.floats(0.4, 1.0),
    share=st.floats(0.0, 3.0),
)
def test_astar_avoiding_blocked_edges_costs_what_dijkstra_does_without_them(
    seed: int, shape: tuple[int, int, int], density: float, share: float
) -> None:
    """Blocked edges, each carried at both ends, are the reference graph with those slots at ``inf``."""
    problem = _random_search(seed, shape, density, 5.0)
    if problem is None:
        return
    region, cost, source, target = problem
    rng = np.random.default_rng(seed + 1)
    u, v = _random_edges(rng, region, int(share * region.sum()))
    blocked = BlockedEdges.of(shape, u, v)
    graph, _ = build_voxel_graph(region, cost, pitch=0.5)
    data = graph.matrix.data.reshape(-1, 26)
    flat_u, flat_v = np.ravel_multi_index(tuple(u.T), shape), np.ravel_multi_index(tuple(v.T), shape)
    data[flat_u, direction_of(v - u)] = np.inf  # the reference: both directions of each edge taken out
    data[flat_v, direction_of(u - v)] = np.inf
    start = int(np.ravel_multi_index(source, shape))
    expected = float(csgraph.dijkstra(graph.matrix, directed=True, indices=start)[np.ravel_multi_index(target, shape)])
    found = least_cost_path(region, cost, source, target, pitch=0.5, blocked=blocked)
    if not np.isfinite(expected):
        assert found is None
        return
    assert found is not None and found.cost == pytest.approx(expected, rel=1e-9)
    _assert_is_a_path_of_cost(found, region, cost, source, target, 0.5)
    taken = {frozenset(pair) for pair in zip(map(tuple, found.ijk[:-1]), map(tuple, found.ijk[1:]), strict=True)}
    assert not taken & {frozenset(pair) for pair in zip(map(tuple, u), map(tuple, v), strict=True)}


def test_blocked_edges_carry_each_edge_at_both_ends_in_opposite_slots() -> None:
    assert direction_of(OFFSETS).tolist() == list(range(26))
    assert direction_of(-OFFSETS).tolist() == list(range(25, -1, -1))  # the opposite of slot e is 25 − e
    u, v = np.array([[1, 1, 1], [1, 1, 1]]), np.array([[2, 2, 2], [1, 1, 0]])
    blocked = BlockedEdges.of((3, 3, 3), u, v)
    centre, corner, below = 13, 26, 12  # flat indices of (1, 1, 1), (2, 2, 2), (1, 1, 0)
    assert blocked.nodes.tolist() == [below, centre, corner] and len(blocked) == 3
    assert blocked.bits.tolist() == [1 << 13, (1 << 25) | (1 << 12), 1 << 0]
    assert len(BlockedEdges.of((3, 3, 3), np.empty((0, 3), np.intp), np.empty((0, 3), np.intp))) == 0


def test_a_floor_below_the_minimum_keeps_the_optimum_and_a_better_one_expands_less() -> None:
    rng = np.random.default_rng(4)
    region = rng.random((24, 24, 12)) < 0.85
    cost = rng.uniform(2.0, 3.0, size=region.shape)
    region[2, 2, 6] = region[21, 21, 6] = True
    source, target = (2, 2, 6), (21, 21, 6)
    expected = _reference_cost(region, cost, source, target, 0.5)
    blind = least_cost_path(region, cost, source, target, pitch=0.5, cost_floor=0.0)  # Dijkstra
    guided = least_cost_path(region, cost, source, target, pitch=0.5)  # the region's minimum
    assert blind is not None and guided is not None
    assert blind.cost == pytest.approx(expected, rel=1e-9) and guided.cost == pytest.approx(expected, rel=1e-9)
    assert guided.expanded < blind.expanded / 2


def test_walls_and_edges_of_the_grid() -> None:
    # a wall across x with one hole at the far corner: the path must go through the hole
    region = np.ones((7, 7, 3), dtype=bool)
    region[3, :, :] = False
    region[3, 6, 2] = True
    cost = np.ones(region.shape)
    found = least_cost_path(region, cost, (0, 0, 0), (6, 0, 0), pitch=1.0)
    assert found is not None and (3, 6, 2) in {tuple(v) for v in found.ijk}
    assert found.cost == pytest.approx(_reference_cost(region, cost, (0, 0, 0), (6, 0, 0), 1.0), rel=1e-12)
    # close the hole: no path
    region[3, 6, 2] = False
    assert least_cost_path(region, cost, (0, 0, 0), (6, 0, 0), pitch=1.0) is None


def test_source_is_target() -> None:
    region = np.ones((2, 2, 2), dtype=bool)
    found = least_cost_path(region, np.ones((2, 2, 2)), (1, 0, 1), (1, 0, 1), pitch=1.0)
    assert found is not None and found.ijk.tolist() == [[1, 0, 1]] and found.cost == 0 and found.expanded == 1


def test_offsets_are_the_reference_order() -> None:
    # the kernel enumerates neighbours in this order; the reference graph's slots use OFFSETS
    assert OFFSETS.tolist() == [list(o) for o in itertools.product((-1, 0, 1), repeat=3) if o != (0, 0, 0)]


def test_bad_arguments_are_named() -> None:
    region = np.ones((3, 3, 3), dtype=bool)
    region[1, 1, 1] = False
    cost = np.ones((3, 3, 3))
    with pytest.raises(
        InvalidParameterError, match=r"region and cost must be 3-D arrays of one shape, got \(3, 3, 3\) and \(3, 3\)"
    ):
        least_cost_path(region, cost[0], (0, 0, 0), (2, 2, 2), pitch=1.0)
    with pytest.raises(InvalidParameterError, match=r"source \(1, 1, 1\) is not a voxel of the region"):
        least_cost_path(region, cost, (1, 1, 1), (2, 2, 2), pitch=1.0)
    with pytest.raises(InvalidParameterError, match=r"target \(3, 0, 0\) is not a voxel of the region"):
        least_cost_path(region, cost, (0, 0, 0), (3, 0, 0), pitch=1.0)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), suboptimality=st.floats(0.0, 3.0))
def test_weighted_astar_stays_within_its_bound(seed: int, suboptimality: float) -> None:
    rng = np.random.default_rng(seed)
    shape = (10, 9, 8)
    region = rng.random(shape) < 0.75
    voxels = np.argwhere(region)
    cost = rng.uniform(1.0, 4.0, size=shape)
    source = tuple(int(v) for v in voxels[0])
    target = tuple(int(v) for v in voxels[-1])
    expected = _reference_cost(region, cost, source, target, 0.5)
    found = least_cost_path(region, cost, source, target, pitch=0.5, suboptimality=suboptimality)  # type: ignore[arg-type]
    if not np.isfinite(expected):
        assert found is None
        return
    assert found is not None
    _assert_is_a_path_of_cost(found, region, cost, source, target, 0.5)
    assert expected - 1e-9 <= found.cost <= (1 + suboptimality) * expected * (1 + 1e-12)


def test_weighted_astar_searches_less_on_an_open_grid() -> None:
    region = np.ones((40, 40, 20), dtype=bool)
    cost = np.random.default_rng(1).uniform(1.0, 2.0, size=region.shape)
    exact = least_cost_path(region, cost, (0, 0, 10), (39, 39, 10), pitch=1.0)
    loose = least_cost_path(region, cost, (0, 0, 10), (39, 39, 10), pitch=1.0, suboptimality=0.5)
    assert exact is not None and loose is not None
    assert loose.expanded < exact.expanded / 4
    with pytest.raises(InvalidParameterError, match=r"suboptimality must be a finite number >= 0, got -0\.5"):
        least_cost_path(region, cost, (0, 0, 10), (39, 39, 10), pitch=1.0, suboptimality=-0.5)


def _voxel(ijk: NDArray[np.intp]) -> tuple[int, int, int]:
    """A voxel index ``(3,)`` as a tuple of ints."""
    return int(ijk[0]), int(ijk[1]), int(ijk[2])


def _problems(
    shape: tuple[int, int, int], count: int, seed: int
) -> list[tuple[NDArray[np.bool_], NDArray[np.float64], tuple[int, int, int], tuple[int, int, int]]]:
    """Random searches on one grid shape, each with its own region, costs and ends."""
    rng = np.random.default_rng(seed)
    problems = []
    for _ in range(count):
        region = rng.random(shape) < rng.uniform(0.4, 0.95)
        voxels = np.argwhere(region)
        cost = rng.uniform(1.0, 5.0, size=shape)
        ends = voxels[rng.integers(len(voxels), size=2)]
        problems.append((region, cost, _voxel(ends[0]), _voxel(ends[1])))
    return problems


def test_searches_that_reuse_a_workspace_answer_as_fresh_ones() -> None:
    # each search leaves its marks, costs and heap in the kept workspace; the next one, on other
    # voxels and costs, must not see them: same path and cost as a search with a new workspace
    problems = _problems((9, 8, 7), 12, seed=5)
    fresh = [
        least_cost_path(region, cost, source, target, pitch=0.5) for region, cost, source, target in problems
    ]  # one-off workspaces
    workspaces = SearchWorkspaces()
    for (region, cost, source, target), alone in zip(problems * 2, fresh * 2, strict=True):
        reused = least_cost_path(region, cost, source, target, pitch=0.5, workspaces=workspaces)
        if alone is None:
            assert reused is None and not np.isfinite(_reference_cost(region, cost, source, target, 0.5))
            continue
        assert reused is not None and reused.ijk.tolist() == alone.ijk.tolist() and reused.cost == alone.cost
        assert reused.cost == pytest.approx(_reference_cost(region, cost, source, target, 0.5), rel=1e-9)
    kept = workspaces.idle()
    assert len(kept) == 1 and kept[0].stamp == 2 * 24  # one workspace served every search


def test_a_search_whose_heap_grows_answers_as_the_reference() -> None:
    """A frontier of thousands of voxels: the heap outgrows its first 1024 slots mid-search."""
    rng = np.random.default_rng(11)
    shape = (32, 32, 32)
    region = rng.random(shape) < 0.9
    region[0, 0, 0] = region[-1, -1, -1] = True
    values = rng.uniform(1.0, 3.0, size=shape)
    source, target = (0, 0, 0), (31, 31, 31)
    workspaces = SearchWorkspaces()  # a new workspace, with the first heap
    found = least_cost_path(
        region, values, source, target, pitch=0.5, cost_floor=1e-3, workspaces=workspaces
    )  # a weak bound: Dijkstra's frontier
    assert found is not None
    _assert_is_a_path_of_cost(found, region, values, source, target, 0.5)
    assert found.cost == pytest.approx(_reference_cost(region, values, source, target, 0.5), rel=1e-12)
    assert len(workspaces.idle()[0].keys) >= 4096  # it doubled twice


def test_a_workspace_whose_stamps_wrap_forgets_its_marks() -> None:
    problems = _problems((6, 6, 6), 4, seed=9)
    workspaces = SearchWorkspaces()
    least_cost_path(*problems[0][:2], problems[0][2], problems[0][3], pitch=1.0, workspaces=workspaces)
    (space,) = workspaces.idle()
    space.stamp = int(np.iinfo(np.uint16).max) - 5  # two searches from the wrap
    # marks left from long ago, with the values the first stamps after the wrap take (2: reached, 3: settled)
    space.mark[:] = np.arange(space.mark.size) % 2 + 2
    for region, cost, source, target in problems:
        found = least_cost_path(region, cost, source, target, pitch=1.0, workspaces=workspaces)
        expected = _reference_cost(region, cost, source, target, 1.0)
        assert (found is None) == (not np.isfinite(expected))
        assert found is None or found.cost == pytest.approx(expected, rel=1e-9)
    assert workspaces.idle() == (space,) and space.stamp < 16


def test_concurrent_searches_get_their_own_workspaces() -> None:
    problems = _problems((16, 16, 16), 6, seed=2)
    expected = [_reference_cost(region, cost, source, target, 1.0) for region, cost, source, target in problems]
    workspaces = SearchWorkspaces()

    def run(k: int) -> float:
        region, cost, source, target = problems[k % len(problems)]
        found = least_cost_path(region, cost, source, target, pitch=1.0, workspaces=workspaces)
        return np.inf if found is None else found.cost

    with ThreadPoolExecutor(max_workers=4) as pool:
        costs = list(pool.map(run, range(96)))
    assert costs == pytest.approx([expected[k % len(problems)] for k in range(96)], rel=1e-9)
    kept = workspaces.idle()
    assert 1 <= len(kept) <= workspaces.kept and len({id(space) for space in kept}) == len(
        kept
    )  # no workspace kept twice


def test_costs_that_add_nothing_or_block_are_told_apart() -> None:
    region = np.ones((1, 1, 4), dtype=bool)
    # a zero cost factor: edges that add nothing cannot be traced back, and the error says so
    with pytest.raises(InvalidParameterError, match=r"cost must be finite and > 0 inside the region"):
        least_cost_path(region, np.zeros((1, 1, 4)), (0, 0, 0), (0, 0, 3), pitch=1.0, cost_floor=0.0)
    # an infinite one (a float32 overflow of a huge penalty): no way through that voxel
    assert (
        least_cost_path(region, np.array([[[1.0, np.inf, 1.0, 1.0]]]), (0, 0, 0), (0, 0, 3), pitch=1.0, cost_floor=1.0)
        is None
    )
    found = least_cost_path(
        region, np.array([[[1.0, 1.0, np.inf, 1.0]]]), (0, 0, 0), (0, 0, 1), pitch=1.0, cost_floor=1.0
    )
    assert found is not None and found.cost == 1.0


@pytest.mark.parametrize("kept", [-1, 1.5, True, "2"])
def test_a_pool_keeps_a_whole_number_of_workspaces(kept: object) -> None:
    with pytest.raises(InvalidParameterError, match=r"kept must be an integer >= 0, got"):
        SearchWorkspaces(kept=kept)  # type: ignore[arg-type]


@contextlib.contextmanager
def _searches_counted() -> Iterator[list[tuple[int, ...]]]:
    """The grid shapes of the searches :func:`least_cost_path` runs meanwhile, in order (bricks, corridor, whole)."""
    shapes: list[tuple[int, ...]] = []
    original = search_module._search

    def counted(region: np.ndarray, *rest: Any) -> Any:
        shapes.append(region.shape)
        return original(region, *rest)

    search_module._search = counted  # type: ignore[assignment]
    try:
        yield shapes
    finally:
        search_module._search = original


def least_cost_path_of_bricks(coarse: CoarseGrid, source: tuple[int, ...], target: tuple[int, ...]) -> np.ndarray:
    """The bricks' own least-cost path between the ends' bricks (as the coarse-to-fine search finds it first)."""
    ends = [tuple(i // 2 for i in source), tuple(i // 2 for i in target)]
    found = least_cost_path(coarse.region, coarse.cost, ends[0], ends[1], pitch=1.0)  # type: ignore[arg-type]
    assert found is not None
    return found.ijk


def _bricks_by_loops(region: np.ndarray, cost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The slow reference of :meth:`CoarseGrid.of`: each brick of 2³ voxels visited one by one."""
    shape = tuple((n + 1) // 2 for n in region.shape)
    pooled, least = np.zeros(shape, dtype=bool), np.full(shape, np.inf, dtype=np.float32)
    for brick in itertools.product(*(range(m) for m in shape)):
        part = tuple(slice(2 * b, 2 * b + 2) for b in brick)
        inside = region[part]
        pooled[brick] = inside.any()
        if inside.any():
            least[brick] = np.float32(cost[part][inside].min())
    return pooled, least


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    shape=st.tuples(st.integers(1, 9), st.integers(1, 9), st.integers(1, 9)),
    density=st.floats(0.0, 1.0),
)
def test_the_bricks_pool_the_region_and_its_least_cost_as_a_loop_does(
    seed: int, shape: tuple[int, int, int], density: float
) -> None:
    rng = np.random.default_rng(seed)
    region = rng.random(shape) < density
    cost = rng.uniform(1.0, 9.0, size=shape).astype(np.float32)
    coarse = CoarseGrid.of(region, cost)
    pooled, least = _bricks_by_loops(region, cost)
    assert coarse.shape == shape
    np.testing.assert_array_equal(coarse.region, pooled)
    np.testing.assert_array_equal(coarse.cost, least)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    seed=st.integers(0, 2**32 - 1),
    shape=st.tuples(st.integers(2, 14), st.integers(2, 14), st.integers(1, 9)),
    density=st.floats(0.4, 1.0),
)
def test_a_coarse_to_fine_search_finds_a_path_whenever_one_exists_never_cheaper_than_the_least(
    seed: int, shape: tuple[int, int, int], density: float
) -> None:
    """Where the corridor joins the ends its path is a real one of the region; elsewhere the whole region is searched."""
    problem = _random_search(seed, shape, density, 6.0)
    if problem is None:
        return
    region, cost, source, target = problem
    exact = least_cost_path(region, cost, source, target, pitch=0.5)
    coarse = CoarseGrid.of(region, cost)
    with _searches_counted() as searched:
        guided = least_cost_path(region, cost, source, target, pitch=0.5, coarse=coarse)
    assert searched[0] == coarse.region.shape  # the bricks first, always
    if exact is None:
        assert guided is None
        return
    assert guided is not None
    if len(searched) == 2:  # the corridor joined the ends: its path lies in it
        corridor = set(coarse.corridor(least_cost_path_of_bricks(coarse, source, target), 2).tolist())
        assert set(np.ravel_multi_index(tuple(guided.ijk.T), shape).tolist()) <= corridor
    _assert_is_a_path_of_cost(guided, region, cost, source, target, 0.5)
    assert guided.cost >= exact.cost * (1 - 1e-12)


def test_a_corridor_that_misses_the_only_gap_falls_back_to_the_whole_region() -> None:
    """A one-voxel wall inside a column of bricks: the bricks see no wall, the corridor holds no gap."""
    region = np.ones((30, 7, 1), dtype=bool)
    region[:, 3, :] = False  # the wall, y = 3 (bricks of y 2–3 still hold free voxels)
    region[29, 3, 0] = True  # its only gap, far along x
    cost = np.ones(region.shape, dtype=np.float32)
    coarse = CoarseGrid.of(region, cost)
    assert coarse.region.all()  # the bricks alone would walk straight through the wall
    with _searches_counted() as searched:
        found = least_cost_path(region, cost, (0, 0, 0), (0, 6, 0), pitch=1.0, coarse=coarse)
    assert searched == [(15, 4, 1), (30, 7, 1), (30, 7, 1)]  # bricks, a corridor without the gap, the whole region
    exact = least_cost_path(region, cost, (0, 0, 0), (0, 6, 0), pitch=1.0)
    assert found is not None and exact is not None
    assert found.cost == exact.cost and (29, 3, 0) in {_voxel(v) for v in found.ijk}
    _assert_is_a_path_of_cost(found, region, cost, (0, 0, 0), (0, 6, 0), 1.0)


def test_ends_the_bricks_lack_are_added_and_a_foreign_brick_grid_is_refused() -> None:
    region = np.zeros((8, 8, 8), dtype=bool)
    region[2:6, 2:6, 2:6] = True
    cost = np.full(region.shape, 2.0, dtype=np.float32)
    coarse = CoarseGrid.of(region, cost)
    region[0, 0, 0] = region[7, 7, 7] = True  # ends added after the bricks, as a planner's leg does
    region[1, 1, 1] = region[6, 6, 6] = True
    with _searches_counted() as searched:
        found = least_cost_path(region, cost, (0, 0, 0), (7, 7, 7), pitch=1.0, coarse=coarse)
    assert searched == [(4, 4, 4), (8, 8, 8)]  # the bricks with the ends added, then the corridor
    exact = least_cost_path(region, cost, (0, 0, 0), (7, 7, 7), pitch=1.0)
    assert found is not None and exact is not None and found.cost == pytest.approx(exact.cost, rel=1e-12)
    assert not coarse.region[0, 0, 0]  # the cached bricks were not changed
    with pytest.raises(
        InvalidParameterError, match=r"coarse is the brick grid of a \(8, 8, 8\) grid, not of this \(8, 8, 9\) one"
    ):
        least_cost_path(
            np.ones((8, 8, 9), dtype=bool), np.ones((8, 8, 9)), (0, 0, 0), (1, 1, 1), pitch=1.0, coarse=coarse
        )
