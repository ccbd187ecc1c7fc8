"""Reading the dataset that ``aisra-extract bag`` writes, checked, as arrays ready to train on.

The format (file names, columns, ``report.json``) is :mod:`data_tools.dataset_format`'s; this
module reads through it. The path of the table itself is accepted too; the two JSON files are
then read beside it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from aisra.artifact import sha256_file
from aisra.errors import AisraError
from aisra.labels import CLASS_NAMES, order_classes
from aisra.scan import InvalidValue
from data_tools.dataset_format import (
    BAG,
    BLOCK,
    LABEL,
    RANGE_PREFIX,
    REPORT_JSON,
    SCALER_JSON,
    SPLIT,
    SPLITS,
    STAMP_NS,
    TEST,
    TRAIN,
    find_table,
    range_columns,
    read_report,
    read_scaler,
)


@dataclass
class Dataset:
    """A checked dataset: float32 features, integer labels indexing ``classes``."""

    path: Path  # the table file
    x: npt.NDArray[np.float32]
    y: npt.NDArray[np.int64]
    split: npt.NDArray[np.str_]
    groups: npt.NDArray[np.int64] | None
    classes: list[str]  # canonical order; y[i] indexes this list
    beams: int
    invalid_value: InvalidValue
    scaler: dict[str, Any]
    report: dict[str, Any]
    sha256: str
    # Where each row sits in time (training.temporal): an integer code per bag (in the order the
    # bags first appear) and the scan's stamp. A table without the bag/stamp columns is read as
    # one recording at 10 Hz in row order.
    recordings: npt.NDArray[np.int64] | None = None
    stamps_ns: npt.NDArray[np.int64] | None = None
    bags: list[str] | None = None

    @property
    def train(self) -> npt.NDArray[np.bool_]:
        return np.asarray(self.split == TRAIN)

    @property
    def test(self) -> npt.NDArray[np.bool_]:
        return np.asarray(self.split == TEST)

    def class_counts(self, mask: npt.NDArray[np.bool_] | None = None) -> dict[str, int]:
        y = self.y if mask is None else self.y[mask]
        counts = np.bincount(y, minlength=len(self.classes))
        return {c: int(n) for c, n in zip(self.classes, counts, strict=True)}


def _read_table(path: Path) -> pd.DataFrame:
    try:
        if path.suffix == ".parquet":
            return pd.read_parquet(path)
        return pd.read_csv(path, low_memory=False)
    except pd.errors.EmptyDataError:
        raise AisraError("the file is empty", path) from None
    except Exception as e:  # pandas/pyarrow raise many types for a garbled file
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise AisraError(f"cannot be read as a dataset table: {first}", path) from None


def _features(df: pd.DataFrame, beams: int, path: Path) -> npt.NDArray[np.float32]:
    cols = range_columns(beams)
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise AisraError(
            f"{len(missing)} of the {beams} range columns are missing (first: {missing[0]})", path
        )
    extra = [c for c in df.columns if c.startswith(RANGE_PREFIX) and c not in set(cols)]
    if extra:
        raise AisraError(f"has range column {extra[0]} beyond the report's {beams} beams", path)
    block = df[cols]
    bad_cols = [c for c in cols if not pd.api.types.is_numeric_dtype(block[c])]
    if bad_cols:
        c = bad_cols[0]
        values = pd.to_numeric(block[c], errors="coerce")
        row = int(np.flatnonzero(values.isna() & block[c].notna())[0])
        raise AisraError(f"column {c} row {row} is not a number: {block[c].iloc[row]!r}", path)
    x = block.to_numpy(dtype=np.float32)
    finite = np.isfinite(x)
    if not finite.all():
        rows, where = np.nonzero(~finite)
        raise AisraError(
            f"{int((~finite.all(axis=1)).sum())} row(s) have NaN or infinite ranges "
            f"(first: row {int(rows[0])}, {cols[int(where[0])]}); the extractor replaces invalid "
            "returns, so this table was edited or garbled",
            path,
        )
    return x


def load_dataset(path: Path | str) -> Dataset:
    """Read and check a dataset directory or table; raise :class:`AisraError` on bad input."""
    table = find_table(path)
    folder = table.parent
    report = read_report(folder / REPORT_JSON)
    beams = report.beams
    scaler = read_scaler(folder / SCALER_JSON, beams)
    df = _read_table(table)
    for col in (LABEL, SPLIT):
        if col not in df.columns:
            raise AisraError(f"has no {col!r} column", table)
    if len(df) == 0:
        raise AisraError("has no rows", table)
    x = _features(df, beams, table)
    labels = df[LABEL].astype(str).to_numpy()
    unknown = sorted(set(labels) - set(CLASS_NAMES))
    if unknown:
        raise AisraError(
            f"unknown label(s) {', '.join(map(repr, unknown[:3]))}; "
            f"the classes are {', '.join(CLASS_NAMES)}",
            table,
        )
    split = df[SPLIT].astype(str).to_numpy()
    bad_split = sorted(set(split) - set(SPLITS))
    if bad_split:
        raise AisraError(
            f"split must be {' or '.join(map(repr, SPLITS))}, found {bad_split[0]!r}", table
        )
    classes = list(order_classes(labels))
    if len(classes) < 2:
        raise AisraError(
            f"the label column has one class only ({classes[0]}); a classifier needs two or more",
            table,
        )
    index = {c: i for i, c in enumerate(classes)}
    y = np.fromiter((index[s] for s in labels), dtype=np.int64, count=len(labels))
    groups = None
    if BLOCK in df.columns and pd.api.types.is_integer_dtype(df[BLOCK]):
        groups = df[BLOCK].to_numpy(dtype=np.int64)
    recordings, stamps_ns, bags = _time_order(df)
    return Dataset(
        path=table,
        x=x,
        y=y,
        split=split,
        groups=groups,
        classes=classes,
        beams=beams,
        invalid_value=report.invalid_value,
        scaler=scaler,
        report=report.data,
        sha256=sha256_file(table),
        recordings=recordings,
        stamps_ns=stamps_ns,
        bags=bags,
    )


def _time_order(
    df: pd.DataFrame,
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], list[str]]:
    """Recording codes, stamps and bag names (one 10 Hz recording if the columns are absent)."""
    n = len(df)
    if BAG in df.columns:
        codes, uniques = pd.factorize(df[BAG].astype(str), sort=False)
        recordings = codes.astype(np.int64)
        bags = [str(b) for b in uniques]
    else:
        recordings, bags = np.zeros(n, dtype=np.int64), ["(one recording)"]
    if STAMP_NS in df.columns and pd.api.types.is_integer_dtype(df[STAMP_NS]):
        stamps = df[STAMP_NS].to_numpy(dtype=np.int64)
    else:
        stamps = np.arange(n, dtype=np.int64) * 100_000_000
    return recordings, stamps, bags


def split_kind(ds: Dataset) -> str | None:
    """How ``aisra-extract`` split the dataset (``report.json``'s ``split.kind``:
    ``"stratified"`` or ``"blocks"``); None for a report that does not say."""
    split = ds.report.get("split")
    kind = split.get("kind") if isinstance(split, dict) else None
    return str(kind) if isinstance(kind, str) else None


def validation_groups(ds: Dataset, mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.int64] | None:
    """The time block of each row under ``mask`` when the dataset was split by blocks (its
    validation slice is then drawn as whole blocks), else None (a stratified slice of rows)."""
    if ds.groups is None or split_kind(ds) != "blocks":
        return None
    return np.asarray(ds.groups[mask], dtype=np.int64)


def require_train_test(ds: Dataset) -> None:
    """Both splits present and every class in the training split (the model's outputs)."""
    for name in SPLITS:
        if not (ds.split == name).any():
            raise AisraError(f"has no {name!r} rows", ds.path)
    counts = ds.class_counts(ds.train)
    absent = [c for c, n in counts.items() if n == 0]
    if absent:
        raise AisraError(f"class(es) {', '.join(absent)} have no training rows", ds.path)
    if sum(1 for n in counts.values() if n > 0) < 2:
        raise AisraError("the training split has one class only", ds.path)


__all__ = [
    "Dataset",
    "find_table",
    "load_dataset",
    "require_train_test",
    "split_kind",
    "validation_groups",
]
