"""Dataset tables on disk: CSV or Parquet through pyarrow (fast, typed, no pickle)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from aisra.errors import AisraError

RANGE_PREFIX = "range_"


def range_columns(beams: int) -> list[str]:
    """``range_0`` … ``range_{beams-1}``."""
    return [f"{RANGE_PREFIX}{i}" for i in range(beams)]


def write_table(parts: Sequence[Mapping[str, Any]], path: Path, fmt: str) -> None:
    """Write parts of one table (named numpy columns) one after another, as CSV or Parquet.

    Contiguous numpy columns go to Arrow without a copy; the parts are not concatenated.
    """
    table = pa.concat_tables([pa.table(dict(p)) for p in parts])
    if fmt == "csv":
        pa_csv.write_csv(table, path, pa_csv.WriteOptions(quoting_style="needed"))
    elif fmt == "parquet":
        pq.write_table(table, path, compression="zstd")
    else:
        raise AisraError(f"unknown table format {fmt!r}", path)
