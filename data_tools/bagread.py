"""Opening bags with ``rosbags`` and turning what goes wrong into one clear line.

ROS 1 ``.bag`` files, ROS 2 bag folders (sqlite3 or mcap) and bare ``.mcap``/``.db3`` files of a
ROS 2 bag are all opened through ``rosbags.highlevel.AnyReader``. ROS 2 bags without embedded
type definitions fall back to the Jazzy typestore.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.highlevel import AnyReader
from rosbags.interfaces import Connection
from rosbags.typesys import Stores, get_typestore

from aisra.errors import AisraError

_JAZZY = get_typestore(Stores.ROS2_JAZZY)


@dataclass(frozen=True)
class TopicSummary:
    topic: str
    msgtype: str
    count: int


def _first_line(e: BaseException) -> str:
    text = str(e).strip().splitlines()
    return f"{type(e).__name__}: {text[0]}" if text else type(e).__name__


def _reader_path(path: Path) -> Path:
    """What AnyReader expects: a ``.bag`` file, or the folder of a ROS 2 bag."""
    if path.is_file() and path.suffix in (".mcap", ".db3"):
        if not (path.parent / "metadata.yaml").is_file():
            raise AisraError("a bare .mcap/.db3 file needs its bag folder (metadata.yaml)", path)
        return path.parent
    return path


@contextlib.contextmanager
def open_bag(path: Path | str) -> Iterator[AnyReader]:
    """An open ``AnyReader`` on one bag, or :class:`AisraError` naming the bag and the problem."""
    path = Path(path)
    if not path.exists():
        raise AisraError("no such file or directory", path)
    if path.is_dir() and not any(path.iterdir()):
        raise AisraError("empty folder, not a ROS 2 bag", path)
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise AisraError("not a ROS 2 bag folder (no metadata.yaml)", path)
    if path.is_file() and path.stat().st_size == 0:
        raise AisraError("empty file, not a bag", path)
    if path.is_file() and path.suffix not in (".bag", ".mcap", ".db3"):
        with path.open("rb") as f:
            ros1 = f.read(13) == b"#ROSBAG V2.0\n"
        if not ros1:
            raise AisraError("not a ROS bag (a ROS 1 .bag file or a ROS 2 bag folder)", path)
        raise AisraError("ROS 1 bag files must be named *.bag", path)
    try:
        reader = AnyReader([_reader_path(path)], default_typestore=_JAZZY)
        reader.open()
    except AisraError:
        raise
    except Exception as e:  # rosbags raises several types for a bag it cannot parse
        raise AisraError(f"cannot open bag: {_first_line(e)}", path) from e
    try:
        yield reader
    finally:
        with contextlib.suppress(Exception):
            reader.close()


def topics(reader: AnyReader) -> list[TopicSummary]:
    """Each topic with its type and message count (connections of one topic merged)."""
    merged: dict[str, TopicSummary] = {}
    for c in reader.connections:
        prev = merged.get(c.topic)
        merged[c.topic] = TopicSummary(c.topic, c.msgtype, c.msgcount + (prev.count if prev else 0))
    return sorted(merged.values(), key=lambda t: t.topic)


def describe_topics(reader: AnyReader) -> str:
    items = topics(reader)
    if not items:
        return "the bag has no topics"
    return "the bag has " + ", ".join(f"{t.topic} ({t.msgtype}, {t.count})" for t in items)


def connections_for(
    reader: AnyReader, path: Path | str, topic: str, msgtypes: tuple[str, ...], role: str
) -> list[Connection]:
    """The connections of ``topic``, checked to carry one of ``msgtypes``."""
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        raise AisraError(f"no {role} topic {topic!r}; {describe_topics(reader)}", path)
    wrong = sorted({c.msgtype for c in conns if c.msgtype not in msgtypes})
    if wrong:
        raise AisraError(
            f"{role} topic {topic!r} has type {', '.join(wrong)}, expected "
            f"{' or '.join(msgtypes)}; {describe_topics(reader)}",
            path,
        )
    return conns


def read_messages(
    reader: AnyReader, path: Path | str, connections: list[Connection]
) -> Iterator[tuple[Connection, int, Any]]:
    """(connection, receive time ns, message) in bag order; corrupt data → :class:`AisraError`."""
    try:
        for conn, t, raw in reader.messages(connections=connections):
            yield conn, t, reader.deserialize(raw, conn.msgtype)
    except AisraError:
        raise
    except Exception as e:  # truncated chunks, bad CDR, sqlite/mcap errors
        raise AisraError(f"corrupt or truncated bag: {_first_line(e)}", path) from e
