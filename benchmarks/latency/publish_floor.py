"""The least a marker message can cost: one DDS publish after the command, at 5 Hz.

:func:`run_publish_floor` starts this module as a process (:func:`main`) that publishes a
``TwistStamped`` (as the node's ``cmd_vel``) every period, and in alternate rounds a
``MarkerArray`` holding one short text marker right after it (the smallest ``~/markers`` message
the node could send, serialised beforehand: the node publishes its markers as bytes), to a
subscriber in the calling process, both reliable as the node's. The
process reports its own CPU time per period (all its threads) for each kind of round; the
difference is what one more message on the wire costs, whatever is in it: the floor under the
node's ``~/markers`` cost (:mod:`benchmarks.latency.markers`).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from typing import Any

ROUNDS = 4  # alternating twist only / twist + marker
TOPIC_CMD = "floor_cmd_vel"
TOPIC_MARKERS = "floor_markers"
MATCH_TIMEOUT = 30.0  # s for the subscriber to be matched
LABEL = "forward 93%\n+0.15 m/s +0.00 rad/s"


def _cpu() -> float:
    return time.clock_gettime(time.CLOCK_PROCESS_CPUTIME_ID)


def main(argv: list[str] | None = None) -> None:
    """The publishing process: ``--rate`` Hz for ``--seconds`` per round; prints JSON."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--rate", type=float, required=True)
    parser.add_argument("--seconds", type=float, required=True)
    args = parser.parse_args(argv)
    import rclpy
    from geometry_msgs.msg import TwistStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from visualization_msgs.msg import Marker, MarkerArray

    rclpy.init()
    node = rclpy.create_node("aisra_publish_floor")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    cmd = node.create_publisher(TwistStamped, TOPIC_CMD, qos)
    markers = node.create_publisher(MarkerArray, TOPIC_MARKERS, qos)
    give_up = time.monotonic() + MATCH_TIMEOUT
    while cmd.get_subscription_count() == 0 or markers.get_subscription_count() == 0:
        if time.monotonic() > give_up:
            sys.exit(f"no subscriber on {TOPIC_CMD} and {TOPIC_MARKERS} in {MATCH_TIMEOUT:g} s")
        rclpy.spin_once(node, timeout_sec=0.1)
    text = Marker(ns="aisra", id=4, type=Marker.TEXT_VIEW_FACING, text=LABEL)
    message = serialize_message(MarkerArray(markers=[text]))
    period = 1.0 / args.rate
    per_round = max(1, round(args.seconds * args.rate))
    cpu: dict[str, float] = {"twist": 0.0, "twist_and_marker": 0.0}
    periods = dict.fromkeys(cpu, 0)
    for round_ in range(ROUNDS):
        order = ("twist", "twist_and_marker") if round_ % 2 == 0 else ("twist_and_marker", "twist")
        for kind in order:
            start = _cpu()
            due = time.monotonic()
            for _ in range(per_round):
                twist = TwistStamped()
                twist.twist.linear.x = 0.15
                cmd.publish(twist)
                if kind == "twist_and_marker":
                    markers.publish(message)
                due += period
                time.sleep(max(0.0, due - time.monotonic()))
            cpu[kind] += _cpu() - start
            periods[kind] += per_round
    node.destroy_node()
    rclpy.shutdown()
    print(json.dumps({k: cpu[k] / periods[k] * 1e6 for k in cpu}))


def run_publish_floor(rate_hz: float, seconds: float, domain_id: int) -> dict[str, Any]:
    """µs of the publishing process's CPU per period with the twist alone and with the marker
    message after it, and the difference (``extra_us``); ``seconds`` in all, split over
    :data:`ROUNDS` rounds of each kind."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from visualization_msgs.msg import MarkerArray

    from harness.client import ScanClient
    from harness.process import ros_environment

    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    per_round = str(seconds / (2 * ROUNDS))
    with ScanClient(stamped=True, domain_id=domain_id, cmd_topic=TOPIC_CMD) as client:
        client.node.create_subscription(MarkerArray, TOPIC_MARKERS, lambda _m: None, reliable)
        proc = subprocess.Popen(
            [sys.executable, "-m", __name__, "--rate", str(rate_hz), "--seconds", per_round],
            stdout=subprocess.PIPE,
            text=True,
            env=ros_environment(domain_id),
        )
        while proc.poll() is None:
            client.spin(0.1)
        out = proc.stdout.read() if proc.stdout else ""
    if proc.returncode != 0:
        return {"skipped": f"the publishing process exited with status {proc.returncode}"}
    per_period = json.loads(out.strip().splitlines()[-1])
    return {
        "rate_hz": rate_hz,
        "twist_us": per_period["twist"],
        "twist_and_marker_us": per_period["twist_and_marker"],
        "extra_us": per_period["twist_and_marker"] - per_period["twist"],
    }


if __name__ == "__main__":
    main()


__all__ = ["ROUNDS", "main", "run_publish_floor"]
