"""The one settings schema: every setting of the node, the simulator and the benchmark.

:class:`Settings` is a plain frozen dataclass. Each field carries, in its metadata
(:class:`Meta`, read with :func:`schema`), its doc, unit, range, choices and whether it is live
(changeable while the node runs) or read-only (fixed at start-up). From it come:

- the node's parameters: names, defaults, descriptors and their checks
  (``ros_nodes.params``, :meth:`Settings.from_values`, :meth:`Settings.validate`);
- the shipped parameter file ``ros_nodes/config/aisra.yaml`` (:func:`params_yaml`; a test
  checks that the file in the repository is what it gives);
- the parameter table of ``docs/reference/parameters.md`` (:func:`markdown_table`, checked likewise);
- the options of the desktop tools that drive a model (``sim.settings_cli``), each of which also
  reads the node's own ``ros__parameters`` YAML with ``--params-file``.

``scripts/generate_settings.py`` writes the two files. A new setting is one field here, the stage
of :mod:`aisra.control` that reads it, and their tests.

Per-class velocity overrides are :attr:`Settings.velocities` (node parameters
``velocities.<class>``: ``[linear, angular]``); unset, ``model.json``'s velocities apply.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

from aisra.errors import AisraError
from aisra.labels import BURGER_MAX_ANGULAR, BURGER_MAX_LINEAR, CLASS_NAMES
from aisra.mounting import Mounting, MountingError

ParamValue = bool | int | float | str | list[str] | list[float]

VELOCITY_PREFIX = "velocities."
NODE_NAME = "aisra_inference"


@dataclass(frozen=True)
class Meta:
    """What the schema knows of one setting besides its name, type and default.

    ``low``/``high`` bound it (inclusive unless ``low_open``/``high_open``); a float is finite
    unless ``infinite`` (then ``.inf`` is allowed at the top). ``choices`` lists a string's
    values. ``group`` orders the table and the YAML.
    """

    doc: str
    unit: str = ""
    live: bool = True
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    infinite: bool = False
    choices: tuple[str, ...] = ()
    group: str = ""


def setting(default: Any, doc: str, **meta: Any) -> Any:
    """A field of :class:`Settings` with its :class:`Meta`."""
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata={"aisra": Meta(doc, **meta)})
    return field(default=default, metadata={"aisra": Meta(doc, **meta)})


MODEL, SAFETY, BEHAVIOUR, VELOCITY, NODE, MOUNTING, RIDE, TELEOP, ADAPT = (
    "model",
    "safety",
    "behaviour",
    "velocity",
    "node",
    "mounting",
    "ride-through",
    "teleop",
    "adapt",
)
RO = {"live": False}


@dataclass(frozen=True)
class Settings:
    """Every setting, with its default. Distances in m, angles in rad, speeds in m/s, rad/s."""

    # -- the model and how it runs ----------------------------------------------------------
    model_dir: str = setting(
        "", "directory holding model.onnx and model.json (required)", **RO, group=MODEL
    )
    providers: list[str] = setting(
        ["CPUExecutionProvider"],
        "onnxruntime execution providers in order of preference",
        **RO,
        group=MODEL,
    )
    intra_op_threads: int = setting(
        1, "onnxruntime intra-op threads (0: onnxruntime's default)", **RO, low=0, group=MODEL
    )
    # -- the safety monitor: the last stage for every command -------------------------------
    stop_distance: float = setting(
        0.20,
        "a valid return nearer than this in the front sector stops forward motion (measured from the laser; from the base origin when laser_x/laser_y are set)",
        unit="m",
        low=0.0,
        group=SAFETY,
    )
    stop_half_angle: float = setting(
        math.radians(30.0),
        "half-width of the front sector of the stop zone (0.5236 = 30°)",
        unit="rad",
        low=0.0,
        high=math.pi,
        group=SAFETY,
    )
    rear_stop_distance: float = setting(
        0.20,
        "a valid return nearer than this in the rear sector stops backward motion (0: no rear check)",
        unit="m",
        low=0.0,
        group=SAFETY,
    )
    rear_half_angle: float = setting(
        math.radians(30.0),
        "half-width of the rear sector, around straight behind",
        unit="rad",
        low=0.0,
        high=math.pi,
        group=SAFETY,
    )
    front_blind: str = setting(
        "free",
        "a mostly invalid stop sector: 'free' (drive on), 'slow' (scale forward speed by front_blind_scale) or 'stop' (no forward motion)",
        choices=("free", "slow", "stop"),
        group=SAFETY,
    )
    front_blind_share: float = setting(
        0.8,
        "share of the stop sector's beams that must be invalid for the front to count as blind",
        low=0.0,
        high=1.0,
        low_open=True,
        group=SAFETY,
    )
    front_blind_scale: float = setting(
        0.5,
        "front_blind 'slow': factor on forward speed while the front is blind",
        low=0.0,
        high=1.0,
        group=SAFETY,
    )
    front_blind_scans: int = setting(
        1, "consecutive blind scans before front_blind acts", low=1, group=SAFETY
    )
    clearance_distance: float = setting(
        0.1,
        "travel swept along the command: forward motion stops when the footprint would meet a valid return, current or remembered (0: off)",
        unit="m",
        low=0.0,
        high=1.0,
        group=SAFETY,
    )
    clearance_half_width: float = setting(
        0.14,
        "the swept footprint's radius (the robot's plus a margin: a Burger's 0.105 m + 0.035 m)",
        unit="m",
        low=0.0,
        high=0.5,
        group=SAFETY,
    )
    clearance_memory: float = setting(
        0.4,
        "how long a valid return is remembered for the clearance sweep, moved by the commands sent",
        unit="s",
        low=0.0,
        high=2.0,
        group=SAFETY,
    )
    clearance_turn: float = setting(
        1.0,
        "a command the clearance check or the stop zone blocks that does not turn turns in place away from what blocks it (0: it stands)",
        unit="rad/s",
        low=0.0,
        high=10.0,
        group=SAFETY,
    )
    approach_time: float = setting(
        1.0,
        "time ahead the clearance check also looks at returns that move between scans (walkers), each where it will be (0: off)",
        unit="s",
        low=0.0,
        high=5.0,
        group=SAFETY,
    )
    max_linear: float = setting(
        BURGER_MAX_LINEAR, "|linear| is clamped to this", unit="m/s", low=0.0, group=SAFETY
    )
    max_angular: float = setting(
        BURGER_MAX_ANGULAR, "|angular| is clamped to this", unit="rad/s", low=0.0, group=SAFETY
    )
    # -- the behaviour filters: the policy's command before the safety monitor ---------------
    min_confidence: float = setting(
        0.0,
        "below this top probability the node stops or repeats its last command",
        low=0.0,
        high=1.0,
        group=BEHAVIOUR,
    )
    low_confidence: str = setting(
        "stop",
        "below min_confidence: 'stop', or 'last' (repeat the last command)",
        choices=("stop", "last"),
        group=BEHAVIOUR,
    )
    smoothing: int = setting(
        1, "majority vote over the last N predictions (1: off)", low=1, group=BEHAVIOUR
    )
    turn_hold: int = setting(
        5,
        "scans after a turn on the spot within which a turn on the spot the other way is turned round (0: off)",
        unit="scans",
        low=0,
        group=BEHAVIOUR,
    )
    recovery_scans: int = setting(
        40,
        "scans in fewer than a fifth of which the robot went forward, after which it turns to the most open heading and drives on (0: off)",
        unit="scans",
        low=0,
        group=BEHAVIOUR,
    )
    # -- the class velocities ---------------------------------------------------------------
    linear_scale: float = setting(1.0, "factor on every class's linear velocity", group=VELOCITY)
    angular_scale: float = setting(1.0, "factor on every class's angular velocity", group=VELOCITY)
    velocities: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    # -- the node ---------------------------------------------------------------------------
    use_stamped: bool = setting(
        False,
        "publish geometry_msgs/TwistStamped (stamped with the scan's stamp)",
        **RO,
        group=NODE,
    )
    frame_id: str = setting("base_link", "frame_id of a TwistStamped", **RO, group=NODE)
    scan_timeout: float = setting(
        0.5,
        "without a scan for this long the watchdog publishes a zero velocity",
        unit="s",
        low=0.0,
        low_open=True,
        group=NODE,
    )
    start_enabled: bool = setting(
        True, "drive from start-up (else wait for ~/enable)", **RO, group=NODE
    )
    diagnostics_period: float = setting(
        1.0, "between /diagnostics messages", unit="s", **RO, low=0.0, low_open=True, group=NODE
    )
    executor: str = setting(
        "single",
        "rclpy executor: 'single' (SingleThreadedExecutor) or 'events' (rclpy.experimental.EventsExecutor: Jazzy's rclpy >= 7.1.4, Kilted)",
        **RO,
        choices=("single", "events"),
        group=NODE,
    )
    markers_rate: float = setting(
        5.0,
        "~/markers (visualization_msgs/MarkerArray for RViz: stop sector, swept footprint, remembered returns, rear sector, class) at most this often, by scan stamp, while subscribed (0: off)",
        unit="Hz",
        low=0.0,
        high=100.0,
        group=NODE,
    )
    # -- where the laser is -----------------------------------------------------------------
    base_frame: str = setting(
        "base_link",
        "the robot's frame: model input and stop zone are in it (TF: base_frame -> scan frame)",
        **RO,
        group=MOUNTING,
    )
    use_tf: bool = setting(
        True,
        "take the laser's mounting from TF when tf2_ros can be imported (else laser_*)",
        **RO,
        group=MOUNTING,
    )
    laser_yaw: float = setting(
        0.0,
        "the laser's yaw in base_frame, CCW (1.5708: its 0 faces the robot's left)",
        unit="rad",
        **RO,
        low=-2.0 * math.pi,
        high=2.0 * math.pi,
        group=MOUNTING,
    )
    laser_x: float = setting(
        0.0,
        "the laser's offset ahead of the base origin (non-zero: returns reprojected)",
        unit="m",
        **RO,
        group=MOUNTING,
    )
    laser_y: float = setting(
        0.0,
        "the laser's offset to the left of the base origin (non-zero: returns reprojected)",
        unit="m",
        **RO,
        group=MOUNTING,
    )
    laser_upside_down: bool = setting(
        False, "the laser is mounted upside down (its scan is mirrored)", **RO, group=MOUNTING
    )
    # -- riding through a laser dropout on predicted scans (aisra.forward) ------------------
    forward_model: str = setting(
        "off",
        "ride through scan dropouts on predicted scans: 'off' (the watchdog alone) or 'rigid' (the last scan moved by the commands sent; beams from model.json, range_max from the scans, the scan period measured from them)",
        **RO,
        choices=("off", "rigid"),
        group=RIDE,
    )
    ride_through_horizon: float = setting(
        1.0,
        "at most this much driving on predicted scans per dropout, then stop (hard bound)",
        unit="s",
        **RO,
        low=0.0,
        high=10.0,
        group=RIDE,
    )
    ride_through_speed_scale: float = setting(
        0.5,
        "factor on both velocities while driving on predicted scans",
        **RO,
        low=0.0,
        high=1.0,
        group=RIDE,
    )
    # -- the person's commands --------------------------------------------------------------
    teleop_topic: str = setting(
        "teleop_cmd_vel",
        "the person's Twist (TwistStamped with teleop_stamped) while they drive; '' = none",
        **RO,
        group=TELEOP,
    )
    teleop_stamped: bool = setting(False, "teleop_topic carries TwistStamped", **RO, group=TELEOP)
    joy_topic: str = setting(
        "", "sensor_msgs/Joy topic (e.g. 'joy') for joystick teleop; '' = none", **RO, group=TELEOP
    )
    joy_deadman_button: int = setting(
        0, "index of the Joy button that must be held while the person drives", low=0, group=TELEOP
    )
    joy_axis_linear: int = setting(
        1, "Joy axis for linear.x (1.0: max_linear)", low=0, group=TELEOP
    )
    joy_axis_angular: int = setting(
        0, "Joy axis for angular.z (1.0: max_angular)", low=0, group=TELEOP
    )
    teleop_timeout: float = setting(
        0.5,
        "after the person's last command they still drive (the model is overridden)",
        unit="s",
        low=0.0,
        low_open=True,
        group=TELEOP,
    )
    teleop_forward: bool = setting(
        True,
        "publish the person's command on cmd_vel (false: a twist_mux does; stay silent)",
        group=TELEOP,
    )
    # -- learning from the person's commands (aisra.adaptive_policy) --------------------------------
    adapt: bool = setting(
        False, "learn the readout from the person's commands (RLS; ~/adapt)", group=ADAPT
    )
    adapt_forgetting: float = setting(
        1.0,
        "RLS forgetting factor λ; remembers about 1/(1-λ) corrections (1.0: never forgets)",
        low=0.0,
        high=1.0,
        low_open=True,
        group=ADAPT,
    )
    adapt_alpha: float = setting(
        1.0,
        "RLS P0 = I/alpha: larger keeps the readout nearer the exported one",
        **RO,
        low=0.0,
        low_open=True,
        group=ADAPT,
    )
    adapt_classes: str = setting(
        "", "comma-separated classes that may be learned ('' = all)", group=ADAPT
    )
    adapt_max_drift: float = setting(
        1.0,
        "refuse updates taking the drift beyond this: |R(W - W_exported)| / |R W_exported| on the rehearsal scans R, else |W - W_exported| / |W_exported| (.inf: no cap)",
        low=0.0,
        low_open=True,
        infinite=True,
        group=ADAPT,
    )
    adapt_replay: int = setting(
        1,
        "rehearsal scans (rehearsal.npz beside the model) replayed into RLS per correction, their targets the exported readout's (0: none)",
        **RO,
        low=0,
        group=ADAPT,
    )
    adapt_accept_every: int = setting(
        0,
        "corrections per acceptance test: the block is undone unless it explains them better and keeps the rehearsal scans' classes within adapt_tolerance (0: keep every update)",
        **RO,
        low=0,
        group=ADAPT,
    )
    adapt_tolerance: float = setting(
        0.02,
        "share of the rehearsal scans whose exported class one accepted block may change",
        **RO,
        low=0.0,
        high=1.0,
        group=ADAPT,
    )
    adapt_save_dir: str = setting("", "where ~/save writes the adapted model ('' = <model_dir>-adapted-<UTC time>)", group=ADAPT)  # fmt: skip

    # -- reading and checking ---------------------------------------------------------------

    def validate(self) -> Settings:
        """``self``, or :class:`AisraError` naming the first setting that cannot be used."""
        for f in schema():
            check_value(f.name, getattr(self, f.name))
        for name, v in self.velocities.items():
            if name not in CLASS_NAMES:
                raise AisraError(
                    f"{VELOCITY_PREFIX}{name}: {name!r} is not a drive class; the classes are "
                    f"{', '.join(CLASS_NAMES)}"
                )
            pair = tuple(v)
            if len(pair) != 2 or not all(_number(x) and math.isfinite(x) for x in pair):
                raise AisraError(f"{VELOCITY_PREFIX}{name} must be [linear, angular], got {v!r}")
        if not self.base_frame:
            raise AisraError("base_frame must name the robot's frame (e.g. base_link)")
        self.mounting()
        learnable_classes(self.adapt_classes)
        return self

    def mounting(self) -> Mounting:
        """The laser's mounting from ``laser_*`` (checked)."""
        try:
            return Mounting(
                float(self.laser_yaw), float(self.laser_x), float(self.laser_y),
                bool(self.laser_upside_down),
            ).check()  # fmt: skip
        except (MountingError, TypeError, ValueError) as e:
            raise AisraError(str(e)) from None

    @classmethod
    def from_values(
        cls, get: Callable[[str], Any], velocities: Mapping[str, Any] | None = None
    ) -> Settings:
        """Settings from ``get(name)`` for every field (a node parameter's value) and the
        ``velocities.<class>`` overrides, checked; :class:`AisraError` names the first bad one."""
        values: dict[str, Any] = {}
        for f in schema():
            v = get(f.name)
            values[f.name] = list(v) if isinstance(f.default, list) else v
        overrides = {
            name: _velocity_pair(VELOCITY_PREFIX + name, value)
            for name, value in (velocities or {}).items()
        }
        return cls(**values, velocities=overrides).validate()

    def with_values(self, values: Mapping[str, Any]) -> Settings:
        """A copy with ``values`` (setting name → value, ``velocities.<class>`` too), checked."""
        known = {f.name: f for f in schema()}
        plain: dict[str, Any] = {}
        velocities = dict(self.velocities)
        for name, value in values.items():
            if name.startswith(VELOCITY_PREFIX):
                velocities[name[len(VELOCITY_PREFIX) :]] = _velocity_pair(name, value)
            elif name in known:
                plain[name] = coerce(known[name], value)
            else:
                raise AisraError(f"{name!r} is not a setting (see docs/reference/parameters.md)")
        return replace(self, **plain, velocities=velocities).validate()

    def parameters(self) -> dict[str, ParamValue]:
        """Every setting as a node parameter (``velocities.<class>`` for each override)."""
        out: dict[str, ParamValue] = {f.name: _plain(getattr(self, f.name)) for f in schema()}
        for name, (lin, ang) in self.velocities.items():
            out[VELOCITY_PREFIX + name] = [float(lin), float(ang)]
        return out

    def changed(self) -> dict[str, ParamValue]:
        """The settings that differ from the defaults, as node parameters."""
        default = Settings().parameters()
        return {k: v for k, v in self.parameters().items() if default.get(k) != v}


