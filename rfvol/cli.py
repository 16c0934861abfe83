"""Command line: ``rfvol plan``, ``rfvol roadmap``, ``rfvol simulate`` and ``rfvol demo``.

``rfvol plan SCENE.json --start X Y Z --goal X Y Z`` prints the plan as JSON
on stdout; a failure prints ``{"error": kind, "detail": message}`` and exits
with status 1 (2 for bad command-line usage). Building the distance fields
shows a progress bar on stderr. ``--png OUT.png`` also writes a snapshot of the
scene with the planned path (see :mod:`rfvol.render`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from tqdm import tqdm

from rfvol.block_jobs import dask_client
from rfvol.errors import InvalidParameterError, RfvolError
from rfvol.field import DEFAULT_BAND
from rfvol.grid import DEFAULT_MAX_VOXELS
from rfvol.ompl_problem import import_problem
from rfvol.options import MODES, OPTION_FIELDS, OptionField, PlanOptions
from rfvol.path_export import export_path, format_from_suffix, query_orientation
from rfvol.planner import MAX_ALTERNATIVES, Planner
from rfvol.png import encode_png
from rfvol.render import check_view, render_scene
from rfvol.scene import BOUNDS_MODES
from rfvol.scene_file import load_scene
from rfvol.simulation import simulate, trajectories_from_spec

__all__ = ["demo_scene_path", "main"]


def demo_scene_path() -> Path:
    """Path of the bundled demo scene (``meshes/demo.json``)."""
    here = Path(__file__).resolve().parent
    for candidate in (
        here.parent / "meshes" / "demo.json",
        Path(str(resources.files("rfvol"))) / "meshes" / "demo.json",
    ):
        if candidate.is_file():
            return candidate
    raise RfvolError("the bundled demo scene meshes/demo.json is missing from this install", parameter="scene")


class _Bar:
    """Progress callback drawing one tqdm bar on stderr."""

    def __init__(self, enabled: bool) -> None:
        self.bar = tqdm(total=1000, desc="fields", unit="‰", file=sys.stderr, disable=not enabled, leave=False)

    def __call__(self, fraction: float, label: str) -> None:
        self.bar.set_description(label[:40])
        self.bar.update(max(0, int(fraction * 1000) - self.bar.n))

    def close(self) -> None:
        self.bar.close()


def _planner(scene_path: str, args: argparse.Namespace) -> Planner:
    scene = load_scene(scene_path)
    if args.bounds_mode is not None:
        scene = dataclasses.replace(scene, bounds_mode=args.bounds_mode)
    bar = _Bar(enabled=not args.quiet)
    try:
        if args.dask is None:
            return Planner(
                scene, backend=args.backend, max_voxels=args.max_voxels, progress=bar, band=args.band or None
            )
        with dask_client(args.dask, parameter="--dask") as client:
            return Planner(
                scene,
                backend=args.backend,
                max_voxels=args.max_voxels,
                progress=bar,
                band=args.band or None,
                executor=client,
            )
    finally:
        bar.close()


_CLI_OPTIONS = tuple(f for f in OPTION_FIELDS if f.name != "weights")
"""The plan options the command line takes (per-obstacle weights belong in the scene file)."""


def _options(args: argparse.Namespace) -> PlanOptions:
    return PlanOptions(**{f.name: getattr(args, f.name) for f in _CLI_OPTIONS})


def _check_alternatives(args: argparse.Namespace) -> None:
    """Refuse ``--alternatives`` out of its range or with ``--via`` sites, before the scene is built."""
    count = args.alternatives
    if not 1 <= count <= MAX_ALTERNATIVES:
        raise InvalidParameterError(
            f"alternatives must be an integer from 1 to {MAX_ALTERNATIVES}, got {count}",
            parameter="alternatives",
            value=count,
        )
    if count > 1 and args.via:
        raise InvalidParameterError(
            f"--alternatives {count} takes a start and a goal only, got {len(args.via)} --via sites",
            parameter="alternatives",
            value=count,
        )


def _plan(planner: Planner, args: argparse.Namespace) -> dict[str, Any]:
    """The plan as JSON; with ``--alternatives K`` above 1, the first alternative's, and every one under ``alternatives``."""
    count = getattr(args, "alternatives", 1)
    if count == 1:
        out = planner.plan(args.start, args.goal, via=args.via or [], options=_options(args)).as_dict()
    else:
        found = planner.alternatives(args.start, args.goal, count, options=_options(args))
        out = {**found[0].result.as_dict(), "alternatives": [a.as_dict() for a in found]}
    out["timings"] = {"build": planner.build_seconds, **out["timings"]}
    return out


