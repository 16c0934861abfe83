"""How to plan: one frozen type holds every plan keyword, its default, its rule and its check.

:class:`PlanOptions` is the single definition of the knobs of
:meth:`rfvol.Planner.plan`. The command line (:mod:`rfvol.cli`) and the HTTP
schema (:mod:`service.schemas`) are built from :data:`OPTION_FIELDS`, so a
default or a range is written once. Constructing an instance checks every value
and names the one at fault; weights are kept in one canonical form, a sorted
tuple of ``(obstacle id, λ)`` pairs, which is hashable and so also the key of
the planner's caches.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from rfvol.errors import InvalidParameterError
from rfvol.rfunctions import check_alpha
from rfvol.scene import check_tau, check_weight

__all__ = [
    "DEFAULT_BOTTLENECK_FRACTION",
    "DEFAULT_CLEARANCE_CAP",
    "DEFAULT_CLEARANCE_WEIGHT",
    "DEFAULT_OUTSIDE_PENALTY",
    "MODES",
    "OPTION_FIELDS",
    "Mode",
    "OptionField",
    "PlanOptions",
    "Weights",
    "weights_key",
]

Mode = Literal["zone", "skeleton", "shortest"]
MODES: tuple[str, ...] = ("zone", "skeleton", "shortest")

Weights = tuple[tuple[str, float], ...]
"""Per-obstacle λ overrides: ``(id, λ)`` pairs sorted by id (the canonical, hashable form)."""

DEFAULT_OUTSIDE_PENALTY = 30.0
"""Cost factor of a voxel outside the medial zone (docs/design.md §3 prototype)."""

DEFAULT_CLEARANCE_WEIGHT = 1.0
"""Weight ``w`` of the clearance term ``(m*/m)²`` (docs/design.md §3: ``1 + (r*/d)²``)."""

DEFAULT_BOTTLENECK_FRACTION = 0.8
"""Share of a leg's bottleneck clearance the search keeps by default: a path never gives up more than a fifth of the widest clearance possible."""

DEFAULT_CLEARANCE_CAP = 1.25
"""The shortcuts keep a zone path's clearance up to this many times its leg's bottleneck, not more.

Clearance beyond the bottleneck raises no path's minimum, only its length. On OMPL.app's scenes at
64 and 128 voxels, 1.25 in the shortcuts alone shortened the default paths by 0.3–4% (Abstract
1.22–1.24 → 1.19–1.20 of OMPL's ball length; with the pulling of :data:`rfvol.smoothing.ZONE_SWEEPS`, 1.16) and lowered no path's
minimum clearance; 1 lowered it by up to 9% (a plateau at the cap is certified only less ``h/8``),
and 1.1 by up to 3%."""


@dataclass(frozen=True)
class OptionField:
    """One plan keyword as the front ends show it.

    Attributes
    ----------
    name : str
    default : object
    description : str
    minimum, maximum : float, optional
        The inclusive range the check enforces (None: unbounded).
    choices : tuple of str, optional
        The values allowed (``mode``).
    """

    name: str
    default: Any
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] | None = None


def _field(default: Any, description: str, **rule: Any) -> Any:
    return dataclasses.field(default=default, metadata={"description": description, **rule})


def weights_key(weights: Mapping[str, float] | Weights | None) -> Weights:
    """The canonical form of per-obstacle λ overrides: ``(id, λ)`` pairs sorted by id.

    Raises
    ------
    InvalidParameterError
        When ``weights`` is neither a mapping nor such pairs, or a λ is out of range.
    """
    if weights is None:
        return ()
    if isinstance(weights, Mapping):
        pairs = list(weights.items())
    elif isinstance(weights, tuple) and all(isinstance(p, tuple) and len(p) == 2 for p in weights):
        pairs = list(weights)
    else:
        raise InvalidParameterError(
            f"weights must map obstacle ids to λ, got {weights!r}", parameter="weights", value=weights
        )
    return tuple(sorted((str(k), check_weight(v, parameter=f"weights[{str(k)!r}]")) for k, v in pairs))


