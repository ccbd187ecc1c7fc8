"""Issue #24 (7, 8): types a bag does not define, and what ``aisra-extract`` says it sees.

Bags whose ROS 1 connection records leave out nested definitions (as old recorders did) are
made by copying a bag written with rosbags, or a real recording, record for record.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
from rosbags.rosbag1 import Reader, Writer

from data_tools.bagwrite import BagWriter
from data_tools.cli import main
from data_tools.salvage import ros1_index_pos
from tests.data_tools.bags import MS, SCAN_PERIOD, T0, write_drive_bag
from tests.data_tools.test_errors import run_bad

SEP = "=" * 80


def strip_nested(src: Path, dst: Path, *, own: dict[str, str] | None = None) -> Path:
    """A copy of ROS 1 bag ``src`` whose connections define only their own type (no ``MSG:``
    sections for the types nested in it); ``own`` replaces a type's definition outright."""
    with Reader(src) as r, Writer(dst) as w:
        conns = {}
        for c in r.connections:
            msgdef = (own or {}).get(c.msgtype) or c.msgdef.data.split(SEP)[0].rstrip() + "\n"
            assert "MSG:" not in msgdef
            ext = c.ext
            conns[c.id] = w.add_connection(
                c.topic,
                c.msgtype,
                msgdef=msgdef,
                md5sum=c.digest,
                callerid=getattr(ext, "callerid", None),
                latching=getattr(ext, "latching", None),
            )
        for c, t, raw in r.messages():
            w.write(conns[c.id], t, raw)
    return dst


def cut_index(bag: Path) -> Path:
    """Cut ``bag`` inside its index: the messages are all there, the index is not."""
    pos = ros1_index_pos(bag)
    assert pos is not None
    data = bag.read_bytes()
    bag.write_bytes(data[: pos + 20])
    return bag


def extract(tmp_path: Path, bag: Path, *args: str) -> tuple[int, str, str]:
    return main(["bag", str(bag), "-o", str(tmp_path / "out"), "--quiet", *args]), "", ""


# --- item 7: nested types the bag does not define ------------------------------------------


def test_ros1_bag_without_nested_definitions_reads_whole(tmp_path, capsys):
    drive = write_drive_bag(tmp_path / "full.bag", "rosbag1")
    bag = strip_nested(drive.path, tmp_path / "old.bag")
    assert main(["info", "--json", str(bag)]) == 0
    out, err = capsys.readouterr()
    assert err == ""  # not taken for damage: nothing was salvaged
    assert json.loads(out)["scan"]["beams"] == 360
    assert main(["bag", str(bag), "-o", str(tmp_path / "o"), "--quiet"]) == 0
    capsys.readouterr()
    full = main(["bag", str(drive.path), "-o", str(tmp_path / "f"), "--quiet"])
    assert full == 0
    a = pd.read_csv(tmp_path / "o" / "dataset.csv")
    b = pd.read_csv(tmp_path / "f" / "dataset.csv")
    pd.testing.assert_frame_equal(a.drop(columns="bag"), b.drop(columns="bag"))


def test_damaged_ros1_bag_without_nested_definitions_is_salvaged(tmp_path, capsys):
    drive = write_drive_bag(tmp_path / "full.bag", "rosbag1")
    bag = cut_index(strip_nested(drive.path, tmp_path / "old.bag"))
    assert main(["bag", str(bag), "-o", str(tmp_path / "o"), "--quiet"]) == 0
    _, err = capsys.readouterr()
    assert "warning" in err and "index" in err and "read 90 message(s)" in err
    assert "KeyError" not in err
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["scans"]["read"] == 45


def test_type_still_undefined_is_one_line(tmp_path, capsys):
    drive = write_drive_bag(tmp_path / "full.bag", "rosbag1")
    lacking = "acme/Header header\nfloat32[] axes\nint32[] buttons\n"
    bag = strip_nested(drive.path, tmp_path / "odd.bag", own={"sensor_msgs/msg/Joy": lacking})
    line = run_bad(capsys, tmp_path, bag)
    assert line == (
        f"aisra-extract: error: {bag}: topic '/joy' has type sensor_msgs/msg/Joy, which needs "
        "acme/msg/Header: the bag does not define it and ROS 1 Noetic has no such type"
    )
    # info reads only the scans' types, which are whole: it still describes the bag
    assert main(["info", str(bag)]) == 0
    assert "360 beams" in capsys.readouterr().out


