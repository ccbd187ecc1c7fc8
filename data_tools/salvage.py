"""Reading what can be read from a damaged bag, and naming files that are not bags at all.

A recorder killed by a power cut or a crash leaves a ROS 1 bag without its index (``rosbag``
calls it "unindexed"), a ROS 2 bag folder without a complete ``metadata.yaml``, or an mcap file
without its summary and footer. ``rosbags`` refuses such a bag as a whole. This module reads it
record by record from the start and keeps every message up to the first damaged record:

- **ROS 1** (format 2.0): the bag header record, then chunk records (``none``, ``bz2`` or
  ``lz4``) holding connection and message data records, then index records. Each record is a
  little-endian ``uint32`` header length, ``name=value`` fields (``op`` gives the record type),
  a ``uint32`` data length and the data. Message definitions come from the connection records.
- **ROS 2 sqlite3**: the ``.db3`` database is read directly (``topics``, ``messages`` and, when
  there, ``message_definitions``), in insertion order, up to the first unreadable row.
- **mcap**: the magic, then records of ``uint8`` opcode, ``uint64`` length and content (Schema,
  Channel, Message, Chunk, ...), up to the first damaged record.

:class:`SalvageReader` offers the part of ``AnyReader``'s interface that the rest of
``data_tools`` uses, and its :class:`Damage` says what was wrong, where the damage began (byte
offset) and what was recovered.
"""

from __future__ import annotations

import bz2
import math
import mmap
import re
import shutil
import sqlite3
import struct
import tempfile
import zlib
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag1,
    ConnectionExtRosbag2,
    MessageDefinition,
    MessageDefinitionFormat,
)
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.msg import normalize_msgtype
from rosbags.typesys.store import Typestore

from aisra.errors import AisraError
from data_tools.typestores import bag_typestore

ROS1_MAGIC = b"#ROSBAG V2.0\n"
ROS1_OLD_MAGIC = b"#ROSRECORD V1.2\n"
MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
MAX_HEADER = 1 << 20  # a record header longer than this is damage, not a header

_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")


class _Damaged(Exception):
    """A record that cannot be read; ``offset`` is where it begins in the file."""

    def __init__(self, offset: int | None, what: str) -> None:
        super().__init__(what)
        self.offset = offset
        self.what = what


@dataclass(frozen=True)
class Damage:
    """What was wrong with a bag and what was recovered from it."""

    file: str  # the damaged file (the .bag, .db3 or .mcap; metadata.yaml for a folder)
    format: str  # rosbag1, sqlite3 or mcap
    problem: str  # what is wrong, in words
    offset: int | None  # byte offset of the first unreadable record (None: no such record)
    size: int  # the file's size in bytes
    messages: int  # messages recovered
    first_ns: int | None  # receive time of the first and last message recovered
    last_ns: int | None
    complete: bool  # no cut or damaged record met: only the index or metadata was missing

    def as_dict(self) -> dict[str, Any]:
        return {
            "file": self.file,
            "format": self.format,
            "problem": self.problem,
            "damaged_at_byte": self.offset,
            "file_size": self.size,
            "messages_recovered": self.messages,
            "last_good_message_ns": self.last_ns,
            "last_good_message_utc": _utc(self.last_ns),
            "complete": self.complete,
        }

    def describe(self) -> str:
        where = f" at byte {self.offset:,} of {self.size:,}" if self.offset is not None else ""
        n = self.messages
        last = f", the last at {_utc(self.last_ns)}" if n else ""
        if self.complete:
            return f"{self.problem}{where}; read {n} message(s) record by record{last}"
        got = f"recovered {n} message(s){last}" if n else "no message could be recovered"
        return f"damaged bag: {self.problem}{where}; {got}; what follows is lost"


