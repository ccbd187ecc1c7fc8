"""aisra-extract bag on bags with known scans and commands, in all three storage formats."""

from __future__ import annotations

import json
import sqlite3

import numpy as np
import pandas as pd
import pytest

from data_tools.cli import main
from tests.data_tools.bags import BAG_NAMES, MS, scan_index, write_drive_bag


def extract(capsys, *args) -> tuple[int, str, str]:
    rc = main(["bag", *map(str, args), "--quiet"])
    out, err = capsys.readouterr()
    return rc, out, err


def load(out_dir) -> tuple[pd.DataFrame, dict, dict]:
    df = pd.read_csv(out_dir / "dataset.csv")
    report = json.loads((out_dir / "report.json").read_text())
    scaler = json.loads((out_dir / "scaler.json").read_text())
    return df, report, scaler


def test_every_scan_gets_the_class_of_its_command(tmp_path, capsys, drive_bag):
    out = tmp_path / "out"
    rc, stdout, _ = extract(capsys, drive_bag.path, "-o", out, "--test-size", "0.2")
    assert rc == 0
    df, report, _ = load(out)
    assert len(df) == 45
    assert list(df.columns[:3]) == ["stamp_ns", "bag", "block"]
    assert list(df.columns[3:363]) == [f"range_{i}" for i in range(360)]
    assert list(df.columns[363:]) == ["label", "split"]
    for _, row in df.iterrows():
        k = scan_index(row["range_0"])
        assert row["label"] == drive_bag.classes[k]
        assert row["stamp_ns"] == drive_bag.scan_stamps[k]
    assert set(df["bag"]) == {drive_bag.path.name}
    # The LDS-01's 0.0 at beam 90 became range_max and was counted.
    assert np.allclose(df["range_90"], 3.5)
    assert report["invalid_returns_per_scan"] == 1.0
    # Stratified: one scan of each of the 9 classes in test.
    assert report["splits"]["test"] == {c: 1 for c in report["classes"]}
    assert (df["split"] == "test").sum() == 9
    assert report["scans"] == {
        "read": 45,
        "kept": 45,
        "dropped": {"no_label_within_tolerance": 0, "class_filtered": 0, "unusable_scan": 0},
    }
    assert report["messages_read"] == {"/scan": 45, "/joy": 45}
    assert report["geometry"][0]["beams"] == 360
    assert report["bags"][0]["scan_rate_hz"] == pytest.approx(5.0)
    assert "45 kept" in stdout


def test_the_three_storage_formats_give_the_same_dataset(tmp_path, capsys):
    frames = []
    for fmt, name in BAG_NAMES.items():
        bag = write_drive_bag(tmp_path / name, fmt)
        rc, _, _ = extract(capsys, bag.path, "-o", tmp_path / f"out_{fmt}")
        assert rc == 0
        frames.append(pd.read_csv(tmp_path / f"out_{fmt}" / "dataset.csv").drop(columns="bag"))
    pd.testing.assert_frame_equal(frames[0], frames[1])
    pd.testing.assert_frame_equal(frames[0], frames[2])


def test_tolerance_is_inclusive_and_drops_are_counted(tmp_path, capsys, bag_format):
    # Scans one second apart; the command 100 ms after even scans, 100 ms + 1 µs after odd ones.
    offsets = [100 * MS + (k % 2) * 1000 for k in range(20)]
    bag = write_drive_bag(
        tmp_path / BAG_NAMES[bag_format],
        bag_format,
        n_scans=20,
        period=1000 * MS,
        offsets=offsets,
        classes=["forward", "left"],
    )
    rc, _, _ = extract(capsys, bag.path, "-o", tmp_path / "o")
    assert rc == 0
    df, report, _ = load(tmp_path / "o")
    assert sorted(scan_index(v) for v in df["range_0"]) == list(range(0, 20, 2))
    assert report["scans"]["dropped"]["no_label_within_tolerance"] == 10
    rc, _, _ = extract(capsys, bag.path, "-o", tmp_path / "o2", "--tolerance", "0.1001")
    assert rc == 0 and len(pd.read_csv(tmp_path / "o2" / "dataset.csv")) == 20


