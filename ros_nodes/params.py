"""The node's parameters: names, defaults, and their checked form (no rclpy here).

``config/aisra.yaml`` lists every entry of :data:`DEFAULTS` with the same value (a test checks
it). Per-class velocity overrides are the optional parameters ``velocities.<class>``
(``[linear, angular]`` as doubles); unset, ``model.json``'s velocities apply.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from aisra.control import DEFAULT_STOP_DISTANCE, DEFAULT_STOP_HALF_ANGLE, ControlConfig
from aisra.errors import AisraError
from aisra.labels import BURGER_MAX_ANGULAR, BURGER_MAX_LINEAR, CLASS_NAMES

ParamValue = bool | int | float | str | list[str] | list[float]

DEFAULTS: dict[str, ParamValue] = {
    "model_dir": "",
    "providers": ["CPUExecutionProvider"],
    "intra_op_threads": 1,
    "use_stamped": False,
    "frame_id": "base_link",
    "linear_scale": 1.0,
    "angular_scale": 1.0,
    "stop_distance": DEFAULT_STOP_DISTANCE,
    "stop_half_angle": DEFAULT_STOP_HALF_ANGLE,
    "scan_timeout": 0.5,
    "min_confidence": 0.0,
    "low_confidence": "stop",
    "smoothing": 1,
    "max_linear": BURGER_MAX_LINEAR,
    "max_angular": BURGER_MAX_ANGULAR,
    "start_enabled": True,
    "diagnostics_period": 1.0,
}

DESCRIPTIONS: dict[str, str] = {
    "model_dir": "directory holding model.onnx and model.json (required)",
    "providers": "onnxruntime execution providers in order of preference",
    "intra_op_threads": "onnxruntime intra-op threads (0: onnxruntime's default)",
    "use_stamped": "publish geometry_msgs/TwistStamped (stamped with the scan's stamp)",
    "frame_id": "frame_id of a TwistStamped",
    "linear_scale": "factor on every class's linear velocity",
    "angular_scale": "factor on every class's angular velocity",
    "stop_distance": "m; a valid return nearer than this in the front sector stops forward motion",
    "stop_half_angle": "rad; half-width of the front sector of the stop zone (0.5236 = 30°)",
    "scan_timeout": "s without a scan before the watchdog publishes a zero velocity",
    "min_confidence": "below this top probability the node stops or holds",
    "low_confidence": "'stop' or 'hold' (the last command) below min_confidence",
    "smoothing": "majority vote over the last N predictions (1: off)",
    "max_linear": "m/s; |linear| is clamped to this",
    "max_angular": "rad/s; |angular| is clamped to this",
    "start_enabled": "drive from start-up (else wait for ~/enable)",
    "diagnostics_period": "s between /diagnostics messages",
}

VELOCITY_PREFIX = "velocities."


@dataclass(frozen=True)
class NodeSettings:
    """Every parameter, checked."""

    model_dir: str
    providers: tuple[str, ...]
    intra_op_threads: int
    use_stamped: bool
    frame_id: str
    scan_timeout: float
    start_enabled: bool
    diagnostics_period: float
    control: ControlConfig


def read_settings(
    get: Callable[[str], Any], velocities: Mapping[str, Any] | None = None
) -> NodeSettings:
    """Settings from ``get(name)`` (a parameter's value) and the ``velocities.*`` overrides.

    Raises :class:`AisraError` naming the first bad parameter.
    """
    v = {name: get(name) for name in DEFAULTS}
    v["providers"] = tuple(v["providers"])
    if not v["model_dir"]:
        raise AisraError("parameter model_dir is not set (the directory of model.onnx)")
    overrides: dict[str, tuple[float, float]] = {}
    for name, value in (velocities or {}).items():
        if name not in CLASS_NAMES:
            raise AisraError(f"parameter {VELOCITY_PREFIX}{name}: {name!r} is not a drive class")
        pair = list(value)
        if len(pair) != 2:
            raise AisraError(f"parameter {VELOCITY_PREFIX}{name} must be [linear, angular]")
        overrides[name] = (float(pair[0]), float(pair[1]))
    for name in ("scan_timeout", "diagnostics_period"):
        if not (math.isfinite(v[name]) and v[name] > 0.0):
            raise AisraError(f"parameter {name} must be a positive number of seconds")
    if v["intra_op_threads"] < 0:
        raise AisraError("parameter intra_op_threads must be ≥ 0")
    control = ControlConfig(
        **{f.name: v[f.name] for f in fields(ControlConfig) if f.name in v},
        velocities=overrides,
    )
    try:
        control.validate()
    except AisraError as e:
        raise AisraError(f"parameter {e}") from None
    return NodeSettings(
        **{f.name: v[f.name] for f in fields(NodeSettings) if f.name in v},
        control=control,
    )
