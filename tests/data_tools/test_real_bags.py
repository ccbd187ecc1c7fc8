"""The recordings of other people's robots in ../shared/data/real/."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from rosbags.highlevel import AnyReader

from aisra.scan import ScanGeometry, preprocess_scan
from data_tools.cli import main


def test_hokuyo_180_degrees_with_odometry_labels(tmp_path, capsys, real_bag):
    bag = real_bag("hokuyo_teleop_odom.bag")
    out = tmp_path / "o"
    rc = main(["bag", str(bag), "-o", str(out), "--labels", "odom", "--quiet", "--per-topic"])
    _, err = capsys.readouterr()
    assert rc == 0, err
    report = json.loads((out / "report.json").read_text())
    g = report["geometry"][0]
    assert (g["beams"], g["field_of_view_deg"], g["range_max"]) == (512, 180.0, pytest.approx(5.6))
    s = report["scans"]
    assert s["read"] == 826 and report["messages_read"] == {"/scan": 826, "/odom": 278}
    assert s["kept"] + sum(s["dropped"].values()) == 826
    # Odometry at ~3.4 Hz cannot cover every 10 Hz scan within 100 ms.
    assert s["dropped"]["no_label_within_tolerance"] > 0
    assert s["kept"] > 400
    df = pd.read_csv(out / "dataset.csv")
    assert len(df) == s["kept"]
    # The robot turned both ways and drove: the labels come from real twist, not one class.
    assert {"forward", "left", "right", "stop"} <= set(df["label"])
    # Behind the 180° scanner, every canonical beam is the invalid value (range_max).
    back = df[[f"range_{i}" for i in range(95, 266)]].to_numpy()
    assert np.allclose(back, 5.6)
    # In front, the dataset holds exactly what the shared preprocessing makes of each raw scan.
    with AnyReader([bag]) as reader:
        conn = next(c for c in reader.connections if c.topic == "/scan")
        for _, t, raw in reader.messages(connections=[conn]):
            msg = reader.deserialize(raw, conn.msgtype)
            if t in set(df["stamp_ns"]):
                break
    expect = preprocess_scan(msg.ranges, ScanGeometry.from_msg(msg)).ranges
    row = df[df["stamp_ns"] == t].iloc[0]
    np.testing.assert_allclose(row[[f"range_{i}" for i in range(360)]].to_numpy(float), expect)
    # The Hokuyo reports returns beyond range_max or below range_min; they were counted.
    assert 0 < report["invalid_returns_per_scan"] < 512
    scans = pd.read_csv(out / "scans.csv")
    assert len(scans) == 826
    # Each class's velocity as this person drove it: the median odometry twist of its train rows.
    driven = report["velocities"]["classes"]
    train = df[df["split"] == "train"]["label"].value_counts().to_dict()
    assert {c: v["rows"] for c, v in driven.items()} == train
    assert driven["forward"]["linear"] > 0.05 and driven["left"]["angular"] > 0.1
    assert driven["right"]["angular"] < -0.1 and abs(driven["stop"]["linear"]) < 0.05


def test_ydlidar_without_a_label_topic_is_a_clear_error(tmp_path, capsys, real_bag):
    bag = real_bag("ydlidar_scan_only.bag")
    rc = main(["bag", str(bag), "-o", str(tmp_path / "o"), "--quiet"])
    _, err = capsys.readouterr()
    assert rc == 2
    assert err.strip() == (
        f"aisra-extract: error: {bag}: no label topic '/joy'; the bag has /scan "
        "(sensor_msgs/msg/LaserScan, 190)"
    )
    assert not (tmp_path / "o").exists()


def test_info_on_both_recordings(capsys, real_bag):
    hokuyo = real_bag("hokuyo_teleop_odom.bag")
    ydlidar = real_bag("ydlidar_scan_only.bag")
    assert main(["info", str(hokuyo), str(ydlidar)]) == 0
    out = capsys.readouterr().out
    assert "/scan" in out and "tf/msg/tfMessage" in out and "1097" in out
    assert "512 beams from -90.0°" in out and "719 beams from -180.0°" in out
    assert main(["info", "--json", str(ydlidar)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["scan"]["beams"] == 719 and info["scan"]["range_max"] == 12.0
    assert info["topics"] == [
        {
            "topic": "/scan",
            "type": "sensor_msgs/msg/LaserScan",
            "count": 190,
            "rate_hz": pytest.approx(9.35, abs=0.01),
        }
    ]
