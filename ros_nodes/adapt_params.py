"""The checks of the node's teleop and adaptation parameters (no rclpy; see ros_nodes.params)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from aisra.errors import AisraError
from aisra.labels import CLASS_NAMES


def learnable_classes(text: str) -> tuple[str, ...]:
    """``adapt_classes``: comma-separated class names; empty: every class of the model."""
    names = tuple(c.strip() for c in text.split(",") if c.strip())
    bad = [c for c in names if c not in CLASS_NAMES]
    if bad:
        raise AisraError(f"parameter adapt_classes: {', '.join(bad)} not drive classes")
    return names


def check_adapt(v: Mapping[str, Any]) -> None:
    """Raise AisraError naming the first bad teleop/adaptation parameter in ``v``."""
    if not (0.0 < v["adapt_forgetting"] <= 1.0):
        raise AisraError("parameter adapt_forgetting (λ) must be in (0, 1]")
    if not (math.isfinite(v["adapt_alpha"]) and v["adapt_alpha"] > 0.0):
        raise AisraError("parameter adapt_alpha must be a positive number")
    if not (v["adapt_max_drift"] > 0.0):
        raise AisraError("parameter adapt_max_drift must be positive (.inf: no cap)")
    if not (math.isfinite(v["teleop_timeout"]) and v["teleop_timeout"] > 0.0):
        raise AisraError("parameter teleop_timeout must be a positive number of seconds")
    for name in ("joy_deadman_button", "joy_axis_linear", "joy_axis_angular"):
        if v[name] < 0:
            raise AisraError(f"parameter {name} must be an index ≥ 0")
    learnable_classes(v["adapt_classes"])