@dataclass(frozen=True)
class SettingField:
    """One setting of the schema: its name, Python type, default and :class:`Meta`."""

    name: str
    type: type
    default: ParamValue
    meta: Meta


_TYPES = {"str": str, "int": int, "float": float, "bool": bool, "list[str]": list}


@functools.cache
def schema() -> tuple[SettingField, ...]:
    """Every setting of :class:`Settings` but ``velocities``, in the order written."""
    defaults = Settings()
    return tuple(
        SettingField(f.name, _TYPES[str(f.type)], getattr(defaults, f.name), f.metadata["aisra"])
        for f in fields(Settings)
        if "aisra" in f.metadata
    )


def setting_field(name: str) -> SettingField:
    for f in schema():
        if f.name == name:
            return f
    raise AisraError(f"{name!r} is not a setting")


def live_settings() -> list[str]:
    """The settings that can change while the node runs (besides ``velocities.*``)."""
    return [f.name for f in schema() if f.meta.live]


def _number(x: object) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _velocity_pair(name: str, value: Any) -> tuple[float, float]:
    """A ``velocities.<class>`` value (a list, tuple or rclpy's array of doubles) as a pair."""
    pair = (
        [] if isinstance(value, str | bytes) else list(value) if hasattr(value, "__len__") else []
    )
    if len(pair) != 2 or not all(_number(x) for x in pair):
        raise AisraError(f"{name} must be [linear, angular], got {value!r}")
    return float(pair[0]), float(pair[1])


