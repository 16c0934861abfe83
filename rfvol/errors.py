"""The library's exceptions.

Every error rfvol raises on purpose derives from :class:`RfvolError`. Each
carries the name of the offending parameter and its value, so that callers
(the command line, the HTTP service) can report them without parsing text.
The library knows nothing of HTTP: the service maps these classes to status
codes in one table.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "GridTooLargeError",
    "InvalidParameterError",
    "LimitExceededError",
    "MeshError",
    "NoPathError",
    "PointBlockedError",
    "PointOutsideBoundsError",
    "RfvolError",
    "SceneFileError",
]


class RfvolError(Exception):
    """Base class of every error rfvol raises on purpose.

    Parameters
    ----------
    message : str
        Human-readable reason; names the parameter and echoes its value.
    parameter : str, optional
        Name of the parameter (or scene key) at fault.
    value : object, optional
        The offending value, as given.
    """

    kind = "rfvol_error"

    def __init__(self, message: str, *, parameter: str | None = None, value: Any = None) -> None:
        super().__init__(message)
        self.message = message
        self.parameter = parameter
        self.value = value


class InvalidParameterError(RfvolError, ValueError):
    """A parameter is out of range or of the wrong shape."""

    kind = "invalid_parameter"


class GridTooLargeError(InvalidParameterError):
    """The requested voxel grid exceeds the voxel limit (checked before allocation)."""

    kind = "grid_too_large"


class LimitExceededError(InvalidParameterError):
    """Input over a limit the caller set (obstacles after splitting, triangles), found before the work.

    Attributes
    ----------
    limit : int
        The limit that was passed.
    """

    kind = "limit_exceeded"

    def __init__(self, message: str, *, parameter: str, value: Any = None, limit: int) -> None:
        super().__init__(message, parameter=parameter, value=value)
        self.limit = limit


class MeshError(RfvolError, ValueError):
    """A mesh is unreadable, empty, degenerate or holds non-finite coordinates."""

    kind = "bad_mesh"


class SceneFileError(InvalidParameterError):
    """A scene description is malformed (missing key, wrong type, unknown option)."""

    kind = "bad_scene"


class PointOutsideBoundsError(InvalidParameterError):
    """A start, goal or via site lies outside the planning bounds."""

    kind = "point_outside_bounds"


class PointBlockedError(RfvolError):
    """A start, goal or via site is too close to an obstacle for the robot radius.

    Attributes
    ----------
    clearance : float
        Exact clearance of the point (negative inside a watertight obstacle).
    radius : float
        The robot radius that was asked for.
    obstacle : str or None
        Id of the nearest obstacle, or ``None`` for the domain boundary.
    """

    kind = "point_blocked"

    def __init__(
        self,
        message: str,
        *,
        parameter: str,
        value: Any,
        clearance: float,
        radius: float,
        obstacle: str | None,
    ) -> None:
        super().__init__(message, parameter=parameter, value=value)
        self.clearance = clearance
        self.radius = radius
        self.obstacle = obstacle


class NoPathError(RfvolError):
    """No collision-free path exists on one leg of the query.

    Attributes
    ----------
    leg : int
        Index of the failing leg (0 is start → first site).
    separated : bool
        True when the two ends of the leg lie in different connected components
        of the clearance region for the requested radius.
    """

    kind = "no_path"

    def __init__(self, message: str, *, leg: int, separated: bool) -> None:
        super().__init__(message, parameter="leg", value=leg)
        self.leg = leg
        self.separated = separated
