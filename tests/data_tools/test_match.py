"""``--match nearest`` and ``--match last`` on bags with known stamps, and on the real Neato bag."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from aisra.labels import CLASS_INDEX, CLASS_NAMES, DEFAULT_VELOCITIES, classify_motion
from data_tools.bagwrite import BagWriter
from data_tools.cli import main
from data_tools.match import NO_LABEL, TOO_OLD, MatchRule, is_sparse, match
from tests.data_tools.bags import BAG_NAMES, MS, T0, scan_index, scan_ranges, write_drive_bag

S = 1000 * MS


def write_command_bag(
    path: Path,
    fmt: str | None,
    *,
    n_scans: int,
    commands: Sequence[tuple[int, str]],
    period: int = 200 * MS,
    stamped: bool = False,
    label_receive_delay_ns: int = 0,
) -> list[int]:
    """Scans every ``period`` from T0 (scan k has range_0 = 1 + k/1000); /cmd_vel only at the
    given (offset ns from T0, class) instants, as keyboard teleop publishes. Returns scan stamps.
    """
    # (receive time, 0 = command / 1 = scan, scan index or command number)
    events = [(T0 + k * period, 1, k) for k in range(n_scans)]
    events += [(T0 + dt + label_receive_delay_ns, 0, i) for i, (dt, _) in enumerate(commands)]
    events.sort()
    with BagWriter(path, fmt) as w:  # type: ignore[arg-type]
        for t, kind, k in events:
            if kind == 1:
                w.write_scan(
                    "/scan",
                    t,
                    scan_ranges(k),
                    stamp_ns=t,
                    angle_min=0.0,
                    angle_increment=math.pi / 180,
                    range_min=0.12,
                    range_max=3.5,
                )
            else:
                dt, c = commands[k]
                lin, ang = DEFAULT_VELOCITIES[c]
                w.write_twist("/cmd_vel", t, lin, ang, stamped=stamped, stamp_ns=T0 + dt)
    return [T0 + k * period for k in range(n_scans)]


def run(capsys, *args) -> tuple[int, str, str]:
    rc = main(["bag", *map(str, args), "--quiet"])
    out, err = capsys.readouterr()
    return rc, out, err


def labels_by_scan(out: Path) -> tuple[dict[int, str], dict]:
    df = pd.read_csv(out / "dataset.csv")
    report = json.loads((out / "report.json").read_text())
    return {scan_index(r): lab for r, lab in zip(df["range_0"], df["label"], strict=True)}, report


# Commands at these offsets (ms); scans every 200 ms from 0 to 9.8 s. The last command is at 3 s:
# after 4 s (max-age 1 s) the bag's tail must stay unlabelled.
COMMANDS = [(100, "forward"), (900, "left"), (1500, "stop"), (2400, "forward"), (3000, "right")]
HOLD_1S = {  # scan index → label with --match last --max-age 1
    **{k: "forward" for k in (1, 2, 3, 4)},  # 0.2–0.8 s: forward from 0.1 s
    **{k: "left" for k in (5, 6, 7)},  # 1.0–1.4 s
    **{k: "stop" for k in (8, 9, 10, 11)},  # 1.6–2.2 s: an all-zero command held is stop
    **{k: "forward" for k in (12, 13, 14)},  # 2.4 s: a command stamped with the scan (age 0)
    **{k: "right" for k in (15, 16, 17, 18, 19, 20)},  # 3.0–4.0 s; 4.0 s is exactly 1 s old
}
NEAREST_100MS = {0: "forward", 1: "forward", 4: "left", 5: "left", 7: "stop", 8: "stop"}
NEAREST_100MS |= {12: "forward", 15: "right"}


@pytest.fixture
def command_bag(tmp_path, bag_format) -> Path:
    path = tmp_path / BAG_NAMES[bag_format]
    write_command_bag(path, bag_format, n_scans=50, commands=[(d * MS, c) for d, c in COMMANDS])
    return path


def test_last_labels_each_scan_with_the_latest_command(tmp_path, capsys, command_bag):
    out = tmp_path / "last"
    rc, stdout, err = run(capsys, command_bag, "-o", out, "--labels", "cmd_vel", "--match", "last")
    assert rc == 0, err
    got, report = labels_by_scan(out)
    assert got == HOLD_1S
    s = report["scans"]
    assert s["read"] == 50 and s["kept"] == len(HOLD_1S) == 20
    # Scan 0 precedes every command; scans 21–49 (4.2–9.8 s) hold a command older than 1 s.
    assert s["dropped"] == {
        "no_label_before_scan": 1,
        "label_older_than_max_age": 29,
        "class_filtered": 0,
        "unusable_scan": 0,
    }
    m = report["matching"]
    assert m["rule"] == "last" and m["max_age_s"] == 1.0
    assert m["per_rule"]["last"]["labelled"] == 20
    assert m["per_rule"]["nearest"] == {
        "labelled": len(NEAREST_100MS),
        "dropped": {"no_label_within_tolerance": 50 - len(NEAREST_100MS)},
    }
    assert (
        "match last (latest label before the scan, at most 1 s old): 20 scans labelled, 30 not "
        "(no label before the scan 1, label older than --max-age 29); --match nearest would "
        "label 8"
    ) in stdout
    assert "hint:" not in stdout


def test_nearest_is_unchanged_and_hints_at_last(tmp_path, capsys, command_bag):
    out = tmp_path / "nearest"
    rc, stdout, err = run(capsys, command_bag, "-o", out, "--labels", "cmd_vel")
    assert rc == 0, err
    got, report = labels_by_scan(out)
    assert got == NEAREST_100MS
    assert report["scans"]["dropped"]["no_label_within_tolerance"] == 42
    assert report["matching"]["per_rule"]["last"]["labelled"] == 20
    hints = [line for line in stdout.splitlines() if line.startswith("hint:")]
    assert len(hints) == 1 and "--match last" in hints[0] and "/cmd_vel" in hints[0]
    # Under nearest, right has one scan and 7 scans cannot give 3 classes a test scan each:
    # right and the rarest other class stay in train, and the run goes on.
    assert report["split"]["train_only_classes"] == {"left": 2, "right": 1}


def test_max_age_edge_is_inclusive(tmp_path, capsys):
    path = tmp_path / "edge.bag"
    write_command_bag(path, None, n_scans=30, commands=[(0, "forward"), (S, "left")])
    # Scan 10 is at 2.0 s: its command (1.0 s) is exactly 1 s old, scan 11 is 1.2 s past it.
    for max_age, last in (("1", 10), ("0.999999999", 9), ("1.2", 11), ("inf", 29)):
        out = tmp_path / f"o{max_age}"
        rc, _, err = run(
            capsys, path, "-o", out, "--labels", "cmd_vel", "--match", "last", "--max-age", max_age
        )
        assert rc == 0, err
        got, report = labels_by_scan(out)
        assert max(got) == last, max_age
        assert got == {k: "forward" if k < 5 else "left" for k in range(last + 1)}
        assert report["scans"]["dropped"]["label_older_than_max_age"] == 29 - last
    assert report["options"]["max_age"] is None  # inf: JSON null, no limit


def test_a_stale_last_command_does_not_label_minutes_of_bag(tmp_path, capsys):
    """A held stop is stop for --max-age; the last command minutes before the end labels no more."""
    path = tmp_path / "stale.bag"
    # 5 Hz for 200 s; forward from 0 s, stop at 1 s, then nothing for 199 s.
    write_command_bag(path, None, n_scans=1000, commands=[(0, "forward"), (S, "stop")])
    args = ["-o", None, "--labels", "cmd_vel", "--match", "last"]
    for max_age, stops in (("1", 6), ("60", 301)):  # stop at 1.0 s … 2.0 s, or … 61.0 s
        out = tmp_path / f"o{max_age}"
        args[1] = out
        rc, _, err = run(capsys, path, *args, "--max-age", max_age)
        assert rc == 0, err
        got, report = labels_by_scan(out)
        assert [got[k] for k in range(5)] == ["forward"] * 5
        assert sorted(k for k, v in got.items() if v == "stop") == list(range(5, 5 + stops))
        assert len(got) == 5 + stops
        assert report["scans"]["dropped"]["label_older_than_max_age"] == 1000 - 5 - stops


def test_last_uses_header_stamps_with_stamp_header(tmp_path, capsys):
    """Commands received 300 ms late: by receive time each scan gets the previous command."""
    path = tmp_path / "late_mcap"
    commands = [(k * S + 10 * MS, c) for k, c in enumerate(["forward", "left", "right"] * 4)]
    write_command_bag(
        path, "mcap", n_scans=60, commands=commands, stamped=True, label_receive_delay_ns=300 * MS
    )
    # Scan k (0.2·k s) holds command (k − 1) // 5 (sent at 1.01 s, 2.01 s, …).
    expect = {k: ["forward", "left", "right"][((k - 1) // 5) % 3] for k in range(1, 60)}
    out = tmp_path / "hdr"
    rc, _, err = run(
        capsys, path, "-o", out, "--labels", "cmd_vel", "--match", "last", "--stamp", "header"
    )
    assert rc == 0, err
    assert labels_by_scan(out)[0] == expect
    out = tmp_path / "recv"
    rc, _, err = run(capsys, path, "-o", out, "--labels", "cmd_vel", "--match", "last")
    assert rc == 0, err
    got = labels_by_scan(out)[0]
    assert got[6] == "forward" and got[7] == "left"  # 1.2 s: the 1.01 s command arrived at 1.31 s


def test_match_function_codes_and_order():
    labels = pd.DataFrame(
        {"stamp_ns": np.array([100, 200, 200, 500]), "class_index": np.array([1, 2, 3, 4])}
    )
    scans = np.array([700, 50, 100, 200, 250, 600, 601], dtype=np.int64)  # not sorted
    hold = match(scans, labels, MatchRule("last", max_age_s=100e-9))
    # At equal stamps the later message in the bag wins (3, not 2).
    assert hold.tolist() == [TOO_OLD, NO_LABEL, 1, 3, 3, 4, TOO_OLD]
    near = match(scans, labels, MatchRule("nearest", tolerance_s=50e-9))
    assert near.tolist()[1:5] == [1, 1, 3, 3] and near[0] == NO_LABEL
    assert match(scans, labels.iloc[:0], MatchRule("last")).tolist() == [NO_LABEL] * 7


def test_info_shows_the_gaps_of_the_label_topic(tmp_path, capsys):
    path = tmp_path / "info.bag"
    write_command_bag(path, None, n_scans=50, commands=[(d * MS, c) for d, c in COMMANDS])
    assert main(["info", "--json", str(path)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["label_topics"] == [
        {
            "topic": "/cmd_vel",
            "type": "geometry_msgs/msg/Twist",
            "count": 5,
            "median_gap_s": 0.7,  # gaps 0.8, 0.6, 0.9, 0.6 s
            "longest_gap_s": 0.9,
            "long_gaps": 0,
            "silent_at_end_s": 6.8,  # last command at 3.0 s, last scan at 9.8 s
            "distinct_values": 4,
            "looks": "unclear",  # few values but no long gap: neither held nor streamed
        }
    ]
    assert main(["info", str(path)]) == 0
    text = capsys.readouterr().out
    assert "label topic /cmd_vel: gaps between messages 0.7 s median, 0.9 s longest" in text


def test_dense_labels_give_no_hint(tmp_path, capsys):
    bag = write_drive_bag(tmp_path / "d.bag", period=200 * MS)
    rc, stdout, _ = run(capsys, bag.path, "-o", tmp_path / "o")
    assert rc == 0 and "hint:" not in stdout
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["matching"]["hint"] is None
    t = report["matching"]["timing"][0]
    assert t["label_median_gap_s"] == pytest.approx(0.2) and t["scan_period_s"] == 0.2


def test_sparse_detection():
    from data_tools.match import Gaps

    assert not is_sparse(Gaps(0.1, 0.15, 0.1))  # a 10 Hz joystick against 10 Hz scans
    assert is_sparse(Gaps(0.3, 0.4, 0.1))  # labels at a third of the scan rate
    assert is_sparse(Gaps(0.03, 3.6, 0.18))  # bursts and silences: keyboard teleop
    assert not is_sparse(Gaps(0.03, 0.7, 0.18))


# The real keyboard-teleop recording -------------------------------------------------------------


def _raw_neato(bag: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scan stamps, command stamps and command classes, read with rosbags directly."""
    scans: list[int] = []
    cmds: list[int] = []
    lin: list[float] = []
    ang: list[float] = []
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic in ("/scan", "/cmd_vel")]
        for conn, t, raw in reader.messages(connections=conns):
            if conn.topic == "/scan":
                scans.append(t)
            else:
                msg: Any = reader.deserialize(raw, conn.msgtype)
                cmds.append(t)
                lin.append(msg.linear.x)
                ang.append(msg.angular.z)
    classes = classify_motion(np.array(lin), np.array(ang))
    return np.array(scans, np.int64), np.array(cmds, np.int64), np.asarray(classes)