def _plain(value: Any) -> ParamValue:
    return list(value) if isinstance(value, tuple | list) else value


def coerce(f: SettingField, value: Any) -> Any:
    """``value`` (from YAML or a command line) as ``f``'s type where that loses nothing: an
    integer for a float; anything else is left for :func:`check_value` to refuse."""
    if f.type is float and _number(value):
        return float(value)
    return value


def check_value(name: str, value: Any) -> None:
    """Raise :class:`AisraError` unless ``value`` suits setting ``name``: its type, range and
    choices."""
    f = setting_field(name)
    m = f.meta
    kind = {str: "a string", int: "an integer", float: "a number", bool: "true or false"}
    if f.type is list:
        if not (isinstance(value, list | tuple) and all(isinstance(x, str) for x in value)):
            raise AisraError(f"{name} must be a list of strings, got {value!r}")
        return
    if f.type is float:
        ok = _number(value) and not math.isnan(value)
        ok = ok and (math.isfinite(value) or (m.infinite and value == math.inf))
    elif f.type is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok = isinstance(value, f.type)
    if not ok:
        what = kind[f.type] + (" (finite)" if f.type is float and not m.infinite else "")
        raise AisraError(f"{name} must be {what}, got {value!r}")
    if m.choices and value not in m.choices:
        raise AisraError(f"{name} must be one of {', '.join(m.choices)}, got {value!r}")
    low_bad = m.low is not None and (value <= m.low if m.low_open else value < m.low)
    high_bad = m.high is not None and (value >= m.high if m.high_open else value > m.high)
    if low_bad or high_bad:
        raise AisraError(f"{name} must be in {range_text(m)}{_unit(m)}, got {value!r}")


