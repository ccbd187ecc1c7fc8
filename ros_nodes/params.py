"""The node's parameters: names, defaults, and their checked form (no rclpy here).

:data:`TABLE` is the one list of the parameters (name, default, description, read-only or live,
range): the node declares from it, ``config/aisra.yaml`` lists every entry of :data:`DEFAULTS`
with the same value (a test checks it), and the simulator maps a ``ControlConfig`` onto it
(:func:`control_parameters`). Per-class velocity overrides are the optional, live parameters
``velocities.<class>`` (``[linear, angular]`` as doubles); unset, ``model.json``'s velocities
apply. :func:`read_settings` checks a set of values, at start-up and on every run-time set.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from aisra.clearance import (
    DEFAULT_CLEARANCE_DISTANCE,
    DEFAULT_CLEARANCE_HALF_WIDTH,
    DEFAULT_CLEARANCE_MEMORY,
    DEFAULT_CLEARANCE_TURN,
)
from aisra.control import DEFAULT_STOP_DISTANCE, DEFAULT_STOP_HALF_ANGLE, ControlConfig
from aisra.errors import AisraError
from aisra.front_blind import (
    DEFAULT_FRONT_BLIND_SCALE,
    DEFAULT_FRONT_BLIND_SCANS,
    DEFAULT_FRONT_BLIND_SHARE,
)
from aisra.labels import BURGER_MAX_ANGULAR, BURGER_MAX_LINEAR, CLASS_NAMES
from aisra.mounting import IDENTITY, Mounting, MountingError
from ros_nodes.adapt_params import check_adapt

ParamValue = bool | int | float | str | list[str] | list[float]

INT64_MAX = 2**63 - 1  # an IntegerRange bound for "no upper limit"


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: its default, what it means, whether it can change at run time, its range.

    ``limits`` (inclusive, ``(low, high)``, ints for an integer parameter) is only what
    ``ros2 param describe`` shows and what rclpy checks first; the rules are
    :func:`read_settings`' (and :meth:`ControlConfig.validate`'s), which never accept a value
    outside it (a test checks it). ``read_only`` parameters are fixed at start-up.
    """

    name: str
    default: ParamValue
    description: str
    read_only: bool = False
    limits: tuple[float, float] | None = None


