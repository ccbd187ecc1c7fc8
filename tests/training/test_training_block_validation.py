"""With a dataset split by blocks, the validation slice (curves, early stopping) is whole blocks of
the train split; with a stratified split it is the stratified slice of rows it always was."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aisra.artifact import MODEL_JSON
from aisra.policy import OnnxPolicy
from tests.training.conftest import MakeDataset
from training.cli import main as train_main
from training.dataset import load_dataset, split_kind, validation_groups
from training.estimator import MLPClassifier, _validation_split, validation_split
from training.train import dataset_scaler

FRACTION = 0.2


def _train(data: Path, out: Path, tiny_args: list[str], *extra: str) -> dict:  # type: ignore[type-arg]
    argv = [str(data), "-o", str(out), *tiny_args, "--validation-fraction", str(FRACTION), *extra]
    assert train_main(argv) == 0
    return json.loads((out / "report.json").read_text())  # type: ignore[no-any-return]


def test_block_split_validation_rows_share_no_block_with_training_rows() -> None:
    rng = np.random.default_rng(3)
    groups = np.repeat(np.arange(30), 8)
    y = rng.integers(0, 3, len(groups))
    for seed in range(5):
        fit_rows, val_rows, info = validation_split(y, FRACTION, seed, groups)
        assert not set(groups[fit_rows]) & set(groups[val_rows])
        assert sorted(np.concatenate([fit_rows, val_rows])) == list(range(len(y)))
        assert set(y[fit_rows]) == {0, 1, 2}  # every class keeps training rows
        assert info == {"kind": "blocks", "blocks": 6, "of_blocks": 30, "rows": len(val_rows)}
    again = validation_split(y, FRACTION, 4, groups)
    assert np.array_equal(again[1], val_rows)  # seeded


def test_stratified_path_is_unchanged() -> None:
    y = np.random.default_rng(0).integers(0, 3, 200)
    fit_rows, val_rows, info = validation_split(y, FRACTION, 7)
    old_fit, old_val = _validation_split(y, FRACTION, 7)
    assert np.array_equal(fit_rows, old_fit) and np.array_equal(val_rows, old_val)
    assert info == {"kind": "stratified", "rows": len(old_val)}
    assert validation_split(y, 0.0, 7)[2]["kind"] == "none"
    one_block = validation_split(y, FRACTION, 7, np.zeros(200, dtype=np.int64))
    assert np.array_equal(one_block[1], old_val) and one_block[2]["kind"] == "stratified"


def test_estimator_validates_on_the_block_rows(synthetic) -> None:  # type: ignore[no-untyped-def]
    x, y = synthetic(240, 16)
    groups = np.arange(240) // 10
    mlp = MLPClassifier(hidden=(8,), epochs=3, batch_size=32, validation_fraction=FRACTION, seed=2)
    mlp.fit(x, y, groups=groups)
    codes = np.searchsorted(mlp.classes_, y)
    fit_rows, val_rows, info = validation_split(codes, FRACTION, 2, groups)
    assert mlp.validation_ == info and info["kind"] == "blocks"
    # The curve's last validation accuracy is the model's accuracy on exactly these rows.
    acc = float((mlp.predict(x[val_rows]) == y[val_rows]).mean())
    assert mlp.history_["val_accuracy"][-1] == pytest.approx(acc, abs=1e-6)
    assert not set(groups[fit_rows]) & set(groups[val_rows])


def test_block_split_dataset_validates_on_whole_blocks(
    make_dataset: MakeDataset, tmp_path: Path, tiny_args: list[str]
) -> None:
    data = make_dataset(split_kind="blocks")
    ds = load_dataset(data)
    assert split_kind(ds) == "blocks"
    groups = validation_groups(ds, ds.train)
    assert groups is not None
    report = _train(data, tmp_path / "m", tiny_args)
    v = report["training"]["validation"]
    n_blocks = len(np.unique(groups))
    assert v["kind"] == "blocks" and v["of_blocks"] == n_blocks
    assert v["blocks"] == int(np.ceil(FRACTION * n_blocks))
    # The exported model.json's training section says so too.
    model_json = json.loads((tmp_path / "m" / MODEL_JSON).read_text())
    assert model_json["training"]["validation"] == v
    # The rows the fit held out: whole blocks of the train split, no block on both sides.
    fit_rows, val_rows, info = validation_split(ds.y[ds.train], FRACTION, 0, groups)
    assert info == v
    assert not set(groups[fit_rows]) & set(groups[val_rows])
    # The curve is the exported model's accuracy on exactly those rows (at the best epoch,
    # whose weights early stopping kept).
    best = report["training"]["best_epoch"] - 1
    pred = OnnxPolicy(tmp_path / "m").predict_proba(ds.x[ds.train][val_rows]).argmax(axis=1)
    acc = float((pred == ds.y[ds.train][val_rows]).mean())
    assert report["history"]["val_accuracy"][best] == pytest.approx(acc, abs=1e-6)


def test_block_split_with_mirror_keeps_blocks(
    make_dataset: MakeDataset, tmp_path: Path, tiny_args: list[str]
) -> None:
    data = make_dataset(split_kind="blocks")
    report = _train(data, tmp_path / "m", tiny_args, "--augment", "mirror")
    assert report["training"]["validation"]["kind"] == "blocks"
    assert report["training"]["augment"] == "mirror"


@pytest.mark.parametrize("kind", [None, "stratified"])
def test_stratified_dataset_validates_on_stratified_rows(
    make_dataset: MakeDataset, tmp_path: Path, tiny_args: list[str], kind: str | None
) -> None:
    data = make_dataset(split_kind=kind)
    ds = load_dataset(data)
    assert validation_groups(ds, ds.train) is None
    report = _train(data, tmp_path / "m", tiny_args)
    v = report["training"]["validation"]
    assert v == {
        "kind": "stratified",
        "rows": len(_validation_split(ds.y[ds.train], FRACTION, 0)[1]),
    }
    # Same as a fit without blocks: the history is the estimator's on its own.
    mlp = MLPClassifier(hidden=(16,), epochs=25, batch_size=16, patience=10,
                        validation_fraction=FRACTION, seed=0)  # fmt: skip
    mlp.fit(dataset_scaler(ds).transform(ds.x[ds.train]), ds.y[ds.train])
    assert report["history"]["val_loss"] == pytest.approx(mlp.history_["val_loss"], rel=1e-6)


def test_summary_names_the_validation(
    make_dataset: MakeDataset,
    tmp_path: Path,
    tiny_args: list[str],
    capsys: pytest.CaptureFixture[str],
) -> None:
    data = make_dataset(split_kind="blocks")
    argv = [str(data), "-o", str(tmp_path / "m"), *[a for a in tiny_args if a != "--quiet"]]
    assert train_main(argv) == 0
    out = capsys.readouterr().out
    assert "time blocks, held out whole" in out


def test_real_recording_block_validation_is_closer_to_the_block_test(
    tmp_path: Path, real_bag
) -> None:  # type: ignore[no-untyped-def]
    """On a real recording split by blocks, the validation accuracy of whole held-out blocks is
    nearer the block test's than a shuffled slice of neighbouring rows (#24)."""
    import copy

    from data_tools.cli import main as extract_main
    from training.train import train_and_export

    bag = real_bag("hokuyo_teleop_odom.bag")
    data = tmp_path / "data"
    argv = ["bag", str(bag), "-o", str(data), "--labels", "odom", "--tolerance", "0.22"]
    assert extract_main([*argv, "--split", "blocks", "--format", "parquet", "--quiet"]) == 0
    ds = load_dataset(data)
    assert split_kind(ds) == "blocks"
    gaps = {}
    for kind in ("blocks", "stratified"):
        d = copy.copy(ds)
        d.report = dict(ds.report, split={"kind": kind})
        params = {"epochs": 200, "patience": 10, "validation_fraction": FRACTION, "seed": 0}
        r = train_and_export(d, tmp_path / kind, params, progress=False)
        assert r["training"]["validation"]["kind"] == kind
        val = r["history"]["val_accuracy"][r["training"]["best_epoch"] - 1]
        gaps[kind] = abs(val - r["metrics"]["test"]["accuracy"])
    assert gaps["blocks"] < gaps["stratified"]
