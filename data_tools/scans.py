"""Collecting a bag's scans into one preallocated array, preprocessed block by block.

The array is column-major (one contiguous run per beam), so that its columns go to Arrow, CSV and
Parquet without a copy, and rows that are dropped are squeezed out in place.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.errors import ScanError
from aisra.mounting import Mounting
from aisra.scan import InvalidValue, ScanGeometry, preprocess_scan


@dataclass
class ScanBlock:
    """The scans of one bag: stamps, preprocessed ranges and what was seen."""

    stamps: npt.NDArray[np.int64]
    ranges: npt.NDArray[np.float32]
    invalid: npt.NDArray[np.int64]
    geometries: Counter[ScanGeometry] = field(default_factory=Counter)
    unusable: int = 0
    frames: Counter[str] = field(default_factory=Counter)  # usable scans per header.frame_id


class ScanCollector:
    """Append raw LaserScans; preprocess them in blocks of one geometry (vectorised).

    Memory holds the output array (``capacity × beams`` float32) plus one block of raw ranges.

    ``mounting_for(frame_id)`` gives the laser's mounting for a scan's frame: each scan is
    resampled in the base frame (:meth:`aisra.mounting.Mounting.geometry`, with its offset when
    ``reproject``), computed once per geometry and frame. ``geometries`` counts the sensors' own.
    """

    def __init__(
        self,
        capacity: int,
        *,
        beams: int,
        invalid_value: InvalidValue,
        block: int = 2048,
        mounting_for: Callable[[str], Mounting] | None = None,
        reproject: bool = False,
    ) -> None:
        self.beams = beams
        self.invalid_value = invalid_value
        self.block = block
        self.out = _column_major(capacity, beams)
        self.stamps = np.empty(capacity, dtype=np.int64)
        self.invalid = np.empty(capacity, dtype=np.int64)
        self.n = 0
        self.geometries: Counter[ScanGeometry] = Counter()
        self.unusable = 0
        self._geometry: ScanGeometry | None = None
        self._base_geometry: ScanGeometry | None = None  # _geometry in the base frame
        self.mounting_for = mounting_for
        self.reproject = reproject
        self.frames: Counter[str] = Counter()
        self._frame = ""
        self._key: tuple[float, float, int, float, float, str] | None = None
        self._raw: npt.NDArray[np.float32] = np.empty((0, 0), dtype=np.float32)
        self._pending = 0
        self._same = 0  # scans of the current geometry not yet in ``geometries``

    def _count_geometry(self) -> None:
        if self._geometry is not None and self._same:
            self.geometries[self._geometry] += self._same
            self.frames[self._frame] += self._same
        self._same = 0

    def add(self, stamp_ns: int, msg: Any) -> bool:
        """Add one sensor_msgs/LaserScan; False (and counted) if it cannot be used."""
        ranges = msg.ranges
        frame = msg.header.frame_id
        key = (msg.angle_min, msg.angle_increment, len(ranges), msg.range_min, msg.range_max, frame)
        if key != self._key:  # geometry and frame changes are rare: set up only then
            self._flush()
            self._count_geometry()
            self._key = key
            self._frame = frame
            geometry = ScanGeometry.from_msg(msg)
            try:
                geometry.check()
            except ScanError:
                self._geometry = None
            else:
                self._geometry = geometry
                self._base_geometry = geometry
                if self.mounting_for is not None:
                    self._base_geometry = self.mounting_for(frame).geometry(
                        geometry, offset=self.reproject
                    )
                if self._raw.shape[1] != geometry.count:
                    self._raw = np.empty((self.block, geometry.count), dtype=np.float32)
        if self._geometry is None:
            self.unusable += 1
            return False
        if self.n + self._pending >= len(self.stamps):
            self._grow()
        self._raw[self._pending] = ranges
        self.stamps[self.n + self._pending] = stamp_ns
        self._pending += 1
        self._same += 1
        if self._pending == self.block:
            self._flush()
        return True

    def _grow(self) -> None:
        # The message count in a bag's index was low (it happens with damaged indexes).
        extra = max(self.block, len(self.stamps) // 2)
        out = _column_major(len(self.stamps) + extra, self.beams)
        out[: self.n] = self.out[: self.n]
        self.out = out
        self.stamps = np.concatenate([self.stamps, np.empty(extra, np.int64)])
        self.invalid = np.concatenate([self.invalid, np.empty(extra, np.int64)])

    def _flush(self) -> None:
        if not self._pending:
            return
        assert self._base_geometry is not None
        k, n = self._pending, self.n
        pre = preprocess_scan(
            self._raw[:k], self._base_geometry, beams=self.beams, invalid_value=self.invalid_value
        )
        self.out[n : n + k] = pre.ranges
        self.invalid[n : n + k] = pre.invalid
        self.n += k
        self._pending = 0

    def finish(self) -> ScanBlock:
        self._flush()
        self._count_geometry()
        n = self.n
        return ScanBlock(
            stamps=self.stamps[:n],
            ranges=self.out[:n],
            invalid=self.invalid[:n],
            geometries=self.geometries,
            unusable=self.unusable,
            frames=self.frames,
        )


def _column_major(rows: int, beams: int) -> npt.NDArray[np.float32]:
    return np.empty((beams, rows), dtype=np.float32).T


def compact_rows(a: npt.NDArray[np.float32], keep: npt.NDArray[np.intp], chunk: int = 4096) -> int:
    """Move rows ``keep`` (ascending) to the front of ``a`` in place; return how many.

    Works chunk by chunk, so the extra memory is one chunk, not a copy of the kept rows.
    """
    for start in range(0, len(keep), chunk):
        idx = keep[start : start + chunk]
        a[start : start + len(idx)] = a[idx]  # keep[j] >= j: never overwrites a row still to move
    return len(keep)
