"""Opening bags with ``rosbags`` and turning what goes wrong into one clear line.

ROS 1 ``.bag`` files, ROS 2 bag folders (sqlite3 or mcap) and bare ``.mcap``/``.db3`` files of a
ROS 2 bag are all opened through ``rosbags.highlevel.AnyReader``.

A bag that ``AnyReader`` refuses because a crash left it without its index (ROS 1), its
``metadata.yaml`` (ROS 2) or its summary (mcap), or because it was cut short, is read record by
record by :mod:`data_tools.salvage` up to the first damaged record, with a warning on stderr
(``salvage=False`` refuses it instead). A file that is not a bag is described for what it is.

Types a bag does not define (nested definitions missing from a ROS 1 connection record, a ROS 2
bag without definitions) come from :mod:`data_tools.typestores`; a topic whose type is still
unknown is refused in one line when it is read.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Generator, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeAlias

from rosbags.highlevel import AnyReader
from rosbags.interfaces import Connection

from aisra.errors import AisraError
from data_tools import salvage as _salvage
from data_tools import typestores
from data_tools.salvage import Damage, SalvageReader


class _Reader(AnyReader):
    """``AnyReader`` whose typestore falls back on a distro's for types the bag does not define.

    ``AnyReader`` itself registers only the bag's definitions, and refuses (with a ``KeyError``
    that reads like damage) a ROS 1 bag whose connection records leave out a nested type.
    """

    def _open(self) -> None:
        assert self.stack
        for reader in self.readers:
            self.stack.enter_context(reader)
        connections = [c for r in self.readers for c in r.connections]
        store = typestores.bag_typestore(connections, is2=self.is2)
        for c in connections:  # what AnyReader checks: the definitions match the digests
            if not c.digest or typestores.undefined(store, c.msgtype):
                continue
            have = store.hash_rihs01(c.msgtype) if self.is2 else store.generate_msgdef(c.msgtype)[1]
            if have != c.digest:
                raise AisraError(
                    f"topic {c.topic!r}: the definition of {c.msgtype} does not match its "
                    f"digest ({have} != {c.digest})",
                    str(self.paths[0]),
                )
        self.connections = connections
        self.typestore = store


BagReader: TypeAlias = AnyReader | SalvageReader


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


def warn_stderr(path: Path, damage: Damage) -> None:
    print(f"aisra-extract: warning: {path}: {damage.describe()}", file=sys.stderr)


def damage_of(reader: BagReader) -> Damage | None:
    """What was wrong with a bag read by salvage (None for a bag ``AnyReader`` read)."""
    return reader.damage if isinstance(reader, SalvageReader) else None


def _ros2_problem(folder: Path) -> str | None:
    """What is wrong with a ROS 2 bag folder's metadata.yaml, or None when it looks whole."""
    import yaml

    meta = folder / "metadata.yaml"
    if not meta.is_file():
        return "metadata.yaml is missing (the recorder did not close the bag)"
    try:
        info = yaml.safe_load(meta.read_text(errors="replace"))["rosbag2_bagfile_information"]
        for key in ("version", "storage_identifier", "duration", "starting_time"):
            info[key]
        for t in info["topics_with_message_count"]:
            t["topic_metadata"]["name"], t["topic_metadata"]["type"], t["message_count"]
        files = info["relative_file_paths"]
        int(info["message_count"])
    except Exception:
        return "metadata.yaml is incomplete or unreadable"
    if not files or not all((folder / f).is_file() for f in files):
        return "metadata.yaml lists data files that are not there"
    return None


def _salvage_or_refuse(
    path: Path, problem: str | None, salvage: bool, warn: Callable[[Path, Damage], None] | None
) -> SalvageReader:
    reader = _salvage.salvage_reader(path, problem)
    damage = reader.damage
    assert damage is not None
    if not damage.complete and damage.messages == 0:
        raise AisraError(damage.describe(), path)
    if not salvage:
        raise AisraError(
            f"{damage.describe()}; refused because of --no-salvage (without it the "
            f"{damage.messages} readable message(s) would be used)",
            path,
        )
    if warn is not None:
        warn(path, damage)
    return reader


