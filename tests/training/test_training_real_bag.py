"""A real recording (../shared/data/real/, skipped where absent) through extraction and training."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aisra.policy import OnnxPolicy
from data_tools.cli import main as extract_main
from training.cli import main as train_main
from training.dataset import load_dataset


def test_hokuyo_recording_trains_and_exports(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], real_bag
) -> None:  # type: ignore[no-untyped-def]
    bag = real_bag("hokuyo_teleop_odom.bag")
    data, model = tmp_path / "data", tmp_path / "model"
    argv = ["bag", str(bag), "-o", str(data), "--labels", "odom", "--format", "parquet"]
    assert extract_main([*argv, "--quiet"]) == 0
    code = train_main([str(data), "-o", str(model), "--hidden", "32", "--epochs", "15", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 0, err
    ds = load_dataset(data)
    policy = OnnxPolicy(model)
    assert policy.classes == ds.classes and len(ds.classes) >= 3
    report = json.loads((model / "report.json").read_text())
    pred = policy.predict_proba(ds.x[ds.test]).argmax(axis=1)
    assert report["metrics"]["test"]["accuracy"] == pytest.approx(
        float((pred == ds.y[ds.test]).mean())
    )
    assert report["dataset"]["test"] == ds.class_counts(ds.test)
    assert np.asarray(report["metrics"]["test"]["confusion"]).sum() == int(ds.test.sum())
    assert "baseline: always" in out
