"""Load a launch file without ROS's ``launch``: what its launch description asks for.

ROS's ``launch`` and ``launch_ros`` are not on the package index, so ``ros2 launch`` cannot run
in a pip venv. :func:`load_launch_file` executes a launch file with recording stand-ins for the
classes it imports from them (nothing else is replaced) and returns the module and its launch
description's entities; each entity keeps the arguments it was built with (``args``,
``kwargs``), so a test checks what the file asks ``launch`` to do.
"""

from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path
from typing import Any

# The `launch` and `launch_ros` modules the package's launch file imports, and their classes.
STAND_INS: dict[str, tuple[str, ...]] = {
    "launch": ("LaunchDescription",),
    "launch.actions": ("DeclareLaunchArgument",),
    "launch.conditions": ("IfCondition", "UnlessCondition"),
    "launch.substitutions": ("LaunchConfiguration",),
    "launch_ros": (),
    "launch_ros.actions": ("Node",),
    "launch_ros.parameter_descriptions": ("ParameterValue",),
}


class Recorded:
    """A stand-in for a ``launch`` class: keeps what it was built with."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        self.args, self.kwargs = args, kwargs


def _stand_in_modules() -> dict[str, types.ModuleType]:
    modules = {}
    for name, members in STAND_INS.items():
        module = types.ModuleType(name)
        for member in members:
            setattr(module, member, type(member, (Recorded,), {}))
        modules[name] = module
    return modules


def load_launch_file(path: Path, module_name: str) -> tuple[Any, list[Any]]:
    """The launch file at ``path`` as a module named ``module_name``, and the entities of its
    ``generate_launch_description()`` (a stand-in ``LaunchDescription``); ``sys.modules`` is as
    it was afterwards."""
    saved = {name: sys.modules.get(name) for name in STAND_INS}
    sys.modules.update(_stand_in_modules())
    try:
        spec = importlib.util.spec_from_file_location(module_name, path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        description = module.generate_launch_description()
    finally:
        for name, old in saved.items():
            if old is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = old
    if type(description).__name__ != "LaunchDescription":
        raise TypeError(f"{path}: generate_launch_description() gave {type(description)}")
    (entities,) = description.args
    return module, list(entities)


__all__ = ["STAND_INS", "Recorded", "load_launch_file"]
