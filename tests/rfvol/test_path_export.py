"""Paths out (:mod:`rfvol.path_export`): each format read back by the library that reads it, and resampling."""

from __future__ import annotations

import csv
import io
import itertools
import json
import os
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from rfvol.cli import main
from rfvol.errors import InvalidParameterError
from rfvol.path_export import FORMATS, MAX_SAMPLES, export_path, format_from_suffix, resample

MESHES = Path(__file__).resolve().parents[2] / "meshes"
PATH = np.array([[1.0, 1.0, 1.0], [2.5, 1.25, 1.0], [2.5, 4.0, 2.0 / 3.0], [9.0, 5.0, 3.0]])


def _read(fmt: str, data: bytes) -> np.ndarray:
    """The vertices of an exported path, read back by the format's own reader."""
    if fmt == "json":
        return np.array(json.loads(data)["path"])
    if fmt == "csv":
        rows = list(csv.reader(io.StringIO(data.decode())))
        assert rows[0] == ["x", "y", "z"]
        return np.array(rows[1:], dtype=float)
    if fmt == "ompl":
        states = np.array([line.split() for line in data.decode().splitlines()], dtype=float)
        assert states.shape[1] == 7 and np.array_equal(states[:, 3:], np.tile([0, 0, 0, 1], (len(states), 1)))
        return states[:, :3]
    loaded = trimesh.load(io.BytesIO(data), file_type=fmt)
    line = loaded if isinstance(loaded, trimesh.path.Path3D) else next(iter(loaded.geometry.values()))  # type: ignore[attr-defined]
    assert isinstance(line, trimesh.path.Path3D) and len(line.entities) == 1
    points = line.vertices[line.entities[0].points]
    keep = np.concatenate([[True], np.any(np.diff(points, axis=0) != 0, axis=1)])  # glTF lines repeat inner vertices
    return np.asarray(points[keep])


@pytest.mark.parametrize("fmt", sorted(FORMATS))
def test_each_format_reads_back_as_the_same_path(fmt: str) -> None:
    exported = export_path(PATH, fmt)
    assert (exported.media_type, exported.extension) == FORMATS[fmt]
    back = _read(fmt, exported.data)
    if fmt == "glb":  # glTF keeps float32 positions
        np.testing.assert_allclose(back, PATH, rtol=1e-7, atol=1e-6)
    else:
        assert np.array_equal(back, PATH)  # to the last bit


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), spacing=st.floats(0.05, 3.0))
def test_resampling_keeps_the_ends_and_spaces_the_vertices_evenly_along_the_path(seed: int, spacing: float) -> None:
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.uniform(-1, 1, (int(rng.integers(2, 8)), 3)), axis=0)
    out = resample(path, spacing)
    assert np.array_equal(out[0], path[0]) and np.array_equal(out[-1], path[-1])
    # every vertex lies on the path, at arc length k·spacing (the last at the whole length)
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    stations = []
    for p in out:
        gaps = []
        for k in range(len(steps)):
            a, b = path[k], path[k + 1]
            t = float(np.clip(np.dot(p - a, b - a) / max(steps[k] ** 2, 1e-300), 0.0, 1.0))
            gaps.append((float(np.linalg.norm(a + t * (b - a) - p)), arc[k] + t * steps[k]))
        distance, station = min(gaps)
        assert distance <= 1e-9 * (1 + arc[-1])
        stations.append(station)
    expected = np.minimum(np.arange(len(out)) * spacing, arc[-1])
    np.testing.assert_allclose(stations[:-1], expected[:-1], atol=1e-9 * (1 + arc[-1]))
    assert arc[-1] - stations[-2] <= spacing + 1e-9 if len(out) > 1 else True


