"""Trained on a laser yawed +90° (from the bag's /tf_static), driving with lasers mounted
otherwise: the grid is the robot's, so the model does not care which way the laser faced."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from aisra.control import Controller
from aisra.mounting import Mounting
from aisra.policy import OnnxPolicy
from aisra.scan import ScanGeometry
from training.cli import main as train_main

extract_cli = pytest.importorskip("data_tools.cli")
bagwrite = pytest.importorskip("data_tools.bagwrite")

T0 = 1_700_000_000_000_000_000
PERIOD = 200_000_000
AXES = {"forward": [0.0, 1.0], "left": [1.0, 0.0], "right": [-1.0, 0.0]}
G = ScanGeometry(0.0, math.pi / 180, 360, 0.12, 3.5)  # the laser's own geometry


def laser_view(base: np.ndarray, yaw_deg: int) -> np.ndarray:
    """What a laser yawed ``yaw_deg`` reports of base-frame scans: its beam j looks at the
    robot's (j + yaw)°."""
    return np.roll(base, -yaw_deg, axis=-1)


def test_trained_at_90_degrees_drives_at_0_and_180(
    tmp_path: Path,
    synthetic: Callable[..., tuple[np.ndarray, np.ndarray]],
    capsys: pytest.CaptureFixture[str],
) -> None:
    base, labels = synthetic(300, 360, tuple(AXES), seed=5)
    bag = tmp_path / "yawed.bag"
    with bagwrite.BagWriter(bag) as w:
        w.write_tf(
            "/tf_static",
            T0 - 1,
            [
                (
                    "base_link",
                    "rplidar_link",
                    (0, 0, 0.2),
                    (0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)),
                )
            ],
        )
        for k, (r, label) in enumerate(zip(laser_view(base, 90), labels, strict=True)):
            t = T0 + k * PERIOD
            w.write_scan(
                "/scan",
                t,
                r,
                angle_min=G.angle_min,
                angle_increment=G.angle_increment,
                range_min=G.range_min,
                range_max=G.range_max,
                frame_id="rplidar_link",
            )
            w.write_joy("/joy", t + 30_000_000, AXES[label] + [0.0] * 4, [0] * 17)
    data, model = tmp_path / "data", tmp_path / "model"
    assert extract_cli.main(["bag", str(bag), "-o", str(data), "--quiet"]) == 0
    assert (
        train_main([str(data), "-o", str(model), "--hidden", "32", "--epochs", "30", "--quiet"])
        == 0
    )
    capsys.readouterr()

    frame = json.loads((model / "model.json").read_text())["training"]["frame"]
    assert frame["base_frame"] == "base_link" and frame["reprojected"] is False
    assert "base frame" in frame["grid"]
    (seen,) = frame["mountings"]
    assert seen["frame_id"] == "rplidar_link" and seen["mounting"]["yaw_deg"] == pytest.approx(90)

    policy = OnnxPolicy(model)
    test_base, test_labels = synthetic(90, 360, tuple(AXES), seed=6)

    def accuracy(yaw_deg: int, geometry: ScanGeometry) -> float:
        c = Controller(policy)
        names = [c.step(r, geometry).class_name for r in laser_view(test_base, yaw_deg)]
        return float(np.mean(np.asarray(names) == test_labels))

    assert accuracy(90, Mounting(yaw=math.pi / 2).geometry(G)) > 0.9  # as trained
    assert accuracy(0, G) > 0.9  # a laser facing forward
    assert accuracy(180, Mounting(yaw=math.pi).geometry(G)) > 0.9  # one facing backwards
    # Read as if it faced forward, the backwards laser confuses the model.
    assert accuracy(180, G) < 0.6
