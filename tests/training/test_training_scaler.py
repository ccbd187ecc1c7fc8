"""The final fit scales with the dataset's ``scaler.json``; cross-validation fits its own."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from aisra.artifact import check_artifact
from training.cli import main
from training.dataset import load_dataset
from training.train import dataset_scaler

MakeDataset = Callable[..., Path]


def widen_scaler(folder: Path, margin: float = 1.0) -> dict:
    """Rewrite scaler.json as a min-max scaler over a range ``margin`` metres wider each side:
    still of the train split's width and row count, but not what a refit would give."""
    path = folder / "scaler.json"
    s = json.loads(path.read_text())
    lo = np.asarray(s["data_min"]) - margin
    hi = np.asarray(s["data_max"]) + margin
    scale = 1.0 / (hi - lo)
    s |= {
        "data_min": lo.tolist(),
        "data_max": hi.tolist(),
        "scale": scale.tolist(),
        "min": (-lo * scale).tolist(),
    }
    path.write_text(json.dumps(s))
    return s


def test_the_pipeline_scaler_is_scaler_json(make_dataset: MakeDataset) -> None:
    folder = make_dataset(n=120, beams=8)
    stored = widen_scaler(folder)
    ds = load_dataset(folder)
    scaler = dataset_scaler(ds)
    x = ds.x[ds.train]
    expected = x * np.asarray(stored["scale"]) + np.asarray(stored["min"])
    np.testing.assert_allclose(scaler.transform(x), expected, rtol=1e-6)
    assert scaler.transform(x).min() > 0.0  # the wider range: a refit would reach 0 exactly


def test_train_exports_scaler_json_and_cv_fits_per_fold(
    make_dataset: MakeDataset,
    tmp_path: Path,
    tiny_args: list[str],
    capsys: pytest.CaptureFixture[str],
) -> None:
    folder = make_dataset(n=150)
    cv_args = ["cv", str(folder), "--folds", "3", *tiny_args]
    assert main([*cv_args, "-o", str(tmp_path / "cv_before")]) == 0
    stored = widen_scaler(folder)
    model = tmp_path / "model"
    assert main([str(folder), "-o", str(model), *tiny_args]) == 0
    meta = check_artifact(model)[0]
    for key in ("data_min", "data_max", "scale", "min"):
        np.testing.assert_array_equal(meta.scaler[key], stored[key])
    assert "scaler.json" in meta.training["scaler"]
    # Cross-validation refits the scaler in each fold: scaler.json does not change its scores.
    assert main([*cv_args, "-o", str(tmp_path / "cv_after")]) == 0
    before = json.loads((tmp_path / "cv_before" / "cv.json").read_text())["per_fold"]
    after = json.loads((tmp_path / "cv_after" / "cv.json").read_text())["per_fold"]
    drop = ("fit_seconds",)
    assert [{k: v for k, v in f.items() if k not in drop} for f in before] == [
        {k: v for k, v in f.items() if k not in drop} for f in after
    ]
    capsys.readouterr()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda s: s | {"n_samples_seen": s["n_samples_seen"] + 1}, "was fitted on"),
        (lambda s: s | {"data_min": s["data_min"][:-1]}, "differ in length"),
    ],
)
def test_a_scaler_json_that_is_not_the_train_splits_is_refused(
    make_dataset: MakeDataset,
    tmp_path: Path,
    tiny_args: list[str],
    capsys: pytest.CaptureFixture[str],
    edit: Callable[[dict], dict],
    message: str,
) -> None:
    folder = make_dataset(n=120)
    path = folder / "scaler.json"
    path.write_text(json.dumps(edit(json.loads(path.read_text()))))
    out = tmp_path / "model"
    code = main([str(folder), "-o", str(out), *tiny_args])
    err = capsys.readouterr().err
    assert code == 2 and message in err and str(path) in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()