TABLE: tuple[ParamSpec, ...] = (
    ParamSpec(
        "model_dir", "", "directory holding model.onnx and model.json (required)", read_only=True
    ),
    ParamSpec(
        "providers",
        ["CPUExecutionProvider"],
        "onnxruntime execution providers in order of preference",
        read_only=True,
    ),
    ParamSpec(
        "intra_op_threads",
        1,
        "onnxruntime intra-op threads (0: onnxruntime's default)",
        read_only=True,
        limits=(0, INT64_MAX),
    ),
    ParamSpec(
        "use_stamped",
        False,
        "publish geometry_msgs/TwistStamped (stamped with the scan's stamp)",
        read_only=True,
    ),
    ParamSpec("frame_id", "base_link", "frame_id of a TwistStamped", read_only=True),
    ParamSpec("linear_scale", 1.0, "factor on every class's linear velocity"),
    ParamSpec("angular_scale", 1.0, "factor on every class's angular velocity"),
    ParamSpec(
        "stop_distance",
        DEFAULT_STOP_DISTANCE,
        "m; a valid return nearer than this in the front sector stops forward motion "
        "(measured from the laser; from the base origin when laser_x/laser_y are set)",
        limits=(0.0, math.inf),
    ),
    ParamSpec(
        "stop_half_angle",
        DEFAULT_STOP_HALF_ANGLE,
        "rad; half-width of the front sector of the stop zone (0.5236 = 30°)",
        limits=(0.0, math.pi),
    ),
    ParamSpec(
        "scan_timeout",
        0.5,
        "s without a scan before the watchdog publishes a zero velocity",
        limits=(0.0, math.inf),
    ),
    ParamSpec(
        "forward_model_dir",
        "",
        "a forward model of the laser (aisra.forward): ride through scan dropouts on predicted "
        "scans ('' = off: the watchdog alone)",
        read_only=True,
    ),
    ParamSpec(
        "blind_horizon",
        1.0,
        "s; at most this much driving on predicted scans per dropout, then stop (hard bound)",
        read_only=True,
        limits=(0.0, 10.0),
    ),
    ParamSpec(
        "blind_speed_scale",
        0.5,
        "factor on both velocities while driving on predicted scans",
        read_only=True,
        limits=(0.0, 1.0),
    ),
    ParamSpec(
        "min_confidence",
        0.0,
        "below this top probability the node stops or holds",
        limits=(0.0, 1.0),
    ),
    ParamSpec("low_confidence", "stop", "'stop' or 'hold' (the last command) below min_confidence"),
    ParamSpec(
        "smoothing",
        1,
        "majority vote over the last N predictions (1: off)",
        limits=(1, INT64_MAX),
    ),
    ParamSpec(
        "max_linear",
        BURGER_MAX_LINEAR,
        "m/s; |linear| is clamped to this",
        limits=(0.0, math.inf),
    ),
    ParamSpec(
        "max_angular",
        BURGER_MAX_ANGULAR,
        "rad/s; |angular| is clamped to this",
        limits=(0.0, math.inf),
    ),
    ParamSpec(
        "front_blind",
        "free",
        "a mostly invalid stop sector: 'free' (drive on), 'slow' (scale forward speed by "
        "front_blind_scale) or 'stop' (no forward motion)",
    ),
    ParamSpec(
        "front_blind_share",
        DEFAULT_FRONT_BLIND_SHARE,
        "share of the stop sector's beams that must be invalid for the front to count as blind",
        limits=(0.0, 1.0),
    ),
    ParamSpec(
        "front_blind_scale",
        DEFAULT_FRONT_BLIND_SCALE,
        "front_blind 'slow': factor on forward speed while the front is blind",
        limits=(0.0, 1.0),
    ),
    ParamSpec(
        "front_blind_scans",
        DEFAULT_FRONT_BLIND_SCANS,
        "consecutive blind scans before front_blind acts",
        limits=(1, INT64_MAX),
    ),
    ParamSpec(
        "clearance_distance",
        DEFAULT_CLEARANCE_DISTANCE,
        "m of travel swept along the command: forward motion stops when the footprint would "
        "meet a valid return, current or remembered (0: off)",
        limits=(0.0, 1.0),
    ),
    ParamSpec(
        "clearance_half_width",
        DEFAULT_CLEARANCE_HALF_WIDTH,
        "m; the swept footprint's radius (the robot's plus a margin)",
        limits=(0.0, 0.5),
    ),
    ParamSpec(
        "clearance_memory",
        DEFAULT_CLEARANCE_MEMORY,
        "s a valid return is remembered for the clearance sweep, moved by the commands sent",
        limits=(0.0, 2.0),
    ),
    ParamSpec(
        "clearance_turn",
        DEFAULT_CLEARANCE_TURN,
        "rad/s; a blocked command that does not turn turns in place away from what blocks it "
        "(0: it stands)",
        limits=(0.0, 10.0),
    ),
    ParamSpec(
        "turn_hold",
        0,
        "scans after a turn on the spot within which a turn on the spot the other way is turned "
        "round (0: off)",
        limits=(0, INT64_MAX),
    ),
    ParamSpec(
        "start_enabled", True, "drive from start-up (else wait for ~/enable)", read_only=True
    ),
    ParamSpec(
        "diagnostics_period",
        1.0,
        "s between /diagnostics messages",
        read_only=True,
        limits=(0.0, math.inf),
    ),
    ParamSpec(
        "executor",
        "single",
        "rclpy executor: 'single' (SingleThreadedExecutor) or 'events' "
        "(rclpy.experimental.EventsExecutor: Jazzy's rclpy >= 7.1.4, Kilted)",
        read_only=True,
    ),
    ParamSpec(
        "base_frame",
        "base_link",
        "the robot's frame: model input and stop zone are in it (TF: base_frame -> scan frame)",
        read_only=True,
    ),
    ParamSpec(
        "use_tf",
        True,
        "take the laser's mounting from TF when tf2_ros can be imported (else laser_*)",
        read_only=True,
    ),
    ParamSpec(
        "laser_yaw",
        0.0,
        "rad; the laser's yaw in base_frame, CCW (1.5708: its 0 faces the robot's left)",
        read_only=True,
        limits=(-2.0 * math.pi, 2.0 * math.pi),
    ),
    ParamSpec(
        "laser_x",
        0.0,
        "m; the laser's offset ahead of the base origin (non-zero: returns reprojected)",
        read_only=True,
    ),
    ParamSpec(
        "laser_y",
        0.0,
        "m; the laser's offset to the left of the base origin (non-zero: returns reprojected)",
        read_only=True,
    ),
    ParamSpec(
        "laser_upside_down",
        False,
        "the laser is mounted upside down (its scan is mirrored)",
        read_only=True,
    ),
    # Teleop and learning from corrections (docs/node.md, "Learning from corrections").
    ParamSpec(
        "teleop_topic",
        "teleop_cmd_vel",
        "the person's Twist (TwistStamped with teleop_stamped) while they drive; '' = none",
        read_only=True,
    ),
    ParamSpec("teleop_stamped", False, "teleop_topic carries TwistStamped", read_only=True),
    ParamSpec(
        "joy_topic",
        "",
        "sensor_msgs/Joy topic (e.g. 'joy') for joystick teleop; '' = none",
        read_only=True,
    ),
    ParamSpec(
        "joy_deadman_button",
        0,
        "index of the Joy button that must be held while the person drives",
        limits=(0, INT64_MAX),
    ),
    ParamSpec(
        "joy_axis_linear", 1, "Joy axis for linear.x (1.0: max_linear)", limits=(0, INT64_MAX)
    ),
    ParamSpec(
        "joy_axis_angular", 0, "Joy axis for angular.z (1.0: max_angular)", limits=(0, INT64_MAX)
    ),
    ParamSpec(
        "teleop_timeout",
        0.5,
        "s after the person's last command that they still drive (the model is overridden)",
        limits=(0.0, math.inf),
    ),
    ParamSpec(
        "teleop_forward",
        True,
        "publish the person's command on cmd_vel (false: a twist_mux does; stay silent)",
    ),
    ParamSpec("teleop_stop_zone", True, "the stop zone also stops the person's forward motion"),
    ParamSpec("adapt", False, "learn the readout from the person's commands (RLS; ~/adapt)"),
    ParamSpec(
        "adapt_forgetting",
        0.999,
        "RLS forgetting factor λ; remembers about 1/(1-λ) corrections (1.0: never forgets)",
        limits=(0.0, 1.0),
    ),
    ParamSpec(
        "adapt_alpha",
        1.0,
        "RLS P0 = I/alpha: larger keeps the readout nearer the exported one",
        read_only=True,
        limits=(0.0, math.inf),
    ),
    ParamSpec("adapt_classes", "", "comma-separated classes that may be learned ('' = all)"),
    ParamSpec(
        "adapt_max_drift",
        1.0,
        "refuse updates taking |W - W_exported| / |W_exported| beyond this (.inf: no cap)",
        limits=(0.0, math.inf),
    ),
    ParamSpec(
        "adapt_save_dir",
        "",
        "where ~/save writes the adapted model ('' = <model_dir>-adapted-<UTC time>)",
    ),
)

