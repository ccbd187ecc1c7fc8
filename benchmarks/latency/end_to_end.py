"""Part 2: scan published → matching ``cmd_vel`` received, through a real ``aisra-node`` process.

The node runs in its own process (:class:`harness.process.NodeProcess`, private
``ROS_DOMAIN_ID``, discovery on localhost) with ``use_stamped:=true``, so each TwistStamped
carries its scan's stamp; this process is the driver (:class:`harness.client.ScanClient`).
The driver publishes at a fixed rate from one thread and spins its executor between scans;
the latency is ``perf_counter_ns`` just before ``publish`` to the driver's cmd_vel callback.
The driver drops its ``~/prediction`` subscription once connected, so the node publishes only
cmd_vel per scan, as on the robot.

With more than one rclpy executor (``E2EConfig.executors``, the node's ``executor`` parameter)
the fixed rates run side by side: :data:`SIDE_BY_SIDE_ROUNDS` rounds, each starting one node per
executor in turn (the order reversed every round: A B, B A, ...) for a share of the duration,
so a burst of load from elsewhere falls on all of them. The first executor's cases keep their
names (``e2e_5hz``); the others' get the executor's name after them (``e2e_5hz_events``). The
ramp and the profile are the first executor's.
"""

from __future__ import annotations

import cProfile
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.atomic import write_text
from aisra.errors import AisraError
from aisra.stamps import ns_to_stamp
from benchmarks.latency.report import PROFILE_ROWS
from benchmarks.latency.sched import SchedTimes, sched_times
from benchmarks.latency.sched import per_scan as sched_per_scan
from benchmarks.latency.timing import summarize
from harness.synthetic import LDS01, room_ranges

FIXED_RATES = {"5hz": 5.0, "200hz": 200.0}
DRAIN_S = 1.0  # how long to wait for the last answers after the last scan
SUSTAINED_SHARE = 0.95  # a rate counts only if the driver really published ≥ 95 % of it
WARMUP_HZ, WARMUP_S = 50.0, 1.0
PROFILE_HZ = 200.0
# A step of the ramp is tried again once before it counts as not sustained, so that one burst
# of load from elsewhere on a shared machine does not end the ramp.
RAMP_TRIES = 2
# Rounds of the fixed rates when executors are compared (each gets duration / rounds per round).
SIDE_BY_SIDE_ROUNDS = 4
NODE_CALLBACKS = [
    ("ros_nodes/aisra_node.py", "_on_scan"),
    ("ros_nodes/aisra_node.py", "_on_diagnostics"),
    ("ros_nodes/aisra_node.py", "_on_watchdog"),
]
PROFILE_PARTS = {
    k: PROFILE_ROWS[k] for k in ("take_us", "user_code_us", "publish_us", "executor_us")
}
DRIVER_CALLBACKS = [
    ("harness/client.py", "_on_cmd"),
    ("harness/client.py", "_on_diagnostics"),
]


@dataclass
class E2EConfig:
    model_dir: Path
    duration: float = 10.0  # s at each fixed rate
    ramp_duration: float = 2.0  # s at each step of the ramp
    ramp_start_hz: float = 100.0
    ramp_factor: float = 1.5
    ramp_max_hz: float = 4000.0
    providers: list[str] | None = None  # the node's onnxruntime providers (None: its default)
    profile: bool = True
    out_dir: Path | None = None  # where the profiles' text goes
    seed: int = 0
    executors: tuple[str, ...] = ("single",)  # the node's executor parameter; several: compared
    rounds: int = SIDE_BY_SIDE_ROUNDS  # of the fixed rates, when several executors are compared


def ros_unavailable() -> str | None:
    """Why the ROS 2 part cannot run here, or None."""
    try:
        import rclpy  # noqa: F401

        import harness.client  # noqa: F401
    except ImportError as e:
        return (
            f"rclpy or the ROS 2 message packages cannot be imported ({e}); source a ROS 2 "
            "installation or install the 'ros' extra"
        )
    return None


