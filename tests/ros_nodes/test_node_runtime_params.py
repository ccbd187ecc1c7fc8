"""Run-time parameters: set over DDS from this process, they act on the very next scan; a bad or
read-only one is refused with the reason and changes nothing. One node for the whole module."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from aisra.control import STOP_ZONE
from aisra.policy import OnnxPolicy
from ros_nodes.params import INT64_MAX, TABLE, live_parameters

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from harness.client import Reply, ScanClient  # noqa: E402
from harness.process import STAGES_ALONE, NodeProcess  # noqa: E402
from harness.synthetic import canonical_geometry, class_ranges  # noqa: E402

G360 = canonical_geometry(360)  # beam i points at i degrees, 0 straight ahead
TIMEOUT = 10.0
# Long, so that the watchdog never resets the vote window between a test's scans. An integer
# for a double parameter: the node reads it as the double it means.
SCAN_TIMEOUT = 60


@pytest.fixture(scope="module")
def node(
    synthetic_model: Path, config_yaml: Path, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[NodeProcess]:
    with NodeProcess(
        params_file=config_yaml,
        params={"model_dir": synthetic_model, "scan_timeout": SCAN_TIMEOUT, **STAGES_ALONE},
        log_dir=tmp_path_factory.mktemp("ros-log"),
    ) as n:
        yield n


@contextmanager
def parameters(client: ScanClient, values: dict[str, Any]) -> Iterator[None]:
    """Set ``values`` (each must be accepted) for the block, then set the old values back."""
    before = client.get_parameters(list(values))
    results = client.set_parameters(values)
    assert results == [(True, "")] * len(values)
    try:
        yield
    finally:
        assert all(ok for ok, _ in client.set_parameters(before))


def forward_with(beams: dict[int, float]) -> np.ndarray:
    r = class_ranges("forward", G360, np.random.default_rng(2))
    for i, distance in beams.items():
        r[i] = distance
    return r


def drive(client: ScanClient, ranges: np.ndarray) -> Reply:
    reply = client.request(ranges, G360, timeout=TIMEOUT)
    assert reply.prediction is not None
    return reply


def velocity(policy: OnnxPolicy, name: str) -> tuple[float, float]:
    lin, ang = policy.meta.velocities[name]
    return lin, ang


def test_a_larger_stop_distance_stops_the_next_scan(
    client: ScanClient, synthetic_policy: OnnxPolicy
) -> None:
    forward = velocity(synthetic_policy, "forward")
    ahead = forward_with({0: 0.3})  # a valid return straight ahead, between 0.2 and 0.5 m
    before = drive(client, ahead)
    assert (before.prediction.class_name, before.prediction.reason) == ("forward", "")
    assert (before.command.linear, before.command.angular) == forward
    with parameters(client, {"stop_distance": 0.5}):
        stopped = drive(client, ahead)
        assert (stopped.prediction.class_name, stopped.prediction.reason) == ("forward", STOP_ZONE)
        assert (stopped.command.linear, stopped.command.angular) == (0.0, forward[1])
    assert drive(client, ahead).prediction.reason == ""


def test_a_wider_stop_sector_sees_a_return_off_to_the_side(client: ScanClient) -> None:
    side = forward_with({315: 0.15})  # 45° to the right, near: outside the default ±30°
    assert drive(client, side).prediction.reason == ""
    with parameters(client, {"stop_half_angle": 1.0}):
        reply = drive(client, side)
        assert reply.prediction.reason == STOP_ZONE
        assert reply.command.linear == 0.0
    assert drive(client, side).prediction.reason == ""


def test_smoothing_votes_from_the_next_scan(
    client: ScanClient, synthetic_policy: OnnxPolicy
) -> None:
    f, left = class_ranges("forward", G360), class_ranges("left", G360)
    # smoothing 1: every scan is its own class
    replies = [drive(client, r) for r in (f, f, left)]
    assert (replies[-1].command.linear, replies[-1].command.angular) == velocity(
        synthetic_policy, "left"
    )
    with parameters(client, {"smoothing": 3}):
        replies = [drive(client, r) for r in (f, f, left)]
        p = replies[-1].prediction
        assert p.class_name == "forward"  # two forwards out-vote one left
        assert max(p.probabilities, key=p.probabilities.__getitem__) == "left"
        assert (replies[-1].command.linear, replies[-1].command.angular) == velocity(
            synthetic_policy, "forward"
        )


def test_a_velocity_override_and_scale_act(
    client: ScanClient, synthetic_policy: OnnxPolicy
) -> None:
    left = class_ranges("left", G360)
    model_left = velocity(synthetic_policy, "left")
    assert (drive(client, left).command.angular) == model_left[1]
    # An override cannot be unset again (a statically typed parameter): put model.json's back.
    assert client.set_parameters({"velocities.left": [0.05, 0.4]}) == [(True, "")]
    try:
        reply = drive(client, left)
        assert (reply.command.linear, reply.command.angular) == (0.05, 0.4)
        with parameters(client, {"angular_scale": 0.5}):
            reply = drive(client, left)
            assert (reply.command.linear, reply.command.angular) == (0.05, 0.2)
    finally:
        assert client.set_parameters({"velocities.left": list(model_left)}) == [(True, "")]
    reply = drive(client, left)
    assert (reply.command.linear, reply.command.angular) == model_left


REFUSED: dict[str, Any] = {
    "stop_distance": -1.0,  # rclpy: out of the declared range
    "min_confidence": 2.0,  # rclpy: out of the declared range
    "model_dir": "/elsewhere",  # rclpy: read-only
}
REFUSED_BY_THE_CHECKS: dict[str, Any] = {  # in range, refused by read_settings
    "max_linear": math.inf,
    "scan_timeout": 0.0,
    "low_confidence": "drift",
    "velocities.right": [0.1],
}


def test_refused_sets_say_why_and_change_nothing(
    node: NodeProcess, client: ScanClient, synthetic_policy: OnnxPolicy
) -> None:
    values = REFUSED | REFUSED_BY_THE_CHECKS
    before = client.get_parameters(list(values))
    results = client.set_parameters(values)
    for (name, value), (ok, reason) in zip(values.items(), results, strict=True):
        assert not ok, name
        assert name in reason, (name, value, reason)
    assert client.get_parameters(list(values)) == before
    assert before["velocities.right"] is None
    # behaviour unchanged: no stop zone at 0.3 m, no low-confidence stop, the model's velocity
    reply = drive(client, forward_with({0: 0.3}))
    assert (reply.prediction.class_name, reply.prediction.reason) == ("forward", "")
    assert (reply.command.linear, reply.command.angular) == velocity(synthetic_policy, "forward")
    assert node.count_lines("parameters set: .*(model_dir|max_linear|low_confidence)") == 0


def test_an_integer_for_a_double_is_read_as_that_double(
    node: NodeProcess, client: ScanClient
) -> None:
    # at start-up (the fixture gives scan_timeout:=60) and at run time
    node.wait_for_line(r"parameter scan_timeout: 60 read as 60\.0", TIMEOUT)
    assert client.get_parameters(["scan_timeout"]) == {"scan_timeout": 60.0}
    with parameters(client, {"stop_distance": 1}):
        assert client.get_parameters(["stop_distance"]) == {"stop_distance": 1.0}
        node.wait_for_line(r"parameter stop_distance: 1 read as 1\.0", TIMEOUT)
        assert drive(client, forward_with({0: 0.8})).prediction.reason == STOP_ZONE
    with parameters(client, {"velocities.left": [0, 1]}):
        assert client.get_parameters(["velocities.left"]) == {"velocities.left": [0.0, 1.0]}


def test_a_wrong_type_is_refused_and_the_log_names_the_parameter(
    node: NodeProcess, client: ScanClient
) -> None:
    lines = len(node.lines)
    [(ok, reason)] = client.set_parameters({"max_angular": "fast"})
    assert not ok and "type" in reason.lower()
    node.wait_for_line(
        r"parameter max_angular: refused 'fast', a string: it takes a double", TIMEOUT, start=lines
    )


def test_every_read_only_parameter_is_refused(client: ScanClient) -> None:
    read_only = [p.name for p in TABLE if p.read_only]
    assert {"model_dir", "providers", "use_stamped", "start_enabled"} <= set(read_only)
    current = client.get_parameters(read_only)
    results = client.set_parameters(current)  # even the value it has
    for name, (ok, reason) in zip(read_only, results, strict=True):
        assert (ok, reason) == (False, f"Trying to set a read-only parameter: {name}.")


def test_scan_timeout_is_live(node: NodeProcess, client: ScanClient) -> None:
    assert drive(client, class_ranges("forward", G360)).command.linear > 0
    lines = len(node.lines)
    with parameters(client, {"scan_timeout": 0.3}):
        quiet_from = time.perf_counter_ns()
        client.wait_for(
            lambda: next(
                (c for c in client.commands if c.received_ns > quiet_from and c.linear == 0), None
            ),
            TIMEOUT,
            "the watchdog's zero after 0.3 s",
        )
        node.wait_for_line(r"watchdog: no scan on /scan for 0\.3 s", TIMEOUT, start=lines)
        assert drive(client, class_ranges("forward", G360)).command.linear > 0


def test_descriptors_show_ranges_and_read_only(client: ScanClient) -> None:
    names = [p.name for p in TABLE] + ["velocities.left"]
    got = client.describe_parameters(names)
    for spec in TABLE:
        d = got[spec.name]
        assert (d.read_only, d.description) == (spec.read_only, spec.description)
        ranges = [(r.from_value, r.to_value) for r in [*d.integer_range, *d.floating_point_range]]
        assert ranges == ([] if spec.limits is None else [spec.limits]), spec.name
    assert (got["min_confidence"].floating_point_range[0].to_value) == 1.0
    assert got["stop_half_angle"].floating_point_range[0].to_value == pytest.approx(math.pi)
    smoothing = got["smoothing"].integer_range[0]
    assert (smoothing.from_value, smoothing.to_value) == (1, INT64_MAX)
    assert not got["velocities.left"].read_only
    live = {n for n in names if not got[n].read_only}
    assert live == {*live_parameters(), "velocities.left"}
    assert {"stop_distance", "smoothing", "scan_timeout", "max_angular"} <= live
