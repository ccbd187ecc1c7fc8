"""Synthetic laser scans for tests, benchmarks and the node's test model: one module, one world.

Two kinds of scene, both as a LiDAR would deliver them:

- **Class scenes** (:func:`labeled_scans`, :func:`class_ranges`): a wall at some distance all
  round and one obstacle whose bearing says the drive class (class ``k`` of
  :data:`aisra.labels.CLASS_NAMES` has its obstacle centred at ``20° + 40°·k``), so that every
  class is learnable from the ranges alone. Optional distractors (a small near spot at a random
  bearing, which a model learns to ignore) and a share of scans that see only their front half
  (a 180° sensor).
- **Rooms** (:func:`room_ranges`): a robot at random poses in rectangular rooms, with range
  noise and dropped returns as 0.0, for timing realistic raw scans.

Angles follow REP 103: beam ``i`` of a geometry points at ``angle_min + i·angle_increment``,
0 straight ahead, counter-clockwise. Only numpy and :mod:`aisra` are needed.
"""

from __future__ import annotations

import array
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from aisra.labels import CLASS_NAMES
from aisra.scan import TWO_PI, ScanGeometry

RANGE_MIN = 0.12
RANGE_MAX = 3.5
OBSTACLE_RANGE = 0.8  # m
OBSTACLE_HALF_WIDTH = math.radians(12.0)


def canonical_geometry(beams: int = 360) -> ScanGeometry:
    """A full-circle scan starting straight ahead, as the LDS-01 gives it."""
    return ScanGeometry(0.0, TWO_PI / beams, beams, RANGE_MIN, RANGE_MAX)


def class_bearing(class_name: str) -> float:
    """Bearing (rad, CCW from ahead) of the obstacle that marks ``class_name``."""
    return math.radians(20.0 + 40.0 * CLASS_NAMES.index(class_name))


def _beam_angles(geometry: ScanGeometry) -> npt.NDArray[np.float64]:
    return (
        geometry.angle_min + np.arange(geometry.count, dtype=np.float64) * geometry.angle_increment
    )


def _angle_off(a: npt.ArrayLike, b: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """|a − b| wrapped to [0, π]."""
    d = np.subtract(a, b, dtype=np.float64)
    off: npt.NDArray[np.float64] = np.abs(np.mod(d + math.pi, TWO_PI) - math.pi)
    return off


def class_ranges(
    class_name: str,
    geometry: ScanGeometry,
    rng: np.random.Generator | None = None,
    *,
    wall: float = 2.5,
    noise: float = 0.02,
) -> npt.NDArray[np.float32]:
    """One raw scan of ``class_name``'s scene in ``geometry`` (float32 metres)."""
    rng = rng or np.random.default_rng(0)
    r = wall + noise * rng.standard_normal(geometry.count)
    r[_angle_off(_beam_angles(geometry), class_bearing(class_name)) <= OBSTACLE_HALF_WIDTH] = (
        OBSTACLE_RANGE
    )
    return np.clip(r, RANGE_MIN, RANGE_MAX).astype(np.float32)


def forward_scene(**beams: float) -> npt.NDArray[np.float32]:
    """``forward``'s scene on the canonical 360-beam grid (seed 5) with the beams named
    ``b<degree>`` set to a range (0.0: invalid): ``forward_scene(b0=0.15)``, a return straight
    ahead."""
    r = class_ranges("forward", canonical_geometry(360), np.random.default_rng(5))
    for name, value in beams.items():
        r[int(name[1:])] = value
    return r


def labeled_scans(
    n: int,
    beams: int = 360,
    classes: Sequence[str] = ("forward", "left", "right"),
    seed: int = 0,
    *,
    label_noise: float = 0.0,
    distractors: float = 0.0,
    half_view: float = 0.0,
    noise: float = 0.02,
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.str_]]:
    """``n`` class scenes on the canonical grid of ``beams`` and their labels (as balanced as
    ``n`` allows, in random order).

    ``label_noise`` relabels that share at random (a driver's inconsistency, which caps the
    accuracy any model can reach); ``distractors`` is the share of scans with a small near spot
    at a random bearing; ``half_view`` the share of scans (of classes whose obstacle is ahead)
    that see only their front half, as a 180° sensor does.
    """
    rng = np.random.default_rng(seed)
    names = np.asarray(classes)
    labels = rng.permutation(np.resize(names, n))
    geometry = canonical_geometry(beams)
    angles = _beam_angles(geometry)
    by_class = {str(c): class_bearing(str(c)) for c in names}
    bearings = np.array([by_class[str(c)] for c in labels])
    wall = rng.uniform(1.5, RANGE_MAX, size=(n, 1)).astype(np.float32)
    x = wall + np.float32(noise) * rng.standard_normal((n, beams), dtype=np.float32)
    x[_angle_off(angles[None, :], bearings[:, None]) <= OBSTACLE_HALF_WIDTH] = OBSTACLE_RANGE
    spots = np.flatnonzero(rng.random(n) < distractors)
    if len(spots):
        centre = rng.integers(beams, size=len(spots))
        cols = (centre[:, None] + np.arange(-1, 2)[None, :]) % beams
        x[spots[:, None], cols] = rng.uniform(0.13, 0.3, size=(len(spots), 1))
    front = (rng.random(n) < half_view) & (np.cos(bearings) > 0.2)
    rear = _angle_off(angles, 0.0) > math.pi / 2
    x[np.ix_(front, rear)] = RANGE_MAX
    np.clip(x, RANGE_MIN, RANGE_MAX, out=x)
    if label_noise > 0:
        flip = rng.random(n) < label_noise
        labels[flip] = names[rng.integers(0, len(names), int(flip.sum()))]
    return x, labels