@dataclass(frozen=True)
class PlanOptions:
    """Every setting of a plan but its sites (immutable, checked when made).

    Parameters
    ----------
    radius : float
        Ball radius ``r >= 0`` (0: a point robot).
    mode : {'zone', 'skeleton', 'shortest'}
    alpha : float, optional
        R-function parameter (zone mode; default the scene's). Skeleton mode uses 1.
    tau : float, optional
        Zone threshold (default the scene's).
    weights : mapping of obstacle id to λ, optional
        Per-obstacle weight overrides (kept as :data:`Weights`).
    outside_penalty : float
        Cost factor outside the zone (``>= 1``).
    clearance_weight : float
        Weight of the clearance term (``>= 0``; 0 turns it off).
    bottleneck_fraction : float
        With the clearance term, search only the voxels whose weighted clearance
        keeps this fraction of the leg's bottleneck (the widest clearance a voxel
        path between its ends can keep; ``0 <= f <= 1``; 0: all of the clearance
        region). The ends are joined at ``f = 1`` already, so the search always
        succeeds inside; the shortcuts may give up ``h/8`` of it.
    suboptimality : float
        ``>= 0``: each leg's voxel path may cost up to ``1 + suboptimality``
        times the least cost (weighted A*), for a search of far fewer voxels.
    clearance_cap : float
        ``>= 1`` (zone and skeleton modes): the shortcuts keep the weighted clearance
        the voxel path had, up to ``clearance_cap`` times the leg's bottleneck. Where
        the path runs wider than that, it is pulled taut down to the cap. (Without the
        clearance term the bottleneck is the voxel path's narrowest clearance.)
    smooth : bool
        Shortcut the voxel path and pull it taut (in zone and skeleton modes, only
        where it runs wider than the clearance cap).
    stay_in_zone : bool
        Zone and skeleton modes: the shortcuts and the pulling taut use only segments
        that pass through voxels of the (weighted) medial zone or of the voxel path
        itself, so the returned path follows the zone as α and λ shape it (the
        paper's family). Off (the default): only the clearance rules bind them, for
        paths 3–25% shorter on OMPL.app's scenes that leave the zone (docs/method.md, step 5).
    keep_topology : bool
        Zone and skeleton modes: plan in :meth:`Planner.family_zone` instead of the
        zone itself — the free space thinned down to the zones of every α from 1 to
        this one, so that the zones of lower α hold those of higher α and every one
        keeps the free space's components, loops and cavities. Its first plan at
        each α thins the free space once per step of the ladder (docs/method.md, step 3).
    certified_shell : bool
        A ball (``radius > 0``) also uses, in the gaps, the voxels below ``r + h·√3/2`` with a
        point that keeps ``r + h/8`` (the shell: the centre, or the point of the voxel its
        clearance climbs to), through edges certified one by one as the searches meet them
        (:mod:`rfvol.shell`), so it passes gaps to within ``h/8`` of their limit wherever they
        lie on the grid. Off, and always for a point robot (the result's settings say so): only
        the voxels with ``d ≥ r + h·√3/2``, whose edges are free without a check.

    Raises
    ------
    InvalidParameterError
        A value out of its range or of the wrong kind (the error names it).
    """

    radius: float = _field(0.0, "Ball radius r ≥ 0 (0: a point robot)", minimum=0.0)
    mode: str = _field("zone", "zone (α < 1), skeleton (α = 1) or shortest (the clearance region only)", choices=MODES)
    alpha: float | None = _field(
        None, "R-function α of the zone (default: the scene's; skeleton mode uses 1)", minimum=0.0, maximum=1.0
    )
    tau: float | None = _field(None, "Zone threshold on −ΔF·F (default: the scene's)", minimum=0.0)
    weights: Weights = _field((), "Per-obstacle λ overrides by obstacle id")  # noqa: RUF009 - _field is dataclasses.field, the default () immutable
    outside_penalty: float = _field(
        DEFAULT_OUTSIDE_PENALTY, "Cost factor of a voxel outside the zone (≥ 1)", minimum=1.0
    )
    clearance_weight: float = _field(
        DEFAULT_CLEARANCE_WEIGHT, "Weight of the clearance term (≥ 0; 0 turns it off)", minimum=0.0
    )
    bottleneck_fraction: float = _field(
        DEFAULT_BOTTLENECK_FRACTION,
        "Keep this share (0–1) of the widest clearance a path can keep; 0: no floor",
        minimum=0.0,
        maximum=1.0,
    )
    suboptimality: float = _field(
        0.0, "≥ 0: each leg's voxel path may cost up to 1 + this times the least cost, for a faster search", minimum=0.0
    )
    clearance_cap: float = _field(
        DEFAULT_CLEARANCE_CAP,
        "≥ 1 (zone, skeleton): keep the voxel path's clearance up to this many times the leg's bottleneck; wider, cut corners",
        minimum=1.0,
    )
    smooth: bool = _field(True, "Shortcut the voxel path and pull it taut")
    stay_in_zone: bool = _field(
        False, "Zone, skeleton: shortcut and pull taut only through voxels of the zone (or of the voxel path)"
    )
    keep_topology: bool = _field(
        False, "Zone, skeleton: plan in the nested zone with the free space's components and loops (slower first plan)"
    )
    certified_shell: bool = _field(
        True, "A ball (r > 0) also passes gaps to within h/8 of their limit, through edges certified one by one"
    )

    def __post_init__(self) -> None:
        """Check every setting (each error names its parameter) and keep its canonical value."""
        # checked in the planner's old order, each naming its parameter (the weights now come before the sites)
        if self.mode not in MODES:
            raise InvalidParameterError(
                f"mode must be one of {list(MODES)}, got {self.mode!r}", parameter="mode", value=self.mode
            )
        object.__setattr__(self, "radius", _number(self.radius, "radius"))
        penalty = _number(self.outside_penalty, "outside_penalty")
        if penalty < 1:
            raise InvalidParameterError(
                f"outside_penalty must be >= 1, got {penalty!r}", parameter="outside_penalty", value=penalty
            )
        object.__setattr__(self, "outside_penalty", penalty)
        object.__setattr__(self, "clearance_weight", _number(self.clearance_weight, "clearance_weight"))
        fraction = _number(self.bottleneck_fraction, "bottleneck_fraction")
        object.__setattr__(self, "suboptimality", _number(self.suboptimality, "suboptimality"))
        object.__setattr__(self, "clearance_cap", _number(self.clearance_cap, "clearance_cap", low=1.0))
        if fraction > 1:
            raise InvalidParameterError(
                f"bottleneck_fraction must be <= 1, got {fraction!r}", parameter="bottleneck_fraction", value=fraction
            )
        object.__setattr__(self, "bottleneck_fraction", fraction)
        if self.alpha is not None and self.mode != "skeleton":  # None: the scene's, checked with it; skeleton uses 1
            object.__setattr__(self, "alpha", check_alpha(self.alpha))
        if self.tau is not None:
            object.__setattr__(self, "tau", check_tau(self.tau))
        # the weights' values here; ids the scene does not have when the field is folded (fields.combined)
        object.__setattr__(self, "weights", weights_key(self.weights))
        object.__setattr__(self, "smooth", bool(self.smooth))  # any truth value, as the planner always took it
        object.__setattr__(self, "stay_in_zone", bool(self.stay_in_zone))
        object.__setattr__(self, "keep_topology", bool(self.keep_topology))
        object.__setattr__(self, "certified_shell", bool(self.certified_shell))

    def settings(self) -> dict[str, Any]:
        """The search and smoothing settings a result reports (the rest it reports on its own)."""
        return {
            "outside_penalty": self.outside_penalty,
            "clearance_weight": self.clearance_weight,
            "bottleneck_fraction": self.bottleneck_fraction,
            "suboptimality": self.suboptimality,
            "clearance_cap": self.clearance_cap,
            "smooth": self.smooth,
            "stay_in_zone": self.stay_in_zone,
            "keep_topology": self.keep_topology,
            "certified_shell": self.certified_shell,
            "weights": dict(self.weights),
        }


def _number(value: Any, name: str, *, low: float = 0.0) -> float:
    """``value`` as a float, if it is a finite number ``>= low`` (not a bool); else an error naming ``name``."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not math.isfinite(number) or number < low:
        raise InvalidParameterError(
            f"{name} must be a finite number >= {low:g}, got {value!r}", parameter=name, value=value
        )
    return number


OPTION_FIELDS: tuple[OptionField, ...] = tuple(
    OptionField(
        name=f.name,
        default=f.default,
        description=f.metadata["description"],
        minimum=f.metadata.get("minimum"),
        maximum=f.metadata.get("maximum"),
        choices=f.metadata.get("choices"),
    )
    for f in dataclasses.fields(PlanOptions)
)
"""The keywords of :class:`PlanOptions` in order, with their defaults and rules, for the front ends."""
