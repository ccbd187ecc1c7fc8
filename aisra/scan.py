"""Scan preprocessing: the one function that turns a LaserScan's ranges into a model's input.

The dataset builder and the inference node both call :func:`preprocess_scan`, so a model always
sees scans prepared exactly as its training data were.

Conventions (REP 103):
- The canonical grid has ``beams`` beams over the full circle; beam ``i`` points at
  ``i * 360 / beams`` degrees, 0 straight ahead, angles growing counter-clockwise (to the left).
- A sensor beam ``j`` points at ``angle_min + j * angle_increment`` radians in the same frame.

Invalid returns (NaN, ±inf, 0.0, below ``range_min`` or above ``range_max``; the one definition is
:func:`valid_returns`, which the controller's stop zone uses too) are replaced by one
value, by default the scan's ``range_max`` ("nothing seen up to the sensor's limit"). When the
sensor is finer than the grid, each canonical beam takes the nearest valid return among the sensor
beams that fall in its angular bin (the conservative choice for obstacle avoidance); when it is
coarser, the nearest sensor beam within half a sensor increment. Canonical beams outside the
sensor's field of view take the invalid value.

A geometry may describe a scan already expressed in the robot's base frame
(:meth:`aisra.mounting.Mounting.geometry`): a yaw or an upside-down mount only changes
``angle_min`` and ``angle_increment``, so the resampling above serves it unchanged. A mounting
offset is ``origin_x``/``origin_y``, where the rays start: then each valid return becomes a point
in the base frame and its bearing and distance from the base origin are binned instead (the
nearest per canonical bin; a return covers the bins within half its beam's width as seen from
the base origin, so neither a coarser sensor nor the far side of the offset leaves gaps),
distances capped at ``range_max``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from aisra.errors import ScanError

DEFAULT_BEAMS = 360
TWO_PI = 2.0 * math.pi
# "range_max" means: use each scan's own range_max as the invalid value.
RANGE_MAX = "range_max"
InvalidValue = float | str


@dataclass(frozen=True)
class ScanGeometry:
    """The angular layout and range limits of a LaserScan (what stays fixed scan to scan).

    ``origin_x``/``origin_y`` (m) are where the rays start in the frame the angles are measured
    in: 0 for a scan in its own frame, the laser's offset for a scan expressed in the robot's
    base frame with the offset applied (see :mod:`aisra.mounting`).
    """

    angle_min: float
    angle_increment: float
    count: int
    range_min: float
    range_max: float
    origin_x: float = 0.0
    origin_y: float = 0.0

    @classmethod
    def from_msg(cls, msg: object) -> ScanGeometry:
        """Read the geometry of a sensor_msgs/LaserScan (rclpy or rosbags message)."""
        ranges = msg.ranges  # type: ignore[attr-defined]
        return cls(
            angle_min=float(msg.angle_min),  # type: ignore[attr-defined]
            angle_increment=float(msg.angle_increment),  # type: ignore[attr-defined]
            count=len(ranges),
            range_min=float(msg.range_min),  # type: ignore[attr-defined]
            range_max=float(msg.range_max),  # type: ignore[attr-defined]
        )

    @property
    def has_origin(self) -> bool:
        """Whether the rays start away from the frame's origin (the offset is applied)."""
        return self.origin_x != 0.0 or self.origin_y != 0.0

    @property
    def angle_max(self) -> float:
        return self.angle_min + (self.count - 1) * self.angle_increment

    @property
    def field_of_view(self) -> float:
        """Angle covered by the beams, in radians (at most 2π)."""
        return min(TWO_PI, abs(self.angle_increment) * self.count)

    def check(self) -> None:
        """Raise :class:`ScanError` if the geometry cannot be resampled."""
        values = (
            self.angle_min,
            self.angle_increment,
            self.range_min,
            self.range_max,
            self.origin_x,
            self.origin_y,
        )
        if not all(math.isfinite(v) for v in values):
            raise ScanError(f"scan geometry is not finite: {self}")
        if self.count <= 0:
            raise ScanError("scan has no ranges")
        if self.angle_increment == 0.0 and self.count > 1:
            raise ScanError("scan angle_increment is 0")
        if self.range_max <= 0.0 or self.range_max < self.range_min:
            raise ScanError(
                f"scan range limits are inconsistent: range_min={self.range_min}, "
                f"range_max={self.range_max}"
            )


class Preprocessed(NamedTuple):
    """Resampled ranges (float32, metres), the number of invalid raw returns per scan and the
    raw returns' validity (:func:`valid_returns`, shaped like the raw ranges: the controller's
    perception reuses it instead of computing it again)."""

    ranges: npt.NDArray[np.float32]
    invalid: npt.NDArray[np.int64]
    valid: npt.NDArray[np.bool_] | None = None