@dataclass
class RateRun:
    """What one fixed-rate run measured."""

    rate_hz: float
    achieved_hz: float
    sent: int
    latencies_ns: npt.NDArray[np.int64]
    publish_ns: npt.NDArray[np.int64]
    diagnostics: list[dict[str, str]] = field(default_factory=list)
    driver_stalls: int = 0  # times the driver fell more than a period behind and went on

    @property
    def answered(self) -> int:
        return int(self.latencies_ns.size)

    @property
    def dropped(self) -> int:
        return self.sent - self.answered

    @property
    def sustained(self) -> bool:
        return self.dropped == 0 and self.achieved_hz >= SUSTAINED_SHARE * self.rate_hz

    def counts(self) -> dict[str, Any]:
        return {
            "rate_hz": self.rate_hz,
            "achieved_hz": round(self.achieved_hz, 2),
            "sent": self.sent,
            "answered": self.answered,
            "dropped": self.dropped,
            "driver_stalls": self.driver_stalls,
            "sustained": self.sustained,
        }

    def node_callback(self) -> dict[str, float | None]:
        """The node's own callback latency from its /diagnostics windows (ms → µs)."""
        p50 = [float(d["latency_p50_ms"]) for d in self.diagnostics]
        p99 = [float(d["latency_p99_ms"]) for d in self.diagnostics]
        p50 = [x for x in p50 if math.isfinite(x)]
        p99 = [x for x in p99 if math.isfinite(x)]
        return {
            "windows": len(p50),
            "p50_us_median_of_windows": 1e3 * float(np.median(p50)) if p50 else None,
            "p99_us_max_of_windows": 1e3 * max(p99) if p99 else None,
        }

    def summary(self, description: str) -> dict[str, Any]:
        if self.answered == 0:
            raise AisraError(
                f"the node answered none of the {self.sent} scans at {self.rate_hz:g} Hz"
            )
        return {
            "description": description,
            **summarize(self.latencies_ns),
            **self.counts(),
            "node_callback": self.node_callback(),
        }


class RatePublisher:
    """Publishes a pool of prepared LaserScans at a fixed rate through a ScanClient."""

    def __init__(self, client: Any, ranges: npt.NDArray[np.float32]) -> None:
        from harness.client import scan_msg

        self.client = client
        self.pool = [scan_msg(r, LDS01, 0) for r in ranges]

    def run(self, rate_hz: float, duration: float) -> RateRun:
        client = self.client
        n = max(2, round(rate_hz * duration))
        period_ns = 1e9 / rate_hz
        client.clear()
        sent = np.zeros(n, dtype=np.int64)
        stamps = np.zeros(n, dtype=np.int64)
        publish = np.zeros(n, dtype=np.int64)
        clock = time.perf_counter_ns
        publisher = client.scan_pub
        start = float(clock())
        stalls = 0
        for i in range(n):
            target = start + i * period_ns
            while (left := target - clock()) > 0:
                client.spin(left / 1e9)
            if left < -period_ns:  # more than a period late: go on from now, never in a burst
                start -= left
                stalls += 1
            msg = self.pool[i % len(self.pool)]
            stamp = client.next_stamp()
            ns_to_stamp(stamp, msg.header.stamp)
            t0 = clock()
            publisher.publish(msg)
            publish[i] = clock() - t0
            sent[i], stamps[i] = t0, stamp
        achieved = float((n - 1) / max((sent[-1] - sent[0]) / 1e9, 1e-9))
        index = {int(s): i for i, s in enumerate(stamps)}
        deadline = time.monotonic() + DRAIN_S
        while time.monotonic() < deadline:
            answered = {c.stamp_ns for c in client.commands if c.stamp_ns in index}
            if len(answered) == n:
                break
            client.spin(0.02)
        received: dict[int, int] = {}
        for c in client.commands:
            if c.stamp_ns in index and c.stamp_ns not in received:
                received[c.stamp_ns] = c.received_ns
        latencies = np.array([received[s] - sent[index[s]] for s in received], dtype=np.int64)
        return RateRun(rate_hz, achieved, n, latencies, publish, list(client.diagnostics), stalls)


def bench_node_parameters(cfg: E2EConfig, executor: str | None = None) -> dict[str, Any]:
    params: dict[str, Any] = {"model_dir": str(cfg.model_dir), "use_stamped": True}
    if cfg.providers:
        params["providers"] = list(cfg.providers)
    params["executor"] = executor or cfg.executors[0]
    return params


def merge_runs(runs: list[RateRun]) -> RateRun:
    """The runs of one rate (one per round) as one."""
    if len(runs) == 1:
        return runs[0]
    sent = sum(r.sent for r in runs)
    seconds = sum(r.sent / r.achieved_hz for r in runs if r.achieved_hz > 0)
    return RateRun(
        runs[0].rate_hz,
        sent / seconds if seconds > 0 else 0.0,
        sent,
        np.concatenate([r.latencies_ns for r in runs]),
        np.concatenate([r.publish_ns for r in runs]),
        [d for r in runs for d in r.diagnostics],
        sum(r.driver_stalls for r in runs),
    )


