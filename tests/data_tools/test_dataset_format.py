"""The dataset format has one owner: what the extractor writes is what the trainer reads."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aisra.errors import AisraError
from data_tools import dataset_format as fmt
from data_tools.cli import main
from data_tools.scaler import fit_scaler
from tests.data_tools.bags import write_drive_bag
from training.dataset import load_dataset


def small_dataset(folder: Path, fmt_name: str = "csv") -> dict:
    x = np.arange(24, dtype=np.float32).reshape(6, 4) / 10
    labels = np.array(["left", "forward", "left", "right", "forward", "right"])
    is_test = np.array([False, False, False, False, True, True])
    part = fmt.table_part(
        stamp_ns=np.arange(6) * 10,
        bag="b.bag",
        block=np.array([0, 0, 1, 1, 2, 2]),
        ranges=x,
        label=labels,
        is_test=is_test,
    )
    folder.mkdir()
    return fmt.write_dataset(
        folder, [part], fmt_name, fit_scaler([x[~is_test]]), invalid_value="range_max"
    )


@pytest.mark.parametrize("table", ["csv", "parquet"])
def test_written_and_read_through_the_same_module(tmp_path: Path, table: str) -> None:
    report = small_dataset(tmp_path / "ds", table)
    assert report["schema_version"] == fmt.REPORT_SCHEMA_VERSION
    assert report["classes"] == ["forward", "left", "right"]  # canonical order
    assert report["splits"] == {
        "train": {"forward": 1, "left": 2, "right": 1},
        "test": {"forward": 1, "right": 1},
    }
    assert report["files"] == {"dataset": f"dataset.{table}", "scaler": "scaler.json"}
    read = fmt.read_report(tmp_path / "ds" / fmt.REPORT_JSON)
    assert (read.beams, read.invalid_value, read.splits) == (4, "range_max", report["splits"])
    ds = load_dataset(tmp_path / "ds")
    assert ds.x.shape == (6, 4) and ds.test.sum() == 2
    assert ds.class_counts(ds.train) == {"forward": 1, "left": 2, "right": 1}
    assert list(ds.groups) == [0, 0, 1, 1, 2, 2]


def test_the_extractor_writes_the_format(tmp_path: Path) -> None:
    bag = write_drive_bag(tmp_path / "d.bag")
    out = tmp_path / "out"
    assert main(["bag", str(bag.path), "-o", str(out), "--quiet"]) == 0
    report = fmt.read_report(out / fmt.REPORT_JSON)
    assert report.data["schema_version"] == fmt.REPORT_SCHEMA_VERSION
    assert report.beams == 360 and report.invalid_value == "range_max"
    ds = load_dataset(out)
    for split in fmt.SPLITS:
        counts = {c: n for c, n in ds.class_counts(ds.split == split).items() if n}
        assert report.splits[split] == counts
    assert report.data["dataset_sha256"] == ds.sha256


def _edit_report(folder: Path, **changes: object) -> Path:
    path = folder / fmt.REPORT_JSON
    report = json.loads(path.read_text())
    for key, value in changes.items():
        if value is None:
            report.pop(key)
        else:
            report[key] = value
    path.write_text(json.dumps(report))
    return path


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"schema_version": None}, "schema_version is None, this AISRA reads dataset reports"),
        ({"schema_version": 99}, "schema_version is 99"),
        ({"preprocessing": {"beams": 4}}, "has no 'preprocessing' with 'beams' and 'invalid"),
        (
            {"preprocessing": {"beams": 4, "invalid_value": "far"}},
            "preprocessing.invalid_value must be a finite number or 'range_max', got 'far'",
        ),
        ({"preprocessing": {"beams": 4, "invalid_value": True}}, "got True"),
        ({"splits": {"train": {"jump": 3}, "test": {}}}, "splits must map train and test"),
        ({"classes": ["forward", "jump"]}, "classes must be a list of drive classes"),
    ],
)
def test_a_bad_report_is_one_line_naming_it(tmp_path: Path, changes: dict, message: str) -> None:
    small_dataset(tmp_path / "ds")
    path = _edit_report(tmp_path / "ds", **changes)
    with pytest.raises(AisraError) as info:
        load_dataset(tmp_path / "ds")
    text = str(info.value)
    assert text.startswith(f"{path}: ") and message in text and "\n" not in text


def test_table_names_and_columns() -> None:
    assert fmt.table_name("csv") == fmt.DATASET_CSV == "dataset.csv"
    assert fmt.table_name("parquet") == fmt.DATASET_PARQUET == "dataset.parquet"
    with pytest.raises(AisraError, match="csv or parquet"):
        fmt.table_name("xlsx")
    assert fmt.range_columns(3) == ["range_0", "range_1", "range_2"]
    part = fmt.table_part(
        stamp_ns=[5],
        bag="b",
        block=[0],
        ranges=np.zeros((1, 2), np.float32),
        label=["left"],
        is_test=np.array([True]),
    )
    assert list(part) == ["stamp_ns", "bag", "block", "range_0", "range_1", "label", "split"]
    assert part["split"].tolist() == ["test"]
