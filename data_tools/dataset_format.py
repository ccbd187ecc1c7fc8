"""The dataset format, in one place: what ``aisra-extract bag`` writes and ``aisra-train`` reads.

A dataset is a directory holding

- the table ``dataset.csv`` or ``dataset.parquet``: columns ``stamp_ns``, ``bag``, ``block``,
  ``range_0`` … ``range_{B-1}`` (metres, after :func:`aisra.scan.preprocess_scan`), ``label``
  and ``split`` (``train`` or ``test``), one row per kept scan;
- ``scaler.json``: the min-max scaler fitted on the train rows (:mod:`data_tools.scaler`);
- ``report.json``: ``schema_version`` (:data:`REPORT_SCHEMA_VERSION`), ``classes``, ``splits``
  (class counts per split), ``preprocessing`` (``beams``, ``invalid_value``), ``files``,
  ``dataset_sha256`` and the extractor's account of what it read.

The extractor writes through :func:`write_dataset` and the trainer reads through
:func:`find_table`, :func:`read_report` and :func:`read_scaler`, so the two cannot drift apart.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from aisra.artifact import sha256_file
from aisra.atomic import write_json
from aisra.errors import AisraError, ScanError
from aisra.labels import CLASS_NAMES
from aisra.scan import InvalidValue, check_invalid_value
from data_tools.scaler import scaler_arrays
from data_tools.tables import write_table

REPORT_SCHEMA_VERSION = 1

TableFormat = Literal["csv", "parquet"]
TABLE_FORMATS: tuple[TableFormat, ...] = ("csv", "parquet")
DATASET_CSV = "dataset.csv"
DATASET_PARQUET = "dataset.parquet"
TABLE_NAMES = (DATASET_PARQUET, DATASET_CSV)  # the order a reader looks for them
SCALER_JSON = "scaler.json"
REPORT_JSON = "report.json"  # the dataset's report (a model directory has its own)

STAMP_NS = "stamp_ns"
BAG = "bag"
BLOCK = "block"
RANGE_PREFIX = "range_"
LABEL = "label"
SPLIT = "split"
TRAIN = "train"
TEST = "test"
SPLITS = (TRAIN, TEST)

Place = Callable[[Path], Path]


def table_name(fmt: str) -> str:
    """``dataset.csv`` or ``dataset.parquet``."""
    if fmt not in TABLE_FORMATS:
        raise AisraError(f"the table format must be csv or parquet, got {fmt!r}")
    return f"dataset.{fmt}"


def range_columns(beams: int) -> list[str]:
    """``range_0`` … ``range_{beams-1}``."""
    return [f"{RANGE_PREFIX}{i}" for i in range(beams)]


def table_part(
    *,
    stamp_ns: npt.ArrayLike,
    bag: str,
    block: npt.ArrayLike,
    ranges: npt.NDArray[np.float32],
    label: npt.ArrayLike,
    is_test: npt.NDArray[np.bool_],
) -> dict[str, Any]:
    """The rows of one bag as the table's named columns, in the table's order."""
    n = len(ranges)
    return {
        STAMP_NS: np.asarray(stamp_ns, dtype=np.int64),
        BAG: np.full(n, bag),
        BLOCK: np.asarray(block, dtype=np.int64),
        **dict(zip(range_columns(ranges.shape[1]), ranges.T, strict=True)),
        LABEL: np.asarray(label),
        SPLIT: np.where(is_test, TEST, TRAIN),
    }


def class_histogram(labels: npt.NDArray[np.str_]) -> dict[str, int]:
    """Rows per class present, in canonical class order."""
    counts = Counter(labels.tolist())
    return {c: counts[c] for c in CLASS_NAMES if counts[c]}


def split_counts(
    labels: npt.NDArray[np.str_], is_test: npt.NDArray[np.bool_]
) -> dict[str, dict[str, int]]:
    """The report's ``splits``: rows per class in each split."""
    return {TRAIN: class_histogram(labels[~is_test]), TEST: class_histogram(labels[is_test])}