def _utc(ns: int | None) -> str | None:
    if ns is None:
        return None
    t = datetime.fromtimestamp(ns // 1_000_000_000, tz=UTC)
    return f"{t:%Y-%m-%dT%H:%M:%S}.{ns % 1_000_000_000:09d}Z"


@dataclass
class _Msg:
    conn: int
    time: int
    data: bytes


# --- What a file that is not a bag looks like -----------------------------------------------

_SIGNATURES = [
    (b"\x1f\x8b", "a gzip-compressed file; decompress it first (gunzip)"),
    (b"PK\x03\x04", "a zip archive; unpack it first"),
    (b"BZh", "a bzip2-compressed file; decompress it first (bunzip2)"),
    (b"\xfd7zXZ\x00", "an xz-compressed file; decompress it first (unxz)"),
    (b"\x28\xb5\x2f\xfd", "a zstd-compressed file; decompress it first (unzstd)"),
    (b"\x7fELF", "an executable (ELF), not a ROS bag"),
    (b"%PDF", "a PDF document, not a ROS bag"),
    (b"\x89PNG", "a PNG image, not a ROS bag"),
]


def describe_non_bag(path: Path) -> str | None:
    """Why ``path`` is not a bag, in words, or None when it starts like one."""
    with path.open("rb") as f:
        head = f.read(4096)
    if not head:
        return "empty file (0 bytes), not a ROS bag"
    if head.startswith(ROS1_OLD_MAGIC[:-1]):
        return (
            "a ROS 1 bag of the old format 1.2 (#ROSRECORD V1.2), which rosbags cannot read; "
            "ROS 1's rosbag reads format 1.2 and writes 2.0: convert it with "
            "`rosbag filter old.bag new.bag True`"
        )
    m = re.match(rb"#ROSBAG V(\d+)\.(\d+)\n", head)
    if m and head[:13] != ROS1_MAGIC:
        version = f"{int(m[1])}.{int(m[2])}"
        return f"a ROS 1 bag of format {version}; only format 2.0 can be read"
    if head.startswith((ROS1_MAGIC, MCAP_MAGIC, SQLITE_MAGIC)):
        return None
    if not head.strip(b"\0"):
        return f"{path.stat().st_size:,} zero bytes, not a ROS bag (allocated but never written)"
    for sig, what in _SIGNATURES:
        if head.startswith(sig):
            return what
    text = _as_text(head)
    if text is not None:
        first = text.strip().splitlines()[0][:40] if text.strip() else ""
        return f"a text file, not a ROS bag (it starts {first!r})"
    if _entropy(head) > 7.5:
        return (
            "random-looking bytes, not a ROS bag (no #ROSBAG V2.0, mcap or SQLite signature "
            "at the start: encrypted, overwritten, or not a recording)"
        )
    return (
        f"binary data, not a ROS bag (it starts {head[:8].hex(' ')}; a ROS 1 bag starts "
        "with #ROSBAG V2.0, an mcap with \\x89MCAP0, a ROS 2 .db3 with 'SQLite format 3')"
    )


def _as_text(head: bytes) -> str | None:
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError:
        try:  # a multi-byte character cut at the end of the sample
            text = head[:-3].decode("utf-8")
        except UnicodeDecodeError:
            return None
    printable = sum(c.isprintable() or c in "\n\r\t" for c in text)
    return text if printable >= 0.95 * len(text) else None


def _entropy(data: bytes) -> float:
    counts = [0] * 256
    for b in data:
        counts[b] += 1
    n = len(data)
    return -sum(c / n * math.log2(c / n) for c in counts if c)


# --- The reader -------------------------------------------------------------------------

_DEFAULT_PROBLEM = {
    "rosbag1": "the bag's index is missing or unreadable",
    "mcap": "the mcap file's summary or footer is missing or damaged",
    "sqlite3": "the database could not be opened as a bag",
}


class SalvageReader:
    """The readable part of a damaged bag, behind the ``AnyReader`` methods ``data_tools`` uses.

    ``files`` are the bag's data files (one ``.bag``; or the ``.db3``/``.mcap`` files of a ROS 2
    bag, in order). Opening reads every file once to find the connections, count the messages
    and locate the first damaged record; :meth:`messages` reads them again.
    """

    def __init__(self, files: list[Path], fmt: str, problem: str | None = None) -> None:
        self.files = files
        self.format = fmt
        self.is2 = fmt != "rosbag1"
        self._problem = problem  # known before scanning (e.g. "metadata.yaml is missing")
        self.connections: list[Connection] = []
        self.typestore: Typestore = get_typestore(Stores.EMPTY)
        self.damage: Damage | None = None
        self.message_count = 0
        self._start = 2**63 - 1
        self._end = 0
        self._readable: dict[Path, Path] = {}  # a cut .db3 → a copy sqlite can open
        self._cut: dict[Path, str] = {}  # what was cut off such a file
        self._tmp: tempfile.TemporaryDirectory[str] | None = None

    # AnyReader's interface ------------------------------------------------------------------

    @property
    def start_time(self) -> int:
        return self._start

    @property
    def end_time(self) -> int:
        return self._end

    @property
    def duration(self) -> int:
        return self._end - self._start if self.message_count else 0

    def open(self) -> None:
        try:
            self._open()
        except BaseException:
            self.close()
            raise

    def _open(self) -> None:
        if self.format == "sqlite3":
            for path in self.files:
                self._make_readable(path)
        conns: dict[tuple[int, int], Connection] = {}
        counts: dict[tuple[int, int], int] = {}
        last: int | None = None
        first: int | None = None
        damage: _Damaged | None = None
        damaged_file = self.files[0]
        for index, path in enumerate(self.files):
            scan = self._scan(path, index, conns, with_data=False)
            try:
                for m in scan:
                    key = (index, m.conn)
                    counts[key] = counts.get(key, 0) + 1
                    self._start = min(self._start, m.time)
                    self._end = max(self._end, m.time + 1)
                    first = m.time if first is None else first
                    last = m.time
            except _Damaged as e:
                damage, damaged_file = e, path
                break
            if path in self._cut:  # a cut .db3 whose rows all read: the cut still lost some
                damage, damaged_file = _Damaged(path.stat().st_size, self._cut[path]), path
                break
        if damage is None and self.format == "rosbag1":
            index_pos = ros1_index_pos(self.files[0])
            size = self.files[0].stat().st_size
            if index_pos is not None and size < index_pos:  # cut at a record boundary
                damage = _Damaged(size, "the file ends before its last chunk")
        self.message_count = sum(counts.values())
        self.connections = [
            c._replace(msgcount=counts.get(key, 0)) for key, c in sorted(conns.items())
        ]
        self._ids = {key: c.id for key, c in sorted(conns.items())}
        self.typestore = self._typestore()
        problem = self._problem
        if damage is not None:
            problem = f"{problem}; {damage.what}" if problem else damage.what
        self.damage = Damage(
            file=str(damaged_file),
            format=self.format,
            problem=problem or _DEFAULT_PROBLEM[self.format],
            offset=damage.offset if damage is not None else None,
            size=damaged_file.stat().st_size,
            messages=self.message_count,
            first_ns=first,
            last_ns=last,
            complete=damage is None or self._in_index(damage),
        )

    def _in_index(self, damage: _Damaged) -> bool:
        """A ROS 1 bag damaged only after its chunks, in the index: no message is lost."""
        if self.format != "rosbag1" or damage.offset is None:
            return False
        index_pos = ros1_index_pos(self.files[0])
        return index_pos is not None and 0 < index_pos <= damage.offset

    def close(self) -> None:
        self.connections = []
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def _make_readable(self, path: Path) -> None:
        """A .db3 cut short is refused whole by sqlite: copy it and fix its page count."""
        if _sqlite_opens(path):
            return
        with path.open("rb") as f:
            head = f.read(100)
        if len(head) < 100 or not head.startswith(SQLITE_MAGIC):
            return  # the scan reports it
        page = int.from_bytes(head[16:18], "big")
        page = 65536 if page == 1 else page
        declared = int.from_bytes(head[28:32], "big")
        size = path.stat().st_size
        pages = size // page
        if not page or pages == 0 or pages >= declared:
            return
        if self._tmp is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="aisra-salvage-")
        copy = Path(self._tmp.name) / f"{len(self._readable)}_{path.name}"
        shutil.copyfile(path, copy)
        with copy.open("r+b") as f:
            f.truncate(pages * page)
            f.seek(28)
            f.write(pages.to_bytes(4, "big"))
        self._readable[path] = copy
        self._cut[path] = f"the database file is cut short ({pages} of {declared} pages)"

    def messages(
        self, connections: Collection[Connection] = ()
    ) -> Iterator[tuple[Connection, int, bytes]]:
        by_id = {c.id: c for c in self.connections}
        wanted = {c.id for c in connections} if connections else set(by_id)
        count = 0
        for index, path in enumerate(self.files):
            try:
                for m in self._scan(path, index, {}, with_data=True):
                    cid = self._ids[(index, m.conn)]
                    count += 1
                    if cid in wanted:
                        yield by_id[cid], m.time, m.data
            except _Damaged:
                break
        if count != self.message_count:  # the file changed between the two passes
            raise AisraError(
                f"the bag changed while it was read ({count} messages, {self.message_count} "
                "before)",
                self.files[0],
            )

    def deserialize(self, rawdata: bytes, typ: str) -> Any:
        if self.is2:
            return self.typestore.deserialize_cdr(rawdata, typ)
        return self.typestore.deserialize_ros1(rawdata, typ)

    # Internals --------------------------------------------------------------------------------

    def _scan(
        self, path: Path, index: int, conns: dict[tuple[int, int], Connection], *, with_data: bool
    ) -> Iterator[_Msg]:
        def add(conn: Connection) -> None:
            key = (index, conn.id)
            if key not in conns:  # ids are made unique over the files of a ROS 2 bag
                conns[key] = conn._replace(id=len(conns) + 1 if self.is2 else conn.id, owner=self)

        if self.format == "rosbag1":
            return _scan_ros1(path, add)
        if self.format == "mcap":
            return _scan_mcap(path, add)
        scan = _scan_sqlite(self._readable.get(path, path), add, with_data=with_data)
        if path not in self._cut:
            return scan
        return _cut_db(scan, path.stat().st_size, self._cut[path])

    def _typestore(self) -> Typestore:
        """Types from the bag's own definitions over ROS 1 Noetic's or ROS 2 Jazzy's."""
        return bag_typestore(self.connections, is2=self.is2)


