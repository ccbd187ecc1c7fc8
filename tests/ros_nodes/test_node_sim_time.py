"""With ``use_sim_time`` the watchdog runs in ROS time (``/clock``), not on the wall clock: it holds
while simulated time stands still, however long that takes, and trips when /clock jumps past
``scan_timeout`` without a scan. One node for the module; its ROS time starts at 0."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from harness.synthetic import canonical_geometry, class_ranges

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from harness.client import CmdVel, ScanClient  # noqa: E402
from harness.process import NodeProcess  # noqa: E402

G360 = canonical_geometry(360)
TIMEOUT = 10.0
SCAN_TIMEOUT = 0.5  # s of ROS time
MS = 1_000_000  # ns
TRIPPED = r"watchdog: no scan on /scan"


@pytest.fixture(scope="module")
def node(synthetic_model: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[NodeProcess]:
    params = {"model_dir": synthetic_model, "use_sim_time": True, "scan_timeout": SCAN_TIMEOUT}
    with NodeProcess(params=params, log_dir=tmp_path_factory.mktemp("ros-log")) as n:
        yield n


@pytest.fixture(scope="module")
def client(node: NodeProcess) -> Iterator[ScanClient]:
    with ScanClient(clock=True) as c:
        c.wait_connected()
        yield c


def commands_after(client: ScanClient, t_ns: int) -> list[CmdVel]:
    return [c for c in client.commands if c.received_ns > t_ns]


def clock_for(client: ScanClient, sim_ns: int, wall_seconds: float) -> None:
    """Keep publishing ``sim_ns`` on /clock for ``wall_seconds`` of wall time."""
    deadline = time.monotonic() + wall_seconds
    while time.monotonic() < deadline:
        client.publish_clock(sim_ns)
        client.spin(0.05)


def test_watchdog_follows_simulated_time(node: NodeProcess, client: ScanClient) -> None:
    assert client.get_parameters(["use_sim_time"]) == {"use_sim_time": True}
    t0 = 100 * MS
    client.publish_clock(t0)
    reply = client.request(class_ranges("forward", G360), G360, stamp_ns=t0, timeout=TIMEOUT)
    assert reply.command.linear > 0
    assert reply.prediction is not None and reply.prediction.stamp_ns == t0
    lines = len(node.lines)
    # Three scan_timeouts of wall time, but simulated time stays within 0.35 s of the scan
    # (and below 0.5 s: the watchdog may have been reset at ROS time 0 or t0).
    for step in range(8):
        clock_for(client, t0 + step * 50 * MS, 3 * SCAN_TIMEOUT / 8)
    assert commands_after(client, reply.command.received_ns) == []
    assert node.count_lines(TRIPPED, start=lines) == 0
    # /clock jumps past scan_timeout with no scan: a zero velocity, said once.
    jumped = time.perf_counter_ns()
    deadline = time.monotonic() + TIMEOUT
    while not commands_after(client, jumped) and time.monotonic() < deadline:
        clock_for(client, t0 + 700 * MS, 0.1)  # repeated: /clock is best effort
    zeros = commands_after(client, jumped)
    assert zeros and all((c.linear, c.angular) == (0.0, 0.0) for c in zeros)
    node.wait_for_line(TRIPPED, TIMEOUT, start=lines)
    # Scans resume in simulated time.
    t1 = t0 + 800 * MS
    client.publish_clock(t1)
    reply = client.request(class_ranges("forward", G360), G360, stamp_ns=t1, timeout=TIMEOUT)
    assert reply.command.linear > 0
    node.wait_for_line("scans resumed", TIMEOUT, start=lines)
    assert node.count_lines(TRIPPED, start=lines) == 1


def test_stops_at_once_while_simulated_time_stands_still(node: NodeProcess) -> None:
    """No timer wakes the node while /clock is still; SIGINT must end it anyway (run last)."""
    t = time.monotonic()
    assert node.stop(timeout=5.0) == 0
    assert time.monotonic() - t < 3.0
    assert node.count_lines("stopping: publishing a zero velocity") == 1