def _sched_sum(a: SchedTimes | None, before: SchedTimes | None, after: SchedTimes | None) -> Any:
    """``a`` plus the counters' change from ``before`` to ``after`` (None if any is unknown)."""
    if a is None or before is None or after is None:
        return None
    return SchedTimes(*(x + (z - y) for x, y, z in zip(a, before, after, strict=True)))


def case_name(key: str, executor: str, cfg: E2EConfig) -> str:
    """``e2e_<key>`` for the first executor, ``e2e_<key>_<executor>`` for the others."""
    return f"e2e_{key}" if executor == cfg.executors[0] else f"e2e_{key}_{executor}"


def _ramp_rates(cfg: E2EConfig) -> list[float]:
    rates: list[float] = []
    r = cfg.ramp_start_hz
    while r <= cfg.ramp_max_hz:
        rates.append(float(round(r)))
        r *= cfg.ramp_factor
    return rates


def _connect(client: Any) -> None:
    """Wait for the node, then drop the ~/prediction subscription (the robot has none)."""
    client.wait_connected()
    client.node.destroy_subscription(client.prediction_sub)
    client.spin(0.5)


def _say(quiet: bool, text: str) -> None:
    if not quiet:
        print(text, file=sys.stderr, flush=True)


def run_end_to_end(cfg: E2EConfig, quiet: bool = False) -> dict[str, Any]:
    """Fixed rates, the ramp, serialisation and the profile; ``{"skipped": why}`` without ROS.

    A node that does not start or a DDS link that does not come up is an :class:`AisraError`.
    """
    why = ros_unavailable()
    if why is not None:
        return {"skipped": why}
    from harness.process import NodeExited

    try:
        return _run_end_to_end(cfg, quiet)
    except NodeExited as e:
        last = next((ln for ln in reversed(e.output.splitlines()) if ln.strip()), "")
        raise AisraError(f"aisra-node exited with status {e.returncode}: {last}") from None
    except TimeoutError as e:
        raise AisraError(f"end to end: {str(e).splitlines()[0]}") from None


def _run_end_to_end(cfg: E2EConfig, quiet: bool) -> dict[str, Any]:
    from geometry_msgs.msg import TwistStamped

    from benchmarks.latency.ros_costs import executor_dispatch_cost, serialisation_costs
    from harness.client import ScanClient, scan_msg
    from harness.process import NodeProcess

    ranges = room_ranges(LDS01, 64, seed=cfg.seed)
    params = bench_node_parameters(cfg)
    cases: dict[str, dict[str, Any]] = {}
    ramp: list[dict[str, Any]] = []
    rounds = 1 if len(cfg.executors) == 1 else cfg.rounds
    seconds = cfg.duration / rounds
    runs: dict[tuple[str, str], list[RateRun]] = {}
    zero = SchedTimes(0, 0, 0)
    sched: dict[tuple[str, str, str], SchedTimes | None] = {}
    max_sustained: float | None = None
    limited_by = "its top rate"  # replaced below when a step fails
    for round_ in range(rounds):
        order = cfg.executors if round_ % 2 == 0 else cfg.executors[::-1]
        for executor in order:
            node_params = bench_node_parameters(cfg, executor)
            with (
                NodeProcess(params=node_params) as node,
                ScanClient(stamped=True, domain_id=node.domain_id) as client,
            ):
                _connect(client)
                publisher = RatePublisher(client, ranges)
                publisher.run(WARMUP_HZ, WARMUP_S)
                for key, rate in FIXED_RATES.items():
                    _say(quiet, f"end to end: {rate:g} Hz for {seconds:g} s (executor {executor})")
                    assert node.proc is not None
                    pids = {"node": node.proc.pid, "driver": os.getpid()}
                    before = {who: sched_times(pid) for who, pid in pids.items()}
                    runs.setdefault((executor, key), []).append(publisher.run(rate, seconds))
                    for who, pid in pids.items():
                        k = (executor, key, who)
                        sched[k] = _sched_sum(sched.get(k, zero), before[who], sched_times(pid))
                if executor == cfg.executors[0] and round_ == rounds - 1:
                    max_sustained, limited_by = _ramp(cfg, publisher, ramp, quiet)
                domain_id = node.domain_id
    for (executor, key), parts in runs.items():
        run = merge_runs(parts)
        rate = FIXED_RATES[key]
        name = case_name(key, executor, cfg)
        cases[name] = run.summary(
            f"scan → cmd_vel through ROS 2 at {rate:g} Hz"
            + ("" if executor == cfg.executors[0] else f", executor {executor}")
        )
        cases[name]["executor"] = executor
        cases[name]["sched"] = {
            who: sched_per_scan(zero, sched[(executor, key, who)], run.sent)
            for who in ("node", "driver")
        }
        if key == "200hz" and executor == cfg.executors[0]:
            cases["driver_publish_200hz"] = {
                "description": "driver: LaserScan publish() call (serialise + DDS write)",
                **summarize(run.publish_ns),
            }
    serial = serialisation_costs(
        {"laserscan_360": scan_msg(ranges[0], LDS01, 1), "twiststamped": TwistStamped()}
    )
    cases |= serial
    cases["executor_spin_once"] = executor_dispatch_cost()
    result: dict[str, Any] = {
        "domain_id": domain_id,
        "node_params": params,
        "executors": list(cfg.executors),
        "side_by_side_rounds": rounds,
        "prediction_subscriber": False,
        "cases": cases,
        "ramp": ramp,
        "max_sustained_hz": max_sustained,
        "ramp_limited_by": limited_by,
    }
    if cfg.profile:
        _say(quiet, f"profiling node and driver at {PROFILE_HZ:g} Hz")
        result["profile"] = run_profile(cfg, ranges)
    result["notes"] = notes(result)
    return result


