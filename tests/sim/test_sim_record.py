"""A recorded demonstration is a real bag: rosbags reads it, aisra-extract labels it right."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from rosbags.highlevel import AnyReader

from aisra.labels import classify_joy
from sim.record import START_NS, record
from sim.world import get_world

NAMES = {"rosbag1": "demo.bag", "sqlite3": "demo_sqlite3", "mcap": "demo_mcap"}


@pytest.mark.parametrize("fmt", sorted(NAMES))
def test_record_writes_consistent_topics(tmp_path, fmt: str) -> None:
    bag = tmp_path / NAMES[fmt]
    episode, recorder = record(get_world("room"), bag, minutes=0.5, seed=3, fmt=fmt)
    assert recorder.counts == {"scan": 150, "joy": 150, "cmd_vel": 150, "odom": 300}
    assert recorder.labels == episode.classes  # the scripted driver drove what it demonstrated
    stamps: dict[str, list[int]] = {}
    joy_classes = []
    twists = []
    with AnyReader([bag]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == {
            "/scan": "sensor_msgs/msg/LaserScan",
            "/joy": "sensor_msgs/msg/Joy",
            "/cmd_vel": "geometry_msgs/msg/Twist",
            "/odom": "nav_msgs/msg/Odometry",
        }
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            stamps.setdefault(conn.topic, []).append(t)
            if conn.topic != "/cmd_vel":
                header_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                assert header_ns == t
            if conn.topic == "/joy":
                joy_classes.append(int(classify_joy(np.asarray([msg.axes]))[0]))
            if conn.topic == "/cmd_vel":
                twists.append((msg.linear.x, msg.angular.z))
            if conn.topic == "/scan":
                assert len(msg.ranges) == 360 and msg.range_max == pytest.approx(3.5)
    scan = np.asarray(stamps["/scan"])
    joy = np.asarray(stamps["/joy"])
    assert scan[0] == START_NS
    np.testing.assert_array_equal(np.diff(scan), 200_000_000)  # 5 Hz
    np.testing.assert_array_equal(joy - scan, 10_000_000)  # each reaction 10 ms after its scan
    assert np.all(np.asarray(stamps["/cmd_vel"]) > joy)
    assert len(stamps["/odom"]) == 300
    # the Twists are the classes the joystick names
    from aisra.labels import classify_motion

    lin, ang = np.asarray(twists).T
    np.testing.assert_array_equal(classify_motion(lin, ang), joy_classes)


def test_extractor_reads_recorded_bags_with_the_right_labels(tmp_path) -> None:
    from data_tools.cli import main as extract

    bags, episodes = [], []
    for world, fmt in (("room", "rosbag1"), ("house", "mcap")):
        bag = tmp_path / f"{world}{'.bag' if fmt == 'rosbag1' else '_mcap'}"
        ep, _ = record(get_world(world), bag, minutes=2.0, seed=5, fmt=fmt)
        bags.append(bag)
        episodes.append(ep)
    out = tmp_path / "dataset"
    assert extract(["bag", *map(str, bags), "-o", str(out), "--quiet"]) == 0
    df = pd.read_csv(out / "dataset.csv")
    assert len(df) == 1200  # every scan labelled
    want: dict[str, int] = {}
    for ep in episodes:
        for name, n in ep.classes.items():
            want[name] = want.get(name, 0) + n
    assert df["label"].value_counts().to_dict() == want
    # the same labels from /cmd_vel instead of /joy
    out2 = tmp_path / "dataset_twist"
    assert extract(["bag", *map(str, bags), "-o", str(out2), "--labels", "cmd_vel", "--quiet"]) == 0
    df2 = pd.read_csv(out2 / "dataset.csv")
    assert (
        df2.sort_values(["bag", "stamp_ns"])["label"].tolist()
        == df.sort_values(["bag", "stamp_ns"])["label"].tolist()
    )


def test_dagger_recording_labels_the_teacher_and_logs_what_drove(tmp_path, sim_model) -> None:
    from collections import Counter

    from aisra.control import Controller
    from aisra.labels import CLASS_NAMES
    from aisra.policy import OnnxPolicy
    from aisra.scan import ScanGeometry
    from sim.drive import PolicyDriver

    bag = tmp_path / "dagger.bag"
    episode, recorder = record(
        get_world("house"), bag, minutes=0.5, seed=8, learner=PolicyDriver(sim_model), beta=0.0
    )
    assert episode.driver == "dagger"
    joy: Counter[str] = Counter()
    scans, twists = [], []
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/joy":
                joy[CLASS_NAMES[int(classify_joy(np.asarray([msg.axes]))[0])]] += 1
            elif conn.topic == "/cmd_vel":
                twists.append((msg.linear.x, msg.angular.z))
            elif conn.topic == "/scan":
                scans.append((np.asarray(msg.ranges), ScanGeometry.from_msg(msg)))
    assert dict(joy) == recorder.labels  # /joy: the scripted teacher's commands
    # /cmd_vel: with beta 0 the model drove every scan; replaying the scans through the
    # controller gives the same commands
    controller = Controller(OnnxPolicy(sim_model))
    replay = []
    for ranges, geometry in scans:
        d = controller.step(ranges, geometry)
        replay.append((d.linear, d.angular))
    assert len(twists) == len(replay) == 150
    np.testing.assert_allclose(twists, replay, atol=1e-6)
