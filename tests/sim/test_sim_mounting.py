"""The simulator's laser mounted otherwise: recordings with /tf_static, datasets in the robot's
frame, and a model trained at one mounting driving at another."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from data_tools.cli import main as extract_main
from sim.engine import SimConfig, Simulator
from sim.laser import LaserConfig
from sim.record import record
from sim.world import get_world

BEAMS = [f"range_{i}" for i in range(360)]


def extract(bag: Path, out: Path, capsys) -> tuple[pd.DataFrame, dict]:
    assert extract_main(["bag", str(bag), "-o", str(out), "--quiet"]) == 0, capsys.readouterr()
    capsys.readouterr()
    return pd.read_csv(out / "dataset.csv"), json.loads((out / "report.json").read_text())


def test_a_laser_at_90_degrees_gives_the_same_dataset(tmp_path, capsys):
    world = get_world("room")
    bags = {}
    for yaw in (0.0, math.pi / 2):
        config = SimConfig(laser=LaserConfig(noise_std=0.0, dropout=0.0, mount_yaw=yaw))
        bags[yaw] = tmp_path / f"yaw{round(math.degrees(yaw))}.bag"
        _, recorder = record(world, bags[yaw], minutes=0.3, seed=2, config=config)
        assert recorder.counts.get("tf_static", 0) == (1 if yaw else 0)
    plain, report0 = extract(bags[0.0], tmp_path / "d0", capsys)
    yawed, report = extract(bags[math.pi / 2], tmp_path / "d90", capsys)
    f = report["bags"][0]["frames"]["scan_frames"][0]
    assert (f["frame_id"], f["source"], f["chain"]) == (
        "base_scan",
        "tf_static",
        ["base_link", "base_scan"],
    )
    assert f["mounting"]["yaw_deg"] == pytest.approx(90.0)
    assert report0["bags"][0]["frames"]["scan_frames"][0]["source"] == "none"
    # The raw scans differ by a quarter turn; in the robot's frame they are the same scans
    # (the same drive: the driver saw the same), up to the ray caster's rounding.
    assert plain["label"].tolist() == yawed["label"].tolist()
    a, b = plain[BEAMS].to_numpy(), yawed[BEAMS].to_numpy()
    assert np.mean(np.abs(a - b) < 1e-3) > 0.999
    assert not np.allclose(np.roll(a, 90, axis=1), b, atol=1e-3)


def test_a_model_trained_at_plus_90_drives_at_0_and_180(tmp_path, capsys):
    pytest.importorskip("torch")
    from training.cli import main as train_main

    world = get_world("room")
    bag = tmp_path / "train.bag"
    laser = LaserConfig(mount_yaw=math.pi / 2)
    record(world, bag, minutes=3.0, seed=5, config=SimConfig(laser=laser))
    extract(bag, tmp_path / "data", capsys)
    model = tmp_path / "model"
    assert train_main([str(tmp_path / "data"), "-o", str(model), "--epochs", "20", "--quiet"]) == 0
    capsys.readouterr()
    # Drive the model in closed loop in an unseen world, the laser (clean, so that the world
    # looks the same from every mounting) at +90° as in training, at 0° and at 180°.
    from sim.drive import PolicyDriver

    class Fooled(PolicyDriver):
        """The model given the laser's own geometry as if it were the robot's."""

        def __init__(self, raw) -> None:
            super().__init__(model)
            self.raw = raw

        def decide(self, ranges, geometry):
            return super().decide(ranges, self.raw)

    def drive(yaw: float, fooled: bool = False):
        laser = LaserConfig(noise_std=0.0, dropout=0.0, mount_yaw=yaw)
        driver = Fooled(laser.geometry) if fooled else PolicyDriver(model)
        sim = Simulator(get_world("clutter:3"), SimConfig(laser=laser), seed=8)
        return sim.run(driver, 60.0)

    as_trained = drive(math.pi / 2)
    assert as_trained.distance > 1.0 and sum(as_trained.classes.values()) == 300
    poses = np.asarray(as_trained.trajectory)[:, 1:3]
    for yaw in (0.0, math.pi):
        ep = drive(yaw)
        # The same drive, decision for decision, up to the ray caster's rounding.
        assert ep.classes == as_trained.classes
        np.testing.assert_allclose(np.asarray(ep.trajectory)[:, 1:3], poses, atol=1e-3)
    # Read as if it faced forward, the laser facing backwards makes another drive.
    fooled = drive(math.pi, fooled=True)
    assert fooled.classes != as_trained.classes


def test_aisra_sim_record_takes_the_mounting(tmp_path, capsys):
    from sim.cli import main as sim_main

    bag = tmp_path / "m.bag"
    argv = ["record", "--world", "room", "--minutes", "0.1", "--seed", "1", "-o", str(bag)]
    assert sim_main([*argv, "--laser-yaw", "3.14159", "--laser-x", "-0.1", "--quiet"]) == 0
    capsys.readouterr()
    _, report = extract(bag, tmp_path / "d", capsys)
    f = report["bags"][0]["frames"]["scan_frames"][0]
    assert f["source"] == "tf_static"
    assert f["mounting"]["yaw_deg"] == pytest.approx(180.0, abs=1e-3)
    assert f["mounting"]["x"] == pytest.approx(-0.1)