def _ramp(
    cfg: E2EConfig, publisher: RatePublisher, ramp: list[dict[str, Any]], quiet: bool
) -> tuple[float | None, str]:
    """The rate ramp (steps appended to ``ramp``): the highest rate sustained, and what ended it."""
    max_sustained: float | None = None
    for rate in _ramp_rates(cfg):
        for attempt in range(1, RAMP_TRIES + 1):
            _say(quiet, f"end to end ramp: {rate:g} Hz for {cfg.ramp_duration:g} s")
            run = publisher.run(rate, cfg.ramp_duration)
            step = run.counts() | {"attempt": attempt}
            if run.answered:
                step |= {k: v for k, v in summarize(run.latencies_ns).items() if k != "n"}
            ramp.append(step)
            if run.sustained:
                break
        if not run.sustained:
            why = "dropped scans" if run.dropped else "the driver (it could not publish faster)"
            return max_sustained, why
        max_sustained = rate
    return max_sustained, "its top rate"


def run_profile(cfg: E2EConfig, ranges: npt.NDArray[np.float32]) -> dict[str, Any]:
    """Both processes under cProfile at 200 Hz; microseconds per scan in each part."""
    from benchmarks.latency.ros_costs import attribute_profile, load_profile, top_functions
    from harness.client import ScanClient
    from harness.process import NodeProcess

    seconds = min(cfg.duration, 5.0)
    with tempfile.TemporaryDirectory(prefix="aisra-bench-") as tmp:
        node_prof = Path(tmp) / "node.prof"
        command = [sys.executable, "-m", "cProfile", "-o", str(node_prof), "-m"]
        params = bench_node_parameters(cfg)
        profiler = cProfile.Profile()
        node = NodeProcess(params=params, command=[*command, "ros_nodes.aisra_node"])
        with node, ScanClient(stamped=True, domain_id=node.domain_id) as client:
            _connect(client)
            publisher = RatePublisher(client, ranges)
            publisher.run(WARMUP_HZ, WARMUP_S)
            profiler.enable()
            run = publisher.run(PROFILE_HZ, seconds)
            profiler.disable()
        if not node_prof.is_file():
            raise AisraError("the profiled node wrote no profile", node_prof)
        node_stats = load_profile(node_prof)
        import pstats

        driver_stats = pstats.Stats(profiler)
        entries = node_stats.stats.items()  # type: ignore[attr-defined]
        on_scan_calls = int(sum(v[1] for k, v in entries if k[2] == "_on_scan"))
        out = {
            "rate_hz": PROFILE_HZ,
            "seconds": seconds,
            "scans": run.sent,
            "node_scans": on_scan_calls,
            "e2e_profiled_p50_us": summarize(run.latencies_ns)["p50_us"] if run.answered else None,
            "node_us_per_scan": attribute_profile(
                node_stats, NODE_CALLBACKS, on_scan_calls, publish_in_callbacks=True
            ),
            "driver_us_per_scan": attribute_profile(
                driver_stats, DRIVER_CALLBACKS, run.sent, publish_in_callbacks=False
            ),
        }
        if cfg.out_dir is not None:
            write_text(cfg.out_dir / "profile_node.txt", top_functions(node_stats))
            write_text(cfg.out_dir / "profile_driver.txt", top_functions(driver_stats))
    return out


def _fmt(x: float | None) -> str:
    return "?" if x is None else f"{x:.0f}"


