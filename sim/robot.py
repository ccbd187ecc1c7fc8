"""A differential-drive robot with a TurtleBot3 Burger's footprint and limits."""

from __future__ import annotations

import math
from dataclasses import dataclass

from aisra.labels import BURGER_MAX_ANGULAR, BURGER_MAX_LINEAR


@dataclass(frozen=True)
class RobotConfig:
    radius: float = 0.105  # m, the Burger's footprint as a disc
    max_linear: float = BURGER_MAX_LINEAR  # m/s
    max_angular: float = BURGER_MAX_ANGULAR  # rad/s
    dt: float = 0.02  # s, the fixed integration step (50 Hz)


@dataclass
class Pose:
    x: float
    y: float
    yaw: float


def clip_command(linear: float, angular: float, config: RobotConfig) -> tuple[float, float]:
    """The command the motors can follow: each part clipped to the robot's limits (NaN → 0)."""
    lin = 0.0 if not math.isfinite(linear) else linear
    ang = 0.0 if not math.isfinite(angular) else angular
    lin = max(-config.max_linear, min(config.max_linear, lin))
    ang = max(-config.max_angular, min(config.max_angular, ang))
    return lin, ang


def integrate(pose: Pose, linear: float, angular: float, dt: float) -> Pose:
    """Exact unicycle motion for ``dt`` at constant ``linear`` and ``angular`` velocity."""
    yaw = pose.yaw
    if abs(angular) < 1e-9:
        x = pose.x + linear * dt * math.cos(yaw)
        y = pose.y + linear * dt * math.sin(yaw)
    else:
        r = linear / angular
        x = pose.x + r * (math.sin(yaw + angular * dt) - math.sin(yaw))
        y = pose.y - r * (math.cos(yaw + angular * dt) - math.cos(yaw))
    new_yaw = math.atan2(math.sin(yaw + angular * dt), math.cos(yaw + angular * dt))
    return Pose(x, y, new_yaw)
