"""A planner built from an earlier version of its scene equals one built from scratch.

``Planner(scene, previous=old)`` keeps unchanged obstacles' fields, re-queries moved
obstacles through their cached acceleration structure and recomputes nothing for a new
weight; each change below is checked bit for bit against a fresh build, field by field,
and by the path it plans.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import slot_scene
from scenes import translate

from rfvol.far_field import far_sums
from rfvol.lattice import BLOCK
from rfvol.mesh_io import primitive_mesh
from rfvol.planner import Planner
from rfvol.scene import Obstacle, Scene

START, GOAL = [1.0, 1.0, 1.0], [9.0, 3.0, 1.0]


def _ball(transform: list[list[float]]) -> Obstacle:
    mesh = primitive_mesh({"type": "sphere", "radius": 0.4}, name="ball")
    return Obstacle(
        id="ball",
        vertices=np.asarray(mesh.vertices),
        faces=np.asarray(mesh.faces),
        transform=np.asarray(transform),
        watertight=True,
        source="sphere",
    )


def _base() -> Scene:
    scene = slot_scene(40)
    return scene.with_obstacles([*scene.obstacles, _ball(translate(2.5, 2.0, 1.0))])


def _changes(base: Scene) -> dict[str, tuple[Scene, dict[str, str]]]:
    ball = base.obstacle("ball")
    left = base.obstacle("left")
    others = [o for o in base.obstacles if o.id not in ("ball",)]
    block = primitive_mesh({"type": "box", "extents": [0.5, 0.5, 0.5]}, name="block")
    added = Obstacle(
        id="block",
        vertices=np.asarray(block.vertices),
        faces=np.asarray(block.faces),
        transform=np.asarray(translate(7.5, 1.0, 1.0)),
        watertight=True,
        source="box",
    )
    merged = base.with_obstacles(
        [*others, ball.moved(translate(5.0, 1.3, 1.0))]
    )  # the ball sinks into the left wall half
    return {
        "add": (
            base.with_obstacles([*base.obstacles, added]),
            {"block": "computed", "ball": "reused", "left": "reused", "right": "reused"},
        ),
        "move": (
            base.with_obstacles([*others, ball.moved(translate(7.5, 2.5, 1.0))]),
            {"ball": "moved", "left": "reused", "right": "reused"},
        ),
        "reweight": (
            base.with_obstacles([o for o in base.obstacles if o.id != "left"] + [left.reweighted(2.0)]),
            {"ball": "reused", "left": "reused", "right": "reused"},
        ),
        "remove": (base.with_obstacles(others), {"left": "reused", "right": "reused"}),
        "merge": (merged, {"ball": "moved", "left": "reused", "right": "reused"}),
        "split": (base, {"ball": "reused", "left": "reused", "right": "reused"}),
    }


@pytest.fixture(scope="module")
def base_planner() -> Planner:
    return Planner(_base())


@pytest.mark.parametrize("change", ["add", "move", "reweight", "remove", "merge", "split"])
def test_derived_planner_equals_a_fresh_build(base_planner: Planner, change: str) -> None:
    base = base_planner.scene
    scene, provenance = _changes(base)[change]
    previous = base_planner
    if change == "split":  # merge first, then move the ball back out of the wall
        previous = Planner(_changes(base)["merge"][0], previous=base_planner)
        provenance = {**provenance, "ball": "moved"}
    previous.plan(START, GOAL, radius=0.1)  # its cached fields and zones are carried over where nothing changed
    derived = Planner(scene, previous=previous)
    fresh = Planner(scene)
    assert derived.fields.provenance == provenance
    assert derived.fields.ids == fresh.fields.ids
    for oid in fresh.fields.ids:
        assert np.array_equal(derived.fields.distances[oid], fresh.fields.distances[oid]), oid
    assert np.array_equal(derived.fields.clearance, fresh.fields.clearance)
    for alpha in (0.9, 1.0):
        assert np.array_equal(derived.combined_field(alpha=alpha), fresh.combined_field(alpha=alpha))
        assert np.array_equal(derived.zone(alpha=alpha, tau=0.5), fresh.zone(alpha=alpha, tau=0.5))
    a, b = derived.plan(START, GOAL, radius=0.1), fresh.plan(START, GOAL, radius=0.1)
    assert np.array_equal(a.path, b.path) and a.length == b.length and a.min_clearance == b.min_clearance
    ((_, derived_costs),) = derived.caches.costs.items()  # the search's per-voxel costs: the graph, implicitly
    ((_, fresh_costs),) = fresh.caches.costs.items()
    assert (
        derived_costs.clearance_part is not None and fresh_costs.clearance_part is not None
    )  # the clearance term is on
    assert np.array_equal(derived_costs.base, fresh_costs.base)
    assert np.array_equal(derived_costs.clearance_part, fresh_costs.clearance_part)


def test_caches_are_carried_whole_while_nothing_moved_and_folded_anew_near_a_move(base_planner: Planner) -> None:
    """The same obstacles, unmoved: F_alpha and zones carried whole; a move: the kept fold carried, partly refolded.

    After the move, the kept terms' fold is folded anew only in the blocks where a kept term
    changed, and the far sums are updated by the changed terms.
    """
    base = base_planner.scene
    alpha = base.alpha
    base_planner.zone(alpha=alpha, tau=0.5)
    again = Planner(base, previous=base_planner)
    assert set(again.fields.provenance.values()) == {"reused"}
    assert (alpha, ()) in dict(again.caches.fields.items()) and (alpha, 0.5, ()) in dict(again.caches.zones.items())
    assert np.array_equal(again.combined_field(alpha=alpha), Planner(base).combined_field(alpha=alpha))
    moved = base.with_obstacles(
        [o for o in base.obstacles if o.id != "ball"] + [base.obstacle("ball").moved(translate(2.7, 2.0, 1.0))]
    )
    derived = Planner(moved, previous=base_planner)
    assert derived.caches.fields.items() == [] and derived.caches.zones.items() == []
    carried = dict(derived.caches.kept.items())[(alpha, ())]
    changed = derived.fields.changed_blocks(base_planner.fields)
    assert 0 < changed.sum() < changed.size
    outside = (
        ~changed.repeat(BLOCK, 0).repeat(BLOCK, 1).repeat(BLOCK, 2)[tuple(slice(0, n) for n in derived.grid.shape)]
    )
    old_kept = dict(base_planner.caches.kept.items())[(alpha, ())]
    assert np.array_equal(carried[outside], old_kept[outside])
    marked = np.where(outside, np.float32(-12345.0), old_kept)  # folded outside the changed blocks, it would not stay
    refolded = derived.fields.refold(marked, changed, alpha=alpha)
    assert np.all(refolded[outside] == -12345.0) and np.array_equal(refolded[~outside], carried[~outside])
    fresh = Planner(moved)
    assert np.array_equal(carried, fresh.fields.kept_fold(alpha=alpha))
    assert len(derived.fields._far) == 1  # the sums came along, updated
    ((key, sums),) = derived.fields._far.items()
    remade = far_sums(fresh.grid, fresh.fields.fields, dict(key))
    assert np.array_equal(sums.first, remade.first) and np.array_equal(sums.second, remade.second)
    assert np.array_equal(derived.combined_field(alpha=alpha), fresh.combined_field(alpha=alpha))
    assert np.array_equal(derived.zone(alpha=alpha, tau=0.5), fresh.zone(alpha=alpha, tau=0.5))


@pytest.mark.parametrize("band", [0.5, 0.0, -1.0, float("nan"), True])
def test_a_band_below_one_is_refused(base_planner: Planner, band: object) -> None:
    """Below 1 a carried field could be the nearest one and the clearance would stop being exact."""
    from rfvol.errors import InvalidParameterError

    scene, _ = _changes(base_planner.scene)["move"]
    with pytest.raises(InvalidParameterError, match=r"band must be a finite number >= 1, got"):
        Planner(scene, previous=base_planner, band=band)  # type: ignore[arg-type]


def test_merge_changes_the_field_where_the_ball_went(base_planner: Planner) -> None:
    merged = Planner(_changes(base_planner.scene)["merge"][0], previous=base_planner)
    in_slot = tuple(merged.grid.index_of([[5.125, 1.625, 1.125]])[0])  # in the slot before, inside the ball now
    assert base_planner.fields.clearance[in_slot] > 0 > merged.fields.clearance[in_slot]
    # where the ball used to be, the clearance grew
    old = base_planner.grid.index_of([[2.5, 2.0, 1.0]])[0]
    assert merged.fields.clearance[tuple(old)] > base_planner.fields.clearance[tuple(old)]


def test_the_previous_planner_is_left_as_it_was(base_planner: Planner) -> None:
    before = base_planner.plan(START, GOAL)
    snapshot = {oid: d.copy() for oid, d in base_planner.fields.distances.items()}
    Planner(_changes(base_planner.scene)["move"][0], previous=base_planner)
    after = base_planner.plan(START, GOAL)
    assert np.array_equal(before.path, after.path)
    for oid, d in snapshot.items():
        assert np.array_equal(base_planner.fields.distances[oid], d)
        assert not base_planner.fields.distances[oid].flags.writeable


def test_another_grid_reuses_nothing(base_planner: Planner) -> None:
    import dataclasses

    finer = Planner(dataclasses.replace(base_planner.scene, resolution=48), previous=base_planner)
    assert set(finer.fields.provenance.values()) == {"computed"}
    assert finer.fields.boundary.shape != base_planner.fields.boundary.shape


def test_a_chain_of_changes_equals_a_fresh_build_at_every_step(base_planner: Planner) -> None:
    """Move the ball three times, then remove a wall half: each step equals a fresh build with the band, bit for bit."""
    planner = base_planner
    scene = base_planner.scene
    for place in ([7.5, 2.5, 1.0], [5.0, 1.3, 1.0], [2.0, 3.0, 1.0], None):
        if place is None:
            scene = scene.with_obstacles([o for o in scene.obstacles if o.id != "right"])
        else:
            scene = scene.with_obstacles([o if o.id != "ball" else o.moved(translate(*place)) for o in scene.obstacles])
        planner = Planner(scene, previous=planner, band=3.0)
        fresh = Planner(scene, band=3.0)
        for oid in fresh.fields.ids:
            assert np.array_equal(planner.fields.fields[oid].blocks, fresh.fields.fields[oid].blocks), oid
            assert np.array_equal(planner.fields.fields[oid].values, fresh.fields.fields[oid].values), oid
        assert np.array_equal(planner.fields.clearance, Planner(scene, band=None).fields.clearance)
        assert np.array_equal(planner.combined_field(alpha=0.9), fresh.combined_field(alpha=0.9))
