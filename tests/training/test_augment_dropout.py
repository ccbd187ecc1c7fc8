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
import sim.beam_dropouts
import training.augment_dropout as augment_module
from aisra.errors import AisraError
from data_tools.mask_library import MaskLibrary
from data_tools.masks import DropoutModel, load_model
from sim.profile import PROFILE_DIR, load_profile
from training import train as train_module
from training.augment_dropout import (
    DROPOUT_OFFSET,
    DropoutAugment,
    dropout_rows,
    dropout_sequences,
    invalid_fill,
    parse_augment,
)
from training.cli import main
from training.dataset import load_dataset
from training.temporal import with_meta

MakeDataset = Callable[..., Path]


def test_one_mask_implementation_for_the_simulator_and_training() -> None:
    assert sim.beam_dropouts.draw_masks is masks.draw_masks
    assert sim.beam_dropouts.DropoutModel is masks.DropoutModel
    assert sim.beam_dropouts.DropoutProcess is masks.DropoutProcess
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
    assert aug.model is not None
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


def test_bad_dropout_options_are_one_line(
    dataset_dir: Path, tmp_path: Path, tiny_args: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    out = str(tmp_path / "m")
    assert main([str(dataset_dir), "-o", out, "--augment", "blur", *tiny_args]) != 0
    assert "'blur'" in capsys.readouterr().err
    argv = [str(dataset_dir), "-o", out, "--augment", "dropout", "--dropout-profile", "nope"]
    assert main([*argv, *tiny_args]) != 0
    assert "unknown laser profile 'nope'" in capsys.readouterr().err
    assert main([str(dataset_dir), "-o", out, "--masks", "lib.npz", *tiny_args]) != 0
    assert "--masks needs --augment dropout" in capsys.readouterr().err
    missing = tmp_path / "missing.npz"
    argv = [str(dataset_dir), "-o", out, "--augment", "dropout", "--masks", str(missing)]
    assert main([*argv, *tiny_args]) == 2
    assert f"{missing}: no such mask library file" in capsys.readouterr().err
    assert not Path(out).exists()


# -- sequences: cv, grid and the temporal models ---------------------------------------------


def identifiable_library(rows: int, beams: int) -> MaskLibrary:
    """Library row i has exactly beam i % beams invalid: a drawn mask names its source row."""
    masks = np.zeros((rows, beams), dtype=bool)
    masks[np.arange(rows), np.arange(rows) % beams] = True
    return MaskLibrary(masks, 0.0, 2 * np.pi / beams, np.zeros(rows, np.int32), ("rec",))


def test_dropout_sequences_draw_one_persistent_sequence_per_segment() -> None:
    beams = 50
    # two recordings; the second has a 3 s gap after its 30th row: three segments of 40, 30, 30
    rec = np.repeat([0.0, 1.0], [40, 60])
    t = np.concatenate([np.arange(40) * 0.2, np.arange(60) * 0.2 + np.repeat([0, 3.0], 30)])
    ranges = np.random.default_rng(0).uniform(0.5, 3.0, (100, beams))
    X = with_meta(ranges, rec, t)
    y = np.arange(100) % 3
    aug = DropoutAugment(
        None, "lib", seed=2, copies=2, library=identifiable_library(5000, beams), fill=3.5
    )
    Xa, ya, info = dropout_sequences(X, y, aug, reset_gap=1.0)
    assert Xa.shape == (300, beams + 2) and info["rows_added"] == 200
    np.testing.assert_array_equal(Xa[:100], X)  # the originals stay
    np.testing.assert_array_equal(ya, np.tile(y, 3))  # labels unchanged
    for c in (1, 2):
        copy = Xa[100 * c : 100 * (c + 1)]
        np.testing.assert_array_equal(copy[:, -2], rec + DROPOUT_OFFSET * c)  # own recordings
        np.testing.assert_array_equal(copy[:, -1], t)
        lost = copy[:, :beams] != ranges
        assert (copy[:, :beams][lost] == 3.5).all() and (lost.sum(axis=1) == 1).all()
        src = lost.argmax(axis=1)
        step = np.diff(src) % beams
        # consecutive library rows inside each segment (one sequence per segment) ...
        inside = np.ones(99, dtype=bool)
        inside[[39, 69]] = False  # segment boundaries: rows 40 and 70 start afresh
        assert (step[inside] == 1).all()
        # ... and a fresh draw at each segment (not the next row by chance, for this seed)
        assert (step[~inside] != 1).any()
    again, _, _ = dropout_sequences(X, y, aug, reset_gap=1.0)
    np.testing.assert_array_equal(again, Xa)


def test_profile_sequences_persist_along_a_segment() -> None:
    beams = 90
    X = with_meta(np.ones((400, beams)), np.zeros(400), np.arange(400) * 0.2)
    aug = DropoutAugment(load_model("lds01"), seed=0, fill=9.0)
    Xa, _, _ = dropout_sequences(X, np.zeros(400), aug)
    lost = Xa[400:, :beams] == 9.0
    assert aug.model is not None
    keep = lost[:-1] & ~masks.dead_at(aug.model, np.arange(beams, dtype=np.float64) * 4.0)
    persistence = (keep & lost[1:]).sum() / keep.sum()
    assert persistence > 0.8  # the profile's ρ = 0.86: far from independent rows (≈ 0.5)


def test_cv_masks_each_folds_training_part_only(
    make_dataset: MakeDataset,
    tiny_args: list[str],
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    ds_dir = make_dataset(beams=24)
    ds = load_dataset(ds_dir)
    seen: list[np.ndarray] = []
    real = augment_module.dropout_sequences

    def spy(X: Any, y: Any, aug: DropoutAugment, reset_gap: float) -> Any:
        seen.append(np.array(X))
        return real(X, y, aug, reset_gap)

    monkeypatch.setattr(augment_module, "dropout_sequences", spy)
    argv = ["cv", str(ds_dir), "--folds", "2", "--augment", "dropout", "--seed", "1", *tiny_args]
    assert main(argv) == 0
    assert "2-fold CV" in capsys.readouterr().out
    assert len(seen) == 2
    times = [set(np.round(x[:, -1], 3)) for x in seen]
    assert ds.stamps_ns is not None
    train_t = set(np.round(ds.stamps_ns[ds.train] * 1e-9, 3))
    assert times[0] | times[1] == train_t  # each fold's training part ...
    assert not times[0] & times[1]  # ... and never its held-out part (the other fold's)


@pytest.mark.parametrize("kind", ["history", "esn"])
def test_temporal_models_train_with_dropout(
    make_dataset: MakeDataset, tmp_path: Path, tiny_args: list[str], kind: str
) -> None:
    ds_dir = make_dataset(beams=24)
    ds = load_dataset(ds_dir)
    out = tmp_path / kind
    extra = ["--units", "40"] if kind == "esn" else []
    argv = [str(ds_dir), "-o", str(out), "--model", kind, "--augment", "mirror,dropout"]
    assert main([*argv, "--seed", "3", *extra, *tiny_args, "--epochs", "5"]) == 0
    report = json.loads((out / train_module.TRAINING_REPORT_JSON).read_text())
    training = report["training"]
    assert training["augment"] == "mirror,dropout" and training["kind"] == kind
    drop = training["dropout"]
    assert drop["source"] == "profile" and drop["profile"] == "lds01" and drop["seed"] == 3
    assert drop["rows_added"] == int(ds.train.sum())  # the training rows only
    assert 0.3 < drop["invalid_share"] < 0.8
    assert report["metrics"]["test"]["n"] == int(ds.test.sum())


def test_grid_and_masks_library(
    make_dataset: MakeDataset, tmp_path: Path, tiny_args: list[str]
) -> None:
    from data_tools.mask_library import save_library

    ds_dir = make_dataset(beams=24)
    lib = save_library(identifiable_library(300, 360), tmp_path / "lib.npz")
    out = tmp_path / "grid"
    argv = ["grid", str(ds_dir), "-o", str(out), "--folds", "2", "--grid", str(tmp_path / "g.json")]
    (tmp_path / "g.json").write_text(json.dumps({"hidden": [[8], [16]]}))
    argv += ["--augment", "dropout", "--masks", str(lib), *tiny_args]
    assert main(argv) == 0
    best = json.loads((out / "best_params.json").read_text())
    assert best["dropout"] == {"source": "masks", "masks": str(lib), "seed": 0, "copies": 1}