# --- ROS 1 ------------------------------------------------------------------------------

_ROS1_OPS = {0x02: "message data", 0x03: "bag header", 0x04: "index data", 0x05: "chunk"}
_ROS1_OPS |= {0x06: "chunk info", 0x07: "connection"}


def _fields(buf: bytes | memoryview, offset: int) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    pos, n = 0, len(buf)
    while pos < n:
        if pos + 4 > n:
            raise _Damaged(offset, "a record header field is cut short")
        (size,) = _U32.unpack_from(buf, pos)
        pos += 4
        if pos + size > n:
            raise _Damaged(offset, "a record header field is longer than its header")
        name, sep, value = bytes(buf[pos : pos + size]).partition(b"=")
        if not sep:
            raise _Damaged(offset, "a record header field has no '='")
        out[name.decode("latin-1")] = value
        pos += size
    return out


def _ros1_record(
    buf: bytes | memoryview, pos: int, base: int, *, partial_data: bool = False
) -> tuple[dict[str, bytes], int, int, int]:
    """The record at ``buf[pos:]``: (header fields, op, data start, data end).

    ``base`` is the file offset of ``buf[0]`` (for the damage report). With ``partial_data``
    a record whose data runs past the end is returned with the data that is there.
    """
    n = len(buf)
    at = base + pos
    if pos + 4 > n:
        raise _Damaged(at, "the file ends inside a record")
    (hlen,) = _U32.unpack_from(buf, pos)
    if hlen > MAX_HEADER or pos + 4 + hlen + 4 > n:
        raise _Damaged(at, "the file ends inside a record" if hlen <= MAX_HEADER else "bad record")
    header = _fields(buf[pos + 4 : pos + 4 + hlen], at)
    op = header.get("op", b"")
    if len(op) != 1 or op[0] not in _ROS1_OPS:
        raise _Damaged(at, "a record of unknown type (op)")
    (dlen,) = _U32.unpack_from(buf, pos + 4 + hlen)
    start = pos + 8 + hlen
    if start + dlen > n and not partial_data:
        raise _Damaged(at, f"the file ends inside a {_ROS1_OPS[op[0]]} record")
    return header, op[0], start, min(start + dlen, n)


