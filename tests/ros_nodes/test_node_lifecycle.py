"""The lifecycle node (ros_nodes.lifecycle_node) over real DDS, driven through ``lifecycle_msgs``.

The node process is ``python -m ros_nodes.lifecycle_node`` on the committed fixture model; this
process changes its state with ``~/change_state`` and reads it with ``~/get_state``, as
``ros2 lifecycle`` and Nav2's lifecycle manager do, and watches ``cmd_vel`` and the graph: while
the node is not active it has no ``scan`` subscription and nothing comes out on ``cmd_vel``; on
deactivation and on shutdown exactly one zero velocity does.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("lifecycle_msgs")
pytestmark = pytest.mark.ros

import sys  # noqa: E402

from lifecycle_msgs.msg import State, Transition  # noqa: E402
from lifecycle_msgs.srv import ChangeState, GetState  # noqa: E402

from harness.client import ScanClient  # noqa: E402
from harness.process import STAGES_ALONE, NodeProcess  # noqa: E402
from harness.synthetic import canonical_geometry, class_ranges  # noqa: E402
from ros_nodes.interface import NODE_NAME, READY_MESSAGE  # noqa: E402
from ros_nodes.lifecycle_node import UNCONFIGURED_MESSAGE  # noqa: E402

SECTOR_MODEL = Path(__file__).resolve().parents[1] / "fixtures" / "sector_model"
G360 = canonical_geometry(360)
TIMEOUT = 10.0
COMMAND = [sys.executable, "-m", "ros_nodes.lifecycle_node"]


def start(model_dir: Path, config_yaml: Path, log_dir: Path) -> NodeProcess:
    node = NodeProcess(
        params_file=config_yaml,
        params={"model_dir": model_dir, "scan_timeout": 60.0, **STAGES_ALONE},
        command=COMMAND,
        log_dir=log_dir,
    ).start()
    try:
        node.wait_for_line(re.escape(UNCONFIGURED_MESSAGE))
    except BaseException:
        node.stop()
        raise
    return node


class Lifecycle:
    """``~/change_state`` and ``~/get_state`` of the node, from the test client."""

    def __init__(self, client: ScanClient) -> None:
        self.client = client
        self.change = client.node.create_client(ChangeState, f"/{NODE_NAME}/change_state")
        self.get = client.node.create_client(GetState, f"/{NODE_NAME}/get_state")

    def _call(self, srv: object, request: object) -> object:
        c = self.client
        c.wait_for(lambda: True if srv.service_is_ready() else None, TIMEOUT, srv.srv_name)  # type: ignore[attr-defined]
        future = srv.call_async(request)  # type: ignore[attr-defined]
        return c.wait_for(lambda: future.result() if future.done() else None, TIMEOUT, "reply")

    def state(self) -> int:
        return self._call(self.get, GetState.Request()).current_state.id  # type: ignore[attr-defined]

    def transition(self, transition_id: int) -> bool:
        request = ChangeState.Request(transition=Transition(id=transition_id))
        return bool(self._call(self.change, request).success)  # type: ignore[attr-defined]


@pytest.fixture
def node(config_yaml: Path, tmp_path: Path) -> Iterator[NodeProcess]:
    """One node per test (the next test's must not find this one on the same domain)."""
    n = start(SECTOR_MODEL, config_yaml, tmp_path / "ros-log")
    try:
        yield n
    finally:
        n.stop()


@pytest.fixture
def client(node: NodeProcess) -> Iterator[ScanClient]:
    with ScanClient(domain_id=node.domain_id) as c:
        yield c


@pytest.fixture
def lifecycle(client: ScanClient) -> Lifecycle:
    return Lifecycle(client)


def forward_scene() -> np.ndarray:
    return class_ranges("forward", G360, np.random.default_rng(5))


def wait_count(client: ScanClient, count: object, want: int, what: str) -> None:
    client.wait_for(lambda: True if count() == want else None, TIMEOUT, what)  # type: ignore[operator]


def test_the_transitions_drive_the_node_and_nothing_goes_out_unless_active(
    node: NodeProcess, client: ScanClient, lifecycle: Lifecycle
) -> None:
    # unconfigured: no model loaded, no topics
    assert lifecycle.state() == State.PRIMARY_STATE_UNCONFIGURED
    assert client.cmd_sub.get_publisher_count() == 0
    assert client.scan_pub.get_subscription_count() == 0

    # configure: the model is loaded and checked; cmd_vel exists, scans are not read
    assert lifecycle.transition(Transition.TRANSITION_CONFIGURE)
    assert lifecycle.state() == State.PRIMARY_STATE_INACTIVE
    node.wait_for_line("configured: model .*sector_model sha256 [0-9a-f]{64}")
    wait_count(client, client.cmd_sub.get_publisher_count, 1, "the node's cmd_vel publisher")
    assert client.scan_pub.get_subscription_count() == 0
    for _ in range(3):
        client.publish_scan(forward_scene(), G360)
    assert client.commands == []

    # activate: it drives
    assert lifecycle.transition(Transition.TRANSITION_ACTIVATE)
    assert lifecycle.state() == State.PRIMARY_STATE_ACTIVE
    node.wait_for_line(re.escape(READY_MESSAGE))
    assert client.commands == []  # the scans sent while inactive were never answered
    client.wait_connected()
    reply = client.request(forward_scene(), G360, timeout=TIMEOUT)
    assert (reply.command.linear, reply.command.angular) == pytest.approx((0.15, 0.0))

    # deactivate: one zero velocity, then no scan subscription and no command
    client.clear()
    assert lifecycle.transition(Transition.TRANSITION_DEACTIVATE)
    zero = client.wait_for(lambda: client.commands[0] if client.commands else None, TIMEOUT, "0")
    assert (zero.linear, zero.angular) == (0.0, 0.0)
    wait_count(client, client.scan_pub.get_subscription_count, 0, "the scan subscription gone")
    for _ in range(3):
        client.publish_scan(forward_scene(), G360)
    assert lifecycle.state() == State.PRIMARY_STATE_INACTIVE
    assert len(client.commands) == 1  # the zero alone

    # active again: it answers again
    assert lifecycle.transition(Transition.TRANSITION_ACTIVATE)
    client.wait_connected()
    assert len(client.commands) == 1
    reply = client.request(forward_scene(), G360, timeout=TIMEOUT)
    assert reply.command.linear == pytest.approx(0.15)

    # deactivate and clean up: the model is released and the publishers go
    assert lifecycle.transition(Transition.TRANSITION_DEACTIVATE)
    assert lifecycle.transition(Transition.TRANSITION_CLEANUP)
    assert lifecycle.state() == State.PRIMARY_STATE_UNCONFIGURED
    node.wait_for_line("cleaned up: model released")
    wait_count(client, client.cmd_sub.get_publisher_count, 0, "the cmd_vel publisher gone")

    # configure and activate once more, then shut down from active: one zero velocity
    assert lifecycle.transition(Transition.TRANSITION_CONFIGURE)
    assert lifecycle.transition(Transition.TRANSITION_ACTIVATE)
    client.wait_connected()
    client.request(forward_scene(), G360, timeout=TIMEOUT)
    client.clear()
    assert lifecycle.transition(Transition.TRANSITION_ACTIVE_SHUTDOWN)
    zero = client.wait_for(lambda: client.commands[0] if client.commands else None, TIMEOUT, "0")
    assert (zero.linear, zero.angular) == (0.0, 0.0)
    assert lifecycle.state() == State.PRIMARY_STATE_FINALIZED
    node.wait_for_line("shut down")
    assert len(client.commands) == 1


def test_a_model_that_cannot_load_fails_configure(config_yaml: Path, tmp_path: Path) -> None:
    empty = tmp_path / "no_model"
    empty.mkdir()
    node = start(empty, config_yaml, tmp_path / "ros-log")
    try:
        with ScanClient(domain_id=node.domain_id, name="aisra_lifecycle_bad") as client:
            lifecycle = Lifecycle(client)
            assert lifecycle.state() == State.PRIMARY_STATE_UNCONFIGURED
            assert not lifecycle.transition(Transition.TRANSITION_CONFIGURE)
            assert lifecycle.state() == State.PRIMARY_STATE_UNCONFIGURED
            line = node.wait_for_line("cannot configure: ")
            assert "no_model" in line
            assert client.cmd_sub.get_publisher_count() == 0
    finally:
        node.stop()
