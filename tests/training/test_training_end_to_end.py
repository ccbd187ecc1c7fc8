"""A rosbags bag → ``aisra-extract bag`` → ``aisra-train`` → a model that onnxruntime runs."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aisra.artifact import check_artifact
from aisra.policy import OnnxPolicy
from aisra.scan import ScanGeometry
from training.cli import main as train_main
from training.dataset import load_dataset

extract_cli = pytest.importorskip("data_tools.cli")
pytest.importorskip("data_tools.bagwrite")
from tests.data_tools.bags import write_scan_bag  # noqa: E402

T0 = 1_700_000_000_000_000_000
PERIOD = 200_000_000  # 5 Hz
AXES = {"forward": [0.0, 1.0], "left": [1.0, 0.0], "right": [-1.0, 0.0]}  # axis 0 angular, 1 linear
GEOMETRY = ScanGeometry(
    angle_min=0.0, angle_increment=math.pi / 180, count=360, range_min=0.12, range_max=3.5
)


def test_bag_to_extract_to_train_to_onnx(
    tmp_path: Path,
    synthetic: Callable[..., tuple[np.ndarray, np.ndarray]],
    capsys: pytest.CaptureFixture[str],
) -> None:
    ranges, labels = synthetic(300, 360, tuple(AXES), seed=4)
    ranges[:, 90] = 0.0  # the LDS-01's missing returns: the extractor replaces them
    bag = tmp_path / "drive.bag"
    write_scan_bag(
        bag,
        ranges,
        GEOMETRY,
        lambda w, k, t: w.write_joy("/joy", t + 30_000_000, AXES[labels[k]] + [0.0] * 4, [0] * 17),
        t0=T0,
        period=PERIOD,
    )
    data = tmp_path / "data"
    assert extract_cli.main(["bag", str(bag), "-o", str(data), "--quiet"]) == 0
    model = tmp_path / "model"
    argv = [str(data), "-o", str(model), "--hidden", "32", "--epochs", "30", "--quiet"]
    code = train_main(argv)
    _, err = capsys.readouterr()
    assert code == 0, err

    meta, _ = check_artifact(model)
    ds = load_dataset(data)
    assert meta.classes == ["forward", "left", "right"] == ds.classes
    assert meta.beams == 360 and meta.dataset_sha256 == ds.sha256
    assert meta.metrics["test"]["accuracy"] > 0.8  # chance is 1/3
    policy = OnnxPolicy(model)
    test = ds.test
    proba = policy.predict_proba(ds.x[test])
    report = json.loads((model / "report.json").read_text())
    assert report["metrics"]["test"]["accuracy"] == pytest.approx(
        float((proba.argmax(axis=1) == ds.y[test]).mean())
    )
    # From the raw scans (with their missing returns) through the shared preprocessing, the
    # policy gives the same probabilities as for the dataset's rows of those scans.
    stamps = (T0 + np.arange(len(ranges)) * PERIOD).astype(np.int64)
    rows = pd.read_csv(data / "dataset.csv", usecols=["stamp_ns"])["stamp_ns"].to_numpy()
    for j, i in enumerate(np.flatnonzero(test)[:20]):  # j: position in the test split
        k = int(np.flatnonzero(stamps == rows[i])[0])  # the scan of dataset row i
        cls, p, pre = policy.predict_scan(ranges[k], GEOMETRY)
        np.testing.assert_array_equal(pre.ranges, ds.x[i])
        np.testing.assert_allclose(p, proba[j], atol=1e-6)
        assert cls == int(proba[j].argmax())