def range_text(m: Meta) -> str:
    """``[0, 1]``, ``(0, ∞)``…: the range of a setting, as the table shows it."""
    if m.low is None and m.high is None:
        return ""
    lo = "-∞" if m.low is None else f"{m.low:g}"
    hi = "∞" if m.high is None else f"{m.high:g}"
    left = "(" if m.low is None or m.low_open else "["
    right = ")" if m.high is None or m.high_open else "]"
    return f"{left}{lo}, {hi}{right}"


def _unit(m: Meta) -> str:
    return f" {m.unit}" if m.unit else ""


def learnable_classes(text: str) -> tuple[str, ...]:
    """``adapt_classes``: comma-separated class names; empty: every class of the model."""
    names = tuple(c.strip() for c in text.split(",") if c.strip())
    bad = [c for c in names if c not in CLASS_NAMES]
    if bad:
        raise AisraError(f"adapt_classes: {', '.join(bad)} not drive classes")
    return names


# -- what is generated from the schema ---------------------------------------------------------


def yaml_value(value: ParamValue) -> str:
    """A parameter's value as YAML (JSON's scalars and lists are YAML too)."""
    if isinstance(value, float) and math.isinf(value):
        return ".inf" if value > 0 else "-.inf"
    return json.dumps(value, ensure_ascii=False)


