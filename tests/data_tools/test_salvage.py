"""Damaged bags lose only what is damaged: cut bags of all three formats, unindexed ROS 1 bags,
ROS 2 bags without metadata.yaml, the real recordings cut short, and files that are not bags.

What "the messages before the cut" are is worked out independently of the salvage code: from
rosbags' own index of the intact ROS 1 bag (record offsets inside the chunks), from where each
message's bytes lie in the intact mcap file, and from the intact sqlite database.
"""

from __future__ import annotations

import json
import shutil
import sqlite3
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from aisra.errors import AisraError
from data_tools import bagread
from data_tools.cli import main
from tests.data_tools.bags import BAG_NAMES, MS, T0, write_drive_bag

U32 = struct.Struct("<I")


@dataclass(frozen=True)
class Rec:
    """One message of an intact bag: where its record ends in the file, and what it is."""

    end: int  # file offset just after the message's record (its chunk, when compressed)
    chunk: int  # file offset of its chunk record (ROS 1), else 0
    topic: str
    time: int
    raw: bytes

    @property
    def msg(self) -> tuple[str, int, bytes]:
        return (self.topic, self.time, self.raw)


def ros1_truth(path: Path) -> list[Rec]:
    """Every message of an intact ROS 1 bag in file order, from rosbags' index."""
    data = path.read_bytes()
    reader = Reader1(path)
    reader.open()
    try:
        topic = {c.id: c.topic for c in reader.connections}
        recs = []
        for cid, entries in reader.indexes.items():
            for e in entries:
                ch = reader.chunks[e.chunk_pos]
                body = data[ch.datapos : ch.datapos + ch.datasize]
                buf = ch.decompressor(body)
                hlen = U32.unpack_from(buf, e.offset)[0]
                dlen = U32.unpack_from(buf, e.offset + 4 + hlen)[0]
                start = e.offset + 8 + hlen
                end = ch.datapos + start + dlen if buf is body else ch.datapos + ch.datasize
                recs.append(
                    (
                        e.chunk_pos,
                        e.offset,
                        Rec(end, e.chunk_pos, topic[cid], e.time, bytes(buf[start : start + dlen])),
                    )
                )
        return [r for _, _, r in sorted(recs, key=lambda x: (x[0], x[1]))]
    finally:
        reader.close()


def located_truth(bag: Path, data_file: Path) -> list[Rec]:
    """Messages of an intact bag written in time order, located by their bytes in the file."""
    data = data_file.read_bytes()
    recs, pos = [], 0
    with AnyReader([bag]) as reader:
        for conn, t, raw in reader.messages():
            i = data.find(raw, pos)
            assert i >= 0
            pos = i + len(raw)
            recs.append(Rec(pos, 0, conn.topic, t, bytes(raw)))
    return recs


def salvaged(path: Path) -> tuple[list[tuple[str, int, bytes]], bagread.Damage | None]:
    """(topic, time, raw) of every message read, in file order, and the damage reported."""
    warnings: list[bagread.Damage] = []
    with bagread.open_bag(path, warn=lambda _p, d: warnings.append(d)) as reader:
        msgs = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages(reader.connections)]
        damage = bagread.damage_of(reader)
    assert warnings == ([damage] if damage else [])
    return msgs, damage


def copy_bag(src: Path, dst: Path) -> Path:
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copyfile(src, dst)
    return dst


def data_file(bag: Path) -> Path:
    if bag.is_file():
        return bag
    return next(p for p in bag.iterdir() if p.suffix in (".db3", ".mcap"))


def cut(path: Path, size: int) -> None:
    with path.open("r+b") as f:
        f.truncate(size)


def check_cut(got: list, damage: bagread.Damage | None, truth: list[Rec], at: int) -> None:
    """Exactly the messages whose records lie wholly before byte ``at``, and the cut reported."""
    expect = [r for r in truth if r.end <= at]
    assert got == [r.msg for r in expect]
    assert damage is not None and not damage.complete
    assert damage.messages == len(expect)
    assert damage.last_ns == expect[-1].time
    assert damage.offset is not None
    assert expect[-1].end <= damage.offset <= at == damage.size