def _u32(header: dict[str, bytes], name: str, at: int) -> int:
    v = header.get(name, b"")
    if len(v) != 4:
        raise _Damaged(at, f"a record without a valid {name!r} field")
    return int(_U32.unpack(v)[0])


def _ros1_connection(header: dict[str, bytes], data: bytes | memoryview, at: int) -> Connection:
    from rosbags.rosbag1.reader import normalize

    fields = _fields(data, at)
    if "type" not in fields or "topic" not in header:
        raise _Damaged(at, "a connection record without topic or type")
    latching = fields.get("latching", b"").decode() or None
    return Connection(
        _u32(header, "conn", at),
        normalize(header["topic"].decode()),
        normalize_msgtype(fields["type"].decode()),
        MessageDefinition(
            MessageDefinitionFormat.MSG, fields.get("message_definition", b"").decode()
        ),
        fields.get("md5sum", b"").decode(),
        0,
        ConnectionExtRosbag1(
            fields["callerid"].decode() if "callerid" in fields else None,
            int(latching) if latching else None,
        ),
        None,
    )


def _ros1_message(header: dict[str, bytes], data: bytes | memoryview, at: int) -> _Msg:
    t = header.get("time", b"")
    if len(t) != 8:
        raise _Damaged(at, "a message record without a valid time")
    sec, nsec = struct.unpack("<LL", t)
    return _Msg(_u32(header, "conn", at), sec * 1_000_000_000 + nsec, bytes(data))


