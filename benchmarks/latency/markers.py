"""What the node's ``~/markers`` (ros_nodes.markers) cost, at the default ``markers_rate`` 5 Hz.

Two figures:

- per scan, in this process (part 1, interleaved with the other cases): ``Controller.step`` and
  then the markers of that step (:func:`aisra.safety_geometry.safety_shapes`, the serialised
  MarkerArray the node publishes), case :data:`CASE`, beside ``controller_step`` on the
  same settings: the difference is one marker message;
- end to end (part 2, ``--ros``): the node's CPU time per scan (all its threads, /proc
  schedstat) with ``markers_rate`` 0 and 5, a driver publishing scans at 5 Hz (the LDS-01's, so
  every scan gets its markers) and subscribed to ``~/markers``; the two run side by side in
  alternating rounds. The goal (issue 27): markers on cost at most :data:`GOAL_SHARE` of the
  node's CPU per scan;
- the floor under it (:mod:`benchmarks.latency.publish_floor`): what one more DDS message, the
  smallest marker message there is, costs a process that publishes its command at 5 Hz, as a
  share of the node's CPU per scan with markers off.
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.policy import OnnxPolicy
from aisra.settings import Settings
from benchmarks.latency.publish_floor import run_publish_floor
from benchmarks.latency.sched import SchedTimes, sched_times
from benchmarks.latency.sched import per_scan as sched_per_scan
from benchmarks.latency.timing import Case
from harness.synthetic import LDS01

CASE = "controller_step_markers"
RATE_HZ = 5.0  # markers_rate (the default) and the scan rate of the end-to-end part
GOAL_SHARE = 0.10  # markers on: at most this much more node CPU per scan
ROUNDS = 4  # alternating off / on (on / off the next round)


def marker_cases(
    policy: OnnxPolicy, pool: list, settings: Settings | None = None
) -> list[Case] | str:
    """The per-scan case, or why it cannot be timed here (no rclpy or visualization_msgs)."""
    try:
        from ros_nodes.markers import MarkerMaker
    except ImportError as e:
        return f"rclpy or visualization_msgs cannot be imported ({e})"
    from aisra.control import Controller
    from aisra.safety_geometry import safety_shapes

    s = settings or Settings()
    controller = Controller(policy, s)
    maker = MarkerMaker()
    scans = [0]

    def step_and_markers(r: Any) -> None:
        d = controller.step(r, LDS01)
        shapes = safety_shapes(controller, d)
        scans[0] += 1  # a 5 Hz scan's stamp: the maker's refresh comes every 5th
        maker.array(shapes, s.base_frame, (scans[0], 0), scans[0] / RATE_HZ)

    return [
        Case(
            CASE,
            "Controller.step + its ~/markers (shapes, the serialised MarkerArray)",
            step_and_markers,
            pool,
        )
    ]


def markers_line(cases: dict[str, dict[str, Any]]) -> str | None:
    """The marker message's own cost, from the per-scan table (None: not both measured)."""
    with_markers, step = cases.get(CASE), cases.get("controller_step")
    if with_markers is None or step is None:
        return None
    extra = with_markers["p50_us"] - step["p50_us"]
    return (
        f"~/markers: {CASE} p50 {with_markers['p50_us']:.1f} µs vs controller_step p50 "
        f"{step['p50_us']:.1f} µs: one marker message costs {extra:.1f} µs in this process"
    )