def _write_png(planner: Planner, plan: dict[str, Any], args: argparse.Namespace) -> None:
    """Write the snapshot of the scene, the planned paths and the sites to ``args.png``."""
    width, height = args.png_size
    azimuth, elevation = args.view
    picture = render_scene(
        planner.scene,
        path=plan["path"],
        voxel_path=plan["voxel_path"],
        start=args.start,
        goal=args.goal,
        via=args.via or [],
        width=width,
        height=height,
        azimuth=azimuth,
        elevation=elevation,
    )
    try:
        Path(args.png).write_bytes(encode_png(picture))
    except OSError as exc:
        raise InvalidParameterError(
            f"cannot write the PNG snapshot to {args.png!r}: {exc.strerror or exc}", parameter="png", value=args.png
        ) from None


def _write_path(path: list[list[float]], fmt: str, args: argparse.Namespace) -> None:
    """Write the planned path to ``args.out`` in ``fmt``."""
    try:  # an imported OMPL.app problem keeps its poses' rotations in the scene file's query
        query = json.loads(Path(args.scene).read_text(encoding="utf-8")).get("query")
    except (OSError, ValueError, AttributeError):
        query = None
    orientation = query_orientation(query, args.start, args.goal)
    exported = export_path(path, fmt, spacing=args.spacing, orientation=orientation)
    try:
        Path(args.out).write_bytes(exported.data)
    except OSError as exc:
        raise InvalidParameterError(
            f"cannot write the path to {args.out!r}: {exc.strerror or exc}", parameter="out", value=args.out
        ) from None


def _add_query_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--start", nargs=3, type=float, metavar=("X", "Y", "Z"), required=True)
    parser.add_argument("--goal", nargs=3, type=float, metavar=("X", "Y", "Z"), required=True)
    parser.add_argument(
        "--via",
        nargs=3,
        type=float,
        metavar=("X", "Y", "Z"),
        action="append",
        help="a site to visit on the way; repeat for several, in order",
    )
    parser.add_argument(
        "--alternatives",
        type=int,
        default=1,
        metavar="K",
        help=f"up to K (1–{MAX_ALTERNATIVES}) certified paths in distinct homotopy classes, shortest first (no --via)",
    )
    for option in _CLI_OPTIONS:
        _add_option(parser, option)


def _add_option(parser: argparse.ArgumentParser, option: OptionField) -> None:
    """One flag of :class:`PlanOptions`: its name with dashes, its default and its rule in the help."""
    if isinstance(option.default, bool):  # a switch: the flag turns it from its default
        on = option.default
        parser.add_argument(
            f"--{'no-' if on else ''}{option.name.replace('_', '-')}",
            dest=option.name,
            action="store_false" if on else "store_true",
            help=f"do not: {option.description}" if on else option.description,
        )
        return
    shown = (
        ""
        if option.default is None
        else f" (default {option.default:g})"
        if isinstance(option.default, float)
        else f" (default {option.default})"
    )
    flag = f"--{option.name.replace('_', '-')}"
    if option.choices is not None:
        parser.add_argument(flag, choices=option.choices, default=option.default, help=option.description + shown)
    else:
        parser.add_argument(flag, type=float, default=option.default, help=option.description + shown)


