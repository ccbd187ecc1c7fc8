"""With ``use_sim_time`` the ride-through (``forward_model: rigid``) measures the scan period and
ride_through_horizon in ROS time (``/clock``), the clock of the scans: while simulated time
stands still it neither drives blind nor stops, however much wall time passes; as /clock advances
it drives on predicted scans for at most ``ride_through_horizon`` simulated seconds, then stops.
Commands are TwistStamped, stamped in ROS time."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from harness.synthetic import canonical_geometry, class_ranges

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from harness.client import ScanClient  # noqa: E402
from harness.process import NodeProcess  # noqa: E402
from ros_nodes.ride_through import PERIOD_GAPS  # noqa: E402

G = canonical_geometry(360)
TIMEOUT = 10.0
PERIOD = 0.2  # s of ROS time between the scans sent: the period the node measures
HORIZON = 1.0
SCALE = 0.5
MS = 1_000_000  # ns
STEP = 50 * MS  # /clock advances this much per step


@pytest.fixture(scope="module")
def node(
    synthetic_model: Path, config_yaml: Path, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[NodeProcess]:
    params = {
        "model_dir": synthetic_model,
        "use_sim_time": True,
        "use_stamped": True,
        "forward_model": "rigid",
        "ride_through_horizon": HORIZON,
        "ride_through_speed_scale": SCALE,
    }
    with NodeProcess(
        params_file=config_yaml, params=params, log_dir=tmp_path_factory.mktemp("ros-log")
    ) as n:
        yield n


@pytest.fixture(scope="module")
def client(node: NodeProcess) -> Iterator[ScanClient]:
    with ScanClient(clock=True, stamped=True) as c:
        c.wait_connected()
        yield c


def clock_for(client: ScanClient, sim_ns: int, wall_seconds: float) -> None:
    """Keep publishing ``sim_ns`` on /clock for ``wall_seconds`` of wall time."""
    deadline = time.monotonic() + wall_seconds
    while time.monotonic() < deadline:
        client.publish_clock(sim_ns)
        client.spin(0.02)


def test_ride_through_horizon_runs_on_simulated_time(node: NodeProcess, client: ScanClient) -> None:
    # scans every PERIOD of simulated time (however long they take in wall time): the period
    # the node measures, on its clock
    for k in range(PERIOD_GAPS + 1):
        t0 = (100 + 200 * k) * MS
        clock_for(client, t0, 0.1)
        reply = client.request(class_ranges("forward", G), G, stamp_ns=t0, timeout=TIMEOUT)
    node.wait_for_line(r"ride-through on: forward model rigid, period 0\.2 s", TIMEOUT)
    real = reply.command.linear
    assert real > 0
    lines = len(node.lines)
    # Simulated time stands at half a scan period after the scan for longer (wall) than one
    # period plus the horizon: no blind command and no stop (on the wall clock both would come).
    clock_for(client, t0 + 100 * MS, PERIOD + HORIZON + 0.3)
    assert [c for c in client.commands if c.received_ns > reply.command.received_ns] == []
    # /clock advances: blind commands on predicted scans, then a stop, all in ROS time.
    for k in range(3, round((PERIOD + HORIZON + 0.3) * 1e9 / STEP) + 1):
        clock_for(client, t0 + k * STEP, 0.06)
    after = [c for c in client.commands if c.received_ns > reply.command.received_ns]
    blind = [c for c in after if (c.linear, c.angular) != (0.0, 0.0)]
    stops = [c for c in after if (c.linear, c.angular) == (0.0, 0.0)]
    assert 2 <= len(blind) <= round(HORIZON / PERIOD)
    assert all(c.linear == pytest.approx(SCALE * real) for c in blind)
    assert all(c.stamp_ns is not None for c in after)
    first = (blind[0].stamp_ns - t0) * 1e-9  # type: ignore[operator]
    assert PERIOD - 1e-6 <= first <= PERIOD + 2 * STEP * 1e-9
    assert stops and stops[0].received_ns > blind[-1].received_ns
    ride_time = (stops[0].stamp_ns - blind[0].stamp_ns) * 1e-9  # type: ignore[operator]
    assert HORIZON - PERIOD - 1e-6 <= ride_time <= HORIZON + 1e-6
    node.wait_for_line("ride-through: no scan for 1 s on predicted scans", TIMEOUT, start=lines)
