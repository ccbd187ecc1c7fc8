"""The message types of a bag: its own definitions, with a distro's typestore underneath.

ROS 1 connection records carry the full text of a message's definition, nested types included,
and ROS 2 bags may carry theirs; but old or hand-made recorders leave nested definitions out
(a 2010 ROS 1 bag's ``sensor_msgs/LaserScan`` without the ``std_msgs/Header`` it uses), and many
ROS 2 bags carry none. Types the bag does not define come from ROS 1 Noetic's typestore (ROS 1)
or ROS 2 Jazzy's (ROS 2); the bag's own definitions win where both have a type.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, cast

from rosbags.interfaces import Connection, MessageDefinitionFormat, Nodetype
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

FALLBACK = {False: Stores.ROS1_NOETIC, True: Stores.ROS2_JAZZY}
FALLBACK_NAME = {False: "ROS 1 Noetic", True: "ROS 2 Jazzy"}
_IDL_SEP = "=" * 80 + "\n"


def bag_types(connections: Iterable[Connection]) -> dict[str, Any]:
    """The field definitions the connections carry (a definition that does not parse is skipped)."""
    typs: dict[str, Any] = {}
    for c in connections:
        try:
            if c.msgdef.format == MessageDefinitionFormat.MSG and c.msgdef.data:
                typs.update(get_types_from_msg(c.msgdef.data, c.msgtype))
            elif c.msgdef.format == MessageDefinitionFormat.IDL and c.msgdef.data:
                if c.msgdef.data.startswith(f"{_IDL_SEP}IDL: "):
                    for part in c.msgdef.data.split(_IDL_SEP)[1:]:
                        typs.update(get_types_from_idl(part.split("\n", 1)[1]))
                else:
                    typs.update(get_types_from_idl(c.msgdef.data))
        except Exception:
            continue
    return typs


def bag_typestore(connections: Iterable[Connection], *, is2: bool) -> Typestore:
    """A typestore of the bag's own types over the fallback distro's."""
    typs = dict(get_typestore(FALLBACK[is2]).fielddefs)
    typs.update(bag_types(connections))
    store = get_typestore(Stores.EMPTY)
    store.register(typs)
    return store


def undefined(store: Typestore, msgtype: str) -> list[str]:
    """The types ``msgtype`` needs (itself included) that ``store`` does not know, sorted."""
    missing: set[str] = set()
    seen: set[str] = set()
    todo = [msgtype]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        fielddef = store.fielddefs.get(name)
        if fielddef is None:
            missing.add(name)
            continue
        for _, node in fielddef[1]:
            kind, details = cast("tuple[Nodetype, Any]", node)
            while kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                kind, details = details[0]
            if kind == Nodetype.NAME:
                todo.append(str(details))
    return sorted(missing)


def check_defined(store: Typestore, connections: Iterable[Connection], *, is2: bool) -> str | None:
    """One line saying which topic's type cannot be read, or None when all of them can."""
    for c in connections:
        missing = undefined(store, c.msgtype)
        if missing:
            return (
                f"topic {c.topic!r} has type {c.msgtype}, which needs {', '.join(missing)}: "
                f"the bag does not define {'it' if len(missing) == 1 else 'them'} and "
                f"{FALLBACK_NAME[is2]} has no such type"
            )
    return None
