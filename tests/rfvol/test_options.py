"""PlanOptions: one definition of the plan keywords, their defaults and checks, read by the planner and the CLI."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest

from rfvol.cli import _parser
from rfvol.errors import InvalidParameterError
from rfvol.options import OPTION_FIELDS, PlanOptions, weights_key
from rfvol.planner import Planner


@pytest.mark.parametrize(
    ("change", "parameter", "message"),
    [
        ({"mode": "fastest"}, "mode", "mode must be one of ['zone', 'skeleton', 'shortest'], got 'fastest'"),
        ({"radius": -1}, "radius", "radius must be a finite number >= 0, got -1"),
        ({"radius": True}, "radius", "radius must be a finite number >= 0, got True"),
        ({"outside_penalty": 0.5}, "outside_penalty", "outside_penalty must be >= 1, got 0.5"),
        (
            {"clearance_weight": float("nan")},
            "clearance_weight",
            "clearance_weight must be a finite number >= 0, got nan",
        ),
        ({"bottleneck_fraction": 1.5}, "bottleneck_fraction", "bottleneck_fraction must be <= 1, got 1.5"),
        ({"suboptimality": "fast"}, "suboptimality", "suboptimality must be a finite number >= 0, got 'fast'"),
        ({"clearance_cap": 0.9}, "clearance_cap", "clearance_cap must be a finite number >= 1, got 0.9"),
        ({"weights": [1, 2]}, "weights", "weights must map obstacle ids to λ, got [1, 2]"),
        ({"weights": {"a": 0}}, "weights['a']", "weights['a'] must be a number > 0"),
    ],
)
def test_every_bad_value_is_named(change: dict, parameter: str, message: str) -> None:
    with pytest.raises(InvalidParameterError) as info:
        PlanOptions(**change)
    assert info.value.parameter == parameter and message in info.value.message


def test_weights_have_one_canonical_hashable_form() -> None:
    a = PlanOptions(weights={"b": 2, "a": 0.5})  # type: ignore[arg-type]  # a mapping on purpose: it is made canonical
    b = PlanOptions(weights=(("a", 0.5), ("b", 2.0)))
    assert a.weights == b.weights == (("a", 0.5), ("b", 2.0)) and hash(a) == hash(b) and a == b
    assert weights_key(None) == () and a.settings()["weights"] == {"a": 0.5, "b": 2.0}


def test_the_fields_table_is_the_dataclass() -> None:
    fields = dataclasses.fields(PlanOptions)
    assert [f.name for f in OPTION_FIELDS] == [f.name for f in fields]
    assert [o.default for o in OPTION_FIELDS] == [f.default for f in fields]
    defaults = PlanOptions()
    for option in OPTION_FIELDS:
        if option.minimum is not None and option.default is not None:
            assert getattr(defaults, option.name) >= option.minimum
            with pytest.raises(InvalidParameterError):
                below: dict[str, Any] = {option.name: option.minimum - 0.5}
                PlanOptions(**below)
        if option.maximum is not None:
            with pytest.raises(InvalidParameterError):
                above: dict[str, Any] = {option.name: option.maximum + 0.5}
                PlanOptions(**above)


def test_the_command_line_takes_every_option_with_its_default() -> None:
    parser = _parser()
    args = parser.parse_args(["plan", "s.json", "--start", "0", "0", "0", "--goal", "1", "1", "1"])
    for option in OPTION_FIELDS:
        if option.name != "weights":
            assert getattr(args, option.name) == option.default, option.name
    changed = parser.parse_args(
        [
            *["plan", "s.json", "--start", "0", "0", "0", "--goal", "1", "1", "1", "--clearance-cap", "2"],
            *["--no-smooth", "--stay-in-zone", "--keep-topology"],
        ]
    )
    assert changed.clearance_cap == 2.0 and changed.smooth is False
    assert changed.stay_in_zone is True and changed.keep_topology is True  # each switch turns from its default


def test_options_or_keywords_give_the_same_plan(slot_planner: Planner) -> None:
    start, goal = [1.0, 1.0, 1.0], [9.0, 3.0, 1.0]
    by_keywords = slot_planner.plan(start, goal, radius=0.1, mode="skeleton")
    by_options = slot_planner.plan(start, goal, options=PlanOptions(radius=0.1, mode="skeleton"))
    assert by_keywords.path.tolist() == by_options.path.tolist() and by_keywords.settings == by_options.settings
    with pytest.raises(InvalidParameterError, match="give options or keywords, not both"):
        slot_planner.plan(start, goal, options=PlanOptions(), radius=0.1)


def test_skeleton_mode_ignores_alpha_and_smooth_takes_any_truth_value() -> None:
    assert PlanOptions(mode="skeleton", alpha=5.0).alpha == 5.0  # skeleton mode plans at α = 1 whatever is given
    with pytest.raises(InvalidParameterError, match=r"alpha must lie in \[0, 1\]"):
        PlanOptions(mode="zone", alpha=5.0)
    assert PlanOptions(smooth=0).smooth is False and PlanOptions(smooth=1).smooth is True  # type: ignore[arg-type]  # ints on purpose