def _decompress_partial(kind: str, data: bytes) -> bytes:
    """As much of a compressed chunk as decompresses (a cut bz2 stream gives its first blocks).

    lz4 goes through rosbags' own decompressor, whole chunks only.
    """
    if kind == "bz2":
        return bz2.BZ2Decompressor().decompress(data)
    from rosbags.rosbag1.reader import decompressors

    return bytes(decompressors[kind](data))


def _scan_ros1(path: Path, add: Any) -> Iterator[_Msg]:
    """Every message of a ROS 1 bag up to the first damaged record (then :class:`_Damaged`)."""
    view = _map(path)
    if bytes(view[: len(ROS1_MAGIC)]) != ROS1_MAGIC:
        raise _Damaged(0, "not a ROS 1 bag of format 2.0")
    known: set[int] = set()
    pos = len(ROS1_MAGIC)
    header, op, start, end = _ros1_record(view, pos, 0)
    if op != 0x03:
        raise _Damaged(pos, "the bag header record is missing")
    pos = end
    while pos < len(view):
        header, op, start, end = _ros1_record(view, pos, 0, partial_data=True)
        cut = end - start < _u32_len(view, pos)
        if op == 0x05:
            yield from _ros1_chunk(view, pos, header, start, end, cut, add, known)
        elif cut:
            raise _Damaged(pos, f"the file ends inside a {_ROS1_OPS[op]} record")
        elif op == 0x07:
            conn = _ros1_connection(header, view[start:end], pos)
            known.add(conn.id)
            add(conn)
        elif op == 0x02:  # a message outside a chunk (a chunk left open by a crash)
            m = _ros1_message(header, view[start:end], pos)
            if m.conn not in known:
                raise _Damaged(pos, "a message record of an unknown connection")
            yield m
        elif op == 0x03:
            raise _Damaged(pos, "a second bag header record")
        pos = end


def _map(path: Path) -> memoryview:
    """The file, memory-mapped (read-only): records are sliced from it without copies.

    The map is released when the last view of it goes.
    """
    with path.open("rb") as f:
        if path.stat().st_size == 0:
            return memoryview(b"")
        return memoryview(mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ))


def _u32_len(view: memoryview, pos: int) -> int:
    """The declared data length of the record at ``pos``."""
    (hlen,) = _U32.unpack_from(view, pos)
    return int(_U32.unpack_from(view, pos + 4 + hlen)[0])


def _ros1_chunk(
    view: memoryview,
    pos: int,
    header: dict[str, bytes],
    start: int,
    end: int,
    cut: bool,
    add: Any,
    known: set[int],
) -> Iterator[_Msg]:
    compression = header.get("compression", b"").decode("latin-1")
    size = _u32(header, "size", pos)
    if compression == "none":
        inner, base = view[start:end], start
    elif compression in ("bz2", "lz4"):
        try:
            inner = memoryview(_decompress_partial(compression, bytes(view[start:end])))
        except Exception:  # bz2 OSError, lz4 RuntimeError, ...:
            raise _Damaged(pos, f"a {compression} chunk that does not decompress") from None
        base = -1  # offsets inside a compressed chunk are not file offsets
    else:
        raise _Damaged(pos, f"a chunk with unknown compression {compression!r}")
    p = 0
    while p < len(inner):
        at = base + p if base >= 0 else pos
        try:
            h, op, s, e = _ros1_record(inner, p, 0)
        except _Damaged as d:
            what = d.what if not cut else "the file ends inside a chunk"
            raise _Damaged(at, what) from None
        if op == 0x07:
            conn = _ros1_connection(h, inner[s:e], at)
            known.add(conn.id)
            add(conn)
        elif op == 0x02:
            m = _ros1_message(h, inner[s:e], at)
            if m.conn not in known:
                raise _Damaged(at, "a message record of an unknown connection")
            yield m
        else:
            raise _Damaged(at, f"a {_ROS1_OPS[op]} record inside a chunk")
        p = e
    if cut:
        raise _Damaged(pos if base < 0 else base + p, "the file ends inside a chunk")
    if len(inner) != size and not (compression == "none" and size == 0):
        raise _Damaged(pos, "a chunk whose size does not match its header")