def cut_points(truth: list[Rec], size: int) -> list[int]:
    """A few fractions of the file, and exactly at and one byte short of a record's end."""
    k = len(truth) // 2
    return [int(size * f) for f in (0.35, 0.7, 0.95)] + [truth[k].end, truth[k].end - 1]


# --- Cut bags, all three formats --------------------------------------------------------


@pytest.mark.parametrize("fmt", ["rosbag1", "mcap"])
def test_cut_bag_keeps_exactly_the_messages_before_the_cut(tmp_path, fmt):
    bag = write_drive_bag(tmp_path / BAG_NAMES[fmt], fmt, n_scans=30).path
    f = data_file(bag)
    truth = ros1_truth(bag) if fmt == "rosbag1" else located_truth(bag, f)
    assert len(truth) == 60
    size = f.stat().st_size
    for i, at in enumerate(cut_points(truth, size)):
        copy = copy_bag(bag, tmp_path / f"cut{i}_{bag.name}")
        cut(data_file(copy), at)
        got, damage = salvaged(copy)
        check_cut(got, damage, truth, at)
        assert damage is not None and damage.file == str(data_file(copy))


def test_cut_sqlite_keeps_a_prefix_of_the_rows_and_reports_the_cut(tmp_path):
    bag = write_drive_bag(tmp_path / "d_sqlite3", "sqlite3", n_scans=100).path
    db = data_file(bag)
    with sqlite3.connect(db) as con:
        rows = con.execute(
            "SELECT topics.name, timestamp, data FROM messages "
            "JOIN topics ON topics.id = messages.topic_id ORDER BY messages.id"
        ).fetchall()
    truth = [(name, t, bytes(raw)) for name, t, raw in rows]
    size = db.stat().st_size
    counts = []
    for frac in (0.5, 0.9):
        copy = copy_bag(bag, tmp_path / f"cut{frac}")
        cut(data_file(copy), int(size * frac))
        got, damage = salvaged(copy)
        assert got == truth[: len(got)]
        assert damage is not None and not damage.complete
        assert damage.offset == int(size * frac) and "cut short" in damage.problem
        assert damage.messages == len(got) and damage.last_ns == got[-1][1]
        counts.append(len(got))
    assert 0 < counts[0] < counts[1] < len(truth)
    assert counts[1] > 0.7 * len(truth)


def test_cut_compressed_ros1_chunks(tmp_path):
    """bz2 and lz4 chunks: every whole chunk before the cut, nothing past it, in order."""
    ts = get_typestore(Stores.ROS1_NOETIC)
    string = ts.types["std_msgs/msg/String"]
    for comp in ("bz2", "lz4"):
        path = tmp_path / f"{comp}.bag"
        w = Writer1(path)
        w.set_compression(getattr(Writer1.CompressionFormat, comp.upper()))
        w.open()
        w.chunk_threshold = 3000
        conns = [w.add_connection(t, "std_msgs/msg/String", typestore=ts) for t in ("/a", "/b")]
        for k in range(300):
            text = f"message {k} " + "".join(chr(97 + (k * j) % 26) for j in range(k % 40))
            w.write(
                conns[k % 3 == 0],
                T0 + k * MS,
                ts.serialize_ros1(string(data=text), string.__msgtype__),
            )
        w.close()
        truth = ros1_truth(path)
        chunks = sorted({r.chunk for r in truth})
        assert len(chunks) > 5
        size = path.stat().st_size
        for at in (int(size * 0.5), chunks[3], truth[-1].end):
            copy = tmp_path / f"cut_{at}_{comp}.bag"
            copy.write_bytes(path.read_bytes()[:at])
            got, damage = salvaged(copy)
            whole = sum(r.end <= at for r in truth)
            started = sum(r.chunk < at for r in truth)
            assert whole <= len(got) <= started
            assert got == [r.msg for r in truth[: len(got)]]
            assert damage is not None and damage.messages == len(got)
            assert damage.offset is not None and damage.offset <= at


# --- Unindexed ROS 1 bags and mcap files without summary: nothing is lost ----------------


def bag_index_pos(path: Path) -> int:
    data = path.read_bytes()
    i = data.index(b"index_pos=", 13)
    return int(struct.unpack_from("<Q", data, i + 10)[0])


