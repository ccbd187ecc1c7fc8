"""The node's ride-through over real DDS: scans stop, it drives on predicted scans for at most
``ride_through_horizon``, then it stops; the first real scan ends blind driving."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from aisra.forward import write_baseline_dir
from aisra.policy import OnnxPolicy

pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy

from harness.client import ScanClient
from harness.process import NodeProcess
from harness.synthetic import canonical_geometry, class_ranges

G = canonical_geometry(360)
TIMEOUT = 10.0
PERIOD = 0.2
HORIZON = 1.0
SCALE = 0.5
SLACK = 0.15  # s: DDS delivery and the node's tick (period / 10)


@pytest.fixture(scope="module")
def node(
    synthetic_model: Path, config_yaml: Path, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[NodeProcess]:
    beams = OnnxPolicy(synthetic_model).meta.beams
    fwd = write_baseline_dir(
        tmp_path_factory.mktemp("fwd") / "rigid", "forward_rigid", beams, PERIOD, 3.5
    )
    with NodeProcess(
        params_file=config_yaml,
        params={
            "model_dir": synthetic_model,
            "forward_model_dir": str(fwd),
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
    """``n`` 'forward' scans at 5 Hz; returns the forward speed the last one was answered with
    and when it was sent (perf_counter_ns)."""
    reply = None
    for i in range(n):
        if i:
            client.spin(PERIOD * 0.8)
        reply = client.request(
            class_ranges("forward", G, np.random.default_rng(i)), G, timeout=TIMEOUT
        )
    assert reply is not None
    return reply.command.linear, reply.sent_ns


def test_node_says_ride_through_is_on(node: NodeProcess) -> None:
    node.wait_ready()
    node.wait_for_line("ride-through on: forward model forward_rigid", TIMEOUT)


def test_scans_stop_it_drives_on_predictions_within_the_horizon_then_stops(
    node: NodeProcess, client: ScanClient, marked: list[tuple[int, dict[str, str]]]
) -> None:
    real, last = drive_scans(client, 5)
    assert real > 0
    lines = len(node.lines)
    client.spin(HORIZON + 1.5)
    after = [c for c in client.commands if c.received_ns > last + 1_000_000 * 20]
    blind = [c for c in after if (c.linear, c.angular) != (0.0, 0.0)]
    assert blind, "no blind command after the scans stopped"
    # reduced speed, at most one step per period within the horizon
    assert all(c.linear == pytest.approx(SCALE * real) for c in blind)
    assert 2 <= len(blind) <= round(HORIZON / PERIOD)
    first = (blind[0].received_ns - last) * 1e-9
    end = (blind[-1].received_ns - last) * 1e-9
    assert PERIOD - 0.05 <= first <= PERIOD + SLACK
    # then zero velocities: the blind time (first blind command to the stop) is bounded
    stop = next(c for c in after if c.received_ns > blind[-1].received_ns)
    assert (stop.linear, stop.angular) == (0.0, 0.0)
    assert (stop.received_ns - blind[0].received_ns) * 1e-9 <= HORIZON + SLACK
    assert end <= PERIOD + HORIZON + SLACK
    assert all(
        (c.linear, c.angular) == (0.0, 0.0) for c in after if c.received_ns > stop.received_ns
    )
    node.wait_for_line("ride-through: no scan for 1 s on predicted scans", TIMEOUT, start=lines)
    node.wait_for_line("watchdog: no scan", TIMEOUT, start=lines)  # then the watchdog, as today
    # the prediction topic marks the predicted steps
    predicted = [v for t, v in marked if t > last and v.get("predicted") == "true"]
    assert len(predicted) == len(blind)
    assert all(float(v["linear"]) == pytest.approx(SCALE * real) for v in predicted)
    # and /diagnostics counts them
    d = client.wait_for(
        lambda: next(
            (
                x
                for x in reversed(client.diagnostics)
                if x.get("riding_through") == "false"
                and int(x.get("ride_steps", "0")) >= len(blind)
            ),
            None,
        ),
        TIMEOUT,
        "diagnostics with the blind steps",
    )
    assert int(d["dropouts"]) >= 1
    assert 0 < float(d["ride_time_s"]) <= HORIZON + SLACK


def test_the_first_real_scan_ends_blind_driving(
    node: NodeProcess, client: ScanClient, marked: list[tuple[int, dict[str, str]]]
) -> None:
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
    # then a scan period of quiet before any blind command again: the dropout ended
    t = time.perf_counter_ns()
    client.spin(PERIOD * 0.7)
    assert not [c for c in client.commands if c.received_ns > t]
    drive_scans(client, 2)  # leave it driving
