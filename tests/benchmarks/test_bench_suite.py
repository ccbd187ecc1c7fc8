"""The suite benchmark runs and reports simulated seconds per wall second per driver."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks.bench_suite import FIXTURE_MODEL, main


def test_bench_suite_reports_speed_per_driver(capsys: pytest.CaptureFixture[str]) -> None:
    assert (Path(FIXTURE_MODEL) / "model.onnx").is_file()
    assert main(["--model", str(FIXTURE_MODEL), "--seconds", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    speeds = out["per_core"]
    for key in ("laser_only_x", "model_x", "scripted_x", "explorer_x", "baseline_x"):
        assert speeds[key] > 0
    assert out["model"] == str(FIXTURE_MODEL) and "default_suite" not in out