def zero_index_pos(path: Path) -> None:
    data = bytearray(path.read_bytes())
    i = data.index(b"index_pos=", 13)
    data[i + 10 : i + 18] = bytes(8)
    path.write_bytes(bytes(data))


def test_unindexed_ros1_bag_reads_completely(tmp_path):
    bag = write_drive_bag(tmp_path / "d.bag", "rosbag1", n_scans=30).path
    truth = ros1_truth(bag)
    index_pos = bag_index_pos(bag)
    assert truth[-1].end < index_pos  # index data records follow each chunk

    cutoff = copy_bag(bag, tmp_path / "index_cut_off.bag")
    cut(cutoff, index_pos)  # the index section cut off
    got, damage = salvaged(cutoff)
    assert got == [r.msg for r in truth]
    assert damage is not None and damage.complete and damage.offset is None
    assert "index is missing" in damage.problem and damage.last_ns == truth[-1].time

    never = copy_bag(cutoff, tmp_path / "never_closed.bag")
    zero_index_pos(never)  # as rosbag record leaves a bag it never closed
    got, damage = salvaged(never)
    assert got == [r.msg for r in truth]
    assert damage is not None and damage.complete and "never closed" in damage.problem

    # rosbag record writes a chunk header with size 0 and fills it in when the chunk closes;
    # killed before that, the chunk's records follow a header that claims no data.
    data = bytearray(never.read_bytes())
    pos = truth[0].chunk
    hlen = U32.unpack_from(data, pos)[0]
    header = data[pos + 4 : pos + 4 + hlen]
    i = header.index(b"size=") + 5
    data[pos + 4 + i : pos + 8 + i] = bytes(4)
    data[pos + 4 + hlen : pos + 8 + hlen] = bytes(4)
    killed = tmp_path / "killed_mid_chunk.bag"
    killed.write_bytes(bytes(data))
    got, damage = salvaged(killed)
    assert got == [r.msg for r in truth]
    assert damage is not None and damage.complete


def test_mcap_without_summary_reads_completely(tmp_path):
    bag = write_drive_bag(tmp_path / "m", "mcap", n_scans=30).path
    f = data_file(bag)
    truth = located_truth(bag, f)
    data = f.read_bytes()
    summary_start = struct.unpack_from("<Q", data, len(data) - 37 + 9)[0]
    assert 0 < summary_start < len(data)
    for name, drop_metadata in (("no_summary", False), ("no_summary_no_metadata", True)):
        copy = copy_bag(bag, tmp_path / name)
        cut(data_file(copy), summary_start)
        if drop_metadata:
            (copy / "metadata.yaml").unlink()
        got, damage = salvaged(copy)
        assert got == [r.msg for r in truth]
        assert damage is not None and damage.complete
        assert ("metadata.yaml is missing" in damage.problem) == drop_metadata


