"""Reading datasets: both table formats, and one clear error for each kind of bad input."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aisra.errors import AisraError
from training.dataset import load_dataset

MakeDataset = Callable[..., Path]


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_reads_a_dataset_directory_or_its_table(make_dataset: MakeDataset, fmt: str) -> None:
    folder = make_dataset(fmt=fmt, n=120, beams=12)
    ds = load_dataset(folder)
    assert ds.path == folder / f"dataset.{fmt}"
    assert ds.x.shape == (120, 12) and ds.x.dtype == np.float32
    assert ds.classes == ["forward", "left", "right"]
    assert ds.beams == 12 and ds.invalid_value == "range_max"
    assert set(np.unique(ds.y)) == {0, 1, 2}
    assert ds.train.sum() + ds.test.sum() == 120
    assert ds.groups is not None and ds.groups.max() == 11
    df = pd.read_csv(ds.path) if fmt == "csv" else pd.read_parquet(ds.path)
    np.testing.assert_array_equal(ds.x[:, 3], df["range_3"].to_numpy(np.float32))
    same = load_dataset(ds.path)
    assert same.sha256 == ds.sha256 and len(ds.sha256) == 64


def _edit_csv(folder: Path, edit) -> None:  # type: ignore[no-untyped-def]
    df = pd.read_csv(folder / "dataset.csv")
    edit(df)
    df.to_csv(folder / "dataset.csv", index=False)


def test_missing_dataset(tmp_path: Path) -> None:
    with pytest.raises(AisraError, match=r"no such dataset"):
        load_dataset(tmp_path / "nope")
    with pytest.raises(AisraError, match=r"no dataset\.parquet or dataset\.csv"):
        load_dataset(tmp_path)


def test_garbled_table(make_dataset: MakeDataset) -> None:
    folder = make_dataset()
    (folder / "dataset.csv").write_bytes(b"\x00\x01garbage\xff\n\x02\x03")
    with pytest.raises(AisraError, match=r"dataset.csv"):
        load_dataset(folder)
    (folder / "dataset.csv").write_text("")
    with pytest.raises(AisraError, match=r"empty"):
        load_dataset(folder)


def test_garbled_parquet(make_dataset: MakeDataset) -> None:
    folder = make_dataset(fmt="parquet")
    data = (folder / "dataset.parquet").read_bytes()
    (folder / "dataset.parquet").write_bytes(data[: len(data) // 2])
    with pytest.raises(AisraError, match=r"cannot be read as a dataset table"):
        load_dataset(folder)


def test_missing_columns_and_non_numbers(make_dataset: MakeDataset) -> None:
    folder = make_dataset()
    _edit_csv(folder, lambda df: df.pop("range_5"))
    with pytest.raises(AisraError, match=r"range columns are missing.*range_5"):
        load_dataset(folder)
    folder = make_dataset()
    _edit_csv(folder, lambda df: df.pop("label"))
    with pytest.raises(AisraError, match=r"no 'label' column"):
        load_dataset(folder)
    folder = make_dataset()

    def text(df: pd.DataFrame) -> None:
        df["range_2"] = df["range_2"].astype(object)
        df.loc[7, "range_2"] = "far"

    _edit_csv(folder, text)
    with pytest.raises(AisraError, match=r"range_2 row 7 is not a number: 'far'"):
        load_dataset(folder)


def test_nan_in_the_features(make_dataset: MakeDataset) -> None:
    folder = make_dataset()
    _edit_csv(folder, lambda df: df.__setitem__("range_4", df["range_4"].where(df.index != 9)))
    with pytest.raises(AisraError, match=r"1 row\(s\) have NaN.*row 9, range_4"):
        load_dataset(folder)


def test_one_class(make_dataset: MakeDataset) -> None:
    folder = make_dataset(classes=("forward",))
    with pytest.raises(AisraError, match=r"one class only \(forward\)"):
        load_dataset(folder)


def test_unknown_label_and_split(make_dataset: MakeDataset) -> None:
    folder = make_dataset()
    _edit_csv(folder, lambda df: df.__setitem__("label", df["label"].replace("left", "jump")))
    with pytest.raises(AisraError, match=r"unknown label.*'jump'"):
        load_dataset(folder)
    folder = make_dataset()
    _edit_csv(folder, lambda df: df.__setitem__("split", df["split"].replace("test", "val")))
    with pytest.raises(AisraError, match=r"found 'val'"):
        load_dataset(folder)


def test_missing_or_inconsistent_json(make_dataset: MakeDataset) -> None:
    folder = make_dataset()
    (folder / "report.json").unlink()
    with pytest.raises(AisraError, match=r"report.json: missing"):
        load_dataset(folder)
    folder = make_dataset()
    (folder / "scaler.json").write_text("{not json")
    with pytest.raises(AisraError, match=r"scaler.json: not valid JSON"):
        load_dataset(folder)
    folder = make_dataset(beams=12)
    report = json.loads((folder / "report.json").read_text())
    report["preprocessing"]["beams"] = 10
    (folder / "report.json").write_text(json.dumps(report))
    with pytest.raises(AisraError, match=r"12 features but the report 10 beams"):
        load_dataset(folder)
