"""The closed loop through the real ROS 2 node over DDS scores exactly as the in-process path."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

from sim.drive import PolicyDriver, run_drivers
from sim.world import get_world

pytestmark = pytest.mark.ros


def test_ros_closed_loop_matches_the_in_process_controller(sim_model) -> None:
    from sim.ros_driver import RosNodeDriver

    world = get_world("corridor")
    with RosNodeDriver(sim_model) as ros:
        (over_dds,) = run_drivers(world, [ros], minutes=0.25, seed=6)
        assert ros.scans == 75  # one request per scan, each answered
        # The node's own watchdog (0.5 s) ran all along, in simulated time, and never tripped.
        assert ros.client is not None
        got = ros.client.get_parameters(["use_sim_time", "scan_timeout"])
        assert got == {"use_sim_time": True, "scan_timeout": 0.5}
        assert ros.node.count_lines("watchdog: no scan") == 0
    (local,) = run_drivers(world, [PolicyDriver(sim_model)], minutes=0.25, seed=6)
    np.testing.assert_array_equal(over_dds.trajectory, local.trajectory)
    assert over_dds.score()["distance_m"] == local.score()["distance_m"]
    assert over_dds.classes == local.classes


def test_cli_drive_ros(tmp_path, sim_model) -> None:
    import json

    from sim.cli import main

    out = tmp_path / "d"
    argv = ["drive", "--ros", "--model", str(sim_model), "--world", "room", "--minutes", "0.1"]
    assert main([*argv, "--no-reference", "-o", str(out), "--quiet"]) == 0
    report = json.loads((out / "drive.json").read_text())
    assert report["through"] == "ros2 node over DDS"
    assert list(report["results"]) == ["model (ros)"]
