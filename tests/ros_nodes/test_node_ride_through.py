"""The node's ride-through over real DDS, switched on by ``forward_model: rigid`` alone (no model
directory): it measures the scan period from the scans, then, when scans stop, drives on
predicted scans (marked ``predicted`` on ``~/prediction``) for at most ``ride_through_horizon``,
then stops; the first real scan ends blind driving. A removed parameter is a fatal line."""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from aisra.policy import OnnxPolicy

pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy

from harness.client import ScanClient
from harness.process import NodeProcess
from harness.synthetic import canonical_geometry, class_ranges
from ros_nodes.ride_through import PERIOD_GAPS

G = canonical_geometry(360)
TIMEOUT = 10.0
PERIOD = 0.2  # s between the scans this test sends: the node measures it
HORIZON = 1.0
SCALE = 0.5
SLACK = 0.15  # s: DDS delivery and the node's tick (period / 10)
ARMED = re.compile(
    r"ride-through on: forward model rigid, period ([0-9.e-]+) s \(the median of \d+ gaps "
    r"between scans\), range_max ([0-9.]+) m \(the laser's\), (\d+) beams \(the policy's\)"
)


@pytest.fixture(scope="module")
def node(
    synthetic_model: Path, config_yaml: Path, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[NodeProcess]:
    with NodeProcess(
        params_file=config_yaml,
        params={
            "model_dir": synthetic_model,
            "forward_model": "rigid",
            "ride_through_horizon": HORIZON,
            "ride_through_speed_scale": SCALE,
        },
        log_dir=tmp_path_factory.mktemp("ros-log"),
    ) as n:
        yield n


@pytest.fixture(scope="module")
def marked(client: ScanClient) -> list[tuple[int, dict[str, str]]]:
    """Every ~/prediction message as (received perf_counter_ns, its values)."""
    got: list[tuple[int, dict[str, str]]] = []

    def on(msg: DiagnosticArray) -> None:
        got.append((time.perf_counter_ns(), {kv.key: kv.value for kv in msg.status[0].values}))

    client.node.create_subscription(
        DiagnosticArray,
        f"{client.node_name}/prediction",
        on,
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
    )
    return got


def drive_scans(client: ScanClient, n: int) -> tuple[float, int]:
    """``n`` 'forward' scans, one every ``PERIOD`` s (paced on the monotonic clock); returns the
    forward speed the last one was answered with and when it was sent (perf_counter_ns)."""
    reply = None
    t0 = time.monotonic()
    for i in range(n):
        if i:
            client.spin(max(0.0, t0 + i * PERIOD - time.monotonic()))
        reply = client.request(
            class_ranges("forward", G, np.random.default_rng(i)), G, timeout=TIMEOUT
        )
    assert reply is not None
    return reply.command.linear, reply.sent_ns


def test_rigid_waits_for_the_scan_period_then_says_what_it_took_from_where(
    node: NodeProcess, client: ScanClient, synthetic_model: Path
) -> None:
    node.wait_ready()
    node.wait_for_line("ride-through: forward model rigid, horizon 1 s at speed x0.5", TIMEOUT)
    d = client.wait_for_diagnostics(lambda v: "forward_model" in v, TIMEOUT, "diagnostics")
    assert d["forward_model"] == "rigid" and d["ride_period_s"] == ""  # not measured: not armed
    assert not any(ARMED.search(line) for line in node.lines)
    drive_scans(client, PERIOD_GAPS + 1)
    line = node.wait_for_line(ARMED.pattern, TIMEOUT)
    m = ARMED.search(line)
    assert m is not None
    period, range_max, beams = float(m[1]), float(m[2]), int(m[3])
    assert abs(period - PERIOD) <= 0.05  # measured from the scans, not assumed
    assert range_max == pytest.approx(G.range_max)
    assert beams == OnnxPolicy(synthetic_model).meta.beams
    d = client.wait_for_diagnostics(lambda v: v.get("ride_period_s") != "", TIMEOUT, "a period")
    assert float(d["ride_period_s"]) == pytest.approx(period, abs=1e-4)


def measured_period(node: NodeProcess) -> float:
    m = ARMED.search(node.wait_for_line(ARMED.pattern, TIMEOUT))
    assert m is not None
    return float(m[1])


def test_scans_stop_it_drives_on_predictions_within_the_horizon_then_stops(
    node: NodeProcess, client: ScanClient, marked: list[tuple[int, dict[str, str]]]
) -> None:
    period = measured_period(node)
    # the counts so far (arming it ended in a dropout too): not riding, so they stand still
    d0 = client.wait_for_diagnostics(lambda v: v.get("riding_through") == "false", TIMEOUT)
    start = time.perf_counter_ns()  # the arming dropout's predicted steps came before this
    real, last = drive_scans(client, 5)
    assert real > 0
    lines = len(node.lines)
    client.spin(HORIZON + 1.5)
    after = [c for c in client.commands if c.received_ns > last + 1_000_000 * 20]
    blind = [c for c in after if (c.linear, c.angular) != (0.0, 0.0)]
    assert blind, "no blind command after the scans stopped"
    # reduced speed, at most one step per period within the horizon
    assert all(c.linear == pytest.approx(SCALE * real) for c in blind)
    assert 2 <= len(blind) <= int(HORIZON / period + 1e-9)
    first = (blind[0].received_ns - last) * 1e-9
    end = (blind[-1].received_ns - last) * 1e-9
    assert period - 0.05 <= first <= period + SLACK
    # then zero velocities: the blind time (first blind command to the stop) is bounded
    stop = next(c for c in after if c.received_ns > blind[-1].received_ns)
    assert (stop.linear, stop.angular) == (0.0, 0.0)
    assert (stop.received_ns - blind[0].received_ns) * 1e-9 <= HORIZON + SLACK
    assert end <= period + HORIZON + SLACK
    assert all(
        (c.linear, c.angular) == (0.0, 0.0) for c in after if c.received_ns > stop.received_ns
    )
    node.wait_for_line("ride-through: no scan for 1 s on predicted scans", TIMEOUT, start=lines)
    node.wait_for_line("watchdog: no scan", TIMEOUT, start=lines)  # then the watchdog, as today
    # the prediction topic marks the predicted steps, and only those
    predicted = [v for t, v in marked if t > last and v.get("predicted") == "true"]
    assert len(predicted) == len(blind)
    assert all(float(v["linear"]) == pytest.approx(SCALE * real) for v in predicted)
    # while the real scans came, none: one reliable topic keeps the node's publishing order, so
    # a predicted step of the arming dropout still in flight at ``start`` arrives before the
    # answer to the first real scan, and only what follows that answer counts
    window = [v for t, v in marked if start <= t <= last]
    first_real = next(i for i, v in enumerate(window) if v.get("predicted") != "true")
    assert not [v for v in window[first_real:] if v.get("predicted") == "true"]
    # and /diagnostics counts them
    d = client.wait_for(
        lambda: next(
            (
                x
                for x in reversed(client.diagnostics)
                if x.get("riding_through") == "false"
                and int(x["ride_steps"]) - int(d0["ride_steps"]) >= len(blind)
            ),
            None,
        ),
        TIMEOUT,
        "diagnostics with the blind steps",
    )
    assert int(d["ride_steps"]) - int(d0["ride_steps"]) == len(blind)
    assert int(d["dropouts"]) - int(d0["dropouts"]) == 1
    assert 0 < float(d["ride_time_s"]) - float(d0["ride_time_s"]) <= HORIZON + SLACK


def test_the_first_real_scan_ends_blind_driving(node: NodeProcess, client: ScanClient) -> None:
    period = measured_period(node)
    real, last = drive_scans(client, 3)
    client.wait_for(
        lambda: next(
            (
                c
                for c in client.commands
                if c.received_ns > last
                and c.linear != 0
                and c.linear == pytest.approx(SCALE * real)
            ),
            None,
        ),
        TIMEOUT,
        "a blind command",
    )
    reply = client.request(class_ranges("forward", G, np.random.default_rng(9)), G, timeout=TIMEOUT)
    assert reply.command.linear == pytest.approx(real)  # full speed again: a real decision
    # then most of a scan period of quiet before any blind command again: the dropout ended
    t = time.perf_counter_ns()
    client.spin(period * 0.7)
    assert not [c for c in client.commands if c.received_ns > t]
    drive_scans(client, 2)  # leave it driving