def run_markers_cpu(
    model_dir: Any,
    ranges: npt.NDArray[np.float32],
    seconds: float,
    params: dict[str, Any],
    quiet: bool = False,
) -> dict[str, Any]:
    """The node's CPU per scan with ``markers_rate`` 0 and :data:`RATE_HZ` (see the module
    doc); ``seconds`` of 5 Hz scans per setting, split over :data:`ROUNDS` rounds."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from visualization_msgs.msg import MarkerArray

    from benchmarks.latency.end_to_end import WARMUP_HZ, WARMUP_S, RatePublisher, _connect
    from harness.client import ScanClient
    from harness.process import NodeProcess, default_domain_id
    from ros_nodes.interface import NODE_NAME

    totals: dict[str, SchedTimes] = {}
    scans = dict.fromkeys(("off", "on"), 0)
    answered = dict.fromkeys(("off", "on"), 0)
    marker_messages = dict.fromkeys(("off", "on"), 0)
    round_cpu: dict[str, list[float]] = {"off": [], "on": []}  # µs per scan, each round
    per_round = max(seconds / ROUNDS, 1.0)
    for round_ in range(ROUNDS):
        order = ("off", "on") if round_ % 2 == 0 else ("on", "off")
        for which in order:
            rate = RATE_HZ if which == "on" else 0.0
            if not quiet:
                print(f"markers: {which} for {per_round:g} s at {RATE_HZ:g} Hz", file=sys.stderr)
            node_params = {**params, "model_dir": str(model_dir), "markers_rate": rate}
            with (
                NodeProcess(params=node_params) as node,
                ScanClient(stamped=True, domain_id=node.domain_id) as client,
            ):
                got: list[int] = []
                reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
                client.node.create_subscription(
                    MarkerArray, f"/{NODE_NAME}/markers", _counter(got), reliable
                )
                _connect(client)
                publisher = RatePublisher(client, ranges)
                publisher.run(WARMUP_HZ, WARMUP_S)
                client.spin(0.2)
                got.clear()  # count the timed run's only
                assert node.proc is not None
                before = sched_times(node.proc.pid)
                run = publisher.run(RATE_HZ, per_round)
                after = sched_times(node.proc.pid)
                client.spin(0.2)
                if before is None or after is None:
                    return {"skipped": "no /proc schedstat here"}
                old = totals.get(which, SchedTimes(0, 0, 0))
                totals[which] = SchedTimes(
                    *(o + (a - b) for o, a, b in zip(old, after, before, strict=True))
                )
                scans[which] += run.sent
                answered[which] += run.answered
                cpu_ns = (after.cpu_ns - before.cpu_ns) if run.sent else 0
                round_cpu[which].append(cpu_ns / 1e3 / max(run.sent, 1))
                marker_messages[which] += len(got)
    zero = SchedTimes(0, 0, 0)
    off = sched_per_scan(zero, totals["off"], scans["off"])
    on = sched_per_scan(zero, totals["on"], scans["on"])
    assert off is not None and on is not None
    share = on["cpu_us_per_scan"] / off["cpu_us_per_scan"] - 1.0
    if not quiet:
        print(f"markers: the floor, one message more at {RATE_HZ:g} Hz", file=sys.stderr)
    floor = run_publish_floor(RATE_HZ, seconds, default_domain_id())
    if "extra_us" in floor:
        floor["share_of_node_off"] = floor["extra_us"] / off["cpu_us_per_scan"]
    return {
        "floor": floor,
        "rate_hz": RATE_HZ,
        "rounds": ROUNDS,
        "scans": scans,
        "answered": answered,
        "marker_messages": marker_messages,
        "off": off,
        "on": on,
        "extra_cpu_us_per_scan": on["cpu_us_per_scan"] - off["cpu_us_per_scan"],
        "extra_share": share,
        # each round's on over off: how far one round's figure strays from the pooled one
        "round_shares": [
            b / a - 1.0 for a, b in zip(round_cpu["off"], round_cpu["on"], strict=True)
        ],
    }


def _counter(into: list[int]) -> Any:
    """A subscription callback that counts the messages into ``into``."""
    return lambda _msg: into.append(1)


def markers_goal(per_scan: dict[str, Any], e2e: dict[str, Any]) -> dict[str, Any]:
    """Markers at 5 Hz: at most :data:`GOAL_SHARE` more node CPU per scan (None: not measured);
    ``measured_ratio`` is the node's CPU per scan with them on over off."""
    m = (e2e or {}).get("markers_cpu") or {}
    if "extra_share" not in m:
        return {"measured_ratio": None, "met": None}
    return {
        "measured_ratio": 1.0 + m["extra_share"],
        "measured_share": m["extra_share"],
        "off_cpu_us_per_scan": m["off"]["cpu_us_per_scan"],
        "on_cpu_us_per_scan": m["on"]["cpu_us_per_scan"],
        "met": m["extra_share"] <= GOAL_SHARE,
        "floor_share": (m.get("floor") or {}).get("share_of_node_off"),
    }


def markers_cpu_lines(m: dict[str, Any]) -> list[str]:
    """What :func:`run_markers_cpu` measured, as lines for the bench's output."""
    if "extra_share" not in m:
        return [f"~/markers at {RATE_HZ:g} Hz skipped: {m.get('skipped')}"]
    lines = [
        f"~/markers at {m['rate_hz']:g} Hz: node CPU {m['off']['cpu_us_per_scan']:.0f} µs/scan "
        f"off, {m['on']['cpu_us_per_scan']:.0f} µs/scan on ({100 * m['extra_share']:+.1f} %), "
        f"{m['marker_messages']['on']} marker messages for {m['scans']['on']} scans; "
        f"the rounds: {', '.join(f'{100 * r:+.0f} %' for r in m.get('round_shares', []))}"
    ]
    floor = m.get("floor") or {}
    if "share_of_node_off" in floor:
        lines.append(
            f"~/markers floor: one short text marker published after the command at "
            f"{floor['rate_hz']:g} Hz costs {floor['extra_us']:.0f} µs of its process's CPU "
            f"per period ({floor['twist_us']:.0f} → {floor['twist_and_marker_us']:.0f} µs), "
            f"{100 * floor['share_of_node_off']:.1f} % of the node's CPU per scan"
        )
    elif floor:
        lines.append(f"~/markers floor skipped: {floor.get('skipped')}")
    return lines


__all__ = [
    "CASE",
    "GOAL_SHARE",
    "RATE_HZ",
    "marker_cases",
    "markers_cpu_lines",
    "markers_goal",
    "markers_line",
    "run_markers_cpu",
]