def _add_build_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--backend", choices=("auto", "open3d", "reference"), default="auto")
    parser.add_argument(
        "--max-voxels", type=int, default=DEFAULT_MAX_VOXELS, help=f"voxel limit (default {DEFAULT_MAX_VOXELS})"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="compute the scene's distances on this Dask scheduler (tcp://host:port; needs rfvol[dask])",
    )
    parser.add_argument(
        "--bounds-mode",
        choices=BOUNDS_MODES,
        help="walls: the whole ball stays inside the bounds; centre: they confine only the centre, as OMPL's do "
        "(default: the scene file's, else walls)",
    )
    parser.add_argument(
        "--band",
        type=float,
        default=DEFAULT_BAND,
        help=f"keep an obstacle's exact distance only within this band of where it decides (default {DEFAULT_BAND:g}; 0: everywhere)",
    )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rfvol", description="3-D path planning on R-function medial zones.")
    sub = parser.add_subparsers(dest="command", required=True)
    imported = sub.add_parser(
        "import-ompl", help="make a scene file of an OMPL.app problem (.cfg and the meshes beside it); print it as JSON"
    )
    imported.add_argument("cfg", help="the OMPL.app problem (.cfg)")
    imported.add_argument("--out", required=True, help="the scene file to write (its world PLY goes beside it)")
    imported.add_argument(
        "--radius",
        default="0",
        help="the ball's radius, or 'bounding' for the robot mesh's bounding sphere about its origin (default 0)",
    )
    imported.add_argument("--resolution", type=int, default=128, help="voxels along the bounds' longest side")
    plan = sub.add_parser("plan", help="plan a path in a scene file and print it as JSON")
    plan.add_argument("scene", help="scene JSON file")
    _add_query_options(plan)
    plan.add_argument("--png", metavar="OUT.png", help="also write a snapshot of the scene and the path as PNG")
    plan.add_argument(
        "--out",
        metavar="FILE",
        help="also write the path to FILE, in the format its extension names: .json .csv .ply .glb .path (OMPL)",
    )
    plan.add_argument(
        "--spacing", type=float, help="with --out: vertices at this even arc length along the path (its ends kept)"
    )
    plan.add_argument(
        "--png-size",
        nargs=2,
        type=int,
        metavar=("W", "H"),
        default=[960, 720],
        help="snapshot size in pixels, each in [16, 4096] (default 960 720)",
    )
    plan.add_argument(
        "--view",
        nargs=2,
        type=float,
        metavar=("AZIMUTH", "ELEVATION"),
        default=[-60.0, 30.0],
        help="snapshot camera direction in degrees: azimuth from +x in the x-y plane, "
        "elevation above it (default -60 30)",
    )
    _add_build_options(plan)
    roadmap = sub.add_parser("roadmap", help="print the skeleton roadmap of a scene as node-link JSON")
    roadmap.add_argument("scene", help="scene JSON file")
    roadmap.add_argument("--tau", type=float, default=None)
    _add_build_options(roadmap)
    sim = sub.add_parser(
        "simulate", help="move the scene's obstacles along its trajectories, replanning each step (JSON lines)"
    )
    sim.add_argument("scene", help="scene JSON file with 'trajectories' and a 'query' (start, goal, radius)")
    sim.add_argument("--steps", type=int, default=20, help="steps of the run (default 20)")
    sim.add_argument(
        "--speed", type=float, default=None, help="robot travel per step (default: 1/steps of the first path)"
    )
    sim.add_argument("--mode", choices=MODES, default="zone")
    _add_build_options(sim)
    demo = sub.add_parser("demo", help="plan on the bundled demo scene and print a summary")
    _add_build_options(demo)
    return parser


