"""``aisra-extract bag`` expresses scans in the robot's base frame: TF from the bag, or by hand.

Most bags here are written with ``data_tools.bagwrite``: 360-beam scans (1°, from 0°) with a wall
at 2 m and one near return, labelled from ``/joy``; a near return at the laser's ``b``° must land
on the canonical beam of its bearing in the base frame.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aisra.mounting import Mounting
from aisra.scan import ScanGeometry, preprocess_scan
from data_tools import bagread
from data_tools.bagwrite import BagWriter
from data_tools.cli import main
from tests.data_tools.bags import MS, SCAN_PERIOD, T0, joy_axes

BEAMS = [f"range_{i}" for i in range(360)]
Transform = tuple[str, str, Sequence[float], Sequence[float]]


def q_yaw(deg: float) -> tuple[float, float, float, float]:
    a = math.radians(deg)
    return (0.0, 0.0, math.sin(a / 2), math.cos(a / 2))


def q_roll_pi_then_yaw(deg: float) -> tuple[float, float, float, float]:
    """Yaw ``deg`` of a laser turned upside down (a roll of 180° about its own x axis)."""
    a = math.radians(deg) / 2
    # q_yaw * q_roll(π) = (cos a·1, sin a·1, 0, 0) in (x, y, z, w) with q_roll = (1, 0, 0, 0)
    return (math.cos(a), math.sin(a), 0.0, 0.0)


def write_bag(
    path: Path,
    *,
    near_beam: int = 0,
    near: float = 0.5,
    frame: str = "base_scan",
    static: Sequence[Transform] = (),
    tf: Sequence[Sequence[Transform]] = (),
    tf_type: str = "tf2_msgs/msg/TFMessage",
    n: int = 40,
    fmt: str | None = None,
) -> Path:
    """``n`` scans; ``static`` on /tf_static at the start; ``tf[k]`` on /tf before scan k."""
    with BagWriter(path, fmt) as w:  # type: ignore[arg-type]
        if static:
            w.write_tf("/tf_static", T0 - MS, list(static))
        for k in range(n):
            t = T0 + k * SCAN_PERIOD
            if k < len(tf):
                w.write_tf("/tf", t - MS, list(tf[k]), msgtype=tf_type)
            r = np.full(360, 2.0, dtype=np.float32)
            r[near_beam] = near
            w.write_scan(
                "/scan",
                t,
                r,
                angle_min=0.0,
                angle_increment=math.pi / 180,
                range_min=0.12,
                range_max=3.5,
                frame_id=frame,
            )
            w.write_joy("/joy", t + 30 * MS, joy_axes("forward" if k % 2 else "left"))
    return path


def extract(capsys, bags: Sequence[Path], out: Path, *args: str) -> tuple[pd.DataFrame, dict, str]:
    rc = main(["bag", *map(str, bags), "-o", str(out), "--quiet", *args])
    stdout, err = capsys.readouterr()
    assert rc == 0, err
    return pd.read_csv(out / "dataset.csv"), json.loads((out / "report.json").read_text()), stdout


def near_beams(df: pd.DataFrame) -> set[int]:
    x = df[BEAMS].to_numpy()
    return {int(i) for i in np.flatnonzero((x < 1.5).any(axis=0))}


def test_a_laser_yawed_90_degrees_in_tf_static(tmp_path, capsys, bag_format):
    name = {"rosbag1": "b.bag", "sqlite3": "b", "mcap": "b_mcap"}[bag_format]
    bag = write_bag(
        tmp_path / name,
        near_beam=270,  # the laser's −90°
        frame="rplidar_link",
        static=[("base_link", "rplidar_link", (0.004, 0.0, 0.2), q_yaw(90))],
        fmt=bag_format,
    )
    df, report, stdout = extract(capsys, [bag], tmp_path / "o")
    assert near_beams(df) == {0}  # straight ahead of the robot
    f = report["bags"][0]["frames"]["scan_frames"][0]
    assert (f["frame_id"], f["source"], f["chain"]) == (
        "rplidar_link",
        "tf_static",
        ["base_link", "rplidar_link"],
    )
    assert f["mounting"]["yaw_deg"] == pytest.approx(90.0)
    assert f["mounting"]["x"] == pytest.approx(0.004) and f["offset_applied"] is False
    assert f["scans"] == 40
    assert (
        "    frame: 'rplidar_link' in base_link: yaw 90.0°, x 0.004 m, y 0 m "
        "(tf_static: base_link -> rplidar_link); offset not applied (--reproject)"
    ) in stdout.splitlines()
    assert "note:" not in stdout
    assert report["frame"]["base_frame"] == "base_link"
    assert report["frame"]["mountings"][0]["bags"] == [name]


def test_a_chain_of_two_transforms_and_another_base_frame(tmp_path, capsys):
    # base_footprint → base_link (up 0.01 m) → laser_mount (yaw 90°) → laser (yaw 90°, 0.05 m
    # along the mount's x): the laser faces backwards, 0.05 m to the robot's left.
    static = [
        ("base_footprint", "base_link", (0.0, 0.0, 0.01), q_yaw(0)),
        ("base_link", "laser_mount", (0.0, 0.0, 0.15), q_yaw(90)),
        ("laser_mount", "laser", (0.05, 0.0, 0.0), q_yaw(90)),
        ("base_link", "camera_link", (0.1, 0.0, 0.3), q_yaw(0)),  # another branch
    ]
    bag = write_bag(tmp_path / "c.bag", near_beam=180, frame="laser", static=static)
    df, report, _ = extract(capsys, [bag], tmp_path / "o", "--base-frame", "base_footprint")
    assert near_beams(df) == {0}  # the laser's 180° is the robot's ahead
    f = report["bags"][0]["frames"]["scan_frames"][0]
    assert f["chain"] == ["base_footprint", "base_link", "laser_mount", "laser"]
    m = f["mounting"]
    assert abs(m["yaw_deg"]) == pytest.approx(180.0)
    assert (m["x"], m["y"], m["upside_down"]) == (pytest.approx(0.0, abs=1e-9), 0.05, False)
    # Up and down a tree: from the camera's frame to the laser's.
    _, report2, _ = extract(capsys, [bag], tmp_path / "o2", "--base-frame", "camera_link")
    f2 = report2["bags"][0]["frames"]["scan_frames"][0]
    assert f2["chain"] == ["camera_link", "base_link", "laser_mount", "laser"]
    assert f2["mounting"]["x"] == pytest.approx(-0.1) and f2["mounting"]["y"] == 0.05


def test_an_upside_down_laser_is_mirrored(tmp_path, capsys):
    bag = write_bag(
        tmp_path / "u.bag",
        near_beam=40,
        frame="laser",
        static=[("base_link", "laser", (0.0, 0.0, 0.2), q_roll_pi_then_yaw(0))],
    )
    df, report, stdout = extract(capsys, [bag], tmp_path / "o")
    assert near_beams(df) == {320}  # 40° to the laser's left is 40° to the robot's right
    assert report["bags"][0]["frames"]["scan_frames"][0]["mounting"]["upside_down"] is True
    assert "upside down (tf_static: base_link -> laser)" in stdout
    # By hand, the same.
    plain = write_bag(tmp_path / "p.bag", near_beam=40)
    df2, report2, _ = extract(capsys, [plain], tmp_path / "o2", "--laser-upside-down")
    assert near_beams(df2) == {320}
    assert report2["bags"][0]["frames"]["scan_frames"][0]["source"] == "options"


def test_no_transform_and_no_option_is_one_note(tmp_path, capsys):
    bags = [write_bag(tmp_path / f"n{i}.bag", near_beam=10) for i in range(2)]
    df, report, stdout = extract(capsys, bags, tmp_path / "o")
    assert near_beams(df) == {10}
    notes = [line for line in stdout.splitlines() if line.startswith("note:")]
    assert notes == [
        "note: no transform from base_link to the scan frame and no --laser-* options, so the "
        "scans are taken as facing the robot's ahead: n0.bag: 'base_scan', n1.bag: 'base_scan'"
    ]
    assert report["frame"]["assumed_base"] == ["n0.bag: 'base_scan'", "n1.bag: 'base_scan'"]
    f = report["bags"][0]["frames"]["scan_frames"][0]
    assert (f["source"], f["mounting"]["yaw_rad"]) == ("none", 0.0)


def test_laser_options_by_hand(tmp_path, capsys):
    bag = write_bag(tmp_path / "h.bag", near_beam=270)
    df, report, stdout = extract(capsys, [bag], tmp_path / "o", "--laser-yaw", "1.5707963")
    assert near_beams(df) == {0}
    assert "note:" not in stdout and "(--laser-* options)" in stdout
    f = report["bags"][0]["frames"]["scan_frames"][0]
    assert f["source"] == "options" and f["bag_transform"] is None
    assert report["options"]["laser_yaw"] == 1.5707963
    rc = main(["bag", str(bag), "-o", str(tmp_path / "bad"), "--laser-x", "nan", "--quiet"])
    assert rc == 2 and "--laser-x must be a finite number" in capsys.readouterr().err


def test_ros1_tf_message_on_tf_with_a_moving_odometry(tmp_path, capsys):
    # Old ROS 1 style: the mounting on /tf (tf/tfMessage, /-prefixed names) at every scan,
    # beside odom → base_link, which moves and is no mounting.
    tf = [
        [
            ("/base_link", "/laser", (-0.02, 0.0, 0.1), q_yaw(180)),
            ("odom", "base_link", (0.01 * k, 0.0, 0.0), q_yaw(k)),
        ]
        for k in range(40)
    ]
    bag = write_bag(
        tmp_path / "r1.bag", near_beam=180, frame="/laser", tf=tf, tf_type="tf/msg/tfMessage"
    )
    df, report, _ = extract(capsys, [bag], tmp_path / "o")
    assert near_beams(df) == {0}
    frames = report["bags"][0]["frames"]
    f = frames["scan_frames"][0]
    assert (f["frame_id"], f["source"], f["chain"]) == ("/laser", "tf", ["base_link", "laser"])
    assert frames["tf_constants_read"] is True
    assert frames["static_frames"] == ["base_link", "laser"]  # odom → base_link moves: left out


def test_reproject_measures_from_the_base_origin(tmp_path, capsys):
    # The laser 0.1 m behind the base origin: a return 1.1 m ahead of it is 1.0 m from the base.
    bag = write_bag(
        tmp_path / "x.bag",
        near_beam=0,
        near=1.1,
        frame="laser",
        static=[("base_link", "laser", (-0.1, 0.0, 0.2), q_yaw(0))],
    )
    df, _, stdout = extract(capsys, [bag], tmp_path / "o")
    assert df["range_0"].to_numpy() == pytest.approx(1.1)
    assert "offset not applied (--reproject)" in stdout
    df, report, stdout = extract(capsys, [bag], tmp_path / "o2", "--reproject")
    assert df["range_0"].to_numpy() == pytest.approx(1.0, abs=1e-5)
    assert "; offset applied" in stdout
    assert report["frame"]["reprojected"] is True
    assert report["bags"][0]["frames"]["scan_frames"][0]["offset_applied"] is True


def test_bags_with_different_mountings_give_one_base_frame_dataset(tmp_path, capsys):
    ahead = write_bag(tmp_path / "a.bag", near_beam=20, frame="laser")  # no TF: as is
    yawed = write_bag(
        tmp_path / "y.bag",
        near_beam=290,  # the laser's −70° = the robot's 20°
        frame="laser",
        static=[("base_link", "laser", (0.0, 0.0, 0.0), q_yaw(90))],
    )
    df, report, _ = extract(capsys, [ahead, yawed], tmp_path / "o")
    for bag in ("a.bag", "y.bag"):
        assert near_beams(df[df["bag"] == bag]) == {20}
    assert sorted(m["source"] for m in report["frame"]["mountings"]) == ["none", "tf_static"]


def test_the_real_neato_recording_with_its_own_tf_static(tmp_path, capsys, real_bag):
    """The Neato's laser faces backwards (base_link → base_laser_link, yaw 180°): the robot's
    forward sector in the dataset is the laser's 180° sector of the raw scans."""
    bag = real_bag("neato_keyboard_ros2")
    df, report, stdout = extract(
        capsys, [bag], tmp_path / "o", "--labels", "cmd_vel", "--match", "last", "--per-topic"
    )
    frames = report["bags"][0]["frames"]
    f = frames["scan_frames"][0]
    assert (f["frame_id"], f["source"], f["chain"]) == (
        "base_laser_link",
        "tf_static",
        ["base_link", "base_laser_link"],
    )
    assert abs(f["mounting"]["yaw_deg"]) == pytest.approx(180.0, abs=1e-3)
    assert f["mounting"]["upside_down"] is False
    # /tf_static gives base_laser_link twice (x −0.1016 then −0.084): the last one wins.
    assert f["mounting"]["x"] == pytest.approx(-0.084)
    assert frames["static_conflicts"] == ["base_laser_link"]
    assert "frame: 'base_laser_link' in base_link: yaw 180.0°" in stdout
    assert "note: no transform" not in stdout

    scans = pd.read_csv(tmp_path / "o" / "scans.csv")
    raw: dict[int, tuple[np.ndarray, ScanGeometry]] = {}
    with bagread.open_bag(bag) as reader:
        conns = [c for c in reader.connections if c.topic == "/scan"]
        for _, t, msg in bagread.read_messages(reader, bag, conns):
            raw[t] = (np.asarray(msg.ranges, dtype=np.float32), ScanGeometry.from_msg(msg))
    assert len(scans) == len(raw) == 243
    g = next(iter(raw.values()))[1]
    assert (g.count, g.angle_min) == (361, pytest.approx(-math.pi))  # beam j at (j − 180)°
    # The robot's forward sector, ±30°: canonical beams 330…359, 0…30.
    front = [*range(330, 360), *range(0, 31)]
    checked = 0
    for _, row in scans.iterrows():
        r, g = raw[int(row["stamp_ns"])]
        got = row[[f"range_{i}" for i in front]].to_numpy(float)
        # The laser's beam at (k + 180)° is raw beam k (and beam 0 shares 180° with beam 360).
        ok = (r >= g.range_min) & (r <= g.range_max) & (r > 0)
        want = np.where(ok, r, g.range_max)[[k % 360 for k in front]]
        want[front.index(0)] = min(want[front.index(0)], np.where(ok, r, np.inf)[360])
        np.testing.assert_allclose(got, want, rtol=1e-6)
        # …and it is the shared preprocessing on the rotated geometry, not on the raw one.
        base = preprocess_scan(r, Mounting(yaw=math.pi).geometry(g)).ranges
        np.testing.assert_allclose(row[BEAMS].to_numpy(float), base, rtol=1e-6)
        checked += int(ok[[k % 360 for k in front]].sum())
    assert checked > 1000  # real returns, not only the invalid value
    # Without the mounting the same sector would have been the laser's own ahead: different.
    df0, _, _ = extract(
        capsys,
        [bag],
        tmp_path / "o0",
        "--labels",
        "cmd_vel",
        "--match",
        "last",
        "--laser-yaw",
        "0",
    )
    assert not np.allclose(df0[BEAMS].to_numpy(), df[BEAMS].to_numpy())