def notes(result: dict[str, Any]) -> list[str]:
    """Plain sentences on how the end-to-end figure splits up."""
    cases = result["cases"]
    out = [
        "Node: aisra-node with use_stamped:=true, intra_op_threads 1, no ~/prediction "
        "subscriber; the driver publishes from one Python thread and spins its executor.",
    ]
    for key in FIXED_RATES:
        s = cases.get(f"e2e_{key}")
        if s:
            out.append(
                f"At {s['rate_hz']:g} Hz: {s['sent']} scans sent, {s['answered']} answered, "
                f"{s['dropped']} dropped, {s['driver_stalls']} driver stalls (more than a "
                "period late, went on without a burst); the node's own callback p50 "
                f"{_fmt(s['node_callback']['p50_us_median_of_windows'])} µs, p99 up to "
                f"{_fmt(s['node_callback']['p99_us_max_of_windows'])} µs (its /diagnostics)."
            )
            for who, t in s.get("sched", {}).items():
                if t:
                    out.append(
                        f"At {s['rate_hz']:g} Hz the {who} process spent "
                        f"{t['cpu_us_per_scan']:.0f} µs per scan on a CPU and "
                        f"{t['runqueue_wait_us_per_scan']:.0f} µs runnable but waiting for one "
                        f"(/proc schedstat, all its threads)."
                    )
    e2e = cases.get("e2e_200hz")
    pub = cases.get("driver_publish_200hz")
    if e2e and pub:
        cb = e2e["node_callback"]["p50_us_median_of_windows"]
        if cb is not None:
            rest = e2e["p50_us"] - pub["p50_us"] - cb
            head = (
                f"At 200 Hz the median {e2e['p50_us']:.0f} µs holds the driver's publish call "
                f"{pub['p50_us']:.0f} µs and the node's scan callback {cb:.0f} µs (its "
                "/diagnostics median, cmd_vel's publish included)"
            )
            if rest >= 0:
                out.append(
                    f"{head}; the other {rest:.0f} µs are DDS delivery both ways and the two "
                    "executors waking, taking and dispatching."
                )
            else:
                out.append(
                    f"{head}, which overlap: on a busy machine the publishing thread can be "
                    "switched out for the receiver it just woke, so the node's work can run "
                    "inside the driver's publish call."
                )
    executors = result.get("executors", [])
    for other in executors[1:]:
        for key in FIXED_RATES:
            a, b = cases.get(f"e2e_{key}"), cases.get(f"e2e_{key}_{other}")
            if a and b:
                ratios = ", ".join(
                    f"{q} {b[f'{q}_us']:.0f} against {a[f'{q}_us']:.0f} µs "
                    f"({b[f'{q}_us'] / a[f'{q}_us']:.2f}×)"
                    for q in ("p50", "p90", "p99")
                )
                out.append(
                    f"At {a['rate_hz']:g} Hz, executor {other} against {executors[0]} (side by "
                    f"side, {result['side_by_side_rounds']} alternating rounds): {ratios}; "
                    f"dropped {b['dropped']} against {a['dropped']}."
                )
    ser = [cases[k]["p50_us"] for k in cases if k.startswith(("serialise_", "deserialise_"))]
    if ser:
        out.append(
            f"Serialisation is small: all four (de)serialisations together take "
            f"{sum(ser):.0f} µs at the median."
        )
    spin = cases.get("executor_spin_once")
    if spin:
        out.append(
            f"One rclpy spin_once with a ready callback and no DDS costs {spin['p50_us']:.0f} µs "
            "at the median; each scan passes through two executors (node and driver)."
        )
    if result.get("max_sustained_hz") is None:
        out.append(
            f"Not even the ramp's first rate was sustained ({result['ramp_limited_by']}, "
            f"{RAMP_TRIES} tries)."
        )
    else:
        out.append(
            f"Highest rate sustained without dropping a scan: {result['max_sustained_hz']:g} Hz "
            f"(the ramp was limited by {result['ramp_limited_by']})."
        )
    prof = result.get("profile")
    if prof:
        total: dict[str, float] = {}
        for who in ("node", "driver"):
            parts = {k: prof[f"{who}_us_per_scan"][k] for k in PROFILE_PARTS}
            for k, v in parts.items():
                total[k] = total.get(k, 0.0) + v
            ranked = ", ".join(
                f"{PROFILE_PARTS[k]} {v:.0f} µs"
                for k, v in sorted(parts.items(), key=lambda kv: -kv[1])
            )
            out.append(f"cProfile of the {who}, per scan: {ranked}.")
        top = max(total, key=lambda k: total[k])
        out.append(
            f"Both processes together, the largest part is {PROFILE_PARTS[top]} "
            f"({total[top]:.0f} of {sum(total.values()):.0f} µs per scan under cProfile, which "
            "inflates Python code several times but not the single C calls for take and publish)."
        )
    return out
