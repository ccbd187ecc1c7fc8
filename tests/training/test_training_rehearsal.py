"""``aisra-train rehearsal``: a model's rehearsal buffer built from its dataset's train split
(class-stratified, the readout's features of those very scans), read back by the robot core;
a model that cannot adapt or a dataset that does not fit it is refused naming the file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aisra.adaptive_policy import AdaptivePolicy
from aisra.rehearsal import rehearsal_path
from training.cli import main
from training.dataset import load_dataset

pytest.importorskip("torch")

from tests.training.conftest import MakeDataset

CLASSES = ["forward", "left", "right"]


def export_mlp(out: Path, beams: int) -> Path:
    import torch

    from harness.sector_model import scaler_dict
    from training.export import export_artifact
    from training.nets import MLP

    torch.manual_seed(0)
    export_artifact(
        MLP(beams, (12,), 3), out, classes=CLASSES, beams=beams, scaler=scaler_dict(beams)
    )
    return out


def test_the_buffer_holds_stratified_train_scans_in_feature_space(
    make_dataset: MakeDataset, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ds_dir = make_dataset(n=300, beams=24)
    model = export_mlp(tmp_path / "model", 24)
    assert main(["rehearsal", str(ds_dir), "--model", str(model), "--size", "30"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["scans"] == 30
    policy = AdaptivePolicy(model, replay=1)
    buf = policy.rehearsal
    assert buf is not None and buf.features.shape == (30, 12)
    assert np.bincount(buf.labels, minlength=3).tolist() == [10, 10, 10]
    # Each stored row is the features of a train scan of its label.
    ds = load_dataset(ds_dir)
    train = ds.train
    feats = policy.features_of(ds.x[train])
    labels = np.array([CLASSES.index(ds.classes[y]) for y in ds.y[train]])
    for f, y in zip(buf.features, buf.labels, strict=True):
        match = np.flatnonzero(np.abs(feats - f).max(axis=1) < 1e-5)
        assert match.size and y in labels[match]


def test_bad_inputs_are_refused_with_the_file_named(
    make_dataset: MakeDataset, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ds_dir = make_dataset(n=120, beams=24)
    other = export_mlp(tmp_path / "wide", 36)
    assert main(["rehearsal", str(ds_dir), "--model", str(other)]) == 2
    err = capsys.readouterr().err
    assert "24 beams, the model 36" in err and "dataset" in err
    assert not rehearsal_path(other).exists()
    from harness.sector_model import write_sector_model

    plain = tmp_path / "plain"
    write_sector_model(plain, beams=24)  # no features output: cannot adapt
    assert main(["rehearsal", str(ds_dir), "--model", str(plain)]) == 2
    assert "cannot adapt" in capsys.readouterr().err


def test_aisra_train_stores_the_buffer_with_the_model(
    make_dataset: MakeDataset, tmp_path: Path, tiny_args: list[str]
) -> None:
    """Every adaptable model aisra-train exports carries its buffer (train split, 256 scans or
    all when fewer); the training report lists the file."""
    ds_dir = make_dataset(n=200, beams=24)
    out = tmp_path / "model"
    assert main([str(ds_dir), "-o", str(out), *tiny_args]) == 0
    policy = AdaptivePolicy(out, replay=1)
    assert policy.rehearsal is not None
    train = int(load_dataset(ds_dir).train.sum())
    assert len(policy.rehearsal) == min(train, 256)
    report = json.loads((out / "report.json").read_text())
    assert "rehearsal.npz" in report["files"]


def test_an_esns_buffer_holds_the_states_of_its_recordings_stepped_in_order(
    make_dataset: MakeDataset, tmp_path: Path
) -> None:
    """An ESN's features at a scan depend on the scans before it: each stored row is the state
    after stepping its recording from a fresh state, in time order, up to that scan."""
    from harness.memory_model import BEAMS, train_memory_model
    from training.rehearsal import build_rehearsal

    model = tmp_path / "esn"
    train_memory_model(model, "esn")
    ds = load_dataset(make_dataset(n=90, beams=BEAMS))
    path, n = build_rehearsal(model, ds, size=12, seed=1)
    policy = AdaptivePolicy(model, replay=1)
    buf = policy.rehearsal
    assert buf is not None and n == len(buf) == 12 and path == rehearsal_path(model)
    # One recording (the synthetic table has no bag column), in row order.
    states = policy.features_of(ds.x)
    train = np.flatnonzero(ds.train)
    for f in buf.features:
        assert np.abs(states[train] - f).max(axis=1).min() < 1e-5
