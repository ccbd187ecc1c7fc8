"""The node's parameters: the settings schema (:mod:`aisra.settings`) as ROS parameters (no
rclpy here).

Every field of :class:`aisra.settings.Settings` is one parameter of the same name, default and
doc; :data:`TABLE` is their descriptor data (``ros2 param describe``: the description with its
unit, read-only or live, an inclusive range), built from the schema. Per-class velocity
overrides are the optional, live parameters ``velocities.<class>`` (``[linear, angular]`` as
doubles). :func:`read_settings` checks a set of values, at start-up and on every run-time set.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from aisra.errors import AisraError
from aisra.settings import (
    VELOCITY_PREFIX,
    ParamValue,
    SettingField,
    Settings,
    schema,
    setting_field,
)

INT64_MAX = 2**63 - 1  # an IntegerRange bound for "no upper limit"


@dataclass(frozen=True)
class ParamSpec:
    """One parameter as the node declares it: default, description, read-only, range.

    ``limits`` (inclusive, ``(low, high)``, ints for an integer parameter) is only what
    ``ros2 param describe`` shows and what rclpy checks first; the rules are
    :meth:`Settings.validate`'s, which never accept a value outside it (a test checks it).
    """

    name: str
    default: ParamValue
    description: str
    read_only: bool = False
    limits: tuple[float, float] | None = None


def param_spec(f: SettingField) -> ParamSpec:
    m = f.meta
    unit = f"{m.unit}; " if m.unit else ""
    limits: tuple[float, float] | None = None
    if f.type is int and (m.low is not None or m.high is not None):
        low = int(m.low) if m.low is not None else -INT64_MAX
        limits = (low, int(m.high) if m.high is not None else INT64_MAX)
    elif f.type is float and (m.low is not None or m.high is not None):
        limits = (
            m.low if m.low is not None else -math.inf,
            m.high if m.high is not None else math.inf,
        )
    return ParamSpec(f.name, f.default, unit + m.doc, not m.live, limits)


TABLE: tuple[ParamSpec, ...] = tuple(param_spec(f) for f in schema())
PARAMS: dict[str, ParamSpec] = {p.name: p for p in TABLE}
DEFAULTS: dict[str, ParamValue] = {p.name: p.default for p in TABLE}
DESCRIPTIONS: dict[str, str] = {p.name: p.description for p in TABLE}
# The values of the executor parameter: rclpy's SingleThreadedExecutor, its EventsExecutor.
EXECUTORS = setting_field("executor").meta.choices


def velocity_description(class_name: str) -> str:
    """The description of the (live, optional) parameter ``velocities.<class_name>``."""
    return f"[linear, angular] for class {class_name}, replacing model.json's"


def is_node_parameter(name: str) -> bool:
    """Whether ``name`` is one of the node's own parameters (the table or an override)."""
    return name in PARAMS or name.startswith(VELOCITY_PREFIX)


def widened(name: str, value: Any) -> float | list[float] | None:
    """An integer given for a double parameter, as the double it means (``1`` → ``1.0``; an
    integer array for ``velocities.<class>``); None when ``value`` needs no widening.

    rclpy refuses an integer for a double outright, without naming the parameter, although the
    person's meaning is not in doubt; the node widens it first and logs that it did.
    """
    spec = PARAMS.get(name)
    if spec is not None:
        wanted_double = isinstance(spec.default, float)
        if wanted_double and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        return None
    if name.startswith(VELOCITY_PREFIX) and not isinstance(value, str | bytes):
        try:
            items = list(value)
        except TypeError:
            return None
        if items and all(isinstance(v, int) and not isinstance(v, bool) for v in items):
            return [float(v) for v in items]
    return None


def live_parameters() -> list[str]:
    """The table's parameters that can change at run time (besides ``velocities.*``)."""
    return [p.name for p in TABLE if not p.read_only]


def help_text(program: str = "aisra-node") -> str:
    """``aisra-node --help``: how to start it, and every parameter (from the schema)."""
    from aisra.settings import REQUIRED, yaml_value

    lines = [
        f"usage: {program} --ros-args -p model_dir:=DIR [--params-file FILE] [-p NAME:=VALUE ...]",
        "",
        "Serves an AISRA model: sensor_msgs/LaserScan on scan in, a velocity on cmd_vel out,",
        "behind the safety monitor (docs/reference/node.md). ROS applies the parameter sources",
        "in the order given, the last one winning. Parameters (live ones change with",
        "ros2 param set):",
        "",
    ]
    for f in schema():
        default = "(required)" if f.name in REQUIRED else yaml_value(f.default)
        kind = "live" if f.meta.live else "read-only"
        unit = f" [{f.meta.unit}]" if f.meta.unit else ""
        lines.append(f"  {f.name} = {default}  ({kind}{unit})")
        lines.append(f"      {f.meta.doc}")
    lines.append(f"  {VELOCITY_PREFIX}<class> = [linear, angular]  (live) replaces model.json's")
    return "\n".join(lines) + "\n"


def wants_help(argv: list[str]) -> bool:
    """Whether the command line asks for help before any ``--ros-args``."""
    head = argv[1 : argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    return any(a in ("-h", "--help") for a in head)


def read_settings(
    get: Callable[[str], Any], velocities: Mapping[str, Any] | None = None
) -> Settings:
    """Settings from ``get(name)`` (a parameter's value) and the ``velocities.*`` overrides.

    Raises :class:`AisraError` naming the first bad parameter.
    """
    if not get("model_dir"):
        raise AisraError(
            "parameter model_dir is empty: give the directory of model.onnx with "
            "-p model_dir:=DIR, after any --params-file that sets it (the last source wins)"
        )
    try:
        return Settings.from_values(get, velocities)
    except AisraError as e:
        raise AisraError(f"parameter {e}") from None