@pytest.mark.parametrize(
    ("call", "parameter", "message"),
    [
        (
            lambda: export_path(PATH, "obj"),
            "format",
            r"format must be one of \['csv', 'glb', 'json', 'ompl', 'ply'\], got 'obj'",
        ),
        (lambda: resample(PATH, 0.0), "spacing", r"spacing must be a positive finite number, got 0\.0"),
        (lambda: resample(PATH, float("nan")), "spacing", r"spacing must be a positive finite number, got nan"),
        (lambda: resample(PATH, True), "spacing", r"spacing must be a positive finite number, got True"),
        (lambda: resample(PATH, 1e-9), "spacing", rf"spacing 1e-09 would make \d+ vertices .*; at most {MAX_SAMPLES}"),
        (
            lambda: format_from_suffix(".obj"),
            "out",
            r"cannot tell the path format from '\.obj': use one of \['\.csv', '\.glb', '\.json', '\.path', '\.ply'\]",
        ),
    ],
)
def test_bad_requests_are_refused_naming_the_parameter(call: object, parameter: str, message: str) -> None:
    with pytest.raises(InvalidParameterError, match=message) as caught:
        call()  # type: ignore[operator]
    assert caught.value.parameter == parameter


def test_the_command_line_writes_the_format_its_extension_names(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    query = ["plan", str(MESHES / "demo.json"), "--start", "1", "1", "1", "--goal", "9", "5", "3", "--quiet"]
    for fmt, (_, extension) in FORMATS.items():
        out = tmp_path / f"path.{extension}"
        assert main([*query, "--out", str(out)]) == 0
        data = json.loads(capsys.readouterr().out)
        assert data["out"] == str(out)
        back = _read(fmt, out.read_bytes())
        np.testing.assert_allclose(back, np.array(data["path"]), rtol=1e-7, atol=1e-6)
    spaced = tmp_path / "spaced.csv"
    assert main([*query, "--out", str(spaced), "--spacing", "0.25"]) == 0
    planned = np.array(json.loads(capsys.readouterr().out)["path"])
    assert np.array_equal(_read("csv", spaced.read_bytes()), resample(planned, 0.25))
    assert main([*query, "--out", str(tmp_path / "path.obj")]) == 1  # refused before the build
    assert json.loads(capsys.readouterr().out)["parameter"] == "out"
    assert main([*query, "--spacing", "0.25"]) == 1
    assert json.loads(capsys.readouterr().out)["detail"] == "--spacing needs --out FILE"


def test_ompl_states_turn_from_the_starts_rotation_to_the_goals() -> None:
    half = np.sqrt(0.5)
    start, goal = [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, half, half]  # 90° about z
    states = np.array(
        [line.split() for line in export_path(PATH, "ompl", orientation=(start, goal)).data.decode().splitlines()],
        dtype=float,
    )
    assert np.array_equal(states[:, :3], PATH)
    assert np.array_equal(states[0, 3:], start) and np.allclose(states[-1, 3:], goal, atol=1e-12)
    assert np.allclose(np.linalg.norm(states[:, 3:], axis=1), 1.0)
    # the angle turned grows with the share of the path's length (spherical interpolation)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(PATH, axis=0), axis=1))])
    turned = 2 * np.arccos(np.clip(states[:, 6], -1, 1))
    np.testing.assert_allclose(turned, np.pi / 2 * arc / arc[-1], atol=1e-9)
    with pytest.raises(
        InvalidParameterError, match=r"the goal orientation must be a quaternion \[qx, qy, qz, qw\], got \[0\.0, 0\.0\]"
    ):
        export_path(PATH, "ompl", orientation=(start, [0.0, 0.0]))


def test_only_a_plan_between_the_querys_own_ends_takes_its_orientation() -> None:
    from rfvol.path_export import query_orientation

    query = {"start": [1, 1, 1], "goal": [9, 5, 3], "orientation": {"start": [0, 0, 0, 1], "goal": [1, 0, 0, 0]}}
    assert query_orientation(query, [1.0, 1.0, 1.0], [9.0, 5.0, 3.0]) == ([0, 0, 0, 1], [1, 0, 0, 0])
    assert query_orientation(query, [1.0, 1.0, 1.5], [9.0, 5.0, 3.0]) is None
    assert query_orientation({"start": [1, 1, 1], "goal": [9, 5, 3]}, [1, 1, 1], [9, 5, 3]) is None
    assert query_orientation(None, [1, 1, 1], [9, 5, 3]) is None


def test_ompl_reads_the_path_text_back_as_a_valid_se3_path(capfd: pytest.CaptureFixture[str]) -> None:
    """The ``ompl`` text of a certified plan, read into OMPL's own SE(3) states.

    OMPL prints them back (``printAsMatrix``, the writer of OMPL.app's ``.path`` files) as the
    same numbers, measures the rotations as we turned them, and its own motion validator, on a
    validity checker built from the independent clearance checker, accepts every segment.
    """
    if os.environ.get("CI"):  # the test extra installs it there: missing is a failure, not a skip
        from ompl import base as ob
        from ompl import geometric as og
    else:
        ob = pytest.importorskip("ompl.base", reason="ompl is in the test extra (wheels for Linux x86-64)")
        og = pytest.importorskip("ompl.geometric")
    from checker import clearance_at, world_meshes

    from rfvol.planner import Planner
    from rfvol.scene_file import load_scene

    planner = Planner(load_scene(MESHES / "demo.json"))
    radius = 0.1
    result = planner.plan([1.0, 1.0, 1.0], [9.0, 5.0, 3.0], radius=radius)
    start = [np.sin(np.pi / 6), 0.0, 0.0, np.cos(np.pi / 6)]  # 60° about x
    goal = [0.0, 0.0, np.sin(np.pi / 3), np.cos(np.pi / 3)]  # 120° about z
    text = export_path(result.path, "ompl", orientation=(start, goal)).data.decode()
    ours = np.array([line.split() for line in text.splitlines()], dtype=float)

    space = ob.SE3StateSpace()
    box = planner.scene.bounds
    limits = ob.RealVectorBounds(3)
    for axis in range(3):
        limits.setLow(axis, float(box[0][axis]))
        limits.setHigh(axis, float(box[1][axis]))
    space.setBounds(limits)
    information = ob.SpaceInformation(space)
    meshes = world_meshes(planner)
    information.setStateValidityChecker(
        lambda s: bool(clearance_at([s.getX(), s.getY(), s.getZ()], meshes, box)[0] >= radius)
    )
    information.setStateValidityCheckingResolution(0.002)
    information.setup()
    states = []
    for x, y, z, qx, qy, qz, qw in ours:
        state = space.allocState()
        state.setXYZ(x, y, z)
        rotation = state.rotation()
        rotation.x, rotation.y, rotation.z, rotation.w = qx, qy, qz, qw
        states.append(state)
    path = og.PathGeometric(information, states)

    capfd.readouterr()
    path.printAsMatrix()
    printed = np.array([line.split() for line in capfd.readouterr().out.splitlines() if line.strip()], dtype=float)
    np.testing.assert_allclose(printed, ours, rtol=1e-5, atol=1e-5)  # OMPL prints 6 significant digits

    # OMPL reads the rotations as turns of 60° and 120° from the identity (its SO(3) distance is half the angle)
    identity = space.allocState()
    identity.setXYZ(ours[0, 0], ours[0, 1], ours[0, 2])
    identity.rotation().setIdentity()
    assert space.distance(identity, states[0]) == pytest.approx(np.pi / 6)
    identity.setXYZ(ours[-1, 0], ours[-1, 1], ours[-1, 2])
    assert space.distance(identity, states[-1]) == pytest.approx(np.pi / 3)
    # SE(3) length: the centre's path plus each step's rotation angle, acos |q_i · q_i+1|
    turned = np.arccos(np.clip(np.abs(np.sum(ours[1:, 3:] * ours[:-1, 3:], axis=1)), 0.0, 1.0))
    assert path.length() == pytest.approx(
        float(np.linalg.norm(np.diff(ours[:, :3], axis=0), axis=1).sum() + turned.sum())
    )
    assert all(space.satisfiesBounds(s) for s in states)
    assert all(information.checkMotion(a, b) for a, b in itertools.pairwise(states))
    assert path.check()