def test_real_ros1_bag_without_nested_definitions_damaged(tmp_path, capsys, real_bag):
    """The 2013 Hokuyo recording, its definitions cut back to their own types, index cut."""
    src = real_bag("hokuyo_teleop_odom.bag")
    bag = cut_index(strip_nested(src, tmp_path / "hokuyo_old.bag"))
    assert main(["info", str(bag)]) == 0
    out, err = capsys.readouterr()
    assert "index" in err and "read 2201 message(s)" in err
    assert "512 beams from -90.0°" in out
    assert main(["bag", str(bag), "--labels", "odom", "-o", str(tmp_path / "o"), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["bag", str(src), "--labels", "odom", "-o", str(tmp_path / "f"), "--quiet"]) == 0
    a = pd.read_csv(tmp_path / "o" / "dataset.csv")
    b = pd.read_csv(tmp_path / "f" / "dataset.csv")
    assert len(a) == 550
    pd.testing.assert_frame_equal(a.drop(columns="bag"), b.drop(columns="bag"))


# --- item 8: what the tool says it sees ----------------------------------------------------


def test_missing_label_topic_suggests_the_one_there(tmp_path, capsys):
    bag = write_drive_bag(tmp_path / "d.bag", label="cmd_vel")
    line = run_bad(capsys, tmp_path, bag.path)
    assert "no label topic '/joy'" in line
    assert line.endswith("; try --labels cmd_vel")


def test_missing_label_topic_suggests_the_topic_option(tmp_path, capsys):
    with BagWriter(tmp_path / "t.bag") as w:
        w.write_scan("/scan", T0, np.full(360, 2.0), angle_min=0.0, angle_increment=0.0175,
                     range_min=0.1, range_max=3.5)  # fmt: skip
        w.write_twist("/teleop/cmd", T0 + MS, 0.2, 0.0)
    line = run_bad(capsys, tmp_path, tmp_path / "t.bag")
    assert line.endswith("; try --labels cmd_vel --cmd-vel-topic /teleop/cmd")


def test_real_missing_label_topic_hint(tmp_path, capsys, real_bag):
    bag = real_bag("neato_keyboard_ros2")
    line = run_bad(capsys, tmp_path, bag)
    assert line.endswith("; try --labels cmd_vel or --labels odom")


def test_note_for_a_class_without_test_rows(tmp_path, capsys, real_bag):
    bag = real_bag("hokuyo_teleop_odom.bag")
    rc = main(["bag", str(bag), "--labels", "odom", "-o", str(tmp_path / "o"), "--quiet"])
    assert rc == 0
    out = capsys.readouterr().out
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["splits"]["test"].get("forward_left", 0) == 0
    assert report["splits"]["train"]["forward_left"] == 2
    assert (
        "note: no test rows for forward_left (2 train): the test scores do not cover it"
    ) in out.splitlines()


def test_no_note_when_every_class_is_tested(tmp_path, capsys):
    bag = write_drive_bag(tmp_path / "d.bag", n_scans=90)
    assert main(["bag", str(bag.path), "-o", str(tmp_path / "o"), "--quiet"]) == 0
    out = capsys.readouterr().out
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert all(v > 0 for v in report["splits"]["test"].values())
    assert "no test rows" not in out


def q_yaw(deg: float) -> tuple[float, float, float, float]:
    a = math.radians(deg)
    return (0.0, 0.0, math.sin(a / 2), math.cos(a / 2))


def write_commands(path: Path, *, keyboard: bool, static: bool = True) -> Path:
    """Scans in frame ``laser``; a keyboard's few /cmd_vel commands with silences between
    them, or a joystick's /joy axes streamed at every scan."""
    with BagWriter(path) as w:
        if static:
            w.write_tf("/tf_static", T0 - MS, [("base_link", "laser", (0.1, 0.0, 0.2), q_yaw(90))])
        for k in range(60):
            t = T0 + k * SCAN_PERIOD
            w.write_scan("/scan", t, np.full(360, 2.0), angle_min=0.0, angle_increment=0.0175,
                         range_min=0.1, range_max=3.5, frame_id="laser")  # fmt: skip
            if keyboard and k % 20 < 3:  # a key pressed for 0.6 s every 4 s
                w.write_twist("/cmd_vel", t + MS, 0.2 if k % 40 < 20 else 0.0, 0.5 * (k % 40 >= 20))
            if not keyboard:
                w.write_joy("/joy", t + MS, [math.sin(k / 7), math.cos(k / 5), 0.0])
    return path


def test_info_frame_and_mounting(tmp_path, capsys):
    bag = write_commands(tmp_path / "k.bag", keyboard=True)
    assert main(["info", str(bag)]) == 0
    out = capsys.readouterr().out
    assert (
        "    frame_id 'laser': in base_link: yaw 90.0°, x 0.1 m, y 0 m "
        "(tf_static: base_link -> laser)"
    ) in out.splitlines()
    bare = write_commands(tmp_path / "n.bag", keyboard=True, static=False)
    assert main(["info", "--json", str(bare)]) == 0
    (frame,) = json.loads(capsys.readouterr().out)["scan"]["frames"]
    assert frame["frame_id"] == "laser" and frame["source"] == "none"


def test_real_info_frame_and_mounting(capsys, real_bag):
    neato = real_bag("neato_keyboard_ros2")
    hokuyo = real_bag("hokuyo_teleop_odom.bag")
    assert main(["info", str(neato), str(hokuyo)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert (
        "    frame_id 'base_laser_link': in base_link: yaw 180.0°, x -0.084 m, y 0 m "
        "(tf_static: base_link -> base_laser_link)"
    ) in lines
    assert (
        "    frame_id 'base_laser': no transform to base_link in the bag (give --laser-* options)"
    ) in lines


def test_info_held_or_streamed(tmp_path, capsys):
    keys = write_commands(tmp_path / "k.bag", keyboard=True)
    joy = write_commands(tmp_path / "j.bag", keyboard=False)
    assert main(["info", "--json", str(keys)]) == 0
    (cmd,) = json.loads(capsys.readouterr().out)["label_topics"]
    assert (cmd["topic"], cmd["looks"], cmd["distinct_values"]) == ("/cmd_vel", "held", 2)
    assert main(["info", str(keys), str(joy)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert (
        "    /cmd_vel looks held (a keyboard?): 2 distinct command(s), sent only when they "
        "change; try --match last"
    ) in lines
    assert (
        "    /joy looks streamed (a joystick?): 60 distinct command(s); --match nearest suits it"
    ) in lines


def test_real_keyboard_looks_held(capsys, real_bag):
    bag = real_bag("neato_keyboard_ros2")
    assert main(["info", "--json", str(bag)]) == 0
    topics = {t["topic"]: t for t in json.loads(capsys.readouterr().out)["label_topics"]}
    assert topics["/cmd_vel"]["looks"] == "held"
    assert topics["/cmd_vel"]["distinct_values"] == 8
    assert "looks" not in topics["/odom"]  # measured, not a command
