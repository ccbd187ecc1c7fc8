"""The settings of every desktop tool that drives a model, generated from the schema.

One way for ``aisra-sim drive``, ``record --policy``, ``adapt``, ``suite``, ``aisra-bench`` and
``studies/collision_diag.py`` to take the controller's settings
(:class:`aisra.settings.Settings`):

- one option per *live* setting of the schema (:func:`aisra.settings.live_settings`):
  ``stop_distance`` is ``--stop-distance``, typed from the field (a bool takes ``true`` or
  ``false``), checked against its range and choices, its help from the schema's doc, unit and
  range; not given (``None``), the setting keeps its value;
- ``--params-file PATH``: the node's own parameter file (``ros_nodes/config/aisra.yaml``: a
  ``/**`` or ``aisra_inference`` section holding ``ros__parameters``), read as the node reads
  it. A name that is not a node parameter is refused, naming the file and the key; read-only
  settings (``model_dir``, ``providers``, the mounting, …) are checked and then ignored, since
  the simulator fixes how a model runs and where its laser is.

:func:`settings_from_args` gives the one :class:`Settings` (the file first, the options on
top); :func:`settings_variants` the suite's several (one per ``--params-file``, named by the
file's stem, each with the options on top).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from aisra.errors import AisraError
from aisra.settings import (
    NODE_NAME,
    VELOCITY_PREFIX,
    SettingField,
    Settings,
    check_value,
    coerce,
    live_settings,
    range_text,
    schema,
    setting_field,
    yaml_value,
)

DEST_PREFIX = "setting__"  # where the options land in the Namespace: no clash with a tool's own
PARAMS = "ros__parameters"
WILDCARD = "/**"
IGNORED = ("use_sim_time",)  # ROS's own parameters a node's file may hold


def option_name(setting: str) -> str:
    """``stop_distance`` → ``--stop-distance``."""
    return "--" + setting.replace("_", "-")


def _parse_bool(text: str) -> bool:
    low = text.strip().lower()
    if low in ("true", "1", "yes", "on"):
        return True
    if low in ("false", "0", "no", "off"):
        return False
    raise ValueError(text)


def _parse_float(text: str) -> float:
    low = text.strip().lower()
    if low in (".inf", "+.inf", "inf", "+inf"):
        return math.inf
    return float(text)


_PARSERS: dict[type, tuple[Callable[[str], Any], str]] = {
    float: (_parse_float, "a number"),
    int: (int, "an integer"),
    bool: (_parse_bool, "true or false"),
    str: (str, "a string"),
    list: (lambda t: [s.strip() for s in t.split(",") if s.strip()], "a comma-separated list"),
}


_METAVARS = {float: "X", int: "N", bool: "true|false", str: "TEXT", list: "A,B"}


def _option_type(f: SettingField) -> Callable[[str], Any]:
    parse, what = _PARSERS[f.type]

    def convert(text: str) -> Any:
        try:
            value = coerce(f, parse(text))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{f.name} must be {what}, got {text!r}") from None
        try:
            check_value(f.name, value)
        except AisraError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
        return value

    convert.__name__ = f.type.__name__  # what argparse names in "invalid <type> value"
    return convert


def _help(f: SettingField) -> str:
    m = f.meta
    where = "; ".join(x for x in (m.unit, range_text(m)) if x)
    default = f"{f.default:g}" if f.type is float else yaml_value(f.default)
    text = f"{m.doc} ({where + '; ' if where else ''}default {default})"
    return text.replace("%", "%%")


def add_settings_options(
    parser: argparse.ArgumentParser, *, several_files: bool = False
) -> argparse.ArgumentParser:
    """Add ``--params-file`` (repeatable with ``several_files``) and one option per live setting
    to ``parser``; return it."""
    g = parser.add_argument_group(
        "controller settings",
        "the node's parameters (docs/reference/parameters.md): a parameter file, then single "
        "settings on top",
    )
    g.add_argument(
        "--params-file",
        type=Path,
        action="append" if several_files else "store",
        default=[] if several_files else None,
        metavar="PATH",
        help="the node's ros__parameters YAML (as ros_nodes/config/aisra.yaml)"
        + (
            "; repeat to score each model once per file, named MODEL[STEM]" if several_files else ""
        ),
    )
    for name in live_settings():
        f = setting_field(name)
        g.add_argument(
            option_name(name),
            dest=DEST_PREFIX + name,
            type=_option_type(f),
            choices=list(f.meta.choices) or None,
            default=None,
            metavar="|".join(f.meta.choices) if f.meta.choices else _METAVARS[f.type],
            help=_help(f),
        )
    return parser


def option_values(args: argparse.Namespace) -> dict[str, Any]:
    """The settings given as options (setting name → value)."""
    out = {}
    for name in live_settings():
        value = getattr(args, DEST_PREFIX + name, None)
        if value is not None:
            out[name] = value
    return out


def _flatten(values: Mapping[Any, Any], prefix: str = "") -> dict[str, Any]:
    """ROS's nested parameter names (``velocities: {forward: …}``) as dotted ones."""
    out: dict[str, Any] = {}
    for k, v in values.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out |= _flatten(v, key + ".")
        else:
            out[key] = v
    return out