# --- mcap -------------------------------------------------------------------------------


def _mcap_str(rec: memoryview, p: int, at: int) -> tuple[str, int]:
    if p + 4 > len(rec):
        raise _Damaged(at, "a record cut short")
    (n,) = _U32.unpack_from(rec, p)
    if p + 4 + n > len(rec):
        raise _Damaged(at, "a record cut short")
    return bytes(rec[p + 4 : p + 4 + n]).decode("utf-8", "replace"), p + 4 + n


def _mcap_records(
    buf: memoryview, base: int | None, at_chunk: int
) -> Iterator[tuple[int, memoryview, int]]:
    """(opcode, content, file offset) of each record in ``buf``; :class:`_Damaged` when cut."""
    p = 0
    while p < len(buf):
        at = base + p if base is not None else at_chunk
        if p + 9 > len(buf):
            raise _Damaged(at, "the file ends inside a record")
        op = buf[p]
        (n,) = _U64.unpack_from(buf, p + 1)
        if p + 9 + n > len(buf):
            raise _Damaged(at, "the file ends inside a record")
        yield op, buf[p + 9 : p + 9 + n], at
        p += 9 + n


def _scan_mcap(path: Path, add: Any) -> Iterator[_Msg]:
    from rosbags.rosbag2.storage_mcap import get_qos

    view = _map(path)
    if bytes(view[: len(MCAP_MAGIC)]) != MCAP_MAGIC:
        raise _Damaged(0, "not an mcap file (no mcap magic)")
    schemas: dict[int, tuple[str, MessageDefinition]] = {}
    channels: set[int] = set()
    fmts = {"ros2msg": MessageDefinitionFormat.MSG, "ros2idl": MessageDefinitionFormat.IDL}
    fmts["omgidl"] = MessageDefinitionFormat.IDL

    def records(buf: memoryview, base: int | None, at_chunk: int) -> Iterator[_Msg]:
        for op, rec, at in _mcap_records(buf, base, at_chunk):
            if op == 0x03:  # Schema
                if len(rec) < 2:
                    raise _Damaged(at, "a schema record cut short")
                (sid,) = struct.unpack_from("<H", rec)
                name, p = _mcap_str(rec, 2, at)
                enc, p = _mcap_str(rec, p, at)
                text, _ = _mcap_str(rec, p, at)
                fmt = fmts.get(enc, MessageDefinitionFormat.NONE)
                schemas[sid] = (name, MessageDefinition(fmt, "" if fmt.value == 0 else text))
            elif op == 0x04:  # Channel
                if len(rec) < 4:
                    raise _Damaged(at, "a channel record cut short")
                cid, sid = struct.unpack_from("<HH", rec)
                topic, p = _mcap_str(rec, 4, at)
                enc, p = _mcap_str(rec, p, at)
                meta = bytes(rec[p + 4 :])
                if sid not in schemas:
                    raise _Damaged(at, "a channel record of an unknown schema")
                name, msgdef = schemas[sid]
                try:
                    qos = get_qos(meta)
                except Exception:
                    qos = []
                channels.add(cid)
                add(
                    Connection(
                        cid, topic, name, msgdef, "", 0, ConnectionExtRosbag2(enc, qos), None
                    )
                )
            elif op == 0x05:  # Message
                if len(rec) < 22:
                    raise _Damaged(at, "a message record cut short")
                cid, _seq, log_time, _pub = struct.unpack_from("<HIQQ", rec)
                if cid not in channels:
                    raise _Damaged(at, "a message record of an unknown channel")
                yield _Msg(cid, log_time, bytes(rec[22:]))
            elif op == 0x06:  # Chunk
                if base is None:
                    raise _Damaged(at, "a chunk inside a chunk")
                yield from chunk(rec, at)
            elif op in (0x02, 0x0F):  # Footer, Data End: the data section is over
                return
            elif op == 0x00 or op > 0x0F:
                raise _Damaged(at, f"a record of unknown opcode {op:#04x}")

    def chunk(rec: memoryview, at: int) -> Iterator[_Msg]:
        if len(rec) < 28:
            raise _Damaged(at, "a chunk record cut short")
        _start, _end, usize, crc = struct.unpack_from("<QQQI", rec)
        compression, p = _mcap_str(rec, 28, at)
        if p + 8 > len(rec):
            raise _Damaged(at, "a chunk record cut short")
        (csize,) = _U64.unpack_from(rec, p)
        body = rec[p + 8 : p + 8 + csize]
        if len(body) != csize:
            raise _Damaged(at, "a chunk record cut short")
        raw = _mcap_decompress(compression, bytes(body), usize, at)
        if len(raw) != usize or (crc and zlib.crc32(raw) != crc):
            raise _Damaged(at, "a chunk whose size or checksum does not match")
        yield from records(memoryview(raw), None, at)

    top = view[len(MCAP_MAGIC) :]
    try:
        yield from records(top, len(MCAP_MAGIC), 0)
    except _Damaged as d:
        # A chunk cut by the end of the file: read the uncompressed records that are there.
        cut = d.what == "the file ends inside a record" and d.offset is not None
        if cut and d.offset is not None and _is_open_chunk(view, d.offset):
            yield from _mcap_cut_chunk(view, d.offset, records)
        raise


