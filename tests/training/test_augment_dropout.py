"""``aisra-train --augment dropout``: masks from a laser profile laid over the training rows only,
labels unchanged, invalid returns set to the dataset's invalid value, the same seed the same
masks; and the one mask implementation shared with the simulator (``data_tools.masks``)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import data_tools.masks as masks
import sim.dropout
from aisra.errors import AisraError
from data_tools.masks import DropoutModel, load_model
from sim.profile import PROFILE_DIR, load_profile
from training import train as train_module
from training.augment_dropout import DropoutAugment, dropout_rows, invalid_fill, parse_augment
from training.cli import main
from training.dataset import load_dataset

MakeDataset = Callable[..., Path]


def test_one_mask_implementation_for_the_simulator_and_training() -> None:
    assert sim.dropout.draw_masks is masks.draw_masks
    assert sim.dropout.DropoutModel is masks.DropoutModel
    assert sim.dropout.DropoutProcess is masks.DropoutProcess
    assert masks.PROFILE_DIR == PROFILE_DIR
    for name in ("lds01", "clean"):
        assert load_model(name) == load_profile(name).model


def test_load_model_refuses_unknown_names_and_files(tmp_path: Path) -> None:
    with pytest.raises(AisraError, match="unknown laser profile 'nope'"):
        load_model("nope")
    with pytest.raises(AisraError, match="no such laser profile file"):
        load_model(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("format: aisra-laser-profile/1\nname: b\nmodel: {flicker: 2}\n")
    with pytest.raises(AisraError, match=r"model.flicker must be in \[0, 1\]"):
        load_model(bad)


def test_parse_augment() -> None:
    assert parse_augment("none") == ()
    assert parse_augment("mirror") == ("mirror",)
    assert parse_augment("dropout,mirror") == ("mirror", "dropout")
    with pytest.raises(ValueError, match="'blur'"):
        parse_augment("mirror,blur")


def test_masked_copies_keep_labels_and_take_the_invalid_value() -> None:
    rng = np.random.default_rng(0)
    x = rng.uniform(0.2, 3.0, (500, 360)).astype(np.float32)
    y = rng.integers(0, 3, 500)
    aug = DropoutAugment(load_model("lds01"), "lds01", seed=3, copies=2)
    xa, ya, info = dropout_rows(x, y, aug, fill=3.5)
    assert xa.shape == (1500, 360) and xa.dtype == np.float32
    np.testing.assert_array_equal(xa[:500], x)  # the originals stay
    np.testing.assert_array_equal(ya, np.concatenate([y, y, y]))  # labels unchanged
    copies = xa[500:].reshape(2, 500, 360)
    lost = copies != x[None]
    assert (copies[lost] == 3.5).all()  # a lost return reads as the invalid value, nothing else
    # The lds01 model loses about half the returns, always in its dead sectors.
    assert 0.3 < lost.mean() < 0.7
    assert info["invalid_share"] == pytest.approx(lost.mean(), abs=1e-3)
    dead = masks.dead_at(aug.model, np.arange(360.0))
    assert dead.any() and lost[:, :, dead].all()
    # Contiguous in bearing: far fewer loss/keep switches than independent beams would give.
    p = lost.mean()
    switches = np.mean(lost[..., 1:] != lost[..., :-1])
    assert switches < 0.5 * 2 * p * (1 - p)
    # Same seed, same masks; another seed, other masks.
    again, _, _ = dropout_rows(x, y, aug, fill=3.5)
    np.testing.assert_array_equal(again, xa)
    other, _, _ = dropout_rows(x, y, DropoutAugment(aug.model, seed=4), fill=3.5)
    assert not np.array_equal(other[500:], xa[500:1000])


def test_a_clean_profile_adds_unmasked_copies() -> None:
    x = np.ones((10, 8))
    xa, ya, info = dropout_rows(x, np.arange(10), DropoutAugment(DropoutModel()), fill=9.0)
    np.testing.assert_array_equal(xa, np.ones((20, 8)))
    assert info["invalid_share"] == 0.0 and list(ya) == [*range(10), *range(10)]


def test_invalid_fill() -> None:
    assert invalid_fill(0.0, None, [[1.0]]) == 0.0
    report = {"geometry": [{"range_max": 3.5}, {"range_max": 12.0}]}
    assert invalid_fill("range_max", report, [[1.0]]) == 12.0
    assert invalid_fill("range_max", {}, [[1.0, 4.2]]) == pytest.approx(4.2)
    with pytest.raises(AisraError):
        invalid_fill(float("nan"), None, [[1.0]])


def test_train_masks_only_the_training_rows(
    make_dataset: MakeDataset,
    tmp_path: Path,
    tiny_args: list[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    ds_dir = make_dataset(beams=36, classes=("forward", "left", "right"))
    ds = load_dataset(ds_dir)
    seen: list[Any] = []
    real = train_module.dropout_rows

    def spy(x: Any, y: Any, aug: DropoutAugment, fill: float) -> Any:
        seen.append((np.array(x), np.array(y), fill))
        return real(x, y, aug, fill)

    monkeypatch.setattr(train_module, "dropout_rows", spy)
    out = tmp_path / "m"
    argv = [str(ds_dir), "-o", str(out), "--augment", "mirror,dropout", "--seed", "5", *tiny_args]
    assert main(argv) == 0
    ((x, _, fill),) = seen
    xtr = ds.x[ds.train]
    # mirror first (the mirrored rows appended), then masks over all of those; no test row
    assert len(x) == 2 * len(xtr)
    np.testing.assert_array_equal(x[: len(xtr)], xtr)
    assert fill == pytest.approx(float(ds.x.max()))  # synthetic dataset: no geometry report
    report = json.loads((out / train_module.TRAINING_REPORT_JSON).read_text())
    assert report["training"]["augment"] == "mirror,dropout"
    drop = report["training"]["dropout"]
    assert drop["profile"] == "lds01" and drop["seed"] == 5 and drop["copies"] == 1
    assert drop["rows_added"] == 2 * len(xtr)
    assert report["metrics"]["test"]["n"] == int(ds.test.sum())  # evaluated on clean test rows
    meta = json.loads((out / "model.json").read_text())
    assert meta["training"]["augment"] == "mirror,dropout"


def test_dropout_is_refused_where_it_is_not_implemented(
    dataset_dir: Path, tmp_path: Path, tiny_args: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["cv", str(dataset_dir), "--augment", "dropout", "--folds", "2", *tiny_args]) != 0
    assert "--augment dropout is implemented for 'train'" in capsys.readouterr().err
    out = str(tmp_path / "m")
    assert main([str(dataset_dir), "-o", out, "--augment", "blur", *tiny_args]) != 0
    assert "'blur'" in capsys.readouterr().err
    argv = [str(dataset_dir), "-o", out, "--augment", "dropout", "--dropout-profile", "nope"]
    assert main([*argv, *tiny_args]) != 0
    assert "unknown laser profile 'nope'" in capsys.readouterr().err
