"""The node trusts the laser's mounting that ``model.json`` recorded, over real DDS on loopback.

A TurtleBot 4's laser is yawed +90° in TF; a model trained on its bags records that mounting
(``training.frame.mountings``). On a robot without TF (a pip install has no ``tf2_ros``) and
with no ``laser_*`` parameter given, the node takes the recorded mounting for scans from that
frame, and refuses to drive on scans from a frame the model never saw. The model is the
torch-free sector model with such a record added to its ``model.json``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from aisra.mounting import Mounting
from harness.sector_model import fixture_with
from harness.synthetic import canonical_geometry, class_ranges

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from harness.client import ScanClient  # noqa: E402
from harness.process import STAGES_ALONE, NodeProcess  # noqa: E402

G360 = canonical_geometry(360)  # the laser's own geometry
TB4 = Mounting(yaw=1.5708)
BASE = TB4.geometry(G360)  # the same beams in the robot's frame
TIMEOUT = 10.0


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    frame = {
        "base_frame": "base_link",
        "reprojected": False,
        "mountings": [
            {"frame_id": "rplidar_link", "mounting": TB4.to_dict(), "source": "tf_static"}
        ],
    }
    out = tmp_path_factory.mktemp("tb4") / "model"
    return fixture_with(out, lambda m: m.setdefault("training", {}).update(frame=frame))


@pytest.fixture(scope="module")
def node(
    config_yaml: Path, model: Path, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[NodeProcess]:
    with NodeProcess(
        params_file=config_yaml,  # the shipped file: it sets no laser_* parameter
        params={"model_dir": model, "use_tf": False, **STAGES_ALONE},
        log_dir=tmp_path_factory.mktemp("ros-log"),
    ) as n:
        yield n


def forward_scene() -> np.ndarray:
    """The robot's forward scene as the +90° laser sees it."""
    return class_ranges("forward", BASE, np.random.default_rng(4))


def test_the_start_up_line_names_the_recorded_mounting(node: NodeProcess) -> None:
    line = node.wait_ready()
    assert "laser mounting from model.json ('rplidar_link' yaw 90.0°, x 0 m, y 0 m)" in line


def test_scans_from_the_recorded_frame_are_turned_as_the_model_was_trained(
    client: ScanClient, node: NodeProcess
) -> None:
    reply = client.request(forward_scene(), G360, timeout=TIMEOUT, frame_id="rplidar_link")
    assert reply.prediction is not None and reply.prediction.class_name == "forward"
    node.wait_for_line(r"scan frame 'rplidar_link' in base_link: yaw 90\.0°.*from model\.json")
    r = forward_scene()
    r[270] = 0.15  # the laser's −90°: straight ahead of the robot
    reply = client.request(r, G360, timeout=TIMEOUT, frame_id="rplidar_link")
    assert reply.prediction is not None and reply.prediction.reason == "stop_zone"
    assert reply.command.linear == 0.0


def test_a_frame_the_model_never_saw_does_not_drive(client: ScanClient) -> None:
    reply = client.request(forward_scene(), G360, timeout=TIMEOUT, frame_id="laser_frame")
    assert reply.prediction is not None and reply.prediction.reason == "unknown_frame"
    assert (reply.command.linear, reply.command.angular) == (0.0, 0.0)
    diag = client.wait_for_diagnostics(
        lambda d: "not one the model was trained on" in d["message"], TIMEOUT, "the error"
    )
    assert diag["level"] == "2"  # ERROR
    assert "Set laser_yaw" in diag["message"]
    # back on the recorded frame, it drives again
    reply = client.request(forward_scene(), G360, timeout=TIMEOUT, frame_id="rplidar_link")
    assert reply.prediction is not None and reply.prediction.class_name == "forward"
