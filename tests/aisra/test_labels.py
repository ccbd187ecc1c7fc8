from __future__ import annotations

import numpy as np
import pytest

from aisra.errors import AisraError
from aisra.labels import (
    BURGER_MAX_ANGULAR,
    BURGER_MAX_LINEAR,
    CLASS_NAMES,
    DEFAULT_VELOCITIES,
    classify_joy,
    classify_motion,
    parse_classes,
)


@pytest.mark.parametrize(
    ("linear", "angular", "name"),
    [
        (0.2, 0.0, "forward"),
        (-0.2, 0.0, "backward"),
        (0.0, 1.0, "left"),
        (0.0, -1.0, "right"),
        (0.2, 0.5, "forward_left"),
        (0.2, -0.5, "forward_right"),
        (-0.2, 0.5, "backward_left"),
        (-0.2, -0.5, "backward_right"),
        (0.0, 0.0, "stop"),
        (0.019, 0.099, "stop"),  # within the thresholds
        (0.021, -0.101, "forward_right"),
        (float("nan"), float("nan"), "stop"),
    ],
)
def test_classify_motion(linear, angular, name):
    assert CLASS_NAMES[int(classify_motion([linear], [angular])[0])] == name


def test_classify_joy_uses_teleop_twist_joy_axes_and_deadzone():
    axes = np.zeros((4, 6))
    axes[0, 1] = 1.0  # stick up
    axes[1, 0] = 1.0  # stick left
    axes[2, [0, 1]] = [-0.5, -0.8]
    axes[3, [0, 1]] = [0.09, 0.05]  # inside the 0.1 deadzone
    got = [CLASS_NAMES[i] for i in classify_joy(axes)]
    assert got == ["forward", "left", "backward_right", "stop"]
    swapped = [CLASS_NAMES[i] for i in classify_joy(axes, linear_axis=0, angular_axis=1)]
    assert swapped == ["left", "forward", "backward_right", "stop"]


def test_classify_joy_needs_the_axes():
    with pytest.raises(AisraError, match="axis 4"):
        classify_joy(np.zeros((2, 3)), linear_axis=4)


def test_parse_classes_orders_and_rejects():
    assert parse_classes("right, forward,left") == ("forward", "left", "right")
    with pytest.raises(AisraError, match="unknown class upward"):
        parse_classes("forward,upward")
    with pytest.raises(AisraError):
        parse_classes(" , ")


def test_default_velocities_are_within_burger_limits_and_agree_with_their_class():
    for name in CLASS_NAMES:
        lin, ang = DEFAULT_VELOCITIES[name]
        assert abs(lin) <= BURGER_MAX_LINEAR and abs(ang) <= BURGER_MAX_ANGULAR
        assert CLASS_NAMES[int(classify_motion([lin], [ang])[0])] == name
