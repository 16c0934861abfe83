"""A planner built from an earlier version of its scene equals one built from scratch.

``Planner(scene, previous=old)`` keeps unchanged obstacles' fields, re-queries moved
obstacles through their cached acceleration structure and recomputes nothing for a new
weight; each change below is checked bit for bit against a fresh build, field by field,
and by the path it plans.
"""

from __future__ import annotations

import numpy as np
import pytest
from checker import check_path, world_meshes
from conftest import slot_scene, translate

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


def test_carried_fields_and_zones_are_recomputed_in_the_changed_box(base_planner: Planner) -> None:
    """With a band a small move changes the distances in a box; the cached F_alpha and zone are recomputed there only."""
    from rfvol.zones import medial_zone

    base_planner.plan(START, GOAL, radius=0.1)
    base = base_planner.scene
    taus = (0.1, 0.5, 1.0)  # zones whose edge lies just outside the changed box, too
    for tau in taus:
        base_planner.zone(alpha=base.alpha, tau=tau)
    scene = base.with_obstacles(
        [o for o in base.obstacles if o.id != "ball"] + [base.obstacle("ball").moved(translate(2.7, 2.0, 1.0))]
    )
    derived = Planner(scene, previous=base_planner, band=4.0)
    box = derived.caches.changed_box
    assert box is not None
    inside = np.zeros(derived.grid.shape, dtype=bool)
    inside[box] = True
    assert 0 < inside.mean() < 1  # a proper part of the grid
    assert (derived.fields.distances["ball"] == base_planner.fields.distances["ball"])[~inside].all()
    alpha = scene.alpha
    assert (alpha, ()) in dict(derived.caches.fields.items()) and all(
        (alpha, tau, ()) in dict(derived.caches.zones.items()) for tau in taus
    )  # carried
    field = derived.combined_field(alpha=alpha)
    assert np.array_equal(field, derived.fields.combined(alpha=alpha, boundary_weight=scene.boundary_weight))
    for tau in taus:
        assert np.array_equal(
            derived.zone(alpha=alpha, tau=tau), medial_zone(field, pitch=derived.grid.pitch, tau=tau)
        ), tau
    assert not np.array_equal(field, base_planner.combined_field(alpha=alpha))  # and the change did reach them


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


def _compare_within_band(derived: Planner, fresh: Planner, band: float) -> None:
    """The band's promise: exact clearance, F_alpha within (1 − α)/(2·band) of the clearance per carried obstacle."""
    assert np.array_equal(derived.fields.clearance, fresh.fields.clearance)
    carried = sum(1 for mask in derived.fields.exact.values() if mask is not None)
    for alpha in (0.8, 0.9):
        error = np.abs(derived.combined_field(alpha=alpha).astype(np.float64) - fresh.combined_field(alpha=alpha))
        bound = carried * (1 - alpha) / (2 * band) * np.abs(fresh.fields.clearance) + 1e-5
        assert np.all(error <= bound), float((error - bound).max())
    assert np.array_equal(
        derived.combined_field(alpha=1.0), fresh.combined_field(alpha=1.0)
    )  # the min needs no exact far field


@pytest.mark.parametrize("change", ["move", "merge", "remove", "add", "reweight"])
def test_band_keeps_the_clearance_exact_and_the_field_within_its_bound(base_planner: Planner, change: str) -> None:
    scene, _ = _changes(base_planner.scene)[change]
    derived = Planner(scene, previous=base_planner, band=4.0)
    fresh = Planner(scene)
    _compare_within_band(derived, fresh, 4.0)
    zone_changed = derived.zone(alpha=0.9, tau=0.5) != fresh.zone(alpha=0.9, tau=0.5)
    assert zone_changed.sum() <= 0.01 * fresh.zone(alpha=0.9, tau=0.5).sum()
    query = derived.plan(START, GOAL, radius=0.1)
    check_path(query.path, world_meshes(derived), scene.bounds, 0.1)
    if change in ("move", "merge"):
        mask = derived.fields.exact["ball"]
        assert mask is not None and 0 < mask.mean() < 1  # queried near where it matters, not everywhere


def test_band_bound_with_weights(base_planner: Planner) -> None:
    """A repelled carried obstacle (λ = 1/band): the bound grows by λ_max/λ, the α = 1 field stays exact."""
    scene, _ = _changes(base_planner.scene)["move"]
    scene = scene.with_obstacles([o.reweighted(0.25) if o.id == "ball" else o for o in scene.obstacles])
    derived, fresh = Planner(scene, previous=base_planner, band=4.0), Planner(scene)
    assert np.array_equal(derived.fields.clearance, fresh.fields.clearance)
    error = np.abs(derived.combined_field(alpha=0.9).astype(np.float64) - fresh.combined_field(alpha=0.9))
    assert np.all(error <= (1 - 0.9) / (2 * 4.0) * (1 / 0.25) * np.abs(fresh.fields.clearance) + 1e-5)
    assert np.array_equal(derived.combined_field(alpha=1.0), fresh.combined_field(alpha=1.0))


def test_stale_carried_values_never_survive_a_later_change(base_planner: Planner) -> None:
    """Carried values inside a wall half must not become the clearance when the wall half goes, banded or not."""
    scene = base_planner.scene
    moved = scene.with_obstacles([o if o.id != "ball" else o.moved(translate(5.0, 0.9, 1.0)) for o in scene.obstacles])
    carried = Planner(moved, previous=base_planner, band=4.0)
    opened = moved.with_obstacles([o for o in moved.obstacles if o.id != "left"])
    for band in (4.0, None):
        derived = Planner(opened, previous=carried, band=band)
        assert np.array_equal(derived.fields.clearance, Planner(opened).fields.clearance), band
    assert Planner(opened, previous=carried).fields.exact["ball"] is None  # without a band: exact again everywhere


def test_a_chain_of_band_updates_stays_within_its_bound(base_planner: Planner) -> None:
    """Move the ball three times, then remove the wall half it sat by: carried fields are made exact where they now matter."""
    planner = base_planner
    scene = base_planner.scene
    for place in ([7.5, 2.5, 1.0], [5.0, 1.3, 1.0], [2.0, 3.0, 1.0]):
        scene = scene.with_obstacles([o if o.id != "ball" else o.moved(translate(*place)) for o in scene.obstacles])
        planner = Planner(scene, previous=planner, band=3.0)
        _compare_within_band(planner, Planner(scene), 3.0)
    scene = scene.with_obstacles([o for o in scene.obstacles if o.id != "right"])
    planner = Planner(scene, previous=planner, band=3.0)
    _compare_within_band(planner, Planner(scene), 3.0)