def _ours(section: object) -> bool:
    """Whether a top-level key of a parameter file addresses this node: ``/**``, or a node
    name (with or without namespace) ending in :data:`aisra.settings.NODE_NAME`."""
    if not isinstance(section, str):
        return False
    return section == WILDCARD or section.rstrip("/").rsplit("/", 1)[-1] == NODE_NAME


def read_params_file(path: Path | str) -> dict[str, Any]:
    """The settings a node parameter file gives (name → value, ``velocities.<class>`` too),
    from its ``/**`` and ``aisra_inference`` sections in file order: every setting of the
    schema, read-only ones included (the simulator's :class:`Settings` is the node's; the
    controller reads the driving ones). Unknown names are refused. Errors name the file."""
    from sim.yaml_file import read_yaml

    p = Path(path)
    raw = read_yaml(p, "parameter file")
    want = f"a mapping with a {WILDCARD} or {NODE_NAME} section holding {PARAMS}"
    if not isinstance(raw, dict):
        raise AisraError(f"a parameter file holds {want}", p)
    sections = [k for k in raw if _ours(k)]
    if not sections:
        found = ", ".join(map(str, raw)) or "none"
        raise AisraError(f"no {WILDCARD} or {NODE_NAME} section (found: {found})", p)
    known = {f.name: f for f in schema()}
    out: dict[str, Any] = {}
    for section in sections:
        body = raw[section]
        if (
            not isinstance(body, dict)
            or set(body) != {PARAMS}
            or not isinstance(body[PARAMS], dict)
        ):
            raise AisraError(
                f"section {section!r} must hold {PARAMS}: a mapping and nothing else", p
            )
        for key, value in _flatten(body[PARAMS]).items():
            if key in IGNORED:
                continue
            if key.startswith(VELOCITY_PREFIX):
                out[key] = value
                continue
            f = known.get(key)
            if f is None:
                raise AisraError(
                    f"{section}.{PARAMS}.{key}: {key!r} is not a parameter of the node "
                    "(docs/reference/node.md lists them)",
                    p,
                )
            try:
                check_value(key, coerce(f, value))
            except AisraError as e:
                raise AisraError(f"{section}.{PARAMS}.{key}: {e}", p) from None
            out[key] = value
    return out


def driving_parameters(settings: Settings) -> dict[str, Any]:
    """The live settings (and ``velocities.<class>``) of ``settings`` as node parameters: what
    the tools take, and what their reports show."""
    live = set(live_settings())
    return {
        k: v for k, v in settings.parameters().items() if k in live or k.startswith(VELOCITY_PREFIX)
    }


def settings_from_file(path: Path | str, base: Settings | None = None) -> Settings:
    """``base`` (the defaults) with the settings of the parameter file ``path``."""
    values = read_params_file(path)
    try:
        return (base or Settings()).with_values(values)
    except AisraError as e:
        raise AisraError(str(e), path) from None


def _on_top(settings: Settings, args: argparse.Namespace) -> Settings:
    values = option_values(args)
    try:
        return settings.with_values(values)
    except AisraError as e:
        raise AisraError(f"{e} (with the options given)") from None


def settings_from_args(args: argparse.Namespace) -> Settings:
    """The :class:`Settings` of a tool's arguments: ``--params-file`` (if any), then the
    options on top."""
    path = getattr(args, "params_file", None)
    if isinstance(path, list):
        if len(path) > 1:
            raise AisraError("give one --params-file here")
        path = path[0] if path else None
    base = settings_from_file(path) if path is not None else Settings()
    return _on_top(base, args)


def settings_variants(args: argparse.Namespace) -> list[tuple[str, Path | None, Settings]]:
    """One ``(name, file, settings)`` per ``--params-file`` (name: the file's stem), the options
    on top of each; without a file, ``("", None, defaults + options)``."""
    files: list[Path] = list(getattr(args, "params_file", None) or [])
    if not files:
        return [("", None, _on_top(Settings(), args))]
    out: list[tuple[str, Path | None, Settings]] = []
    seen: dict[str, Path] = {}
    for path in files:
        name = path.stem
        if name in seen:
            raise AisraError(
                f"two parameter files named {name!r} ({seen[name]} and {path}): each names a "
                "model variant, so their stems must differ"
            )
        seen[name] = path
        out.append((name, path, _on_top(settings_from_file(path), args)))
    return out


__all__ = [
    "add_settings_options",
    "driving_parameters",
    "option_name",
    "option_values",
    "read_params_file",
    "settings_from_args",
    "settings_from_file",
    "settings_variants",
]
