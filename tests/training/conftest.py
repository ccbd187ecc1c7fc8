"""Fixtures of the training tests: synthetic datasets in the dataset format, learnable classes
(``training.synthetic``: the driver turns away from a close obstacle)."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sklearn.preprocessing import MinMaxScaler

from data_tools.scaler import scaler_to_dict
from harness.synthetic import labeled_scans

MakeDataset = Callable[..., Path]


def write_dataset(
    folder: Path,
    n: int = 240,
    beams: int = 24,
    classes: Sequence[str] = ("forward", "left", "right"),
    seed: int = 0,
    fmt: str = "csv",
    test_fraction: float = 0.25,
    block_rows: int = 10,
) -> Path:
    """Write ``dataset.{csv,parquet}``, ``scaler.json``, ``report.json`` to ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    x, labels = labeled_scans(n, beams, classes, seed)
    rng = np.random.default_rng(seed + 1)
    split = np.where(rng.random(n) < test_fraction, "test", "train")
    for c in classes:  # each class in both splits
        rows = np.flatnonzero(labels == c)
        if len(rows) >= 2:
            split[rows[0]], split[rows[1]] = "train", "test"
    df = pd.DataFrame({"stamp_ns": np.arange(n, dtype=np.int64) * 200_000_000})
    df["bag"] = "synthetic.bag"
    df["block"] = np.arange(n, dtype=np.int64) // block_rows
    ranges = pd.DataFrame(x, columns=[f"range_{i}" for i in range(beams)])
    df = pd.concat([df, ranges], axis=1)
    df["label"] = labels
    df["split"] = split
    if fmt == "parquet":
        df.to_parquet(folder / "dataset.parquet", index=False)
    else:
        df.to_csv(folder / "dataset.csv", index=False)
    scaler = MinMaxScaler().fit(x[split == "train"])
    (folder / "scaler.json").write_text(json.dumps(scaler_to_dict(scaler)))
    present = [c for c in classes if (labels == c).any()]
    report = {
        "preprocessing": {"beams": beams, "invalid_value": "range_max"},
        "classes": present,
        "counts": {
            s: {c: int(((labels == c) & (split == s)).sum()) for c in present}
            for s in ("train", "test")
        },
    }
    (folder / "report.json").write_text(json.dumps(report))
    return folder


# Small and fast: the tests' model parameters.
TINY = ["--hidden", "16", "--epochs", "25", "--batch-size", "16", "--quiet"]


@pytest.fixture
def make_dataset(tmp_path: Path) -> MakeDataset:
    counter = iter(range(1000))

    def make(**kwargs: object) -> Path:
        return write_dataset(tmp_path / f"ds{next(counter)}", **kwargs)  # type: ignore[arg-type]

    return make


@pytest.fixture
def dataset_dir(make_dataset: MakeDataset) -> Path:
    return make_dataset()


@pytest.fixture
def tiny_args() -> list[str]:
    return list(TINY)


@pytest.fixture
def synthetic() -> Callable[..., tuple[np.ndarray, np.ndarray]]:
    """``synthetic(n, beams, classes, seed)``: learnable (ranges, labels) rows."""
    return labeled_scans
