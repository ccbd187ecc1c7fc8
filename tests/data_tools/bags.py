"""Bags with known scans and commands, written with rosbags through data_tools.bagwrite."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aisra.labels import CLASS_NAMES, DEFAULT_VELOCITIES
from aisra.scan import ScanGeometry
from data_tools.bagwrite import BagWriter

T0 = 1_700_000_000_000_000_000  # ns
MS = 1_000_000
SCAN_PERIOD = 200 * MS  # LDS-01 at 5 Hz
BAG_NAMES = {"rosbag1": "drive.bag", "sqlite3": "drive_sqlite3", "mcap": "drive_mcap"}


def scan_ranges(k: int) -> np.ndarray:
    """Scan k is recognisable from its first beam: 1 + k/1000 m."""
    r = np.full(360, 2.0, dtype=np.float32)
    r[0] = 1.0 + k / 1000
    r[90] = 0.0  # the LDS-01's missing return
    return r


def scan_index(range_0: float) -> int:
    return round((range_0 - 1.0) * 1000)


def joy_axes(name: str) -> list[float]:
    """Gamepad axes (axis 1 linear, axis 0 angular) for a class."""
    lin, ang = DEFAULT_VELOCITIES[name]
    return [float(np.sign(ang)), float(np.sign(lin)), 0.0, 0.0, 0.0, 0.0]


@dataclass
class DriveBag:
    path: Path
    classes: list[str]  # the class commanded at scan k
    scan_stamps: list[int]


def write_drive_bag(
    path: Path,
    fmt: str | None = None,
    *,
    classes: Sequence[str] = CLASS_NAMES,
    n_scans: int = 45,
    label: str = "joy",
    label_offset_ns: int = 30 * MS,
    offsets: Sequence[int] | None = None,
    t0: int = T0,
    period: int = SCAN_PERIOD,
    receive_delay_ns: int = 0,
    label_receive_delay_ns: int = 0,
    velocities: Mapping[str, tuple[float, float]] | None = None,
) -> DriveBag:
    """Scans every ``period``; after scan k one label message commanding ``classes[k % n]``.

    Header stamps are the true times; receive times add the given delays. A twist or odometry
    label drives each class at ``velocities[class]`` (default :data:`DEFAULT_VELOCITIES`).
    """
    speeds = dict(DEFAULT_VELOCITIES) | dict(velocities or {})
    cycle = [classes[k % len(classes)] for k in range(n_scans)]
    stamps = []
    with BagWriter(path, fmt) as w:  # type: ignore[arg-type]
        for k in range(n_scans):
            t = t0 + k * period
            stamps.append(t)
            w.write_scan(
                "/scan",
                t + receive_delay_ns,
                scan_ranges(k),
                stamp_ns=t,
                angle_min=0.0,
                angle_increment=math.pi / 180,
                range_min=0.12,
                range_max=3.5,
            )
            tl = t + (offsets[k] if offsets is not None else label_offset_ns)
            lin, ang = speeds[cycle[k]]
            recv = tl + label_receive_delay_ns
            if label == "joy":
                w.write_joy("/joy", recv, joy_axes(cycle[k]), [0] * 17, stamp_ns=tl)
            elif label == "cmd_vel":
                w.write_twist("/cmd_vel", recv, lin, ang)
            elif label == "cmd_vel_stamped":
                w.write_twist("/cmd_vel", recv, lin, ang, stamped=True, stamp_ns=tl)
            elif label == "odom":
                w.write_odom(
                    "/odom", recv, x=0.0, y=0.0, yaw=0.0, linear=lin, angular=ang, stamp_ns=tl
                )
    return DriveBag(path, cycle, stamps)


def write_scan_bag(
    path: Path,
    ranges: np.ndarray,
    geometry: ScanGeometry,
    label: Callable[[BagWriter, int, int], None],
    *,
    t0: int = T0,
    period: int = SCAN_PERIOD,
) -> None:
    """A ROS 1 bag of the scans ``ranges`` (one row each, ``geometry``'s, on ``/scan`` every
    ``period`` from ``t0``); after scan k, ``label(writer, k, t)`` writes its label message."""
    with BagWriter(path) as w:
        for k, r in enumerate(ranges):
            t = t0 + k * period
            w.write_scan(
                "/scan",
                t,
                r,
                stamp_ns=t,
                angle_min=geometry.angle_min,
                angle_increment=geometry.angle_increment,
                range_min=geometry.range_min,
                range_max=geometry.range_max,
            )
            label(w, k, t)
