"""Fixtures of the training tests: synthetic datasets in the dataset format, learnable classes
(``training.synthetic``: the driver turns away from a close obstacle)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest

from aisra.scan import RANGE_MAX
from data_tools.dataset_format import table_part, write_dataset
from data_tools.scaler import fit_scaler
from harness.synthetic import labeled_scans

MakeDataset = Callable[..., Path]


def write_synthetic_dataset(
    folder: Path,
    n: int = 240,
    beams: int = 24,
    classes: Sequence[str] = ("forward", "left", "right"),
    seed: int = 0,
    fmt: str = "csv",
    test_fraction: float = 0.25,
    block_rows: int = 10,
    split_kind: str | None = None,
) -> Path:
    """Write a synthetic dataset to ``folder`` through the extractor's own writer.

    The table, ``scaler.json`` and ``report.json`` come from
    :func:`data_tools.dataset_format.write_dataset` and :func:`data_tools.scaler.fit_scaler`,
    exactly as ``aisra-extract bag`` writes them, so these fixtures cannot drift from the format.
    ``split_kind`` ``"blocks"``: the test rows are whole blocks and ``report.json`` says
    ``split.kind`` as ``aisra-extract --split blocks`` does (``"stratified"`` says so too; None
    leaves the key out, as the older fixtures had it).
    """
    x, labels = labeled_scans(n, beams, classes, seed)
    rng = np.random.default_rng(seed + 1)
    block = np.arange(n, dtype=np.int64) // block_rows
    if split_kind == "blocks":
        blocks = np.unique(block)
        test_blocks = rng.choice(blocks, max(1, round(len(blocks) * test_fraction)), replace=False)
        is_test = np.isin(block, test_blocks)
        for c in classes:
            assert len(set(labels[is_test & (labels == c)])) == 1, "a class missing from test"
            assert len(set(labels[~is_test & (labels == c)])) == 1, "a class missing from train"
    else:
        is_test = rng.random(n) < test_fraction
        for c in classes:  # each class in both splits
            rows = np.flatnonzero(labels == c)
            if len(rows) >= 2:
                is_test[rows[0]], is_test[rows[1]] = False, True
    part = table_part(
        stamp_ns=np.arange(n, dtype=np.int64) * 200_000_000,
        bag="synthetic.bag",
        block=block,
        ranges=x,
        label=labels,
        is_test=is_test,
    )
    folder.mkdir(parents=True, exist_ok=True)
    write_dataset(
        folder,
        [part],
        fmt,  # type: ignore[arg-type]
        fit_scaler([x[~is_test]]),
        invalid_value=RANGE_MAX,
        details={"synthetic": {"seed": seed}}
        | ({"split": {"kind": split_kind}} if split_kind else {}),
    )
    return folder


# Small and fast: the tests' model parameters.
TINY = ["--hidden", "16", "--epochs", "25", "--batch-size", "16", "--quiet"]


@pytest.fixture
def make_dataset(tmp_path: Path) -> MakeDataset:
    counter = iter(range(1000))

    def make(**kwargs: object) -> Path:
        return write_synthetic_dataset(tmp_path / f"ds{next(counter)}", **kwargs)  # type: ignore[arg-type]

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
