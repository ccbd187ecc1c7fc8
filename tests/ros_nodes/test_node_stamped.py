"""The node with TwistStamped, remapped topics and a params file that changes the defaults."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml

from aisra.labels import CLASS_NAMES
from aisra.policy import OnnxPolicy

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from harness.client import ScanClient  # noqa: E402
from harness.process import NodeProcess  # noqa: E402
from harness.synthetic import canonical_geometry, class_ranges  # noqa: E402

G360 = canonical_geometry(360)
TIMEOUT = 10.0
LINEAR_SCALE = 0.5
LEFT_OVERRIDE = [0.05, 0.5]


@pytest.fixture(scope="module")
def params_file(config_yaml: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """config/aisra.yaml with a TurtleBot3-on-Jazzy setup and a per-class override."""
    doc = yaml.safe_load(config_yaml.read_text())
    p = doc["/**"]["ros__parameters"]
    p.update(use_stamped=True, linear_scale=LINEAR_SCALE, frame_id="base_footprint")
    p["velocities"] = {"left": LEFT_OVERRIDE}
    out = tmp_path_factory.mktemp("params") / "robot.yaml"
    out.write_text(yaml.safe_dump(doc))
    return out


@pytest.fixture(scope="module")
def node(
    synthetic_model: Path, params_file: Path, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[NodeProcess]:
    with NodeProcess(
        params_file=params_file,
        params={"model_dir": synthetic_model},
        remaps={"scan": "front/scan", "cmd_vel": "robot/cmd_vel"},
        log_dir=tmp_path_factory.mktemp("ros-log"),
    ) as n:
        yield n


@pytest.fixture(scope="module")
def client(node: NodeProcess) -> Iterator[ScanClient]:
    with ScanClient(scan_topic="front/scan", cmd_topic="robot/cmd_vel", stamped=True) as c:
        c.wait_connected()
        yield c


def test_remapped_topics_and_file_parameters(node: NodeProcess, client: ScanClient) -> None:
    assert "/front/scan -> /robot/cmd_vel (TwistStamped)" in node.wait_ready()
    got = client.get_parameters(["use_stamped", "linear_scale", "frame_id", "velocities.left"])
    assert got == {
        "use_stamped": True,
        "linear_scale": LINEAR_SCALE,
        "frame_id": "base_footprint",
        "velocities.left": LEFT_OVERRIDE,
    }
    assert client.get_parameters(["velocities.right"]) == {"velocities.right": None}


@pytest.mark.parametrize("name", CLASS_NAMES)
def test_stamped_commands_carry_the_scan_stamp(
    client: ScanClient, synthetic_policy: OnnxPolicy, name: str
) -> None:
    ranges = class_ranges(name, G360, np.random.default_rng(3))
    reply = client.request(ranges, G360, timeout=TIMEOUT)
    assert reply.command.stamp_ns == reply.stamp_ns
    lin, ang = LEFT_OVERRIDE if name == "left" else synthetic_policy.meta.velocities[name]
    assert reply.command.linear == pytest.approx(LINEAR_SCALE * lin)
    assert reply.command.angular == pytest.approx(ang)


def test_an_old_stamp_is_echoed(client: ScanClient) -> None:
    stamp = 1_234_567_890_123_456_789
    ranges = class_ranges("right", G360, np.random.default_rng(4))
    reply = client.request(ranges, G360, stamp_ns=stamp, timeout=TIMEOUT)
    assert reply.command.stamp_ns == stamp
    assert reply.latency_ns > 0
