"""The drive classes: how a command becomes a class, and the velocity each class stands for.

Nine classes as in the source study. A command is classified by the signs of its linear and
angular parts against thresholds (REP 103: +x forward, +z counter-clockwise, i.e. to the left).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import numpy.typing as npt

from aisra.errors import AisraError

CLASS_NAMES: tuple[str, ...] = (
    "forward",
    "backward",
    "left",
    "right",
    "forward_left",
    "forward_right",
    "backward_left",
    "backward_right",
    "stop",
)
CLASS_INDEX = {name: i for i, name in enumerate(CLASS_NAMES)}

# Class index by (sign of linear, sign of angular), each sign in {-1, 0, +1}.
_BY_SIGNS = np.array(
    [
        # angular: right(-1), none(0), left(+1)
        [CLASS_INDEX["backward_right"], CLASS_INDEX["backward"], CLASS_INDEX["backward_left"]],
        [CLASS_INDEX["right"], CLASS_INDEX["stop"], CLASS_INDEX["left"]],
        [CLASS_INDEX["forward_right"], CLASS_INDEX["forward"], CLASS_INDEX["forward_left"]],
    ],
    dtype=np.int64,
)

# TurtleBot3 Burger limits.
BURGER_MAX_LINEAR = 0.22  # m/s
BURGER_MAX_ANGULAR = 2.84  # rad/s

# The command each class stands for when a model drives: (linear m/s, angular rad/s).
DEFAULT_VELOCITIES: dict[str, tuple[float, float]] = {
    "forward": (0.15, 0.0),
    "backward": (-0.10, 0.0),
    "left": (0.0, 1.0),
    "right": (0.0, -1.0),
    "forward_left": (0.10, 0.8),
    "forward_right": (0.10, -0.8),
    "backward_left": (-0.08, 0.8),
    "backward_right": (-0.08, -0.8),
    "stop": (0.0, 0.0),
}

DEFAULT_LINEAR_THRESHOLD = 0.02  # m/s
DEFAULT_ANGULAR_THRESHOLD = 0.1  # rad/s
DEFAULT_DEADZONE = 0.1
DEFAULT_JOY_LINEAR_AXIS = 1  # teleop_twist_joy's defaults
DEFAULT_JOY_ANGULAR_AXIS = 0


def _signs(values: npt.ArrayLike, threshold: float) -> npt.NDArray[np.int64]:
    v = np.asarray(values, dtype=np.float64)
    return (v > threshold).astype(np.int64) - (v < -threshold).astype(np.int64)


def classify_motion(
    linear: npt.ArrayLike,
    angular: npt.ArrayLike,
    *,
    linear_threshold: float = DEFAULT_LINEAR_THRESHOLD,
    angular_threshold: float = DEFAULT_ANGULAR_THRESHOLD,
) -> npt.NDArray[np.int64]:
    """Class index of each (linear, angular) command; values within ±threshold count as zero.

    NaN counts as zero in both parts (a stop), so a garbled command never becomes a motion.
    """
    lin = _signs(linear, linear_threshold)
    ang = _signs(angular, angular_threshold)
    return _BY_SIGNS[lin + 1, ang + 1]


def classify_joy(
    axes: npt.ArrayLike,
    *,
    linear_axis: int = DEFAULT_JOY_LINEAR_AXIS,
    angular_axis: int = DEFAULT_JOY_ANGULAR_AXIS,
    deadzone: float = DEFAULT_DEADZONE,
) -> npt.NDArray[np.int64]:
    """Class index of each row of joystick axes (shape ``(n, n_axes)``), as teleop_twist_joy."""
    a = np.asarray(axes, dtype=np.float64)
    if a.ndim != 2:
        raise AisraError(f"joystick axes must be a 2-D array, got shape {a.shape}")
    need = max(linear_axis, angular_axis) + 1
    if a.shape[1] < need:
        raise AisraError(f"joystick messages have {a.shape[1]} axes; axis {need - 1} was asked for")
    return classify_motion(
        a[:, linear_axis], a[:, angular_axis], linear_threshold=deadzone, angular_threshold=deadzone
    )


def parse_classes(spec: str | Iterable[str]) -> tuple[str, ...]:
    """Check a class subset (``"forward,left,right"`` or names) and put it in canonical order."""
    names = [s.strip() for s in spec.split(",")] if isinstance(spec, str) else list(spec)
    names = [n for n in names if n]
    unknown = [n for n in names if n not in CLASS_INDEX]
    if unknown:
        raise AisraError(
            f"unknown class {', '.join(unknown)}; the classes are {', '.join(CLASS_NAMES)}"
        )
    if not names:
        raise AisraError("the class list is empty")
    return tuple(n for n in CLASS_NAMES if n in set(names))


def order_classes(names: Sequence[str]) -> tuple[str, ...]:
    """The classes present, in canonical order (the order of a model's outputs)."""
    return parse_classes(sorted(set(names)))
