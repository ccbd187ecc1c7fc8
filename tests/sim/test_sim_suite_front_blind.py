"""The closed-loop suite's ``--front-blind``: each model scored once per setting, its driver's
controller using that setting; and a short suite run with the LDS-01 profile."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from aisra.errors import AisraError
from sim.cli import main
from sim.suite import driver_specs, make_driver

SECTOR_MODEL = Path(__file__).resolve().parents[1] / "fixtures" / "sector_model"


def test_one_model_driver_per_front_blind_setting() -> None:
    specs = driver_specs([str(SECTOR_MODEL)], ["baseline"], ["free", "stop", "slow"])
    assert [(s.name, s.front_blind) for s in specs] == [
        ("model[free]", "free"),
        ("model[stop]", "stop"),
        ("model[slow]", "slow"),
        ("baseline", "free"),
    ]
    assert make_driver(specs[1], 0).controller.config.front_blind == "stop"
    assert [s.name for s in driver_specs([str(SECTOR_MODEL)], [])] == ["model"]  # default
    with pytest.raises(AisraError, match="front_blind takes free, slow, stop, got 'brake'"):
        driver_specs([str(SECTOR_MODEL)], [], ["brake"])


def test_suite_runs_each_setting_with_the_lds01_profile(tmp_path: Path) -> None:
    argv = ["suite", "--model", str(SECTOR_MODEL), "--drivers", "", "--worlds", "corridor"]
    argv += ["--runs", "1", "--minutes", "0.5", "--jobs", "1", "--laser-profile", "lds01"]
    assert main([*argv, "--front-blind", "free,stop", "-o", str(tmp_path), "--quiet"]) == 0
    report = json.loads((tmp_path / "suite.json").read_text())
    drivers = {d["name"]: d["front_blind"] for d in report["drivers"]}
    assert drivers == {"model[free]": "free", "model[stop]": "stop"}
