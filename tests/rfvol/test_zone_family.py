"""The nested, topology-safe family of zones (``keep_topology``, ``Planner.family_zone``) against the zones themselves.

Three pillars floor to ceiling in a room, h = 0.2: the free space is one component with three
independent loops (one round each pillar). The zones of the paper's rule ``−ΔF·F ≥ τ`` keep that
down to α = 0.7 and then break (measured: five loops at α = 0.6, nine components at 0.5), and
they do not nest. The family's members nest, hold their own α's zone, keep the free space's
Betti numbers at every α, and the path planned in them does not lengthen as α falls.
"""

from __future__ import annotations

import itertools
from typing import Any

import pytest
from checker import check_path, world_meshes
from scenes import pillars_spec

from rfvol.planner import Planner
from rfvol.scene_file import scene_from_dict
from rfvol.topology import betti

ALPHAS = (1.0, 0.9, 0.8, 0.7, 0.6, 0.5)
START, GOAL = [0.5, 0.5, 1.5], [7.5, 5.5, 1.5]


@pytest.fixture(scope="module")
def pillars() -> Planner:
    return Planner(scene_from_dict(pillars_spec()))


def test_the_family_nests_and_keeps_the_free_spaces_topology(pillars: Planner) -> None:
    free = betti(pillars.fields.clearance > 0)
    assert free == (1, 3, 0)
    before = None
    for alpha in ALPHAS:
        member = pillars.family_zone(alpha=alpha, tau=0.5)
        zone = pillars.zone(alpha=alpha, tau=0.5)
        assert betti(member) == free, alpha
        assert not (zone & ~member).any(), alpha  # it holds its own zone
        if before is not None:
            assert not (before & ~member).any(), alpha  # and every member of higher α
        before = member


def test_the_paper_zones_alone_lose_the_topology_at_low_alpha(pillars: Planner) -> None:
    """The other side of the choice: the rule's own zones, which plans use unless ``keep_topology`` is set."""
    free = betti(pillars.fields.clearance > 0)
    assert betti(pillars.zone(alpha=0.9, tau=0.5)) == free
    assert betti(pillars.zone(alpha=0.6, tau=0.5)) != free
    assert betti(pillars.zone(alpha=0.5, tau=0.5)) != free
    shares = [pillars.zone(alpha=a, tau=0.5).sum() for a in ALPHAS]
    assert shares[-1] < max(shares)  # and they shrink again below α = 0.8


def test_paths_in_the_family_do_not_lengthen_as_alpha_falls(pillars: Planner) -> None:
    meshes, bounds = world_meshes(pillars), pillars.scene.bounds
    lengths = []
    for alpha in ALPHAS:
        result = pillars.plan(START, GOAL, alpha=alpha, keep_topology=True, stay_in_zone=True)
        check_path(result.path, meshes, bounds, 0.0)
        assert result.settings["keep_topology"] is True
        assert result.zone_fraction >= 0.85, alpha  # the rest: leaving and joining the corner sites
        lengths.append(result.length)
    assert all(b <= a + 1e-9 for a, b in itertools.pairwise(lengths)), lengths
    assert lengths[-1] < lengths[0] - 0.2  # α visibly trades clearance for length


def test_a_member_is_thinned_once_then_read_from_the_cache(pillars: Planner, monkeypatch: pytest.MonkeyPatch) -> None:
    """Down to α = 0.1 the ladder has ten members; asking again (or for a member above) thins nothing."""
    import rfvol.planner

    calls: list[int] = []
    real = rfvol.planner.thin

    def counted(*args: Any) -> Any:
        calls.append(1)
        return real(*args)

    monkeypatch.setattr(rfvol.planner, "thin", counted)
    low = pillars.family_zone(alpha=0.1, tau=0.5)
    first = len(calls)
    assert first <= 10
    again = pillars.family_zone(alpha=0.1, tau=0.5)
    assert len(calls) == first and again is low
    assert not (pillars.family_zone(alpha=0.9, tau=0.5) & ~low).any() and len(calls) == first
