"""Obstacles that follow trajectories, replanned at every step from the robot's position.

A trajectory moves one obstacle through a list of world-space ``offsets`` added
to the translation of its placement in the scene, visited at evenly spaced
steps with linear interpolation in between (the paper's Fig. 10 setting). At
each step :func:`simulate` places the obstacles, derives the step's planner
from the previous one (only the moved obstacles are queried again), plans from
the robot's current position to the goal, and moves the robot ``speed`` along
the new path.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rfvol.errors import InvalidParameterError, NoPathError, PointBlockedError, RfvolError, SceneFileError
from rfvol.planner import Planner, PlanResult
from rfvol.scene import Scene

__all__ = ["Step", "Trajectory", "point_along", "simulate", "trajectories_from_spec"]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Where one obstacle goes.

    Attributes
    ----------
    obstacle : str
        Obstacle id.
    offsets : (k, 3) float64 ndarray
        World translations added to the obstacle's placement, at evenly spaced
        fractions of the run (the first at its start, the last at its end).
    """

    obstacle: str
    offsets: NDArray[np.float64]

    def offset(self, fraction: float) -> NDArray[np.float64]:
        """(3,) offset at ``fraction`` in [0, 1] of the run (piecewise linear)."""
        if len(self.offsets) == 1:
            return self.offsets[0].copy()
        where = min(max(fraction, 0.0), 1.0) * (len(self.offsets) - 1)
        k = min(int(where), len(self.offsets) - 2)
        t = where - k
        return (1 - t) * self.offsets[k] + t * self.offsets[k + 1]


@dataclass(frozen=True, eq=False)
class Step:
    """One step of a simulation.

    Attributes
    ----------
    index : int
    position : (3,) float64 ndarray
        The robot's position when the step planned.
    planner : Planner
        The step's planner (its scene holds the step's obstacle placements).
    result : PlanResult or None
        The plan, or None when ``error`` says why there was none.
    error : RfvolError or None
        A blocked position or no path (the robot then waits).
    update_seconds : float
        Deriving the step's planner from the previous one (0 at step 0).
    plan_seconds : float
    """

    index: int
    position: NDArray[np.float64]
    planner: Planner
    result: PlanResult | None
    error: RfvolError | None
    update_seconds: float
    plan_seconds: float


def trajectories_from_spec(spec: Any, scene: Scene) -> tuple[Trajectory, ...]:
    """Read the scene file's ``trajectories``: ``[{"obstacle": id, "offsets": [[dx, dy, dz], ...]}, ...]``.

    Raises
    ------
    SceneFileError
        Unknown obstacle, malformed offsets or keys.
    """
    if not isinstance(spec, Sequence) or isinstance(spec, str):
        raise SceneFileError(f"trajectories must be a list, got {spec!r}", parameter="trajectories", value=spec)
    ids = [o.id for o in scene.obstacles]
    result = []
    for index, item in enumerate(spec):
        if not isinstance(item, Mapping) or set(item) != {"obstacle", "offsets"}:
            raise SceneFileError(
                f"trajectories[{index}] must be {{'obstacle': id, 'offsets': [[dx, dy, dz], ...]}}, got {item!r}",
                parameter=f"trajectories[{index}]",
                value=item,
            )
        if item["obstacle"] not in ids:
            raise SceneFileError(
                f"trajectories[{index}] moves unknown obstacle {item['obstacle']!r}; ids are {ids}",
                parameter=f"trajectories[{index}].obstacle",
                value=item["obstacle"],
            )
        try:
            offsets = np.asarray(item["offsets"], dtype=np.float64)
        except (TypeError, ValueError):
            offsets = np.empty((0,))
        if offsets.ndim != 2 or offsets.shape[1] != 3 or len(offsets) == 0 or not np.all(np.isfinite(offsets)):
            raise SceneFileError(
                f"trajectories[{index}].offsets must be a non-empty list of finite [dx, dy, dz], got {item['offsets']!r}",
                parameter=f"trajectories[{index}].offsets",
                value=item["offsets"],
            )
        result.append(Trajectory(obstacle=item["obstacle"], offsets=offsets))
    return tuple(result)


def point_along(path: NDArray[np.float64], distance: float) -> NDArray[np.float64]:
    """The point ``distance`` along a polyline ``path`` (k, 3) from its start (its end if shorter)."""
    left = distance
    for a, b in itertools.pairwise(path):
        length = float(np.linalg.norm(b - a))
        if left <= length:
            return a + (b - a) * (left / length if length > 0 else 0.0)
        left -= length
    return path[-1].copy()


def simulate(
    planner: Planner,
    trajectories: Sequence[Trajectory],
    *,
    start: ArrayLike,
    goal: ArrayLike,
    steps: int,
    speed: float,
    radius: float = 0.0,
    mode: str = "zone",
) -> Iterator[Step]:
    """Move the obstacles along their trajectories and replan at every step.

    Parameters
    ----------
    planner : Planner
        The scene at the start of the run.
    trajectories : sequence of Trajectory
    start, goal : (3,) array_like
    steps : int
        Number of steps (≥ 1); the run ends early when the robot reaches the goal.
    speed : float
        Distance the robot moves along its path per step (> 0).
    radius : float
        Ball radius of the robot.
    mode : {'zone', 'skeleton', 'shortest'}
        (Each update keeps the planner's band, :class:`rfvol.field.SceneFields`.)

    Yields
    ------
    Step
    """
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise InvalidParameterError(f"steps must be an integer >= 1, got {steps!r}", parameter="steps", value=steps)
    if not (isinstance(speed, int | float) and np.isfinite(speed) and speed > 0):
        raise InvalidParameterError(f"speed must be a number > 0, got {speed!r}", parameter="speed", value=speed)
    base = {o.id: o for o in planner.scene.obstacles}
    position = np.asarray(start, dtype=np.float64)
    target = np.asarray(goal, dtype=np.float64)
    for index in range(steps):
        update = 0.0
        if index > 0 and trajectories:
            fraction = index / (steps - 1)
            placed = dict(base)
            for trajectory in trajectories:
                obstacle = base[trajectory.obstacle]
                transform = obstacle.transform.copy()
                transform[:3, 3] += trajectory.offset(fraction)
                placed[trajectory.obstacle] = obstacle.moved(transform)
            began = time.perf_counter()
            planner = Planner(
                planner.scene.with_obstacles(list(placed.values())),
                backend=planner.fields.backend,
                max_voxels=planner.grid.size,
                previous=planner,
                band=planner.fields.band,
            )
            update = time.perf_counter() - began
        began = time.perf_counter()
        result: PlanResult | None = None
        error: RfvolError | None = None
        try:
            result = planner.plan(position, target, radius=radius, mode=mode)
        except (PointBlockedError, NoPathError) as exc:
            error = exc
        yield Step(index, position.copy(), planner, result, error, update, time.perf_counter() - began)
        if result is not None:
            position = point_along(result.path, speed)
            if np.linalg.norm(position - target) <= 1e-9:
                return
