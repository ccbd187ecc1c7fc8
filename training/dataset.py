"""Reading the dataset that ``aisra-extract bag`` writes, checked, as arrays ready to train on.

A dataset is a directory holding ``dataset.csv`` or ``dataset.parquet`` (columns ``stamp_ns``,
``bag``, ``block``, ``range_0`` … ``range_{B-1}``, ``label``, ``split``), ``scaler.json`` and
``report.json`` (with ``"preprocessing": {"beams", "invalid_value"}``). The path of the table
itself is accepted too; the two JSON files are then read beside it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd

from aisra.artifact import sha256_file
from aisra.errors import AisraError
from aisra.labels import CLASS_NAMES, order_classes
from aisra.scan import RANGE_MAX, InvalidValue
from data_tools.scaler import scaler_arrays

TABLE_NAMES = ("dataset.parquet", "dataset.csv")
SCALER_JSON = "scaler.json"
REPORT_JSON = "report.json"
SPLITS = ("train", "test")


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

    @property
    def train(self) -> npt.NDArray[np.bool_]:
        return np.asarray(self.split == "train")

    @property
    def test(self) -> npt.NDArray[np.bool_]:
        return np.asarray(self.split == "test")

    def class_counts(self, mask: npt.NDArray[np.bool_] | None = None) -> dict[str, int]:
        y = self.y if mask is None else self.y[mask]
        counts = np.bincount(y, minlength=len(self.classes))
        return {c: int(n) for c, n in zip(self.classes, counts, strict=True)}


def find_table(path: Path | str) -> Path:
    """The dataset table of a dataset directory, or ``path`` itself if it is a table file."""
    p = Path(path)
    if p.is_dir():
        for name in TABLE_NAMES:
            if (p / name).is_file():
                return p / name
        raise AisraError(f"no {' or '.join(TABLE_NAMES)} in this directory", p)
    if not p.exists():
        raise AisraError("no such dataset", p)
    if p.suffix not in (".csv", ".parquet"):
        raise AisraError("a dataset is a directory, a .csv or a .parquet file", p)
    return p


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise AisraError(
            "missing (it is written beside the dataset by aisra-extract)", path
        ) from None
    except (OSError, UnicodeDecodeError) as e:
        raise AisraError(f"cannot read: {e}", path) from None
    except json.JSONDecodeError as e:
        raise AisraError(f"not valid JSON ({e.msg} at line {e.lineno})", path) from None
    if not isinstance(data, dict):
        raise AisraError("does not hold a JSON object", path)
    return data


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


def _preprocessing(report: dict[str, Any], path: Path) -> tuple[int, InvalidValue]:
    pre = report.get("preprocessing")
    if not isinstance(pre, dict) or "beams" not in pre:
        raise AisraError("has no 'preprocessing' with 'beams'", path)
    beams = pre["beams"]
    if not isinstance(beams, int) or isinstance(beams, bool) or beams <= 0:
        raise AisraError(f"preprocessing.beams must be a positive integer, got {beams!r}", path)
    iv = pre.get("invalid_value", RANGE_MAX)
    ok_number = isinstance(iv, int | float) and not isinstance(iv, bool) and math.isfinite(iv)
    if iv != RANGE_MAX and not ok_number:
        raise AisraError(
            f"preprocessing.invalid_value must be a number or 'range_max': {iv!r}", path
        )
    return beams, iv


def _features(df: pd.DataFrame, beams: int, path: Path) -> npt.NDArray[np.float32]:
    cols = [f"range_{i}" for i in range(beams)]
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise AisraError(
            f"{len(missing)} of the {beams} range columns are missing (first: {missing[0]})", path
        )
    extra = [c for c in df.columns if c.startswith("range_") and c not in set(cols)]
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
    report = _read_json(folder / REPORT_JSON)
    beams, invalid_value = _preprocessing(report, folder / REPORT_JSON)
    scaler = _read_json(folder / SCALER_JSON)
    try:
        scale, _ = scaler_arrays(scaler)
    except (AisraError, KeyError, TypeError, ValueError) as e:
        raise AisraError(f"not a usable scaler: {e}", folder / SCALER_JSON) from None
    if scale.shape[0] != beams:
        raise AisraError(
            f"the scaler has {scale.shape[0]} features but the report {beams} beams",
            folder / SCALER_JSON,
        )
    df = _read_table(table)
    for col in ("label", "split"):
        if col not in df.columns:
            raise AisraError(f"has no {col!r} column", table)
    if len(df) == 0:
        raise AisraError("has no rows", table)
    x = _features(df, beams, table)
    labels = df["label"].astype(str).to_numpy()
    unknown = sorted(set(labels) - set(CLASS_NAMES))
    if unknown:
        raise AisraError(
            f"unknown label(s) {', '.join(map(repr, unknown[:3]))}; "
            f"the classes are {', '.join(CLASS_NAMES)}",
            table,
        )
    split = df["split"].astype(str).to_numpy()
    bad_split = sorted(set(split) - set(SPLITS))
    if bad_split:
        raise AisraError(f"split must be 'train' or 'test', found {bad_split[0]!r}", table)
    classes = list(order_classes(labels))
    if len(classes) < 2:
        raise AisraError(
            f"the label column has one class only ({classes[0]}); a classifier needs two or more",
            table,
        )
    index = {c: i for i, c in enumerate(classes)}
    y = np.fromiter((index[s] for s in labels), dtype=np.int64, count=len(labels))
    groups = None
    if "block" in df.columns and pd.api.types.is_integer_dtype(df["block"]):
        groups = df["block"].to_numpy(dtype=np.int64)
    return Dataset(
        path=table,
        x=x,
        y=y,
        split=split,
        groups=groups,
        classes=classes,
        beams=beams,
        invalid_value=invalid_value,
        scaler=scaler,
        report=report,
        sha256=sha256_file(table),
    )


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


__all__ = ["Dataset", "find_table", "load_dataset", "require_train_test"]
