"""Tests of the scene file (rfvol.scene_file): weights, ids, keys and transforms in a scene, and reading the file."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from conftest import BOUNDS, MESHES, one_obstacle, write
from scenes import translate

from rfvol.errors import InvalidParameterError, SceneFileError
from rfvol.scene_file import load_scene, scene_from_dict

# --- weights, ids, keys, transforms in a scene -----------------------------------------------


def test_angle_45_is_weight_one() -> None:
    scene = scene_from_dict(one_obstacle(angle=45))
    assert abs(scene.obstacles[0].weight - 1.0) <= 1e-12


def test_angle_is_the_arctangent_of_the_weight() -> None:
    scene = scene_from_dict(one_obstacle(angle=60))
    assert scene.obstacles[0].weight == pytest.approx(math.sqrt(3), rel=1e-14)
    assert scene_from_dict(one_obstacle(weight=2.5)).obstacles[0].weight == 2.5
    assert scene_from_dict(one_obstacle()).obstacles[0].weight == 1.0


def test_weight_and_angle_together_are_rejected() -> None:
    with pytest.raises(SceneFileError, match=r"^obstacle 'thing': give weight or angle, not both$"):
        scene_from_dict(one_obstacle(weight=1.0, angle=45))


@pytest.mark.parametrize("angle", [0, 90, -10, 120, "steep", True])
def test_angle_out_of_range_is_rejected(angle: object) -> None:
    with pytest.raises(InvalidParameterError, match=r"^angle must be in degrees, 0 < angle < 90, got "):
        scene_from_dict(one_obstacle(angle=angle))


@pytest.mark.parametrize("weight", [0, -1.0, math.inf, math.nan, "heavy", False, 1e7, 1e-7, 1e300])
def test_weight_must_be_positive_and_finite(weight: object) -> None:
    with pytest.raises(InvalidParameterError, match=r"^weight must be a number > 0 \(from 1e-06 to 1e\+06\), got "):
        scene_from_dict(one_obstacle(weight=weight))


def test_angle_whose_weight_is_out_of_range_is_rejected() -> None:
    with pytest.raises(InvalidParameterError, match=r"^tan\(angle\) for angle 1e-09 must be a number > 0"):
        scene_from_dict(one_obstacle(angle=1e-9))


def test_obstacles_are_sorted_by_id() -> None:
    box = {"type": "box", "extents": [1, 1, 1]}
    scene = scene_from_dict(
        {"bounds": BOUNDS, "obstacles": [{"id": name, "primitive": box} for name in ("zeta", "Alpha", "mid", "alpha")]}
    )
    assert [o.id for o in scene.obstacles] == ["Alpha", "alpha", "mid", "zeta"]


def test_obstacles_without_an_id_are_numbered() -> None:
    box = {"type": "box", "extents": [1, 1, 1]}
    scene = scene_from_dict({"bounds": BOUNDS, "obstacles": [{"primitive": box}, {"primitive": box}]})
    assert [o.id for o in scene.obstacles] == ["obstacle0", "obstacle1"]


def test_duplicate_ids_are_rejected() -> None:
    box = {"type": "box", "extents": [1, 1, 1]}
    with pytest.raises(SceneFileError, match=r"^obstacle ids must be unique, repeated: \['a'\]$") as info:
        scene_from_dict(
            {
                "bounds": BOUNDS,
                "obstacles": [
                    {"id": "a", "primitive": box},
                    {"id": "b", "primitive": box},
                    {"id": "a", "primitive": box},
                ],
            }
        )
    assert info.value.parameter == "id"


def test_a_split_part_clashing_with_another_id_is_rejected() -> None:
    box = {"type": "box", "extents": [1, 1, 1]}
    with pytest.raises(SceneFileError, match=r"^obstacle ids must be unique, repeated: \['wall\.1'\]$"):
        scene_from_dict(
            {
                "bounds": [[-1, -1, -1], [1, 7, 5]],
                "obstacles": [
                    {"id": "wall", "mesh": str(MESHES / "wall.stl"), "split": True},
                    {"id": "wall.1", "primitive": box},
                ],
            }
        )


def test_unknown_scene_key_is_rejected() -> None:
    with pytest.raises(
        SceneFileError, match=r"^scene has unknown keys \['colour', 'resolutoin'\]; allowed: \['alpha', "
    ) as info:
        scene_from_dict({"bounds": BOUNDS, "resolutoin": 32, "colour": "red"})
    assert info.value.parameter == "scene"


def test_unknown_obstacle_key_is_rejected() -> None:
    with pytest.raises(
        SceneFileError, match=r"^obstacles\[0\] has unknown keys \['scale'\]; allowed: \['angle', "
    ) as info:
        scene_from_dict(one_obstacle(scale=2.0))
    assert info.value.parameter == "obstacles[0]"


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ([1, 2], r"^a scene must be a JSON object, got list$"),
        ({"resolution": 8}, r"^scene needs 'bounds': "),
        ({"bounds": BOUNDS, "obstacles": {"id": "a"}}, r"^obstacles must be a list, got "),
        ({"bounds": BOUNDS, "obstacles": ["box"]}, r"^obstacles\[0\] must be an object, got 'box'$"),
        ({"bounds": BOUNDS, "obstacles": [{"id": "a"}]}, r"^obstacle 'a' needs exactly one of 'mesh' and 'primitive'$"),
        (
            {
                "bounds": BOUNDS,
                "obstacles": [{"id": "a", "mesh": "x.stl", "primitive": {"type": "sphere", "radius": 1}}],
            },
            r"^obstacle 'a' needs exactly one of 'mesh' and 'primitive'$",
        ),
        (
            {"bounds": BOUNDS, "obstacles": [{"id": "", "mesh": "x.stl"}]},
            r"^obstacles\[0\]\.id must be a non-empty string, got ''$",
        ),
        (
            {"bounds": BOUNDS, "obstacles": [{"id": 7, "mesh": "x.stl"}]},
            r"^obstacles\[0\]\.id must be a non-empty string, got 7$",
        ),
        (
            {"bounds": BOUNDS, "obstacles": [{"id": "a", "mesh": ""}]},
            r"^obstacle 'a': mesh must be a file name, got ''$",
        ),
        (
            {
                "bounds": BOUNDS,
                "obstacles": [{"id": "a", "primitive": {"type": "sphere", "radius": 1}, "split": "yes"}],
            },
            r"^obstacle 'a': split must be true or false, got 'yes'$",
        ),
    ],
)
def test_malformed_scenes_are_rejected(data: object, message: str) -> None:
    with pytest.raises(SceneFileError, match=message):
        scene_from_dict(data)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"bounds": BOUNDS, "alpha": 1.5}, r"^alpha must lie in \[0, 1\], got 1\.5$"),
        ({"bounds": BOUNDS, "tau": -1}, r"^tau must be a number >= 0, got -1$"),
        (
            {"bounds": BOUNDS, "boundary_weight": 0},
            r"^boundary_weight must be a number > 0 \(from 1e-06 to 1e\+06\), got 0$",
        ),
        ({"bounds": BOUNDS, "resolution": 1}, r"^resolution must be between 2 and 100000 voxels, got 1$"),
        ({"bounds": BOUNDS, "resolution": 8, "pitch": 0.5}, r"^give exactly one of resolution and pitch"),
        ({"bounds": [[0, 0, 0], [0, 1, 1]]}, r"^bounds must have max > min on every axis"),
    ],
)
def test_scene_parameters_are_checked(data: dict[str, object], message: str) -> None:
    with pytest.raises(InvalidParameterError, match=message):
        scene_from_dict(data)


def test_a_huge_resolution_is_accepted_without_allocating() -> None:
    # the scene only checks the numbers; the voxel limit applies when a grid is asked for
    scene = scene_from_dict({"bounds": BOUNDS, "resolution": 100_000})
    assert scene.resolution == 100_000


def test_non_rigid_transform_is_rejected_in_a_scene() -> None:
    scale = [[2, 0, 0, 0], [0, 2, 0, 0], [0, 0, 2, 0], [0, 0, 0, 1]]
    with pytest.raises(
        InvalidParameterError, match=r"^obstacle 'thing' transform must be rigid .*scale the mesh itself instead"
    ):
        scene_from_dict(one_obstacle(transform=scale))


def test_nan_transform_is_rejected_in_a_scene() -> None:
    transform = translate(0, 0, 0)
    transform[1][3] = math.nan
    with pytest.raises(
        InvalidParameterError,
        match=r"^obstacle 'thing' transform must be finite, got \[\[1\.0, 0\.0, 0\.0, 0\.0\], \[0\.0, 1\.0, 0\.0, nan\]",
    ):
        scene_from_dict(one_obstacle(transform=transform))


# --- load_scene errors -----------------------------------------------------------------------


def test_load_scene_invalid_json(tmp_path: Path) -> None:
    path = write(tmp_path / "broken.json", '{"bounds": [[0, 0, 0], [1, 1, 1]],\n "obstacles": [}\n')
    with pytest.raises(
        SceneFileError, match=r"^scene file '.*broken\.json' is not valid JSON: Expecting value at line 2$"
    ) as info:
        load_scene(path)
    assert info.value.parameter == "scene"


def test_load_scene_missing_file(tmp_path: Path) -> None:
    with pytest.raises(
        SceneFileError, match=r"^scene file '.*nothing\.json' cannot be read: No such file or directory$"
    ):
        load_scene(tmp_path / "nothing.json")


def test_load_scene_of_a_folder(tmp_path: Path) -> None:
    with pytest.raises(SceneFileError, match=r"^scene file '.*' cannot be read: Is a directory$"):
        load_scene(tmp_path)