def _is_open_chunk(view: memoryview, at: int) -> bool:
    return at + 9 <= len(view) and view[at] == 0x06


def _mcap_cut_chunk(view: memoryview, at: int, records: Any) -> Iterator[_Msg]:
    """The whole records of an uncompressed chunk that the end of the file cut."""
    rec = view[at + 9 :]
    if len(rec) < 32:
        return
    (n,) = _U32.unpack_from(rec, 28)
    p = 32 + n
    if bytes(rec[32:p]) != b"" or p + 8 > len(rec):  # only uncompressed chunks
        return
    body = rec[p + 8 :]
    base = at + 9 + p + 8
    try:
        yield from records(body, base, at)
    except _Damaged as d:
        raise _Damaged(d.offset, "the file ends inside a chunk") from None
    raise _Damaged(len(view), "the file ends inside a chunk")


def _mcap_decompress(compression: str, body: bytes, usize: int, at: int) -> bytes:
    from rosbags.rosbag2.storage_mcap import DECOMPRESSORS

    if compression not in DECOMPRESSORS:
        raise _Damaged(at, f"a chunk with unknown compression {compression!r}")
    try:
        return bytes(DECOMPRESSORS[compression](body, usize))
    except Exception:
        raise _Damaged(at, f"a {compression} chunk that does not decompress") from None


# --- ROS 2 sqlite3 ----------------------------------------------------------------------


def _cut_db(scan: Iterator[_Msg], size: int, cut: str) -> Iterator[_Msg]:
    try:
        yield from scan
    except _Damaged as e:
        raise _Damaged(size, f"{cut}; {e.what}") from None