def test_classes_subset_counts_the_rest_as_filtered(tmp_path, capsys):
    bag = write_drive_bag(tmp_path / "d.bag")
    rc, _, _ = extract(capsys, bag.path, "-o", tmp_path / "o", "--classes", "right,forward,left")
    assert rc == 0
    df, report, _ = load(tmp_path / "o")
    assert set(df["label"]) == {"forward", "left", "right"}
    assert len(df) == 15
    assert report["classes"] == ["forward", "left", "right"]
    s = report["scans"]
    assert s["dropped"]["class_filtered"] == 30
    assert s["kept"] + sum(s["dropped"].values()) == s["read"] == 45


@pytest.mark.parametrize("label", ["cmd_vel", "cmd_vel_stamped", "odom"])
def test_twist_and_odometry_labels(tmp_path, capsys, label):
    bag = write_drive_bag(tmp_path / "d.bag", label=label)
    flag = "odom" if label == "odom" else "cmd_vel"
    rc, _, err = extract(capsys, bag.path, "-o", tmp_path / "o", "--labels", flag)
    assert rc == 0, err
    df, _, _ = load(tmp_path / "o")
    assert [bag.classes[scan_index(v)] for v in df["range_0"]] == df["label"].tolist()
    assert len(df) == 45


def test_header_stamps(tmp_path, capsys):
    # Receive times lag: scans by 50 ms, commands by 300 ms; header stamps are 5 ms apart.
    bag = write_drive_bag(
        tmp_path / "d_mcap",
        "mcap",
        label="cmd_vel_stamped",
        label_offset_ns=5 * MS,
        n_scans=45,
        period=1000 * MS,
        receive_delay_ns=50 * MS,
        label_receive_delay_ns=300 * MS,
    )
    rc, _, _ = extract(capsys, bag.path, "-o", tmp_path / "recv", "--labels", "cmd_vel")
    assert rc == 2  # by receive time nothing matches within 100 ms
    rc, _, err = extract(
        capsys,
        bag.path,
        "-o",
        tmp_path / "hdr",
        "--labels",
        "cmd_vel",
        "--stamp",
        "header",
        "--tolerance",
        "0.01",
    )
    assert rc == 0, err
    df, _, _ = load(tmp_path / "hdr")
    assert len(df) == 45
    assert df["stamp_ns"].isin(bag.scan_stamps).all()


def test_header_stamps_need_a_header(tmp_path, capsys):
    bag = write_drive_bag(tmp_path / "d.bag", label="cmd_vel")
    rc, _, err = extract(
        capsys, bag.path, "-o", tmp_path / "o", "--labels", "cmd_vel", "--stamp", "header"
    )
    assert rc == 2 and "has no header" in err


def test_block_split_keeps_time_blocks_whole(tmp_path, capsys):
    bag = write_drive_bag(tmp_path / "d.bag", n_scans=600, classes=["forward", "left", "right"])
    rc, _, err = extract(
        capsys, bag.path, "-o", tmp_path / "o", "--split", "blocks", "--block-seconds", "5"
    )
    assert rc == 0, err
    df, report, _ = load(tmp_path / "o")
    assert df["block"].nunique() == 24  # 120 s in 5 s blocks
    assert (df.groupby("block")["split"].nunique() == 1).all()
    frac = (df["split"] == "test").mean()
    assert 0.15 < frac < 0.35
    assert set(report["splits"]["test"]) == {"forward", "left", "right"}


def test_scaler_is_fitted_on_train_rows_only(tmp_path, capsys):
    bag = write_drive_bag(tmp_path / "d.bag", n_scans=90)
    rc, _, _ = extract(capsys, bag.path, "-o", tmp_path / "o")
    assert rc == 0
    df, _, scaler = load(tmp_path / "o")
    train = df[df["split"] == "train"]
    cols = [f"range_{i}" for i in range(360)]
    np.testing.assert_allclose(scaler["data_min"], train[cols].min().to_numpy(), rtol=1e-6)
    np.testing.assert_allclose(scaler["data_max"], train[cols].max().to_numpy(), rtol=1e-6)
    # range_0 encodes the scan index, so the full data's max differs unless the last scan is train.
    assert scaler["data_max"][0] == pytest.approx(train["range_0"].max())
    assert scaler["n_samples_seen"] == len(train)
    # The CSV keeps metres.
    assert df["range_1"].max() == pytest.approx(2.0)


