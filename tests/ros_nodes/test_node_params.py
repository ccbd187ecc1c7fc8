"""The node's parameters without ROS: the shipped YAML and the checks."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from aisra.errors import AisraError
from ros_nodes.params import DEFAULTS, DESCRIPTIONS, read_settings


def test_config_yaml_lists_every_parameter_with_its_default(config_yaml: Path) -> None:
    doc = yaml.safe_load(config_yaml.read_text())
    params = doc["/**"]["ros__parameters"]
    assert params == DEFAULTS
    assert set(DESCRIPTIONS) == set(DEFAULTS)


def settings(**changes: Any) -> Any:
    values = DEFAULTS | {"model_dir": "/models/m"} | changes
    return lambda name: values[name]


def test_settings_are_read_and_checked() -> None:
    s = read_settings(settings(linear_scale=0.5, smoothing=3), {"left": [0.0, 0.5]})
    assert s.control.linear_scale == 0.5
    assert s.control.smoothing == 3
    assert s.control.velocities == {"left": (0.0, 0.5)}
    assert s.providers == ("CPUExecutionProvider",)


@pytest.mark.parametrize(
    ("changes", "overrides", "says"),
    [
        ({"model_dir": ""}, {}, "model_dir"),
        ({"scan_timeout": 0.0}, {}, "scan_timeout"),
        ({"smoothing": 0}, {}, "smoothing"),
        ({"low_confidence": "drift"}, {}, "low_confidence"),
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