def _scan_sqlite(path: Path, add: Any, *, with_data: bool) -> Iterator[_Msg]:
    try:
        db = sqlite3.connect(f"file:{path}?mode=ro&immutable=1", uri=True)
    except sqlite3.Error:
        raise _Damaged(None, "the database cannot be opened") from None
    last_id: int | None = None
    try:
        try:
            tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            if not {"topics", "messages"} <= tables:
                raise _Damaged(None, "the database has no topics and messages tables")
            defs: dict[str, MessageDefinition] = {}
            if "message_definitions" in tables:
                fmts = {"ros2msg": MessageDefinitionFormat.MSG}
                fmts["ros2idl"] = MessageDefinitionFormat.IDL
                for name, enc, text in db.execute(
                    "SELECT topic_type, encoding, encoded_message_definition "
                    "FROM message_definitions"
                ):
                    if enc in fmts and text:
                        defs[name] = MessageDefinition(fmts[enc], text)
            columns = {r[1] for r in db.execute("PRAGMA table_info(topics)")}
            qos_col = "offered_qos_profiles" if "offered_qos_profiles" in columns else "''"
            none = MessageDefinition(MessageDefinitionFormat.NONE, "")
            from rosbags.rosbag2.metadata import parse_qos

            for tid, name, typ, ser, qos in db.execute(
                f"SELECT id, name, type, serialization_format, {qos_col} FROM topics ORDER BY id"
            ):
                try:
                    profiles = parse_qos(qos) if qos else []
                except Exception:
                    profiles = []
                ext = ConnectionExtRosbag2(ser, profiles)
                add(Connection(tid, name, typ, defs.get(typ, none), "", 0, ext, None))
        except sqlite3.Error as e:
            raise _Damaged(None, f"the database's tables cannot be read ({e})") from None
        data = "data" if with_data else "NULL"
        try:
            for mid, tid, t, raw in db.execute(
                f"SELECT id, topic_id, timestamp, {data} FROM messages ORDER BY id"
            ):
                last_id = mid
                yield _Msg(tid, t, bytes(raw) if raw is not None else b"")
        except sqlite3.Error as e:
            after = f" after message id {last_id}" if last_id is not None else ""
            raise _Damaged(None, f"the database is damaged{after} ({e})") from None
    finally:
        db.close()


# --- Where the data of a bag is -----------------------------------------------------------


def _ros2_index(p: Path) -> tuple[int, str]:
    m = re.search(r"_(\d+)\.(db3|mcap)$", p.name)
    return (int(m[1]) if m else -1, p.name)


def ros2_data_files(folder: Path) -> list[Path]:
    """The .db3 or .mcap files of a ROS 2 bag folder, in split order."""
    files = [p for p in folder.iterdir() if p.is_file() and p.suffix in (".db3", ".mcap")]
    return sorted(files, key=_ros2_index)


def salvage_reader(path: Path, problem: str | None = None) -> SalvageReader:
    """A :class:`SalvageReader` on the data of ``path`` (a .bag, a ROS 2 folder or data file)."""
    if path.is_dir():
        files = ros2_data_files(path)
        if not files:
            raise AisraError("not a ROS 2 bag folder (no .db3 or .mcap data file)", path)
        kinds = {p.suffix for p in files}
        if len(kinds) > 1:
            raise AisraError("a folder with both .db3 and .mcap files and no usable metadata", path)
        fmt = "mcap" if files[0].suffix == ".mcap" else "sqlite3"
    else:
        files = [path]
        with path.open("rb") as f:
            head = f.read(16)
        if head.startswith(ROS1_MAGIC):
            fmt = "rosbag1"
        elif head.startswith(MCAP_MAGIC):
            fmt = "mcap"
        elif head.startswith(SQLITE_MAGIC):
            fmt = "sqlite3"
        else:
            raise AisraError(describe_non_bag(path) or "not a ROS bag", path)
    reader = SalvageReader(files, fmt, problem)
    reader.open()
    return reader


def ros1_index_pos(path: Path) -> int | None:
    """Where the bag header says the index of a ROS 1 bag begins (0: never written)."""
    try:
        with path.open("rb") as f:
            buf = f.read(len(ROS1_MAGIC) + 4096 + 64)
        header, _, _, _ = _ros1_record(memoryview(buf), len(ROS1_MAGIC), 0, partial_data=True)
        return int(_U64.unpack(header["index_pos"])[0])
    except (_Damaged, KeyError, struct.error):
        return None


def ros1_index_problem(path: Path) -> str:
    """Why rosbags could not read the index of a ROS 1 bag, in words."""
    index_pos = ros1_index_pos(path)
    if index_pos is None:
        return "the bag header is damaged"
    size = path.stat().st_size
    if index_pos == 0:
        return "the bag was never closed (no index, as after a crash or power cut)"
    if index_pos >= size:
        return f"the index is missing (it was to start at byte {index_pos:,})"
    return f"the index (from byte {index_pos:,}) is damaged"


def _sqlite_opens(path: Path) -> bool:
    """Whether sqlite reads ``path``'s schema as it is (read-only, untouched)."""
    try:
        db = sqlite3.connect(f"file:{path}?mode=ro&immutable=1", uri=True)
    except sqlite3.DatabaseError:
        return False
    try:
        db.execute("SELECT name FROM sqlite_master").fetchall()
        return True
    except sqlite3.DatabaseError:
        return False
    finally:
        db.close()
