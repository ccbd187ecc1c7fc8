"""The node's parameters without ROS: the shipped YAML and the checks."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
import yaml

from aisra.errors import AisraError
from aisra.settings import REQUIRED, UNSET_IN_FILE, Settings, setting_field
from ros_nodes.params import (
    DEFAULTS,
    DESCRIPTIONS,
    INT64_MAX,
    TABLE,
    ParamSpec,
    live_parameters,
    read_settings,
)


def test_config_yaml_lists_every_parameter_with_its_default(config_yaml: Path) -> None:
    doc = yaml.safe_load(config_yaml.read_text())
    params = doc["/**"]["ros__parameters"]
    assert params == {k: v for k, v in DEFAULTS.items() if k not in (*REQUIRED, *UNSET_IN_FILE)}
    assert set(DESCRIPTIONS) == set(DEFAULTS)


def settings(**changes: Any) -> Any:
    values = DEFAULTS | {"model_dir": "/models/m"} | changes
    return lambda name: values[name]


def test_settings_are_read_and_checked() -> None:
    s = read_settings(settings(linear_scale=0.5, smoothing=3), {"left": [0.0, 0.5]})
    assert s.linear_scale == 0.5
    assert s.smoothing == 3
    assert s.velocities == {"left": (0.0, 0.5)}
    assert s.providers == ["CPUExecutionProvider"]


@pytest.mark.parametrize(
    ("changes", "overrides", "says"),
    [
        ({"model_dir": ""}, {}, "model_dir"),
        ({"scan_timeout": 0.0}, {}, "scan_timeout"),
        ({"smoothing": 0}, {}, "smoothing"),
        ({"low_confidence": "drift"}, {}, "low_confidence"),
        ({"executor": "multi"}, {}, "executor must be one of single, events, got 'multi'"),
        ({"max_angular": float("nan")}, {}, "max_angular"),
        ({}, {"sideways": [0.1, 0.0]}, "velocities.sideways"),
        ({}, {"left": [0.1]}, "velocities.left"),
    ],
)
def test_bad_settings_name_the_parameter(
    changes: dict[str, Any], overrides: dict[str, Any], says: str
) -> None:
    with pytest.raises(AisraError, match=says):
        read_settings(settings(**changes), overrides)


def _accepted(name: str, value: Any) -> bool:
    try:
        read_settings(settings(**{name: value}))
    except AisraError:
        return False
    return True


@pytest.mark.parametrize("spec", [p for p in TABLE if p.limits is not None], ids=lambda p: p.name)
def test_declared_ranges_are_the_checks_bounds(spec: ParamSpec) -> None:
    """rclpy refuses outside a declared range first: the checks must refuse there too (so the
    range only describes them), and accept its finite ends unless the check is strict (> 0)."""
    assert spec.limits is not None
    low, high = spec.limits
    integer = isinstance(spec.default, int)
    below = low - 1 if integer else math.nextafter(low, -math.inf)
    assert not _accepted(spec.name, below)
    if high not in (math.inf, INT64_MAX):
        assert not _accepted(spec.name, math.nextafter(high, math.inf))
        assert _accepted(spec.name, high)
    assert _accepted(spec.name, low) == (spec.name not in STRICTLY_POSITIVE)
    assert _accepted(spec.name, spec.default)


STRICTLY_POSITIVE = {
    "scan_timeout",
    "diagnostics_period",
    "teleop_timeout",
    "adapt_forgetting",
    "adapt_alpha",
    "adapt_max_drift",
    "front_blind_share",  # a share of beams: 0 would make every scan blind
}


def test_only_start_up_settings_are_read_only() -> None:
    read_only = {p.name for p in TABLE if p.read_only}
    assert read_only == set(DEFAULTS) - set(live_parameters())
    driving = {
        name
        for name in DEFAULTS
        if setting_field(name).meta.group in ("safety", "behaviour", "velocity")
    }
    assert driving <= set(live_parameters())  # every setting of the pipeline can change live
    assert read_only.isdisjoint(driving)


def test_node_parameters_are_typed_as_declared_and_read_back_the_same() -> None:
    s = Settings(
        stop_distance=0.3,
        smoothing=3,
        low_confidence="last",
        max_linear=1.0,
        velocities={"left": (0.0, 1.0)},
    )
    params = s.parameters()
    for name in DEFAULTS:  # typed as the node declares them (a double stays a double)
        assert type(params[name]) is type(DEFAULTS[name]), name
    assert params["max_linear"] == 1.0 and params["velocities.left"] == [0.0, 1.0]
    overrides = {"left": params.pop("velocities.left")}
    params["model_dir"] = "/models/m"
    assert read_settings(lambda n: params[n], overrides) == s.with_values(
        {"model_dir": "/models/m"}
    )


def test_config_yaml_comments_are_the_table(config_yaml: Path) -> None:
    lines = config_yaml.read_text().splitlines()
    for spec in TABLE:
        if spec.name in (*REQUIRED, *UNSET_IN_FILE):
            continue
        at = next(i for i, line in enumerate(lines) if line.strip().startswith(f"{spec.name}:"))
        marker = " (read-only)" if spec.read_only else ""
        assert lines[at - 1].strip() == f"# {spec.description}{marker}", spec.name


PRESETS = sorted((Path(__file__).resolve().parents[2] / "ros_nodes/config/presets").glob("*.yaml"))


@pytest.mark.parametrize("preset", PRESETS, ids=[p.stem for p in PRESETS])
def test_each_robot_preset_is_a_valid_parameter_file_of_live_limits(preset: Path) -> None:
    """A preset sets the base's limits and size (live settings of the schema), nothing else."""
    values = yaml.safe_load(preset.read_text())["/**"]["ros__parameters"]
    s = Settings().with_values(values)
    assert set(values) <= set(live_parameters())
    assert {"max_linear", "max_angular", "clearance_half_width", "stop_distance"} <= set(values)
    assert s.stop_distance > s.clearance_half_width  # the stop distance clears the footprint


def test_the_presets_are_the_burger_waffle_tb4_create_neato_and_a_template() -> None:
    assert [p.stem for p in PRESETS] == [
        "create_neato",
        "custom",
        "turtlebot3_burger",
        "turtlebot3_waffle_pi",
        "turtlebot4",
    ]
    burger = yaml.safe_load(PRESETS[2].read_text())["/**"]["ros__parameters"]
    # the node's defaults are the Burger's
    assert {k: getattr(Settings(), k) for k in burger} == burger
