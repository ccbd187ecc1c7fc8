"""A class too rare to split stays in train and is reported; only no split at all is an error."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from aisra.errors import AisraError
from data_tools.cli import main
from data_tools.split import block_split, stratified_split
from tests.data_tools.bags import scan_index, write_drive_bag


def run(capsys, *args) -> tuple[int, str, str]:
    rc = main(["bag", *map(str, args), "--quiet"])
    out, err = capsys.readouterr()
    return rc, out, err


def load(out) -> tuple[pd.DataFrame, dict]:
    return pd.read_csv(out / "dataset.csv"), json.loads((out / "report.json").read_text())


def test_a_class_seen_once_goes_to_train(tmp_path, capsys):
    classes = ["forward", "left"] * 22 + ["right"]  # right only at the last scan
    bag = write_drive_bag(tmp_path / "d.bag", n_scans=45, classes=classes)
    out = tmp_path / "o"
    rc, stdout, err = run(capsys, bag.path, "-o", out)
    assert rc == 0, err
    df, report = load(out)
    assert len(df) == 45  # nothing was dropped for it
    right = df[df["label"] == "right"]
    assert len(right) == 1 and right["split"].tolist() == ["train"]
    assert scan_index(right["range_0"].iloc[0]) == 44
    assert report["split"]["kind"] == "stratified"
    assert report["split"]["train_only_classes"] == {"right": 1}
    assert report["splits"]["train"]["right"] == 1 and "right" not in report["splits"]["test"]
    # The other classes are still split, stratified.
    test = report["splits"]["test"]
    assert set(test) == {"forward", "left"} and sum(test.values()) == 11  # ceil(0.25 × 44)
    assert (
        "note: kept in train only (one scan each, so they cannot be tested): right (1); "
        "the test scores do not cover them"
    ) in stdout.splitlines()
    assert report["split"]["notes"] == [
        "kept in train only (one scan each, so they cannot be tested): right (1); "
        "the test scores do not cover them"
    ]


def test_no_rare_class_no_note(tmp_path, capsys):
    bag = write_drive_bag(tmp_path / "d.bag")
    rc, stdout, _ = run(capsys, bag.path, "-o", tmp_path / "o")
    assert rc == 0
    _, report = load(tmp_path / "o")
    assert report["split"] == {"kind": "stratified", "train_only_classes": {}, "notes": []}
    # The one note is the frame's (the bag has no /tf_static), none about the split.
    notes = [line for line in stdout.splitlines() if line.startswith("note:")]
    assert len(notes) == 1 and notes[0].startswith("note: no transform from base_link")


@pytest.mark.parametrize("seed", range(8))
def test_a_class_in_a_single_block_goes_to_train_with_its_block(tmp_path, capsys, seed):
    # 600 scans at 5 Hz in 5 s blocks (25 scans each): right only in block 4 (scans 100–104).
    classes = ["forward", "left"] * 300
    classes[100:105] = ["right"] * 5
    bag = write_drive_bag(tmp_path / "d.bag", n_scans=600, classes=classes)
    out = tmp_path / "o"
    rc, stdout, err = run(
        capsys, bag.path, "-o", out, "--split", "blocks", "--block-seconds", "5", "--seed", seed
    )
    assert rc == 0, err
    df, report = load(out)
    assert len(df) == 600
    assert (df.groupby("block")["split"].nunique() == 1).all()
    assert set(df.loc[df["label"] == "right", "split"]) == {"train"}
    assert set(df.loc[df["block"] == 4, "split"]) == {"train"}
    assert report["split"]["train_only_classes"] == {"right": 5}
    assert "right (5)" in report["split"]["notes"][0] and "single time block" in stdout
    frac = (df["split"] == "test").mean()
    assert 0.15 < frac < 0.35
    assert set(report["splits"]["test"]) == {"forward", "left"}


def test_every_class_once_is_still_an_error(tmp_path, capsys):
    bag = write_drive_bag(tmp_path / "d.bag", n_scans=3, classes=["forward", "left", "right"])
    out = tmp_path / "o"
    rc, _, err = run(capsys, bag.path, "-o", out)
    assert rc == 2
    assert err.strip().splitlines() == [
        "aisra-extract: error: no stratified split is possible: 3 scan(s), forward (1), left (1), "
        "right (1); a test split with --test-size 0.25 needs a class with enough scans for both "
        "sides (record more, or leave classes out with --classes)"
    ]
    assert not out.exists() or list(out.iterdir()) == []


def test_stratified_split_function():
    y = np.array(["a"] * 10 + ["b"] * 10 + ["c"])
    r = stratified_split(y, 0.25, 0)
    assert not r.is_test[-1] and r.train_only == {"c": 1}
    assert r.is_test.sum() == 5  # ceil(0.25 × 20) of the splittable scans
    assert r.is_test[:10].sum() in (2, 3) and r.is_test[10:20].sum() in (2, 3)
    with pytest.raises(AisraError, match="no stratified split is possible"):
        stratified_split(np.array(["a"]), 0.25, 0)
    with pytest.raises(AisraError, match="no stratified split is possible"):
        stratified_split(np.array(["a", "b"]), 0.25, 0)
    # One class, two scans: one each side.
    assert stratified_split(np.array(["a", "a"]), 0.5, 0).is_test.sum() == 1


def test_block_split_function_keeps_single_block_classes_in_train():
    blocks = np.repeat(np.arange(12), 10)
    y = np.array(["a", "b"] * 60)
    y[35] = "c"  # block 3
    y[80:82] = "d"  # block 8
    for seed in range(10):
        r = block_split(y, blocks, 0.25, seed)
        assert not r.is_test[blocks == 3].any() and not r.is_test[blocks == 8].any()
        assert r.train_only == {"c": 1, "d": 2}
        for b in range(12):  # blocks whole
            assert len(set(r.is_test[blocks == b])) == 1
    with pytest.raises(AisraError, match="time blocks"):
        block_split(y[:10], blocks[:10], 0.25, 0)