def _simulate(args: argparse.Namespace) -> None:
    """Print one JSON line per step, then medians of the update and plan times on stderr."""
    spec = json.loads(Path(args.scene).read_text(encoding="utf-8"))
    planner = _planner(args.scene, args)
    query = spec.get("query") or {}
    if "start" not in query or "goal" not in query:
        raise RfvolError("the scene needs a 'query' with 'start' and 'goal' to simulate", parameter="query")
    trajectories = trajectories_from_spec(spec.get("trajectories", []), planner.scene)
    radius = float(query.get("radius", 0.0))
    speed = args.speed
    if speed is None:
        first = planner.plan(query["start"], query["goal"], radius=radius, mode=args.mode)
        speed = max(first.length / max(args.steps, 1), planner.grid.pitch)
    updates, plans = [], []
    for step in simulate(
        planner,
        trajectories,
        start=query["start"],
        goal=query["goal"],
        steps=args.steps,
        speed=speed,
        radius=radius,
        mode=args.mode,
    ):
        line: dict[str, Any] = {
            "step": step.index,
            "position": step.position.tolist(),
            "update_s": step.update_seconds,
            "plan_s": step.plan_seconds,
            "recomputed": sorted(k for k, v in step.planner.fields.provenance.items() if v != "reused"),
        }
        if step.result is not None:
            line.update(
                length=step.result.length, min_clearance=step.result.min_clearance, path=step.result.path.tolist()
            )
        else:
            assert step.error is not None
            line.update(error=step.error.kind, detail=step.error.message)
        print(json.dumps(line), flush=True)
        if step.index > 0:
            updates.append(step.update_seconds)
        plans.append(step.plan_seconds)
    if not args.quiet:
        median = lambda xs: sorted(xs)[len(xs) // 2] if xs else 0.0  # noqa: E731
        print(
            f"{len(plans)} steps: update {median(updates) * 1000:.0f} ms, plan {median(plans) * 1000:.0f} ms (medians)",
            file=sys.stderr,
        )


def _summary(data: dict[str, Any], scene: str) -> str:
    lines = [
        f"scene        {scene}",
        f"grid         {' × '.join(map(str, data['shape']))} voxels, pitch {data['pitch']:.4g}",
        f"mode         {data['mode']} (alpha {data['alpha']:g}, tau {data['tau']:g}), radius {data['radius']:g}",
        f"path         {len(data['path'])} vertices ({len(data['voxel_path'])} before shortcuts), "
        f"length {data['length']:.4g}",
        f"clearance    {data['min_clearance']:.4g} (minimum, exact, along every segment)",
        f"in zone      {100 * data['zone_fraction']:.1f}% of the path",
        "timings      " + ", ".join(f"{k} {v * 1000:.0f} ms" for k, v in data["timings"].items()),
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rfvol`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "plan":
            if args.png is not None:
                check_view(*args.png_size, *args.view)  # before the build and the plan, not after
            fmt = None if args.out is None else format_from_suffix(Path(args.out).suffix)  # before any work too
            if args.spacing is not None and fmt is None:
                raise InvalidParameterError("--spacing needs --out FILE", parameter="spacing", value=args.spacing)
            _check_alternatives(args)
            planner = _planner(args.scene, args)
            data = _plan(planner, args)
            if args.png is not None:
                _write_png(planner, data, args)
                data["png"] = args.png
            if fmt is not None:
                _write_path(data["path"], fmt, args)
                data["out"] = args.out
            print(json.dumps(data))
        elif args.command == "import-ompl":
            radius: float | str = args.radius
            if radius != "bounding":
                try:
                    radius = float(radius)
                except ValueError:
                    raise InvalidParameterError(
                        f"--radius must be a number or 'bounding', got {args.radius!r}",
                        parameter="radius",
                        value=radius,
                    ) from None
            spec, _ = import_problem(Path(args.cfg), Path(args.out), radius=radius, resolution=args.resolution)
            print(json.dumps(spec))
        elif args.command == "simulate":
            _simulate(args)
        elif args.command == "roadmap":
            planner = _planner(args.scene, args)
            print(json.dumps(planner.roadmap(tau=args.tau).to_node_link()))
        else:
            path = demo_scene_path()
            spec = json.loads(path.read_text(encoding="utf-8"))
            query = spec.get("query", {})
            args.scene = str(path)
            defaults = {f.name: f.default for f in _CLI_OPTIONS}
            demo_args = argparse.Namespace(
                **vars(args),
                **{**defaults, "radius": query.get("radius", 0.0)},
                start=query.get("start"),
                goal=query.get("goal"),
                via=query.get("via"),
            )
            print(_summary(_plan(_planner(str(path), demo_args), demo_args), path.name))
    except RfvolError as exc:
        print(json.dumps({"error": exc.kind, "detail": exc.message, "parameter": exc.parameter}))
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