def build_report(
    *,
    beams: int,
    invalid_value: InvalidValue,
    labels: npt.NDArray[np.str_],
    is_test: npt.NDArray[np.bool_],
    files: Mapping[str, str],
    dataset_sha256: str,
    details: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """``report.json``: the keys a reader checks, plus the writer's ``details``."""
    return {
        "schema_version": REPORT_SCHEMA_VERSION,
        **(details or {}),
        "classes": [c for c in CLASS_NAMES if c in set(labels.tolist())],
        "splits": split_counts(labels, is_test),
        "preprocessing": {"beams": beams, "invalid_value": check_invalid_value(invalid_value)},
        "files": dict(files),
        "dataset_sha256": dataset_sha256,
    }


def _as_is(path: Path) -> Path:
    return path


def write_dataset(
    out_dir: Path,
    parts: Sequence[Mapping[str, Any]],
    fmt: TableFormat,
    scaler: dict[str, Any],
    *,
    invalid_value: InvalidValue,
    extra_files: Mapping[str, str] | None = None,
    details: Mapping[str, Any] | None = None,
    place: Place = _as_is,
) -> dict[str, Any]:
    """Write the table (``parts`` from :func:`table_part`), ``scaler.json`` and ``report.json``.

    ``place`` maps a final path to where it is written (a staging path). Returns the report.
    """
    if not parts:
        raise AisraError("a dataset needs at least one table part", out_dir)
    beams = sum(1 for c in parts[0] if c.startswith(RANGE_PREFIX))
    table = place(out_dir / table_name(fmt))
    write_table(parts, table, fmt)
    labels = np.concatenate([np.asarray(p[LABEL]) for p in parts])
    is_test = np.concatenate([np.asarray(p[SPLIT]) == TEST for p in parts])
    report = build_report(
        beams=beams,
        invalid_value=invalid_value,
        labels=labels,
        is_test=is_test,
        files={"dataset": table_name(fmt), "scaler": SCALER_JSON, **(extra_files or {})},
        dataset_sha256=sha256_file(table),
        details=details,
    )
    write_json(place(out_dir / SCALER_JSON), scaler)
    write_json(place(out_dir / REPORT_JSON), report)
    return report


def find_table(path: Path | str) -> Path:
    """The table of a dataset directory, or ``path`` itself if it is a table file."""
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


def read_json_object(
    path: Path, missing: str = "missing (it is written beside the dataset by aisra-extract)"
) -> dict[str, Any]:
    """A JSON object from a file (by default one of the dataset's); one-line errors naming the
    file, ``missing`` when there is none."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise AisraError(missing, path) from None
    except (OSError, UnicodeDecodeError) as e:
        raise AisraError(f"cannot read: {e}", path) from None
    except json.JSONDecodeError as e:
        raise AisraError(f"not valid JSON ({e.msg} at line {e.lineno})", path) from None
    if not isinstance(data, dict):
        raise AisraError("does not hold a JSON object", path)
    return data


@dataclass(frozen=True)
class DatasetReport:
    """The checked parts of ``report.json``; ``data`` is the whole object."""

    path: Path
    beams: int
    invalid_value: InvalidValue
    classes: list[str]
    splits: dict[str, dict[str, int]]
    data: dict[str, Any]


def _check_version(report: dict[str, Any], path: Path) -> None:
    version = report.get("schema_version")
    if version != REPORT_SCHEMA_VERSION:
        raise AisraError(
            f"schema_version is {version!r}, this AISRA reads dataset reports of version "
            f"{REPORT_SCHEMA_VERSION}; run aisra-extract bag again",
            path,
        )


def _preprocessing(report: dict[str, Any], path: Path) -> tuple[int, InvalidValue]:
    pre = report.get("preprocessing")
    if not isinstance(pre, dict) or "beams" not in pre or "invalid_value" not in pre:
        raise AisraError("has no 'preprocessing' with 'beams' and 'invalid_value'", path)
    beams = pre["beams"]
    if not isinstance(beams, int) or isinstance(beams, bool) or beams <= 0:
        raise AisraError(f"preprocessing.beams must be a positive integer, got {beams!r}", path)
    try:
        return beams, check_invalid_value(pre["invalid_value"])
    except ScanError as e:
        raise AisraError(f"preprocessing.{e.message}", path) from None


def _classes_and_splits(
    report: dict[str, Any], path: Path
) -> tuple[list[str], dict[str, dict[str, int]]]:
    classes = report.get("classes")
    if not isinstance(classes, list) or any(c not in CLASS_NAMES for c in classes):
        raise AisraError(f"classes must be a list of drive classes, got {classes!r}", path)
    splits = report.get("splits")
    if not (isinstance(splits, dict) and set(splits) == set(SPLITS)) or not all(
        _is_counts(counts, classes) for counts in splits.values()
    ):
        raise AisraError("splits must map train and test to counts of the report's classes", path)
    return classes, splits


def _is_counts(counts: object, classes: list[str]) -> bool:
    """``{class: count}`` over some of ``classes``, counts integers ≥ 0."""
    return (
        isinstance(counts, dict)
        and set(counts) <= set(classes)
        and all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in counts.values())
    )


def read_report(path: Path) -> DatasetReport:
    """Read and check a dataset's ``report.json``; raise :class:`AisraError` naming it."""
    data = read_json_object(path)
    _check_version(data, path)
    beams, invalid_value = _preprocessing(data, path)
    classes, splits = _classes_and_splits(data, path)
    return DatasetReport(path, beams, invalid_value, classes, splits, data)


def read_scaler(path: Path, beams: int) -> dict[str, Any]:
    """Read and check a dataset's ``scaler.json`` against the report's ``beams``."""
    scaler = read_json_object(path)
    try:
        scale, _ = scaler_arrays(scaler)
    except (AisraError, KeyError, TypeError, ValueError) as e:
        raise AisraError(f"not a usable scaler: {e}", path) from None
    if scale.shape[0] != beams:
        raise AisraError(
            f"the scaler has {scale.shape[0]} features but the report {beams} beams", path
        )
    return scaler


__all__ = [
    "BAG",
    "BLOCK",
    "DATASET_CSV",
    "DATASET_PARQUET",
    "LABEL",
    "RANGE_PREFIX",
    "REPORT_JSON",
    "REPORT_SCHEMA_VERSION",
    "SCALER_JSON",
    "SPLIT",
    "SPLITS",
    "STAMP_NS",
    "TABLE_FORMATS",
    "TABLE_NAMES",
    "TEST",
    "TRAIN",
    "DatasetReport",
    "TableFormat",
    "build_report",
    "class_histogram",
    "find_table",
    "range_columns",
    "read_json_object",
    "read_report",
    "read_scaler",
    "split_counts",
    "table_name",
    "table_part",
    "write_dataset",
]
