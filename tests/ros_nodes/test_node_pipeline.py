"""Every command the node sends passes its safety monitor, the person's teleop too: over real
DDS, on the committed fixture model (``tests/fixtures/sector_model``).

On ``forward``'s scene the model says ``forward`` whatever one beam at 45° shows (between the
class sectors); a return there at 0.15 m, the point (0.106, 0.106), is outside the stop sector
but inside the 0.125 m disc swept 0.10 m ahead (tests/ros_nodes/test_node_clearance.py). Beams
175°…185° are straight behind, inside the rear check's ±30°.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from aisra.clearance import CLEARANCE
from aisra.control import REAR_CHECK, TELEOP

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from geometry_msgs.msg import Twist  # noqa: E402

from harness.client import Reply, ScanClient  # noqa: E402
from harness.process import NodeProcess  # noqa: E402
from harness.synthetic import canonical_geometry, class_ranges  # noqa: E402

G360 = canonical_geometry(360)
TIMEOUT = 10.0


@pytest.fixture(scope="module")
def node(sector_node: NodeProcess) -> NodeProcess:
    return sector_node


@pytest.fixture
def person(client: ScanClient) -> Iterator[Any]:
    """``person(linear, angular)`` publishes the person's Twist on the node's teleop topic; the
    person's command outlives the test (a 60 s teleop_timeout), so it ends by the fixture's
    restoring the timeout and waiting for the model to drive again."""
    pub = client.node.create_publisher(Twist, "teleop_cmd_vel", 10)
    assert client.set_parameters({"teleop_timeout": 60.0}) == [(True, "")]

    def send(linear: float, angular: float) -> None:
        t = Twist()
        t.linear.x, t.angular.z = linear, angular
        pub.publish(t)
        client.spin(0.05)

    yield send
    assert client.set_parameters({"teleop_timeout": 0.5}) == [(True, "")]
    client.wait_for(
        lambda: _source(client.request(scene(), G360, timeout=TIMEOUT)) != TELEOP or None,
        TIMEOUT,
        "the model driving again",
    )
    client.node.destroy_publisher(pub)


def scene(beam45: float | None = None, behind: float | None = None) -> np.ndarray:
    r = class_ranges("forward", G360, np.random.default_rng(5))
    if beam45 is not None:
        r[45] = beam45
    if behind is not None:
        r[175:186] = behind
    return r


def _source(reply: Reply) -> str:
    assert reply.prediction is not None
    return reply.prediction.source


def persons_reply(client: ScanClient, send: Any, cmd: tuple[float, float], ranges: Any) -> Reply:
    """Send the person's command, then scans until the node answers one as the person's (the
    command and the scans travel on two topics with no order between them)."""
    got: list[Reply] = []

    def ask() -> bool | None:
        send(*cmd)
        reply = client.request(ranges, G360, timeout=TIMEOUT)
        got.append(reply)
        return _source(reply) == TELEOP or None

    client.wait_for(ask, TIMEOUT, "the person's command")
    return got[-1]


def test_a_persons_forward_command_into_a_wall_inside_the_sweep_is_stopped(
    client: ScanClient, person: Any
) -> None:
    assert client.set_parameters({"clearance_distance": 0.1, "clearance_turn": 0.0}) == [
        (True, ""),
        (True, ""),
    ]
    try:
        free = persons_reply(client, person, (0.2, 0.0), scene())
        assert (free.command.linear, free.command.angular) == pytest.approx((0.2, 0.0))
        blocked = persons_reply(client, person, (0.2, 0.0), scene(beam45=0.15))
        assert blocked.prediction is not None and blocked.prediction.reason == CLEARANCE
        assert (blocked.command.linear, blocked.command.angular) == pytest.approx((0.0, 0.0))
    finally:
        assert client.set_parameters({"clearance_distance": 0.0, "clearance_turn": 1.0}) == [
            (True, ""),
            (True, ""),
        ]


def test_backing_into_a_wall_inside_the_rear_check_is_stopped(
    client: ScanClient, person: Any
) -> None:
    assert client.get_parameters(["rear_stop_distance"]) == {"rear_stop_distance": 0.2}
    clear = persons_reply(client, person, (-0.1, 0.3), scene(behind=1.0))
    assert (clear.command.linear, clear.command.angular) == pytest.approx((-0.1, 0.3))
    near = persons_reply(client, person, (-0.1, 0.3), scene(behind=0.15))
    assert near.prediction is not None and near.prediction.reason == REAR_CHECK
    assert (near.command.linear, near.command.angular) == pytest.approx((0.0, 0.3))
