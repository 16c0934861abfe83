"""End to end on two more of OMPL.app's scenes: a narrow passage and the clearance floor.

The scenes are read from the OMPL scenes folder (``tests/ompl_scenes.py``: ``RFVOL_OMPL_SCENES``,
else ``../shared/scenes/ompl``; skipped without it). ``meshes/`` holds generated scenes with the
same traits, which ``test_generated_scenes.py`` plans on everywhere.
"""

from __future__ import annotations

import pytest
from checker import check_path, sampled_min_clearance, world_meshes
from ompl_scenes import env_scene, load_results, load_scenes, missing_reason, scenes_dir

from rfvol.errors import NoPathError
from rfvol.planner import Planner

SCENES = scenes_dir()
REASON = missing_reason(SCENES, ("bugtrap", "Home"))
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")


@pytest.fixture(scope="module")
def entries() -> dict[str, dict]:
    return load_scenes(SCENES)


@pytest.mark.slow
def test_bugtrap_narrow_passage_is_found_at_128_voxels(entries: dict[str, dict]) -> None:
    """r* ≈ 0.84 in a 53 × 64 × 29 box: at 128 voxels along y (h = 0.5) a point robot gets out of the trap."""
    entry = entries["bugtrap"]
    planner = Planner(env_scene(entry, 128))
    result = planner.plan(entry["start"], entry["goal"])
    meshes = world_meshes(planner)
    check_path(result.path, meshes, planner.grid.bounds, 0.0)
    lowest = sampled_min_clearance(result.path, meshes, planner.grid.bounds, planner.grid.pitch / 8)
    assert lowest >= 0.75 * entry["bottleneck_radius_estimate"]
    assert result.legs[0].bottleneck <= entry["bottleneck_radius_estimate"] + planner.grid.pitch


@pytest.mark.slow
def test_bugtraps_ball_gets_out_at_128_voxels_through_the_certified_shell(entries: dict[str, dict]) -> None:
    """OMPL's ball (r = 0.422) in the trap's mouth (r* ≈ 0.84): no voxel keeps r + h·√3/2 = 0.855 there, but the shell's do."""
    entry = entries["bugtrap"]
    radius = float(load_results()["bugtrap"]["ball_radius"])
    planner = Planner(env_scene(entry, 128))
    meshes = world_meshes(planner)
    for mode in ("zone", "shortest"):
        result = planner.plan(entry["start"], entry["goal"], radius=radius, mode=mode)
        check_path(result.path, meshes, planner.grid.bounds, radius)
        assert result.settings["certified_shell"] is True
    with pytest.raises(NoPathError, match="different free components"):
        planner.plan(entry["start"], entry["goal"], radius=radius, certified_shell=False)


@pytest.mark.slow
def test_home_bottleneck_fraction_buys_clearance_with_length(entries: dict[str, dict]) -> None:
    """On Home the widest route (r* ≈ 21.7) goes round the house; the default floor (0.8) keeps the doorways (18.2)."""
    entry = entries["Home"]
    planner = Planner(env_scene(entry, 128))
    meshes = world_meshes(planner)
    h = planner.grid.pitch
    default = planner.plan(entry["start"], entry["goal"])
    strict = planner.plan(entry["start"], entry["goal"], bottleneck_fraction=0.9)
    for result, fraction in ((default, 0.8), (strict, 0.9)):
        check_path(result.path, meshes, planner.grid.bounds, 0.0)
        lowest = sampled_min_clearance(result.path, meshes, planner.grid.bounds, h / 8)
        assert (
            lowest >= fraction * result.legs[0].bottleneck - h / 8 - h / 16
        )  # the floor, less the shortcuts' slack and sampling
    assert strict.legs[0].bottleneck == pytest.approx(entry["bottleneck_radius_estimate"], abs=h)
    assert (
        sampled_min_clearance(strict.path, meshes, planner.grid.bounds, h / 8)
        >= 0.9 * entry["bottleneck_radius_estimate"] - h / 4
    )
    assert default.length < 0.7 * strict.length  # the doorways are much shorter
