"""Label sources: joystick, velocity command or odometry messages to drive classes."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import pandas as pd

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
    """Gathers one bag's label messages; :meth:`frame` classifies them all at once."""

    def __init__(self, options: LabelOptions, path: Path | str) -> None:
        self.options = options
        self.path = path
        self.stamps: list[int] = []
        self.rows: list[Any] = []

    def add(self, t_ns: int, msg: Any, msgtype: str) -> None:
        self.stamps.append(t_ns)
        if msgtype == JOY:
            self.rows.append(np.asarray(msg.axes, dtype=np.float32))
        elif msgtype == TWIST:
            self.rows.append(_twist_values(msg))
        elif msgtype == TWIST_STAMPED:
            self.rows.append(_twist_values(msg.twist))
        else:  # ODOMETRY
            self.rows.append(_twist_values(msg.twist.twist))

    def frame(self) -> pd.DataFrame:
        """``stamp_ns``, ``class_index`` and the raw fields, sorted by stamp."""
        o = self.options
        stamps = np.asarray(self.stamps, dtype=np.int64)
        raw: dict[str, npt.NDArray[Any]]
        if o.kind == "joy":
            width = max((len(a) for a in self.rows), default=0)
            need = max(o.linear_axis, o.angular_axis) + 1
            short = next((i for i, a in enumerate(self.rows) if len(a) < need), None)
            if short is not None:
                raise AisraError(
                    f"a joystick message on {o.topic_name} has {len(self.rows[short])} axes; "
                    f"axis {need - 1} was asked for (--joy-linear-axis/--joy-angular-axis)",
                    self.path,
                )
            axes = np.full((len(self.rows), width), np.nan, dtype=np.float32)
            for i, a in enumerate(self.rows):
                axes[i, : len(a)] = a
            classes = classify_joy(
                axes if len(axes) else np.zeros((0, need)),
                linear_axis=o.linear_axis,
                angular_axis=o.angular_axis,
                deadzone=o.deadzone,
            )
            raw = {f"axis_{k}": axes[:, k] for k in range(width)}
        else:
            values = np.asarray(self.rows, dtype=np.float64).reshape(-1, len(_TWIST_FIELDS))
            classes = classify_motion(
                values[:, 0],
                values[:, 5],
                linear_threshold=o.linear_threshold,
                angular_threshold=o.angular_threshold,
            )
            raw = {name: values[:, k] for k, name in enumerate(_TWIST_FIELDS)}
        df = pd.DataFrame({"stamp_ns": stamps, "class_index": classes, **raw})
        return df.sort_values("stamp_ns", kind="stable", ignore_index=True)
