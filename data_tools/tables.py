"""Dataset tables on disk: CSV or Parquet through pyarrow (fast, typed, no pickle)."""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from aisra.errors import AisraError


def write_table(parts: Sequence[Mapping[str, Any]], path: Path, fmt: str) -> None:
    """Write parts of one table (named numpy columns) one after another, as CSV or Parquet.

    Contiguous numpy columns go to Arrow without a copy; the parts are not concatenated.
    """
    table = pa.concat_tables([pa.table(dict(p)) for p in parts])
    if fmt == "csv":
        _write_csv(table, path)
    elif fmt == "parquet":
        pq.write_table(table, path, compression="zstd")
    else:
        raise AisraError(f"unknown table format {fmt!r}", path)


def _csv_bytes(item: tuple[int, pa.RecordBatch]) -> pa.Buffer:
    first, batch = item
    sink = pa.BufferOutputStream()
    options = pa_csv.WriteOptions(include_header=first == 0, quoting_style="needed")
    pa_csv.write_csv(batch, sink, options)
    return sink.getvalue()


def _write_csv(table: pa.Table, path: Path, rows_per_batch: int = 4096) -> None:
    """CSV with the number formatting spread over the cores, written in order.

    Formatting floats is most of a CSV's cost; pyarrow releases the GIL while it formats, so
    batches are formatted in a small thread pool (at most a few batches ahead of the file).
    """
    workers = max(1, min(4, os.cpu_count() or 1))
    batches = enumerate(table.to_batches(max_chunksize=rows_per_batch))
    with open(path, "wb") as f, ThreadPoolExecutor(workers) as pool:
        ahead: deque[Future[pa.Buffer]] = deque()
        for item in batches:
            ahead.append(pool.submit(_csv_bytes, item))
            if len(ahead) > 2 * workers:
                f.write(ahead.popleft().result())
        while ahead:
            f.write(ahead.popleft().result())