def test_neato_keyboard_hold_keeps_the_scans_within_max_age(tmp_path, capsys, real_bag):
    bag = real_bag("neato_keyboard_ros2")
    scans, cmds, cmd_classes = _raw_neato(bag)
    order = np.argsort(cmds, kind="stable")
    cmds, cmd_classes = cmds[order], cmd_classes[order]
    # Independently: the latest command at or before each scan, and its age.
    j = np.searchsorted(cmds, scans, side="right") - 1
    has = j >= 0
    age = np.where(has, scans - cmds[np.maximum(j, 0)], np.iinfo(np.int64).max)
    within = has & (age <= S)
    assert len(scans) == 243 and len(cmds) == 391
    assert 100 < within.sum() < 243

    out = tmp_path / "last"
    rc, stdout, err = run(capsys, bag, "-o", out, "--labels", "cmd_vel", "--match", "last")
    assert rc == 0, err
    report = json.loads((out / "report.json").read_text())
    s = report["scans"]
    assert s["read"] == 243
    assert s["kept"] + s["dropped"]["class_filtered"] == within.sum()
    assert s["dropped"]["no_label_before_scan"] == (~has).sum()
    assert s["dropped"]["label_older_than_max_age"] == (has & ~within).sum()
    # Each kept scan has the class of the latest command before it.
    df = pd.read_csv(out / "dataset.csv")
    expect = dict(zip(scans[within], np.asarray(CLASS_NAMES)[cmd_classes[j[within]]], strict=True))
    assert {t: expect[t] for t in df["stamp_ns"]} == dict(
        zip(df["stamp_ns"], df["label"], strict=True)
    )
    assert len(df) == s["kept"]
    # The nearest match keeps far fewer; it says so and hints at hold.
    nearest = report["matching"]["per_rule"]["nearest"]["labelled"]
    assert s["kept"] > 2 * nearest
    rc, stdout, err = run(capsys, bag, "-o", tmp_path / "near", "--labels", "cmd_vel")
    assert rc == 0, err
    assert any(x.startswith("hint:") and "--match last" in x for x in stdout.splitlines())
    # The last command is about 18 s before the end of the bag: no max-age, every later scan.
    rc, _, err = run(
        capsys, bag, "-o", tmp_path / "inf", "--labels", "cmd_vel", "--match", "last",
        "--max-age", "inf",
    )  # fmt: skip
    assert rc == 0, err
    report = json.loads((tmp_path / "inf" / "report.json").read_text())
    assert report["matching"]["per_rule"]["last"]["labelled"] == has.sum()
    assert CLASS_INDEX["stop"] in set(cmd_classes.tolist())