REQUIRED = ("model_dir",)  # no default that can work: set on the command line, not in the file
# Left out of the shipped file, so that setting one means something: the laser's mounting given
# by the person overrides model.json's (ros_nodes.frames); unset, TF or model.json give it.
UNSET_IN_FILE = ("laser_yaw", "laser_x", "laser_y", "laser_upside_down")


def params_yaml() -> str:
    """``ros_nodes/config/aisra.yaml``: every setting with its default and doc."""
    lines = [
        "# Every parameter of the aisra_inference node, with its default. Generated from the",
        "# settings schema (aisra/settings.py) by scripts/generate_settings.py: do not edit.",
        "#   aisra-node --ros-args --params-file aisra.yaml -p model_dir:=/path/to/model",
        "# ROS applies the parameter sources in the order given, the last one winning: a",
        "# -p after --params-file overrides the file. Those marked (read-only) are fixed at",
        "# start-up; the others, and velocities.<class>, can change while the node runs:",
        "#   ros2 param set /aisra_inference stop_distance 0.3",
        "/**:",
        "  ros__parameters:",
    ]
    group = None
    for f in schema():
        if f.meta.group != group:
            group = f.meta.group
            lines.append(f"    # -- {group}")
        ro = " (read-only)" if not f.meta.live else ""
        unit = f"{f.meta.unit}; " if f.meta.unit else ""
        lines.append(f"    # {unit}{f.meta.doc}{ro}")
        if f.name in REQUIRED:
            lines.append(f"    # {f.name}: (required: -p {f.name}:=...)")
        elif f.name in UNSET_IN_FILE:
            lines.append(
                f"    # {f.name}: {yaml_value(f.default)}  (without TF: overrides model.json)"
            )
        else:
            lines.append(f"    {f.name}: {yaml_value(f.default)}")
    lines.append("    # velocities.<class>: [linear, angular] replaces model.json's (live), e.g.")
    lines.append("    # velocities.forward: [0.15, 0.0]")
    return "\n".join(lines) + "\n"


def markdown_table() -> str:
    """The parameter table of ``docs/reference/parameters.md``."""
    rows = [
        "| parameter | default | unit | range | live | what it does |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for f in schema():
        m = f.meta
        default = "(required)" if f.name in REQUIRED else f"`{yaml_value(f.default)}`"
        values = " / ".join(f"`{c}`" for c in m.choices) if m.choices else range_text(m)
        live = "live" if m.live else "read-only"
        rows.append(f"| `{f.name}` | {default} | {m.unit} | {values} | {live} | {m.doc} |")
    rows.append(
        "| `velocities.<class>` | (model.json's) | m/s, rad/s | | live | `[linear, angular]` "
        "for the class, replacing model.json's |"
    )
    return "\n".join(rows) + "\n"


__all__ = [
    "NODE_NAME",
    "UNSET_IN_FILE",
    "VELOCITY_PREFIX",
    "Meta",
    "ParamValue",
    "SettingField",
    "Settings",
    "check_value",
    "learnable_classes",
    "live_settings",
    "markdown_table",
    "params_yaml",
    "range_text",
    "schema",
    "setting_field",
    "yaml_value",
]