@contextlib.contextmanager
def open_bag(
    path: Path | str,
    *,
    salvage: bool = True,
    warn: Callable[[Path, Damage], None] | None = warn_stderr,
) -> Iterator[BagReader]:
    """An open reader on one bag, or :class:`AisraError` naming the bag and the problem.

    A damaged bag gives a :class:`SalvageReader` on its readable part and a ``warn`` call;
    with ``salvage=False`` it is refused with a message saying what is damaged.
    """
    path = Path(path)
    if not path.exists():
        raise AisraError("no such file or directory", path)
    if path.is_dir() and not any(path.iterdir()):
        raise AisraError("empty folder, not a ROS 2 bag", path)
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        if not _salvage.ros2_data_files(path):
            raise AisraError("not a ROS 2 bag folder (no metadata.yaml)", path)
        reader: BagReader = _salvage_or_refuse(path, _ros2_problem(path), salvage, warn)
        yield from _closing(reader)
        return
    if path.is_file():
        what = _salvage.describe_non_bag(path)
        if what is not None:
            raise AisraError(what, path)
        if path.suffix not in (".bag", ".mcap", ".db3"):
            with path.open("rb") as f:
                ros1 = f.read(13) == _salvage.ROS1_MAGIC
            if not ros1:
                raise AisraError("not a ROS bag (a ROS 1 .bag file or a ROS 2 bag folder)", path)
            raise AisraError("ROS 1 bag files must be named *.bag", path)
        if path.suffix in (".mcap", ".db3") and not (path.parent / "metadata.yaml").is_file():
            problem: str | None = (
                f"a bare {path.suffix} file without the metadata.yaml of its bag folder"
            )
            reader = _salvage_or_refuse(path, problem, salvage, warn)
            yield from _closing(reader)
            return
    try:
        any_reader = _Reader([_reader_path(path)])
        any_reader.open()
        reader = any_reader
    except AisraError:
        raise
    except Exception as e:  # rosbags raises several types for a bag it cannot parse
        folder = _reader_path(path)
        problem = _ros2_problem(folder) if folder.is_dir() else _salvage.ros1_index_problem(path)
        try:
            reader = _salvage_or_refuse(folder, problem, salvage, warn)
        except AisraError as err:
            raise err from e
    yield from _closing(reader)


def _closing(reader: BagReader) -> Iterator[BagReader]:
    try:
        yield reader
    finally:
        with contextlib.suppress(Exception):
            reader.close()


def topics(reader: BagReader) -> list[TopicSummary]:
    """Each topic with its type and message count (connections of one topic merged)."""
    merged: dict[str, TopicSummary] = {}
    for c in reader.connections:
        prev = merged.get(c.topic)
        merged[c.topic] = TopicSummary(c.topic, c.msgtype, c.msgcount + (prev.count if prev else 0))
    return sorted(merged.values(), key=lambda t: t.topic)


def describe_topics(reader: BagReader) -> str:
    items = topics(reader)
    if not items:
        return "the bag has no topics"
    return "the bag has " + ", ".join(f"{t.topic} ({t.msgtype}, {t.count})" for t in items)


def connections_for(
    reader: BagReader,
    path: Path | str,
    topic: str,
    msgtypes: tuple[str, ...],
    role: str,
    hint: str | None = None,
) -> list[Connection]:
    """The connections of ``topic``, checked to carry one of ``msgtypes``.

    ``hint`` (e.g. "try --labels cmd_vel") ends the error when the topic is missing.
    """
    conns = [c for c in reader.connections if c.topic == topic]
    if not conns:
        tail = f"; {hint}" if hint else ""
        raise AisraError(f"no {role} topic {topic!r}; {describe_topics(reader)}{tail}", path)
    wrong = sorted({c.msgtype for c in conns if c.msgtype not in msgtypes})
    if wrong:
        raise AisraError(
            f"{role} topic {topic!r} has type {', '.join(wrong)}, expected "
            f"{' or '.join(msgtypes)}; {describe_topics(reader)}",
            path,
        )
    return conns


def read_messages(
    reader: BagReader, path: Path | str, connections: list[Connection]
) -> Generator[tuple[Connection, int, Any], None, None]:
    """(connection, receive time ns, message) in bag order; corrupt data → :class:`AisraError`.

    A connection whose type (or a type nested in it) neither the bag nor the fallback typestore
    defines is refused before anything is read.
    """
    problem = typestores.check_defined(reader.typestore, connections, is2=reader.is2)
    if problem is not None:
        raise AisraError(problem, path)
    try:
        for conn, t, raw in reader.messages(connections=connections):
            yield conn, t, reader.deserialize(raw, conn.msgtype)
    except AisraError:
        raise
    except Exception as e:  # truncated chunks, bad CDR, sqlite/mcap errors
        raise AisraError(f"corrupt or truncated bag: {_first_line(e)}", path) from e
