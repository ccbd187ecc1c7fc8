"""The closed-loop suite's ``--clearance``: each model scored once per setting, its driver's
controller using that setting (aisra.clearance); likewise ``--turn-hold`` (aisra.control)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from aisra.errors import AisraError
from sim.cli import main
from sim.suite import driver_specs, make_driver, parse_clearance

SECTOR_MODEL = Path(__file__).resolve().parents[1] / "fixtures" / "sector_model"


def test_parse_clearance() -> None:
    assert parse_clearance("off") == (0.0, 0.0, 0.0)
    assert parse_clearance("0.1") == (0.1, 0.4, 1.0)  # ControlConfig's defaults
    assert parse_clearance("0.1@0.6") == (0.1, 0.6, 1.0)
    assert parse_clearance("0.1@0@0") == (0.1, 0.0, 0.0)
    assert parse_clearance("0.1@0.4@1") == (0.1, 0.4, 1.0)
    for bad, says in (("near", "clearance takes"), ("0.1@0.4@1@2", "clearance takes")):
        with pytest.raises(AisraError, match=says):
            parse_clearance(bad)
    with pytest.raises(AisraError, match="clearance_memory"):
        parse_clearance("0.1@9")


def test_one_model_driver_per_clearance_setting() -> None:
    specs = driver_specs([str(SECTOR_MODEL)], [], ["free"], ["off", "0.1@0.4@1"])
    assert [(s.name, s.clearance) for s in specs] == [
        ("model[clear=off]", (0.0, 0.0, 0.0)),
        ("model[clear=0.1@0.4@1]", (0.1, 0.4, 1.0)),
    ]
    c = make_driver(specs[1], 0).controller.config
    assert (c.clearance_distance, c.clearance_memory, c.clearance_turn) == (0.1, 0.4, 1.0)
    assert make_driver(specs[0], 0).controller.config.clearance_distance == 0.0
    both = driver_specs([str(SECTOR_MODEL)], [], ["free", "stop"], ["0.1"])
    assert [s.name for s in both] == ["model[free,clear=0.1]", "model[stop,clear=0.1]"]
    assert [s.name for s in driver_specs([str(SECTOR_MODEL)], [])] == ["model"]  # default


def test_suite_records_the_setting(tmp_path: Path) -> None:
    argv = ["suite", "--model", str(SECTOR_MODEL), "--drivers", "", "--worlds", "corridor"]
    argv += ["--runs", "1", "--minutes", "0.2", "--jobs", "1", "--laser-profile", "lds01"]
    assert main([*argv, "--clearance", "0.1@0.4", "-o", str(tmp_path), "--quiet"]) == 0
    report = json.loads((tmp_path / "suite.json").read_text())
    assert {d["name"]: d["clearance"] for d in report["drivers"]} == {
        "model[clear=0.1@0.4]": [0.1, 0.4, 1.0]
    }


def test_one_model_driver_per_turn_hold(tmp_path: Path) -> None:
    specs = driver_specs([str(SECTOR_MODEL)], [], ["free"], ["0.1"], [0, 3])
    assert [(s.name, s.turn_hold) for s in specs] == [
        ("model[clear=0.1,hold=0]", 0),
        ("model[clear=0.1,hold=3]", 3),
    ]
    assert [make_driver(s, 0).controller.config.turn_hold for s in specs] == [0, 3]
    with pytest.raises(AisraError, match="turn_hold must be an integer"):
        driver_specs([str(SECTOR_MODEL)], [], ["free"], ["off"], [-1])
    argv = ["suite", "--model", str(SECTOR_MODEL), "--drivers", "", "--worlds", "corridor"]
    argv += ["--runs", "1", "--minutes", "0.2", "--jobs", "1", "-o", str(tmp_path), "--quiet"]
    assert main([*argv, "--turn-hold", "2"]) == 0
    report = json.loads((tmp_path / "suite.json").read_text())
    assert [(d["name"], d["turn_hold"]) for d in report["drivers"]] == [("model[hold=2]", 2)]
    assert main([*argv, "--turn-hold", "two"]) == 2