PARAMS: dict[str, ParamSpec] = {p.name: p for p in TABLE}
DEFAULTS: dict[str, ParamValue] = {p.name: p.default for p in TABLE}
DESCRIPTIONS: dict[str, str] = {p.name: p.description for p in TABLE}

VELOCITY_PREFIX = "velocities."
# The values of the executor parameter: rclpy's SingleThreadedExecutor, its EventsExecutor.
EXECUTORS = ("single", "events")


def velocity_description(class_name: str) -> str:
    """The description of the (live, optional) parameter ``velocities.<class_name>``."""
    return f"[linear, angular] for class {class_name}, replacing model.json's"


def is_node_parameter(name: str) -> bool:
    """Whether ``name`` is one of the node's own parameters (the table or an override)."""
    return name in PARAMS or name.startswith(VELOCITY_PREFIX)


def live_parameters() -> list[str]:
    """The table's parameters that can change at run time (besides ``velocities.*``)."""
    return [p.name for p in TABLE if not p.read_only]


def control_parameters(config: ControlConfig) -> dict[str, ParamValue]:
    """The node parameters that give a controller ``config``: the table's ControlConfig fields
    (typed as the table's defaults) and one ``velocities.<class>`` per override.

    Raises :class:`AisraError` when ``config`` cannot be used."""
    config.validate()
    out: dict[str, ParamValue] = {}
    for f in fields(ControlConfig):
        spec = PARAMS.get(f.name)
        if spec is not None:
            out[f.name] = type(spec.default)(getattr(config, f.name))
    for name, (lin, ang) in config.velocities.items():
        out[VELOCITY_PREFIX + name] = [float(lin), float(ang)]
    return out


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
    executor: str  # one of EXECUTORS
    base_frame: str
    use_tf: bool
    control: ControlConfig
    mounting: Mounting = IDENTITY  # from laser_yaw, laser_x, laser_y, laser_upside_down
    teleop_topic: str = "teleop_cmd_vel"
    teleop_stamped: bool = False
    joy_topic: str = ""
    joy_deadman_button: int = 0
    joy_axis_linear: int = 1
    joy_axis_angular: int = 0
    teleop_timeout: float = 0.5
    teleop_forward: bool = True
    teleop_stop_zone: bool = True
    adapt: bool = False
    adapt_forgetting: float = 0.999
    adapt_alpha: float = 1.0
    adapt_classes: str = ""
    adapt_max_drift: float = 1.0
    adapt_save_dir: str = ""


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
    for name, high in (("blind_horizon", 10.0), ("blind_speed_scale", 1.0)):  # ride_through
        if not (math.isfinite(v[name]) and 0.0 <= v[name] <= high):
            raise AisraError(f"parameter {name} must be between 0 and {high:g}")
    if v["executor"] not in EXECUTORS:
        raise AisraError(
            f"parameter executor must be one of {', '.join(EXECUTORS)}, not {v['executor']!r}"
        )
    if v["intra_op_threads"] < 0:
        raise AisraError("parameter intra_op_threads must be ≥ 0")
    try:
        mounting = Mounting(
            float(v["laser_yaw"]), float(v["laser_x"]), float(v["laser_y"]), v["laser_upside_down"]
        ).check()
    except (MountingError, TypeError, ValueError) as e:
        raise AisraError(f"parameter {e}") from None
    if abs(mounting.yaw) > 2.0 * math.pi:
        raise AisraError("parameter laser_yaw is in radians, at most 2π either way")
    if not v["base_frame"]:
        raise AisraError("parameter base_frame must name the robot's frame (e.g. base_link)")
    control = ControlConfig(
        **{f.name: v[f.name] for f in fields(ControlConfig) if f.name in v},
        velocities=overrides,
    )
    try:
        control.validate()
    except AisraError as e:
        raise AisraError(f"parameter {e}") from None
    check_adapt(v)
    return NodeSettings(
        **{f.name: v[f.name] for f in fields(NodeSettings) if f.name in v},
        control=control,
        mounting=mounting,
    )
