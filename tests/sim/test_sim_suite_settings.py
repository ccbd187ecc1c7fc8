"""The closed-loop suite's ``--params-file``: each model scored once per parameter file, named
by the file's stem, its driver's controller using that file's settings (and the options given on
top of every file); and a short suite run with the LDS-01 profile."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import pytest

from aisra.errors import AisraError
from aisra.settings import Settings
from sim.cli import main
from sim.suite import DriverSpec, driver_specs, make_driver

SECTOR_MODEL = Path(__file__).resolve().parents[1] / "fixtures" / "sector_model"
SWEEP = {"clearance_distance": 0.15, "clearance_memory": 0.6}
STOP = {"front_blind": "stop", "turn_hold": 3}


def params_file(path: Path, values: dict[str, object]) -> Path:
    body = "".join(f"    {k}: {json.dumps(v)}\n" for k, v in values.items())
    path.write_text(f"/**:\n  ros__parameters:\n{body}", encoding="utf-8")
    return path


def test_one_model_driver_per_settings_variant() -> None:
    variants = [
        ("sweep", "sweep.yaml", Settings().with_values(SWEEP)),
        ("stop", None, Settings().with_values(STOP)),
    ]
    specs = driver_specs([str(SECTOR_MODEL)], ["baseline"], variants)
    assert [(s.name, dict(s.settings), s.params_file) for s in specs] == [
        ("model[sweep]", SWEEP, "sweep.yaml"),
        ("model[stop]", STOP, None),
        ("baseline", {}, None),
    ]
    c = make_driver(specs[1], 0).controller.settings
    assert (c.front_blind, c.turn_hold, c.clearance_distance) == ("stop", 3, 0.1)  # a default
    assert make_driver(specs[0], 0).controller.settings == Settings().with_values(SWEEP)
    # a task's spec crosses to joblib's and Dask's workers as a pickle
    assert pickle.loads(pickle.dumps(specs[0])) == specs[0]
    # none given: the defaults, and the model is plain "model"
    (plain,) = driver_specs([str(SECTOR_MODEL)], [])
    assert (plain.name, dict(plain.settings)) == ("model", {})
    assert make_driver(plain, 0).controller.settings == Settings()
    with pytest.raises(AisraError, match="same name"):
        driver_specs([str(SECTOR_MODEL)], [], [variants[0], variants[0]])
    assert DriverSpec("m", "model").controller_settings() == Settings()


def test_suite_scores_each_params_file_side_by_side(tmp_path: Path, capsys) -> None:
    sweep = params_file(tmp_path / "sweep.yaml", SWEEP)
    stop = params_file(tmp_path / "stop.yaml", STOP)
    argv = ["suite", "--model", str(SECTOR_MODEL), "--drivers", "baseline", "--worlds", "corridor"]
    argv += ["--runs", "1", "--minutes", "0.5", "--jobs", "1", "--laser-profile", "lds01"]
    argv += ["--params-file", str(sweep), "--params-file", str(stop), "--smoothing", "2"]
    assert main([*argv, "-o", str(tmp_path / "out"), "--quiet"]) == 0
    report = json.loads((tmp_path / "out" / "suite.json").read_text())
    drivers = {d["name"]: (d["settings"], d["params_file"]) for d in report["drivers"]}
    assert drivers == {
        "model[sweep]": (SWEEP | {"smoothing": 2}, str(sweep)),
        "model[stop]": (STOP | {"smoothing": 2}, str(stop)),
        "baseline": (None, None),
    }
    assert {r["driver"] for r in report["runs"]} == set(drivers)
    assert set(report["overall"]) == set(drivers)
    md = (tmp_path / "out" / "suite.md").read_text()
    assert f"- model[sweep] ({sweep}): clearance_distance 0.15, clearance_memory 0.6" in md
    assert "settings: model[stop]" in capsys.readouterr().out


def test_defaults_add_no_settings_section(tmp_path: Path) -> None:
    argv = ["suite", "--model", str(SECTOR_MODEL), "--drivers", "", "--worlds", "corridor"]
    argv += ["--runs", "1", "--minutes", "0.2", "--jobs", "1", "-o", str(tmp_path), "--quiet"]
    assert main(argv) == 0
    report = json.loads((tmp_path / "suite.json").read_text())
    assert [(d["name"], d["settings"]) for d in report["drivers"]] == [("model", {})]
    assert "Controller settings" not in (tmp_path / "suite.md").read_text()


def test_the_old_options_are_gone_and_bad_files_stop_before_any_run(tmp_path: Path, capsys) -> None:
    argv = ["suite", "--model", str(SECTOR_MODEL), "--drivers", "", "--worlds", "corridor"]
    argv += ["--runs", "1", "--minutes", "0.2", "--jobs", "1", "-o", str(tmp_path / "o")]
    assert main([*argv, "--clearance", "0.1@0.4@1.0"]) == 2  # ambiguous: --clearance-*
    capsys.readouterr()
    bad = params_file(tmp_path / "bad.yaml", {"turn_holds": 2})
    assert main([*argv, "--params-file", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert str(bad) in err and "'turn_holds' is not a parameter" in err
    assert not (tmp_path / "o").exists()
