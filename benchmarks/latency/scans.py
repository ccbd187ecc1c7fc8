"""Realistic raw scans to time: a robot at random poses in rectangular rooms, as a LiDAR sees them.

The ranges are what the driver delivers: ``array.array("f")`` as in an rclpy LaserScan, 0.0 for
missing returns (beyond range, too close, or dropped), a little range noise.
"""

from __future__ import annotations

import array
import math
from dataclasses import dataclass

import numpy as np

from aisra.scan import ScanGeometry

# TurtleBot3's LDS-01: 360 beams at 1°, 0.12–3.5 m, starting straight ahead.
LDS01 = ScanGeometry(
    angle_min=0.0,
    angle_increment=2.0 * math.pi / 360,
    count=360,
    range_min=0.12,
    range_max=3.5,
)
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


def as_messages_ranges(ranges: np.ndarray) -> list[array.array]:
    """Each scan as the ``array.array("f")`` an rclpy LaserScan holds."""
    return [array.array("f", row.tobytes()) for row in np.asarray(ranges, dtype=np.float32)]