def test_parquet_holds_the_same_rows(tmp_path, capsys):
    bag = write_drive_bag(tmp_path / "d.bag")
    assert extract(capsys, bag.path, "-o", tmp_path / "c")[0] == 0
    assert extract(capsys, bag.path, "-o", tmp_path / "p", "--format", "parquet")[0] == 0
    csv = pd.read_csv(tmp_path / "c" / "dataset.csv")
    pq = pd.read_parquet(tmp_path / "p" / "dataset.parquet")
    pd.testing.assert_frame_equal(csv, pq, check_dtype=False)
    assert not (tmp_path / "p" / "dataset.csv").exists()


def test_per_topic_tables(tmp_path, capsys):
    bag = write_drive_bag(
        tmp_path / "d.bag", offsets=[30 * MS] * 40 + [150 * MS] * 5, n_scans=45, period=1000 * MS
    )
    assert extract(capsys, bag.path, "-o", tmp_path / "o", "--per-topic")[0] == 0
    scans = pd.read_csv(tmp_path / "o" / "scans.csv")
    labels = pd.read_csv(tmp_path / "o" / "labels.csv")
    assert len(scans) == 45 and len(labels) == 45  # all scans read, also the unmatched ones
    assert len(pd.read_csv(tmp_path / "o" / "dataset.csv")) == 40
    assert [c for c in labels.columns if c.startswith("axis_")] == [f"axis_{i}" for i in range(6)]
    first = labels.iloc[0]
    assert (first["axis_1"], first["axis_0"], first["label"]) == (1.0, 0.0, "forward")


def test_several_bags_keep_their_names_and_distinct_blocks(tmp_path, capsys):
    a = write_drive_bag(tmp_path / "a.bag", n_scans=100)
    b = write_drive_bag(tmp_path / "b_mcap", "mcap", n_scans=100, t0=a.scan_stamps[0])
    rc, _, _ = extract(capsys, a.path, b.path, "-o", tmp_path / "o")
    assert rc == 0
    df, report, _ = load(tmp_path / "o")
    assert df["bag"].value_counts().to_dict() == {"a.bag": 100, "b_mcap": 100}
    blocks = df.groupby("bag")["block"].agg(set)
    assert not blocks["a.bag"] & blocks["b_mcap"]
    assert report["messages_read"] == {"/scan": 200, "/joy": 200}


def test_ros2_bag_without_type_definitions_uses_the_jazzy_typestore(tmp_path, capsys):
    """Bags from older rosbag2 versions carry no message definitions."""
    bag = write_drive_bag(tmp_path / "humble", "sqlite3")
    db = next(bag.path.glob("*.db3"))
    assert db.name == "humble.db3"
    with sqlite3.connect(db) as conn:
        conn.execute("DELETE FROM message_definitions")
    rc, _, err = extract(capsys, bag.path, "-o", tmp_path / "o")
    assert rc == 0, err
    df, _, _ = load(tmp_path / "o")
    assert [bag.classes[scan_index(v)] for v in df["range_0"]] == df["label"].tolist()


def test_info_in_every_format(capsys, drive_bag):
    assert main(["info", "--json", str(drive_bag.path)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["messages"] == 90
    assert info["duration_s"] == pytest.approx(44 * 0.2 + 0.03, abs=1e-6)
    assert {t["topic"]: (t["type"], t["count"]) for t in info["topics"]} == {
        "/joy": ("sensor_msgs/msg/Joy", 45),
        "/scan": ("sensor_msgs/msg/LaserScan", 45),
    }
    assert info["scan"]["beams"] == 360 and info["scan"]["field_of_view_deg"] == 360.0
    assert main(["info", str(drive_bag.path)]) == 0
    assert "360 beams from 0.0° to 359.0°" in capsys.readouterr().out
