"""sim.settings_cli: the controller's settings from the node's parameter file and one option per
live setting of the schema, as every tool that drives a model takes them."""

from __future__ import annotations

import argparse
import json
import math
import re
from pathlib import Path
from typing import Any

import pytest

from aisra.errors import AisraError
from aisra.settings import (
    UNSET_IN_FILE,
    Settings,
    live_settings,
    schema,
    setting_field,
)
from harness.settings_values import non_default
from sim.settings_cli import (
    add_settings_options,
    option_name,
    read_params_file,
    settings_from_args,
    settings_from_file,
    settings_variants,
)

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "ros_nodes" / "config" / "aisra.yaml"
SECTOR_MODEL = ROOT / "tests" / "fixtures" / "sector_model"


def parse(*argv: str, several: bool = False) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="t", exit_on_error=False)
    return add_settings_options(p, several_files=several).parse_args(list(argv))


def other_value(name: str) -> tuple[str, Any]:
    """A valid non-default value of setting ``name``: the command line's text and the value."""
    value = non_default(setting_field(name))
    return (str(value).lower() if isinstance(value, bool) else str(value)), value


@pytest.mark.parametrize("name", live_settings())
def test_every_live_setting_has_its_option(name: str) -> None:
    text, value = other_value(name)
    got = settings_from_args(parse(option_name(name), text))
    assert getattr(got, name) == value
    assert got.changed() == {name: value}
    assert settings_from_args(parse()) == Settings()  # not given: the defaults


def test_only_live_settings_have_options() -> None:
    p = add_settings_options(argparse.ArgumentParser())
    options = {o for a in p._actions for o in a.option_strings}
    for f in schema():
        assert (option_name(f.name) in options) == f.meta.live, f.name
    assert "--params-file" in options


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--stop-distance", "-1"], "stop_distance must be in [0, ∞) m"),
        (["--smoothing", "1.5"], "smoothing must be an integer"),
        (["--front-blind", "brake"], "front_blind must be one of free, slow, stop"),
        (["--adapt", "maybe"], "adapt must be true or false"),
        (["--min-confidence", "nan"], "min_confidence must be a number"),
    ],
)
def test_a_bad_option_is_refused_naming_the_setting(argv: list[str], says: str) -> None:
    with pytest.raises(argparse.ArgumentError, match=re.escape(says)):
        parse(*argv)


def test_the_shipped_parameter_file_gives_the_node_s_settings() -> None:
    # every parameter the node has, at its default: what the node starts with from this file
    assert settings_from_file(SHIPPED) == Settings()
    assert set(read_params_file(SHIPPED)) == {f.name for f in schema()} - {
        "model_dir",
        *UNSET_IN_FILE,
    }
    args = parse("--params-file", str(SHIPPED), "--turn-hold", "4")
    assert settings_from_args(args).changed() == {"turn_hold": 4}  # the option on top


def test_a_small_parameter_file(tmp_path: Path) -> None:
    path = tmp_path / "sweep.yaml"
    path.write_text(
        "aisra_inference:\n"
        "  ros__parameters:\n"
        "    model_dir: /robot/model      # read-only: kept, the simulator drives its own model\n"
        "    providers: [CPUExecutionProvider]\n"
        "    use_sim_time: true\n"
        "    clearance_distance: 0.15\n"
        "    clearance_turn: 0           # an integer for a float, as ROS YAML allows\n"
        "    low_confidence: last\n"
        "    adapt_max_drift: .inf\n"
        "    velocities:\n"
        "      forward: [0.1, 0]\n",
        encoding="utf-8",
    )
    want = Settings().with_values(
        {
            "clearance_distance": 0.15,
            "clearance_turn": 0.0,
            "low_confidence": "last",
            "adapt_max_drift": math.inf,
            "velocities.forward": [0.1, 0.0],
            "model_dir": "/robot/model",
        }
    )
    got = settings_from_file(path)
    assert got == want and isinstance(got.clearance_turn, float)
    # the options on top of the file
    args = parse("--params-file", str(path), "--clearance-distance", "0.2", "--smoothing", "3")
    assert settings_from_args(args) == want.with_values({"clearance_distance": 0.2, "smoothing": 3})
    # "/**" and a namespaced node name address the node too; later sections win
    both = tmp_path / "both.yaml"
    both.write_text(
        "/**:\n  ros__parameters:\n    stop_distance: 0.3\n    smoothing: 2\n"
        "/robot1/aisra_inference:\n  ros__parameters:\n    stop_distance: 0.25\n"
        "twist_mux:\n  ros__parameters:\n    topics: {}\n",  # another node's: not ours
        encoding="utf-8",
    )
    assert settings_from_file(both).changed() == {"stop_distance": 0.25, "smoothing": 2}


