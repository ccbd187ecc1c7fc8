"""aisra.settings: the one schema, its checks, and what is generated from it."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from aisra.errors import AisraError
from aisra.settings import (
    UNSET_IN_FILE,
    SettingField,
    Settings,
    check_value,
    live_settings,
    markdown_table,
    params_yaml,
    schema,
    yaml_value,
)
from harness.settings_values import non_default

REPO = Path(__file__).resolve().parents[2]
FIELDS = schema()


def test_the_schema_holds_every_setting_once_with_a_doc() -> None:
    names = [f.name for f in FIELDS]
    assert len(names) == len(set(names)) > 40
    for f in FIELDS:
        assert f.meta.doc and f.meta.group, f.name
        check_value(f.name, f.default)  # every default passes its own check


@pytest.mark.parametrize("f", FIELDS, ids=[f.name for f in FIELDS])
def test_every_setting_round_trips_through_node_parameters_and_yaml(f: SettingField) -> None:
    """A non-default value: Settings → node parameters → YAML text → Settings again."""
    import yaml

    value = non_default(f)
    s = Settings().with_values({f.name: value})
    params = s.parameters()
    assert params[f.name] == value
    again = Settings.from_values(lambda n: params[n])
    assert getattr(again, f.name) == getattr(s, f.name)
    text = f"{f.name}: {yaml_value(params[f.name])}\n"
    parsed = yaml.safe_load(text)
    assert Settings().with_values(parsed) == s
    assert s.changed() == {f.name: value}


@pytest.mark.parametrize(
    ("name", "value", "says"),
    [
        ("stop_distance", -0.1, r"stop_distance must be in \[0, ∞\) m"),
        ("stop_distance", math.nan, "stop_distance must be a number"),
        ("stop_half_angle", 30.0, r"stop_half_angle must be in \[0, 3.14159\] rad"),
        ("smoothing", 0, r"smoothing must be in \[1, ∞\)"),
        ("smoothing", 2.0, "smoothing must be an integer"),
        ("low_confidence", "hold", "low_confidence must be one of stop, last"),
        ("adapt_max_drift", math.inf, None),
        ("max_linear", math.inf, "max_linear must be a number"),
        ("use_tf", 1, "use_tf must be true or false"),
        ("providers", "CPUExecutionProvider", "providers must be a list of strings"),
        ("adapt_classes", "forward,sideways", "adapt_classes: sideways not drive classes"),
        ("laser_yaw", 7.0, "laser_yaw must be in"),
        ("base_frame", "", "base_frame must name the robot's frame"),
    ],
)
def test_a_bad_value_is_refused_naming_the_setting(name: str, value: Any, says: str | None) -> None:
    if says is None:
        assert getattr(Settings().with_values({name: value}), name) == value
        return
    with pytest.raises(AisraError, match=says):
        Settings().with_values({name: value})


def test_unknown_names_and_bad_velocities_are_refused() -> None:
    with pytest.raises(AisraError, match="'stop_dist' is not a setting"):
        Settings().with_values({"stop_dist": 0.3})
    with pytest.raises(AisraError, match="velocities.sideways: 'sideways' is not a drive class"):
        Settings().with_values({"velocities.sideways": [0.1, 0.0]})
    with pytest.raises(AisraError, match=r"velocities.left must be \[linear, angular\]"):
        Settings().with_values({"velocities.left": [0.1]})
    s = Settings().with_values({"velocities.left": [0, 1]})
    assert s.velocities == {"left": (0.0, 1.0)}
    assert s.parameters()["velocities.left"] == [0.0, 1.0]


def test_live_and_read_only() -> None:
    live = set(live_settings())
    assert {"stop_distance", "clearance_distance", "turn_hold", "rear_stop_distance"} <= live
    assert not {"model_dir", "laser_yaw", "executor", "forward_model"} & live


def test_the_shipped_files_are_what_the_schema_gives() -> None:
    """ros_nodes/config/aisra.yaml and docs/reference/parameters.md (generate_settings.py)."""
    assert (REPO / "ros_nodes" / "config" / "aisra.yaml").read_text() == params_yaml()
    assert markdown_table() in (REPO / "docs" / "reference" / "parameters.md").read_text()
    out = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "generate_settings.py"), "--check"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr


def test_the_shipped_yaml_gives_the_defaults_and_leaves_model_dir_to_the_command_line() -> None:
    import yaml

    doc = yaml.safe_load((REPO / "ros_nodes" / "config" / "aisra.yaml").read_text())
    values = doc["/**"]["ros__parameters"]
    assert "model_dir" not in values
    assert Settings().with_values(values) == Settings()
    # the laser's mounting too is left to TF, model.json or the person (ros_nodes.frames)
    assert set(values) == {f.name for f in FIELDS} - {"model_dir", *UNSET_IN_FILE}