# TurtleBot3's LDS-01: 360 beams at 1°, 0.12–3.5 m, starting straight ahead.
LDS01 = canonical_geometry(360)
# A finer 720-beam scanner (RPLidar-like) whose scans must be resampled onto the 360-beam grid.
FINE720 = ScanGeometry(
    angle_min=-math.pi,
    angle_increment=2.0 * math.pi / 720,
    count=720,
    range_min=0.15,
    range_max=12.0,
)


@dataclass(frozen=True)
class RoomScans:
    """How the rooms and the sensor's imperfections are drawn."""

    min_side: float = 1.5  # m
    max_side: float = 8.0  # m
    noise: float = 0.01  # m, standard deviation
    dropout: float = 0.05  # share of beams that return nothing


def room_ranges(
    geometry: ScanGeometry, n: int, seed: int = 0, rooms: RoomScans = RoomScans()
) -> np.ndarray:
    """``n`` scans of shape ``(n, geometry.count)``, float32, with 0.0 for missing returns."""
    rng = np.random.default_rng(seed)
    w = rng.uniform(rooms.min_side, rooms.max_side, size=(n, 1))
    h = rng.uniform(rooms.min_side, rooms.max_side, size=(n, 1))
    # Robot position inside the room (at least 0.2 m from a wall) and heading.
    x = rng.uniform(0.2, w - 0.2)
    y = rng.uniform(0.2, h - 0.2)
    yaw = rng.uniform(-math.pi, math.pi, size=(n, 1))
    beam = geometry.angle_min + np.arange(geometry.count) * geometry.angle_increment
    theta = yaw + beam[None, :]
    c, s = np.cos(theta), np.sin(theta)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(c > 0, (w - x) / c, np.where(c < 0, -x / c, np.inf))
        ty = np.where(s > 0, (h - y) / s, np.where(s < 0, -y / s, np.inf))
    r = np.minimum(tx, ty) + rng.normal(0.0, rooms.noise, size=theta.shape)
    missing = (r < geometry.range_min) | (r > geometry.range_max)
    missing |= rng.random(theta.shape) < rooms.dropout
    r[missing] = 0.0
    return r.astype(np.float32)


def as_message_ranges(ranges: np.ndarray) -> list[array.array]:
    """Each scan as the ``array.array("f")`` an rclpy LaserScan holds."""
    return [array.array("f", row.tobytes()) for row in np.asarray(ranges, dtype=np.float32)]