def valid_returns(ranges: npt.NDArray[np.float32], geometry: ScanGeometry) -> npt.NDArray[np.bool_]:
    """The one definition of a valid return: a boolean mask shaped like ``ranges``.

    Invalid are NaN, ±inf, anything below ``range_min`` or above ``range_max``, and 0.0 (a
    missing return, even where ``range_min`` is 0 or less). The resampler and the controller's
    stop zone both call it. It costs what the comparisons cost: the mask is built in place, no
    copy of ``ranges`` is made.
    """
    valid = ranges >= geometry.range_min  # NaN compares False
    valid &= ranges <= geometry.range_max
    if geometry.range_min <= 0.0:
        valid &= ranges > 0.0
    return valid


class _Resampler:
    """The gather index from one sensor geometry onto one canonical grid, computed once."""

    def __init__(self, geometry: ScanGeometry, beams: int) -> None:
        geometry.check()
        if beams <= 0:
            raise ScanError(f"beams must be positive, got {beams}")
        self.geometry = geometry
        self.beams = beams
        m = geometry.count
        step = TWO_PI / beams
        sensor = np.mod(geometry.angle_min + np.arange(m) * geometry.angle_increment, TWO_PI)
        grid = np.arange(beams) * step
        # Sensor beams that fall in each canonical bin [θ_i − step/2, θ_i + step/2).
        bins = np.mod(np.floor(sensor / step + 0.5).astype(np.int64), beams)
        counts = np.bincount(bins, minlength=beams)
        # Canonical beams with no sensor beam in their bin: the nearest one, if close enough.
        half_inc = 0.5 * abs(geometry.angle_increment) if m > 1 else 0.5 * step
        diff = np.abs(grid[:, None] - sensor[None, :])
        diff = np.minimum(diff, TWO_PI - diff)
        nearest = diff.argmin(axis=1)
        near_ok = diff[np.arange(beams), nearest] <= half_inc * (1.0 + 1e-6) + 1e-9
        width = max(1, int(counts.max()))
        index = np.full((beams, width), m, dtype=np.intp)  # m points at a +inf column
        order = np.argsort(bins, kind="stable")  # sensor beams grouped by bin, in beam order
        rank = np.arange(m) - (np.cumsum(counts) - counts)[bins[order]]
        index[bins[order], rank] = order
        fill = (counts == 0) & near_ok
        index[fill, 0] = nearest[fill]
        self.index = index[:, 0] if width == 1 else index

    def __call__(self, r: npt.NDArray[np.float32], invalid_value: float) -> Preprocessed:
        """Resample float32 ranges of shape ``(count,)`` or ``(n, count)``."""
        g = self.geometry
        valid = valid_returns(r, g)
        work = np.empty((*r.shape[:-1], g.count + 1), dtype=np.float32)
        body = work[..., :-1]
        np.copyto(body, r)
        body[~valid] = np.inf
        work[..., -1] = np.inf  # the column that padded bins and unseen beams point at
        picked = work[..., self.index]
        out = picked if picked.ndim == r.ndim else picked.min(axis=-1)
        out[out == np.inf] = invalid_value
        if r.ndim == 1:
            invalid = np.asarray(g.count - np.count_nonzero(valid), dtype=np.int64)
        else:
            invalid = (g.count - np.count_nonzero(valid, axis=-1)).astype(np.int64)
        return Preprocessed(out, invalid, valid)


# A return's angular footprint seen from the base origin grows as range / distance; this caps it
# (a return very near the base origin would otherwise cover half the circle).
_FOOTPRINT_CAP = 4.0