def test_zstd_mcap_without_summary(tmp_path):
    """Compressed mcap chunks (zstd, as ros2 bag record often writes them) decompress."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    string = ts.types["std_msgs/msg/String"]
    path = tmp_path / "z"
    w = Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP)
    w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    w.open()
    conn = w.add_connection("/chatter", string.__msgtype__, typestore=ts)
    for k in range(50):
        w.write(conn, T0 + k * MS, ts.serialize_cdr(string(data=f"hello {k}"), string.__msgtype__))
    w.close()
    f = data_file(path)
    data = f.read_bytes()
    assert b"hello 7" not in data  # compressed
    cut(f, struct.unpack_from("<Q", data, len(data) - 37 + 9)[0])
    got, damage = salvaged(path)
    assert got == [("/chatter", T0 + k * MS, got[k][2]) for k in range(50)]
    with bagread.open_bag(path, warn=None) as reader:
        texts = [m.data for _, _, m in bagread.read_messages(reader, path, reader.connections)]
    assert texts == [f"hello {k}" for k in range(50)]
    assert damage is not None and damage.complete


def test_sqlite_bag_without_metadata_yaml(tmp_path):
    """A recorder killed before it wrote metadata.yaml: its committed rows are all there."""
    bag = write_drive_bag(tmp_path / "s", "sqlite3", n_scans=30).path
    with AnyReader([bag]) as reader:
        truth = sorted((c.topic, t, bytes(raw)) for c, t, raw in reader.messages())
    (bag / "metadata.yaml").unlink()
    got, damage = salvaged(bag)
    assert sorted(got) == truth
    assert damage is not None and damage.complete and "metadata.yaml is missing" in damage.problem


# --- The real recordings -----------------------------------------------------------------


def test_hokuyo_cut_short(tmp_path, real_bag):
    src = real_bag("hokuyo_teleop_odom.bag")
    truth = ros1_truth(src)
    assert len(truth) == 1097 + 826 + 278
    data = src.read_bytes()
    for frac in (0.3, 0.8):
        at = int(len(data) * frac)
        copy = tmp_path / f"hokuyo_{frac}.bag"
        copy.write_bytes(data[:at])
        got, damage = salvaged(copy)
        check_cut(got, damage, truth, at)


def test_hokuyo_unindexed_reads_completely(tmp_path, real_bag):
    src = real_bag("hokuyo_teleop_odom.bag")
    with AnyReader([src]) as reader:
        intact = sorted((c.topic, t, bytes(raw)) for c, t, raw in reader.messages())
    copy = tmp_path / "hokuyo_unindexed.bag"
    copy.write_bytes(src.read_bytes()[: bag_index_pos(src)])
    zero_index_pos(copy)
    got, damage = salvaged(copy)
    assert sorted(got) == intact
    assert damage is not None and damage.complete and "never closed" in damage.problem


def test_hokuyo_cut_short_through_extract(tmp_path, capsys, real_bag):
    src = real_bag("hokuyo_teleop_odom.bag")
    truth = ros1_truth(src)
    at = int(src.stat().st_size * 0.6)
    copy = tmp_path / "hokuyo_cut.bag"
    copy.write_bytes(src.read_bytes()[:at])
    expect = [r for r in truth if r.end <= at]
    out = tmp_path / "o"
    rc = main(["bag", str(copy), "-o", str(out), "--labels", "odom", "--quiet"])
    stdout, err = capsys.readouterr()
    assert rc == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"aisra-extract: warning: {copy}: damaged bag")
    assert "Header could not be read" not in err
    report = json.loads((out / "report.json").read_text())
    d = report["bags"][0]["damage"]
    assert d["messages_recovered"] == len(expect)
    assert d["last_good_message_ns"] == expect[-1].time
    assert expect[-1].end <= d["damaged_at_byte"] <= at == d["file_size"]
    assert not d["complete"]
    n_scan = sum(r.topic == "/scan" for r in expect)
    n_odom = sum(r.topic == "/odom" for r in expect)
    assert report["messages_read"] == {"/scan": n_scan, "/odom": n_odom}
    s = report["scans"]
    assert s["read"] == n_scan and s["kept"] + sum(s["dropped"].values()) == n_scan
    assert "    damaged: the index is missing" in stdout
    assert f"at byte {d['damaged_at_byte']:,}; {len(expect)} messages recovered" in stdout
    # --no-salvage refuses it, saying what is damaged and what would be read.
    rc = main(["bag", str(copy), "-o", str(tmp_path / "o2"), "--labels", "odom", "--no-salvage"])
    _, err = capsys.readouterr()
    assert rc == 2 and not (tmp_path / "o2").exists()
    assert f"{len(expect)} readable message(s)" in err and "--no-salvage" in err


def neato_rows(db: Path) -> list[tuple[str, int, bytes]]:
    with sqlite3.connect(f"file:{db}?mode=ro&immutable=1", uri=True) as con:
        rows = con.execute(
            "SELECT topics.name, timestamp, data FROM messages "
            "JOIN topics ON topics.id = messages.topic_id ORDER BY messages.id"
        ).fetchall()
    return [(n, t, bytes(raw)) for n, t, raw in rows]


def test_neato_sqlite_crash_cases(tmp_path, real_bag):
    src = real_bag("neato_keyboard_ros2")
    with AnyReader([src], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        intact = sorted((c.topic, t, bytes(raw)) for c, t, raw in reader.messages())
    assert len(intact) == 2862

    # metadata.yaml never written
    bag = copy_bag(src, tmp_path / "no_metadata")
    (bag / "metadata.yaml").unlink()
    got, damage = salvaged(bag)
    assert sorted(got) == intact
    assert damage is not None and damage.complete and damage.last_ns == max(t for _, t, _ in got)

    # metadata.yaml cut in the middle of writing
    bag = copy_bag(src, tmp_path / "half_metadata")
    meta = bag / "metadata.yaml"
    meta.chmod(0o644)
    meta.write_bytes(meta.read_bytes()[: meta.stat().st_size // 2])
    got, damage = salvaged(bag)
    assert sorted(got) == intact
    assert damage is not None and "metadata.yaml is incomplete" in damage.problem

    # killed mid-recording: only the first 1000 rows were committed, no metadata.yaml
    bag = copy_bag(src, tmp_path / "killed")
    (bag / "metadata.yaml").unlink()
    db = data_file(bag)
    db.chmod(0o644)
    rows = neato_rows(db)
    with sqlite3.connect(db) as con:
        con.execute(
            "DELETE FROM messages WHERE id > "
            "(SELECT id FROM messages ORDER BY id LIMIT 1 OFFSET 999)"
        )
    got, damage = salvaged(bag)
    assert got == rows[:1000]
    assert damage is not None and damage.messages == 1000 and damage.last_ns == rows[999][1]

    # the scans of a salvaged bag decode (Jazzy fallback, no type definitions in the bag)
    with bagread.open_bag(bag, warn=None) as reader:
        conns = [c for c in reader.connections if c.topic == "/scan"]
        msgs = list(bagread.read_messages(reader, bag, conns))
    assert len(msgs) == sum(n == "/scan" for n, _, _ in rows[:1000]) > 0
    assert len(msgs[0][2].ranges) == 361


# --- Not a bag at all, and ROS 1 format 1.2 ------------------------------------------------


def one_error(capsys, tmp_path: Path, path: Path) -> str:
    rc = main(["bag", str(path), "-o", str(tmp_path / "out"), "--quiet"])
    _, err = capsys.readouterr()
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"aisra-extract: error: {path}: ")
    assert "magic" not in err and "AssertionError" not in err and "cannot open bag" not in err
    return lines[0]


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (b"", "empty file (0 bytes), not a ROS bag"),
        (b"topic,stamp\n/scan,1\n", "a text file, not a ROS bag (it starts 'topic,stamp')"),
        (np.random.default_rng(4).bytes(3000), "random-looking bytes, not a ROS bag"),
        (bytes(3000), "3,000 zero bytes, not a ROS bag"),
        (b"\x1f\x8b\x08\x00" + bytes(100), "a gzip-compressed file; decompress it first"),
    ],
)
def test_not_a_bag_says_what_it_looks_like(tmp_path, capsys, content, needle):
    path = tmp_path / "x.bag"
    path.write_bytes(content)
    assert needle in one_error(capsys, tmp_path, path)


def test_rosbag_format_1_2(tmp_path, capsys):
    path = tmp_path / "old.bag"
    path.write_bytes(b"#ROSRECORD V1.2\n" + np.random.default_rng(5).bytes(500))
    line = one_error(capsys, tmp_path, path)
    assert "ROS 1 bag of the old format 1.2" in line
    assert "rosbag reads format 1.2 and writes 2.0" in line
    assert "rosbag filter old.bag new.bag True" in line


def test_damaged_bag_with_nothing_readable(tmp_path, capsys):
    bag = write_drive_bag(tmp_path / "d.bag", "rosbag1", n_scans=30).path
    cut(bag, 3000)  # inside the bag header record
    line = one_error(capsys, tmp_path, bag)
    assert "damaged bag" in line and "no message could be recovered" in line


def test_open_bag_refuses_with_salvage_false(tmp_path):
    bag = write_drive_bag(tmp_path / "d.bag", "rosbag1", n_scans=30).path
    cut(bag, bag_index_pos(bag))
    with (
        pytest.raises(AisraError, match="refused because of --no-salvage"),
        bagread.open_bag(bag, salvage=False),
    ):
        pass
