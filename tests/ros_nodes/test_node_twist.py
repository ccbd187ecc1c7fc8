"""The node in its own process, publishing Twist, with config/aisra.yaml: real DDS on loopback."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from aisra.labels import CLASS_NAMES
from aisra.policy import OnnxPolicy
from aisra.scan import ScanGeometry

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from harness.client import CmdVel, ScanClient  # noqa: E402
from harness.process import STAGES_ALONE, NodeProcess  # noqa: E402
from harness.synthetic import canonical_geometry, class_bearing, class_ranges  # noqa: E402

G360 = canonical_geometry(360)
G720 = ScanGeometry(-math.pi, 2 * math.pi / 720, 720, 0.12, 3.5)
G180 = ScanGeometry(-math.pi / 2, math.pi / 180, 181, 0.12, 3.5)
FRONT_CLASSES = [c for c in CLASS_NAMES if math.cos(class_bearing(c)) > 0.2]
TIMEOUT = 10.0


@pytest.fixture(scope="module")
def node(
    synthetic_model: Path, config_yaml: Path, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[NodeProcess]:
    with NodeProcess(
        params_file=config_yaml,
        params={"model_dir": synthetic_model, **STAGES_ALONE},
        log_dir=tmp_path_factory.mktemp("ros-log"),
    ) as n:
        yield n


def scan(name: str, geometry: ScanGeometry = G360, seed: int = 2) -> np.ndarray:
    return class_ranges(name, geometry, np.random.default_rng(seed))


def velocity(policy: OnnxPolicy, name: str) -> tuple[float, float]:
    lin, ang = policy.meta.velocities[name]
    return lin, ang


def commands_after(client: ScanClient, t_ns: int) -> list[CmdVel]:
    return [c for c in client.commands if c.received_ns > t_ns]


def test_start_up_line_names_model_and_topics(node: NodeProcess, synthetic_policy: OnnxPolicy):
    line = node.wait_ready()
    meta = synthetic_policy.meta
    assert f"sha256 {meta.onnx_sha256}" in line
    assert f"classes {','.join(meta.classes)} beams {meta.beams}" in line
    assert "providers CPUExecutionProvider" in line
    assert "/scan -> /cmd_vel (Twist)" in line


@pytest.mark.parametrize("name", CLASS_NAMES)
def test_each_class_drives_its_velocity(
    client: ScanClient, synthetic_policy: OnnxPolicy, name: str
) -> None:
    reply = client.request(scan(name), G360, timeout=TIMEOUT)
    assert reply.prediction is not None
    assert reply.prediction.class_name == name
    assert reply.prediction.class_index == synthetic_policy.classes.index(name)
    assert list(reply.prediction.probabilities) == synthetic_policy.classes
    assert (reply.command.linear, reply.command.angular) == velocity(synthetic_policy, name)
    assert reply.command.stamp_ns is None  # a plain Twist


@pytest.mark.parametrize(
    ("geometry", "names"), [(G720, CLASS_NAMES), (G180, FRONT_CLASSES)], ids=["720", "180deg"]
)
def test_other_scanners_are_resampled(
    client: ScanClient, synthetic_policy: OnnxPolicy, geometry: ScanGeometry, names: list[str]
) -> None:
    for name in names:
        reply = client.request(scan(name, geometry), geometry, timeout=TIMEOUT)
        assert reply.prediction is not None and reply.prediction.class_name == name
        assert (reply.command.linear, reply.command.angular) == velocity(synthetic_policy, name)


def test_stop_zone_suppresses_forward_motion(
    client: ScanClient, synthetic_policy: OnnxPolicy
) -> None:
    forward = velocity(synthetic_policy, "forward")
    assert forward[0] > 0
    r = scan("forward")
    r[0] = 0.05  # below range_min: an invalid return, not an obstacle
    reply = client.request(r, G360, timeout=TIMEOUT)
    assert (reply.command.linear, reply.command.angular) == forward
    r[0] = 0.15  # a valid return straight ahead, nearer than stop_distance
    reply = client.request(r, G360, timeout=TIMEOUT)
    assert reply.prediction is not None
    assert (reply.prediction.class_name, reply.prediction.reason) == ("forward", "stop_zone")
    assert (reply.command.linear, reply.command.angular) == (0.0, forward[1])


UNUSABLE = {
    "empty": (np.zeros(0, np.float32), ScanGeometry(0.0, 0.0175, 0, 0.12, 3.5)),
    "all-invalid": (np.r_[np.full(120, np.nan), np.zeros(120), np.full(120, 9.0)], G360),
    "zero-increment": (scan("forward"), ScanGeometry(0.0, 0.0, 360, 0.12, 3.5)),
    "nan-geometry": (scan("forward"), ScanGeometry(math.nan, 0.0175, 360, 0.12, 3.5)),
}


def test_unusable_scans_stop_and_are_counted(
    client: ScanClient, synthetic_policy: OnnxPolicy
) -> None:
    base = int(client.wait_for(lambda: client.diagnostics[-1:] or None, TIMEOUT)[0]["scans"])
    for name, (ranges, geometry) in UNUSABLE.items():
        moving = client.request(scan("forward"), G360, timeout=TIMEOUT)
        assert moving.command.linear > 0
        reply = client.request(ranges, geometry, timeout=TIMEOUT)
        assert reply.prediction is not None
        assert (reply.prediction.reason, reply.prediction.class_index) == ("unusable_scan", -1)
        assert (reply.command.linear, reply.command.angular) == (0.0, 0.0), name
    reply = client.request(scan("left"), G360, timeout=TIMEOUT)
    assert (reply.command.linear, reply.command.angular) == velocity(synthetic_policy, "left")
    # /diagnostics counts them (about once a second).
    n = len(UNUSABLE)
    diag = client.wait_for(
        lambda: next((d for d in client.diagnostics if int(d["scans"]) >= base + 2 * n + 1), None),
        TIMEOUT,
        "diagnostics",
    )
    assert int(diag["scans_rejected"]) >= n


def test_diagnostics_report_the_model_and_latency(
    client: ScanClient, synthetic_policy: OnnxPolicy
) -> None:
    client.diagnostics.clear()
    deadline = time.monotonic() + TIMEOUT
    while time.monotonic() < deadline and not any(
        d["latency_p50_ms"] != "nan" for d in client.diagnostics
    ):
        client.request(scan("right"), G360, timeout=TIMEOUT)
        client.spin(0.1)
    d = next(d for d in client.diagnostics if d["latency_p50_ms"] != "nan")
    assert d["model_sha256"] == synthetic_policy.meta.onnx_sha256
    assert d["classes"] == ",".join(synthetic_policy.classes)
    assert 0 < float(d["latency_p50_ms"]) <= float(d["latency_p99_ms"])
    assert float(d["scan_rate_hz"]) > 0
    assert {"stop_zone_events", "watchdog_events", "scans_rejected"} <= set(d)


def test_watchdog_stops_and_says_so_once(
    node: NodeProcess, client: ScanClient, synthetic_policy: OnnxPolicy
) -> None:
    timeout = 0.5  # config/aisra.yaml's scan_timeout
    assert client.request(scan("forward"), G360, timeout=TIMEOUT).command.linear > 0
    lines = len(node.lines)
    quiet_from = time.perf_counter_ns()
    client.wait_for(
        lambda: next((c for c in commands_after(client, quiet_from) if c.linear == 0.0), None),
        TIMEOUT,
        "the watchdog's zero velocity",
    )
    node.wait_for_line("watchdog: no scan on /scan", TIMEOUT, start=lines)
    client.spin(4 * timeout)  # it keeps the robot stopped, and does not log again
    after = commands_after(client, quiet_from)
    assert len(after) >= 2
    assert all((c.linear, c.angular) == (0.0, 0.0) for c in after)
    assert node.count_lines("watchdog") == node.count_lines("watchdog", end=lines) + 1
    lines = len(node.lines)
    reply = client.request(scan("left"), G360, timeout=TIMEOUT)
    assert (reply.command.linear, reply.command.angular) == velocity(synthetic_policy, "left")
    node.wait_for_line("scans resumed", TIMEOUT, start=lines)


def test_enable_service_disengages_and_engages(
    client: ScanClient, synthetic_policy: OnnxPolicy
) -> None:
    left = velocity(synthetic_policy, "left")
    assert client.request(scan("forward"), G360, timeout=TIMEOUT).command.linear > 0
    t = time.perf_counter_ns()
    response = client.set_enabled(False)
    assert (response.success, response.message) == (True, "disengaged")
    client.wait_for(
        lambda: next((c for c in commands_after(client, t) if c.linear == 0.0), None), TIMEOUT
    )
    # Disengaged: it still predicts (on ~/prediction) but drives nothing.
    stamp, sent = client.publish_scan(scan("left"), G360)
    assert client.prediction_for(stamp, TIMEOUT).class_name == "left"
    client.spin(0.3)
    assert not [c for c in commands_after(client, sent) if (c.linear, c.angular) == left]
    response = client.set_enabled(True)
    assert (response.success, response.message) == (True, "engaged")
    reply = client.request(scan("left"), G360, timeout=TIMEOUT)
    assert (reply.command.linear, reply.command.angular) == left