def test_no_bare_sklearn_warning_on_stderr(tmp_path):
    """Several short bags, a block split and a class with fewer scans than folds: one own line."""
    paths = []
    for i in range(3):
        classes = ["forward", "left"] * 40
        classes[10 + 30 * i] = "right"  # one right scan in three different blocks
        bag = write_drive_bag(
            tmp_path / f"short{i}.bag", n_scans=80, classes=classes, t0=T0 + i * 100 * S
        )
        paths.append(str(bag.path))
    out = tmp_path / "o"
    cmd = [sys.executable, "-m", "data_tools.cli", "bag", *paths, "-o", str(out), "--quiet"]
    proc = subprocess.run(
        [*cmd, "--split", "blocks", "--block-seconds", "4"],
        capture_output=True,
        text=True,
        check=False,
        cwd=Path(__file__).resolve().parents[2],
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    notes = [x for x in proc.stdout.splitlines() if x.startswith("note:")]
    # (the bags have no /tf_static: the frame note, one line, comes last)
    assert notes[-1].startswith("note: no transform from base_link to the scan frame")
    notes = notes[:-1]
    assert notes == [
        "note: the block split has 4 folds, more than the scans of right (3): the test share of "
        "such a class is whatever its blocks give",
        "note: no test rows for right (3 train): the test scores do not cover it",
    ]
    report = json.loads((out / "report.json").read_text())
    assert report["split"]["notes"] == [notes[0].removeprefix("note: ")]


@pytest.mark.parametrize(("value", "shown"), [("-1", "-1.0"), ("nan", "nan")])
def test_bad_max_age_is_one_line(tmp_path, capsys, value, shown):
    bag = write_drive_bag(tmp_path / "d.bag")
    rc, _, err = run(capsys, bag.path, "-o", tmp_path / "o", "--match", "last", "--max-age", value)
    assert rc == 2
    assert err.strip().splitlines() == [
        f"aisra-extract: error: --max-age must be a number of seconds ≥ 0 or inf, got {shown}"
    ]