@pytest.mark.parametrize(
    ("text", "says"),
    [
        (
            "/**:\n  ros__parameters:\n    stop_distanse: 0.3\n",
            "'stop_distanse' is not a parameter",
        ),
        ("/**:\n  ros__parameters:\n    turn_hold: -1\n", "turn_hold must be in [0, ∞)"),
        ("/**:\n  ros__parameters:\n    laser_yaw: nine\n", "laser_yaw must be a number"),
        ("/**:\n  ros__parameters:\n    velocities.forward: 1\n", "velocities.forward must be"),
        ("/**:\n  stop_distance: 0.3\n", "must hold ros__parameters"),
        ("other_node:\n  ros__parameters: {}\n", "no /** or aisra_inference section"),
        ("- 1\n", "a parameter file holds a mapping"),
        ("/**: [\n", "not valid YAML"),
    ],
)
def test_a_bad_parameter_file_is_one_line_naming_the_file(
    tmp_path: Path, text: str, says: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(AisraError) as err:
        settings_from_args(parse("--params-file", str(path)))
    message = str(err.value)
    assert message.startswith(f"{path}: ") and says in message and "\n" not in message
    with pytest.raises(AisraError, match="no such parameter file"):
        settings_from_file(tmp_path / "missing.yaml")


def test_the_unknown_key_is_named_on_the_command_line(tmp_path: Path, capsys) -> None:
    from sim.cli import main

    path = tmp_path / "typo.yaml"
    path.write_text("aisra_inference:\n  ros__parameters:\n    stop_dist: 0.3\n", encoding="utf-8")
    argv = ["drive", "--model", str(SECTOR_MODEL), "--params-file", str(path), "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert str(path) in err and "aisra_inference.ros__parameters.stop_dist" in err


def test_several_files_are_named_variants_with_the_options_on_top(tmp_path: Path) -> None:
    a, b = tmp_path / "a" / "sweep.yaml", tmp_path / "hold.yaml"
    a.parent.mkdir()
    a.write_text("/**:\n  ros__parameters:\n    clearance_distance: 0.15\n", encoding="utf-8")
    b.write_text("/**:\n  ros__parameters:\n    turn_hold: 3\n", encoding="utf-8")
    args = parse("--params-file", str(a), "--params-file", str(b), "--smoothing", "2", several=True)
    got = [(name, path, s.changed()) for name, path, s in settings_variants(args)]
    assert got == [
        ("sweep", a, {"clearance_distance": 0.15, "smoothing": 2}),
        ("hold", b, {"turn_hold": 3, "smoothing": 2}),
    ]
    assert [(n, s.changed()) for n, _, s in settings_variants(parse(several=True))] == [("", {})]
    with pytest.raises(AisraError, match="one --params-file"):
        settings_from_args(args)
    twice = parse("--params-file", str(a), "--params-file", str(a), several=True)
    with pytest.raises(AisraError, match="two parameter files named 'sweep'"):
        settings_variants(twice)


def test_the_drive_report_says_which_settings(tmp_path: Path) -> None:
    from sim.cli import main

    out = tmp_path / "d"
    argv = ["drive", "--model", str(SECTOR_MODEL), "--world", "corridor", "--minutes", "0.05"]
    argv += ["--no-reference", "--turn-hold", "3", "--stop-distance", "0.25", "-o", str(out)]
    assert main([*argv, "--quiet"]) == 0
    report = json.loads((out / "drive.json").read_text())
    assert report["settings_changed"] == {"stop_distance": 0.25, "turn_hold": 3}
    assert report["control"]["turn_hold"] == 3 and "model_dir" not in report["control"]


@pytest.mark.parametrize("f", schema(), ids=[f.name for f in schema()])
def test_every_setting_round_trips_from_node_parameter_to_yaml_to_the_simulator(
    f: Any, tmp_path: Path
) -> None:
    """A non-default value of each setting, as the node's parameter (``Settings.parameters``),
    written as a ``ros__parameters`` file the way the shipped one is (``yaml_value``), read by
    the simulator's ``--params-file``: the same setting."""
    from aisra.settings import yaml_value

    value = non_default(f)
    node = Settings().with_values({f.name: value})
    param = node.parameters()[f.name]
    path = tmp_path / "one.yaml"
    path.write_text(f"/**:\n  ros__parameters:\n    {f.name}: {yaml_value(param)}\n")
    sim = settings_from_args(parse("--params-file", str(path)))
    assert sim == node
    assert getattr(sim, f.name) == value
