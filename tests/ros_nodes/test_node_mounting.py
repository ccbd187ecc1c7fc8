"""The node with a laser mounted at +90° (``laser_yaw:=1.5708``), over real DDS on loopback.

The model is the torch-free sector model (``tests/fixtures/sector_model``): it answers the class
whose sector, in the *base* frame, is nearest. The scans are what a laser yawed +90° reports: its
beam at −90° points at the robot's ahead, its beam at 0° at the robot's left.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from aisra.mounting import Mounting
from harness.sector_model import FIXTURE
from harness.synthetic import canonical_geometry, class_ranges

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from harness.client import ScanClient  # noqa: E402
from harness.process import STAGES_ALONE, NodeProcess, default_domain_id  # noqa: E402

G360 = canonical_geometry(360)  # the laser's own geometry: beam i at i° of the laser
YAW = 1.5708
BASE = Mounting(yaw=YAW).geometry(G360)  # the same beams in the robot's frame
TIMEOUT = 10.0
FORWARD = (0.15, 0.0)  # the sector model's velocity for forward (DEFAULT_VELOCITIES)
OFFSET_DOMAIN = 1 + (default_domain_id() + 37) % 100


@pytest.fixture(scope="module")
def node(config_yaml: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[NodeProcess]:
    with NodeProcess(
        params_file=config_yaml,
        params={"model_dir": FIXTURE, "laser_yaw": YAW, "use_tf": False, **STAGES_ALONE},
        log_dir=tmp_path_factory.mktemp("ros-log"),
    ) as n:
        yield n


def forward_scene() -> np.ndarray:
    """The robot's forward scene (an obstacle 20° left of its ahead), as the yawed laser sees it."""
    return class_ranges("forward", BASE, np.random.default_rng(4))


def test_start_up_line_names_the_mounting(node: NodeProcess) -> None:
    line = node.wait_ready()
    assert (
        "in base_link, laser mounting from the laser_* parameters (yaw 90.0°, x 0 m, y 0 m)" in line
    )


def test_model_input_is_in_the_base_frame(client: ScanClient, node: NodeProcess) -> None:
    reply = client.request(forward_scene(), G360, timeout=TIMEOUT)
    assert reply.prediction is not None and reply.prediction.class_name == "forward"
    assert (reply.command.linear, reply.command.angular) == FORWARD
    node.wait_for_line(r"scan frame 'base_scan' in base_link: yaw 90\.0°.*from parameters")


def test_stops_for_a_wall_ahead_of_the_robot_not_ahead_of_the_laser(client: ScanClient) -> None:
    r = forward_scene()
    r[270] = 0.15  # laser beam at −90°: straight ahead of the robot, nearer than 0.20 m
    reply = client.request(r, G360, timeout=TIMEOUT)
    assert reply.prediction is not None
    assert (reply.prediction.class_name, reply.prediction.reason) == ("forward", "stop_zone")
    assert (reply.command.linear, reply.command.angular) == (0.0, 0.0)

    r = forward_scene()
    r[0] = 0.15  # laser beam at 0°: the robot's left side, outside the stop zone
    reply = client.request(r, G360, timeout=TIMEOUT)
    assert reply.prediction is not None and reply.prediction.reason == ""
    assert (reply.command.linear, reply.command.angular) == FORWARD


def test_an_unknown_scan_frame_stops_and_reports_error(
    client: ScanClient, node: NodeProcess
) -> None:
    reply = client.request(forward_scene(), G360, timeout=TIMEOUT, frame_id="other_laser")
    assert reply.prediction is not None and reply.prediction.reason == "unknown_frame"
    assert (reply.command.linear, reply.command.angular) == (0.0, 0.0)
    node.wait_for_line(r"scan frame_id changed to 'other_laser'.*stopped")
    client.diagnostics.clear()
    diag = client.wait_for(
        lambda: next((d for d in client.diagnostics if d["level"] == "2"), None),
        TIMEOUT,
        "an ERROR diagnostic",
    )
    assert "other_laser" in diag["message"] and int(diag["frame_errors"]) >= 1
    # Back on the laser's own frame it drives again.
    reply = client.request(forward_scene(), G360, timeout=TIMEOUT)
    assert (reply.command.linear, reply.command.angular) == FORWARD
    client.diagnostics.clear()
    diag = client.wait_for(lambda: client.diagnostics[-1:] or None, TIMEOUT)[0]
    # No longer ERROR (WARN at most: the watchdog, with no scans since).
    assert diag["level"] != "2" and diag["scan_frame"] == "base_scan"
    assert diag["mounting"].startswith("scan frame 'base_scan' in base_link: yaw 90.0°")


@pytest.fixture(scope="module")
def offset_node(config_yaml: Path, tmp_path_factory: pytest.TempPathFactory):
    # The laser 0.1 m behind the base origin, facing forward; a domain of its own, apart from
    # the module's other node.
    return NodeProcess(
        domain_id=OFFSET_DOMAIN,
        params_file=config_yaml,
        params={"model_dir": FIXTURE, "laser_x": -0.1, "use_tf": False, **STAGES_ALONE},
        log_dir=tmp_path_factory.mktemp("ros-log"),
    )


def test_with_an_offset_the_stop_distance_is_from_the_base_origin(offset_node: NodeProcess):
    g = Mounting(x=-0.1).geometry(G360)  # directions as seen from the laser
    with offset_node, ScanClient(domain_id=OFFSET_DOMAIN) as client:
        client.wait_connected()
        r = class_ranges("forward", g, np.random.default_rng(4))
        r[0] = 0.35  # 0.35 m from the laser is 0.25 m from the base origin: beyond 0.20 m
        reply = client.request(r, G360, timeout=TIMEOUT)
        assert reply.prediction is not None and reply.prediction.reason == ""
        assert reply.command.linear == FORWARD[0]
        r[0] = 0.28  # 0.18 m from the base origin (the laser alone would say 0.28 m: go)
        reply = client.request(r, G360, timeout=TIMEOUT)
        assert reply.prediction is not None
        assert (reply.prediction.class_name, reply.prediction.reason) == ("forward", "stop_zone")
        assert reply.command.linear == 0.0
        offset_node.wait_for_line(r"x -0\.1 m, y 0 m \(from parameters, offset applied\)")
