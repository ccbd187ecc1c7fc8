"""Label sources: joystick, velocity command or odometry messages to drive classes."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import pandas as pd
from rosbags.interfaces import Connection

from aisra.errors import AisraError
from aisra.labels import (
    DEFAULT_ANGULAR_THRESHOLD,
    DEFAULT_DEADZONE,
    DEFAULT_JOY_ANGULAR_AXIS,
    DEFAULT_JOY_LINEAR_AXIS,
    DEFAULT_LINEAR_THRESHOLD,
    classify_joy,
    classify_motion,
)
from data_tools.bagwrite import JOY, ODOMETRY, TWIST, TWIST_STAMPED

LabelKind = Literal["joy", "cmd_vel", "odom"]
LABEL_KINDS: tuple[LabelKind, ...] = ("joy", "cmd_vel", "odom")
LABEL_TYPES: dict[LabelKind, tuple[str, ...]] = {
    "joy": (JOY,),
    "cmd_vel": (TWIST, TWIST_STAMPED),
    "odom": (ODOMETRY,),
}
DEFAULT_TOPICS: dict[LabelKind, str] = {"joy": "/joy", "cmd_vel": "/cmd_vel", "odom": "/odom"}
_TWIST_FIELDS = ("linear_x", "linear_y", "linear_z", "angular_x", "angular_y", "angular_z")


@dataclass(frozen=True)
class LabelOptions:
    """How label messages become classes."""

    kind: LabelKind = "joy"
    topic: str | None = None
    linear_axis: int = DEFAULT_JOY_LINEAR_AXIS
    angular_axis: int = DEFAULT_JOY_ANGULAR_AXIS
    deadzone: float = DEFAULT_DEADZONE
    linear_threshold: float = DEFAULT_LINEAR_THRESHOLD
    angular_threshold: float = DEFAULT_ANGULAR_THRESHOLD

    @property
    def topic_name(self) -> str:
        return self.topic or DEFAULT_TOPICS[self.kind]

    def check(self) -> None:
        if self.kind not in LABEL_KINDS:
            raise AisraError(f"--labels must be one of {', '.join(LABEL_KINDS)}")
        if self.linear_axis < 0 or self.angular_axis < 0:
            raise AisraError("joystick axis numbers must be 0 or more")
        for name in ("deadzone", "linear_threshold", "angular_threshold"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise AisraError(f"--{name.replace('_', '-')} must be a number ≥ 0, got {value}")


def _twist_values(twist: Any) -> tuple[float, ...]:
    lin, ang = twist.linear, twist.angular
    return (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)


class LabelCollector:
    """Gathers one bag's label messages into arrays; :meth:`frame` classifies them all at once."""

    def __init__(self, options: LabelOptions, path: Path | str, capacity: int = 1024) -> None:
        self.options = options
        self.path = path
        self.n = 0
        self.stamps = np.empty(max(capacity, 1), dtype=np.int64)
        width = 0 if options.kind == "joy" else len(_TWIST_FIELDS)
        self.values = np.full((len(self.stamps), width), np.nan, dtype=np.float64)
        self.lengths = np.zeros(len(self.stamps), dtype=np.int64)  # axes per Joy message

    def add(self, t_ns: int, msg: Any, msgtype: str) -> None:
        if self.n == len(self.stamps):
            self._grow(rows=len(self.stamps))
        if msgtype == JOY:
            axes = msg.axes
            if len(axes) > self.values.shape[1]:
                self._grow(cols=len(axes) - self.values.shape[1])
            self.values[self.n, : len(axes)] = axes
            self.lengths[self.n] = len(axes)
        elif msgtype == TWIST:
            self.values[self.n] = _twist_values(msg)
        elif msgtype == TWIST_STAMPED:
            self.values[self.n] = _twist_values(msg.twist)
        else:  # ODOMETRY
            self.values[self.n] = _twist_values(msg.twist.twist)
        self.stamps[self.n] = t_ns
        self.n += 1

    def _grow(self, rows: int = 0, cols: int = 0) -> None:
        r, c = self.values.shape
        values = np.full((r + rows, c + cols), np.nan, dtype=np.float64)
        values[:r, :c] = self.values
        self.values = values
        if rows:
            self.stamps = np.concatenate([self.stamps, np.empty(rows, np.int64)])
            self.lengths = np.concatenate([self.lengths, np.zeros(rows, np.int64)])

    def frame(self) -> pd.DataFrame:
        """``stamp_ns``, ``class_index`` and the raw fields, sorted by stamp."""
        o = self.options
        n = self.n
        values = self.values[:n]
        raw: dict[str, npt.NDArray[Any]]
        if o.kind == "joy":
            need = max(o.linear_axis, o.angular_axis) + 1
            short = np.flatnonzero(self.lengths[:n] < need)
            if len(short):
                raise AisraError(
                    f"a joystick message on {o.topic_name} has {self.lengths[short[0]]} axes; "
                    f"axis {need - 1} was asked for (--joy-linear-axis/--joy-angular-axis)",
                    self.path,
                )
            classes = classify_joy(
                values if n else np.zeros((0, need)),
                linear_axis=o.linear_axis,
                angular_axis=o.angular_axis,
                deadzone=o.deadzone,
            )
            raw = {f"axis_{k}": values[:, k].astype(np.float32) for k in range(values.shape[1])}
        else:
            classes = classify_motion(
                values[:, 0],
                values[:, 5],
                linear_threshold=o.linear_threshold,
                angular_threshold=o.angular_threshold,
            )
            raw = {name: values[:, k] for k, name in enumerate(_TWIST_FIELDS)}
        df = pd.DataFrame({"stamp_ns": self.stamps[:n], "class_index": classes, **raw})
        return df.sort_values("stamp_ns", kind="stable", ignore_index=True)


def label_hint(connections: Iterable[Connection], kind: LabelKind) -> str | None:
    """The ``--labels`` options that would read a label topic this bag has, or None.

    For a bag without the topic ``kind`` expects: each other kind whose default topic, or else
    another topic, carries one of its types (``try --labels cmd_vel``).
    """
    by_topic = {c.topic: c.msgtype for c in connections}
    tries = []
    for other in LABEL_KINDS:
        if other == kind:
            continue
        topics = sorted(t for t, typ in by_topic.items() if typ in LABEL_TYPES[other])
        if not topics:
            continue
        if DEFAULT_TOPICS[other] in topics:
            tries.append(f"--labels {other}")
        else:
            tries.append(f"--labels {other} --{other.replace('_', '-')}-topic {topics[0]}")
    return f"try {' or '.join(tries)}" if tries else None