class _Reprojector:
    """Returns → points → bearing and distance from the frame's origin, binned (an offset).

    Each valid return covers the canonical bins within half its beam's angular width as seen
    from the origin (``half_increment · range / distance``, at most :data:`_FOOTPRINT_CAP` times
    the sensor's), so that neither a coarser sensor nor the sparser side of an offset laser
    leaves gaps; a bin takes the nearest return covering it.
    """

    def __init__(self, geometry: ScanGeometry, beams: int) -> None:
        geometry.check()
        if beams <= 0:
            raise ScanError(f"beams must be positive, got {beams}")
        self.geometry = geometry
        self.beams = beams
        self.step = TWO_PI / beams
        m = geometry.count
        angles = geometry.angle_min + np.arange(m) * geometry.angle_increment
        self.cos = np.cos(angles).astype(np.float32)
        self.sin = np.sin(angles).astype(np.float32)
        self.half_inc = 0.5 * abs(geometry.angle_increment) if m > 1 else 0.5 * self.step

    def __call__(self, r: npt.NDArray[np.float32], invalid_value: float) -> Preprocessed:
        g = self.geometry
        valid = valid_returns(r, g)
        r = np.where(valid, r, np.float32(0.0))  # no NaN/inf point: each is masked out below
        px = r * self.cos
        px += np.float32(g.origin_x)
        py = r * self.sin
        py += np.float32(g.origin_y)
        dist = np.sqrt(px * px + py * py)
        bearing = np.arctan2(py, px)  # (−π, π]
        centre = np.rint(bearing * np.float32(1.0 / self.step))  # −beams/2 … beams/2
        delta = centre * np.float32(self.step) - bearing  # |delta| ≤ step/2: no wrap needed
        with np.errstate(divide="ignore", invalid="ignore"):
            half = np.minimum(r / dist, np.float32(_FOOTPRINT_CAP))
        half *= np.float32(self.half_inc * (1.0 + 1e-6))
        half += np.float32(1e-9)
        dist[~valid] = np.inf
        np.minimum(dist, np.float32(g.range_max), out=dist)
        half[~valid] = 0.0
        # Each scan's row holds two turns of bins, so that a bin j away never needs wrapping:
        # bin k of the row is canonical beam k mod beams.
        beams = self.beams
        n = 1 if r.ndim == 1 else len(r)
        k = centre.astype(np.intp)
        k += beams
        if r.ndim == 2:
            k += (np.arange(n) * (2 * beams))[:, None]
        out = np.full(n * 2 * beams, np.inf, dtype=np.float32)
        np.minimum.at(out, k.reshape(-1), dist.reshape(-1))
        reach = int((float(half.max(initial=0.0)) + 0.5 * self.step) // self.step)
        for j in range(1, min(reach, beams // 2 - 1) + 1):
            for sj in (j, -j):
                covered = np.abs(delta + np.float32(sj * self.step)) <= half
                np.minimum.at(out, k[covered] + sj, dist[covered])
        res = out.reshape(n, 2, beams).min(axis=1)
        res[res == np.inf] = invalid_value
        counts = g.count - np.count_nonzero(valid, axis=-1)
        if r.ndim == 1:
            return Preprocessed(res[0], np.asarray(counts, dtype=np.int64), valid)
        return Preprocessed(res, counts.astype(np.int64), valid)


@lru_cache(maxsize=64)
def _resampler(geometry: ScanGeometry, beams: int) -> _Resampler | _Reprojector:
    if geometry.has_origin:
        return _Reprojector(geometry, beams)
    return _Resampler(geometry, beams)


def check_invalid_value(value: object) -> InvalidValue:
    """The one check of an ``invalid_value``: ``"range_max"`` or a finite number (not a bool).

    Returns ``"range_max"`` or the number as a float; raises :class:`ScanError` otherwise. The
    extractor's options, its command line, the dataset reader and ``model.json`` all call it.
    """
    if value == RANGE_MAX:
        return RANGE_MAX
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScanError(f"invalid_value must be a finite number or {RANGE_MAX!r}, got {value!r}")
    return float(value)


def resolve_invalid_value(invalid_value: InvalidValue, geometry: ScanGeometry) -> float:
    """The number that replaces invalid returns: the scan's ``range_max`` or the given number."""
    value = check_invalid_value(invalid_value)
    return float(geometry.range_max) if value == RANGE_MAX else float(value)


def preprocess_scan(
    ranges: npt.ArrayLike,
    geometry: ScanGeometry,
    *,
    beams: int = DEFAULT_BEAMS,
    invalid_value: InvalidValue = RANGE_MAX,
) -> Preprocessed:
    """Replace invalid returns and resample ``ranges`` onto the canonical grid of ``beams``.

    ``ranges`` is one scan of shape ``(count,)`` or a block of scans of shape ``(n, count)`` that
    share ``geometry``. Returns float32 ranges of shape ``(beams,)`` or ``(n, beams)`` and the count
    of invalid raw returns per scan. Raises :class:`ScanError` for unusable geometry.
    """
    arr = np.asarray(ranges, dtype=np.float32)
    if arr.ndim not in (1, 2) or arr.shape[-1] != geometry.count:
        raise ScanError(
            f"scan has {arr.shape[-1] if arr.ndim else 0} ranges but its geometry says "
            f"{geometry.count}"
        )
    resampler = _resampler(geometry, beams)
    return resampler(arr, resolve_invalid_value(invalid_value, geometry))


def canonical_angles(beams: int = DEFAULT_BEAMS) -> npt.NDArray[np.float64]:
    """Angle of each canonical beam in radians, in [0, 2π)."""
    return np.arange(beams, dtype=np.float64) * (TWO_PI / beams)
