"""Where the end-to-end time goes: message (de)serialisation timed alone, and a cProfile of a
process that spins an rclpy executor, split into wait, take, callbacks, publish and executor.

cProfile slows Python code down several times but not the C calls it times as one call each
(``wait``, ``take_message``, ``publish``, onnxruntime's ``run``), so the split says which part
dominates, not the unprofiled figures.
"""

from __future__ import annotations

import functools
import pstats
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.latency.timing import Case, run_interleaved, summaries, summarize

# How to recognise each function: (file suffix, function name), or ("", part of a built-in's name).
_WAIT = ("", "_rclpy_pybind11.wait>")
_TAKE = ("", "_rclpy_pybind11.take_message>")
_PUBLISH = ("", "_rclpy_pybind11.publish>")
_SPIN_ONCE = ("rclpy/executors.py", "spin_once")
_ORT_RUN = ("", "onnxruntime_pybind11_state.run>")
_STEP = ("aisra/control.py", "step")
_PREPROCESS = ("aisra/scan.py", "preprocess_scan")


def _cumulative(stats: pstats.Stats, pattern: tuple[str, str]) -> tuple[int, float]:
    """(calls, cumulative seconds) of the functions matching ``pattern``: a Python function by
    file suffix and name, a built-in by a part of its name."""
    suffix, name = pattern
    calls, seconds = 0, 0.0
    for (filename, _line, func), value in stats.stats.items():  # type: ignore[attr-defined]
        if suffix and not filename.replace("\\", "/").endswith(suffix):
            continue
        if (func == name) if suffix else (name in func):
            calls += value[1]
            seconds += value[3]
    return calls, seconds


def attribute_profile(
    stats: pstats.Stats,
    callbacks: Iterable[tuple[str, str]],
    per: int,
    publish_in_callbacks: bool,
) -> dict[str, float]:
    """Microseconds per scan (``per`` scans) in each part of an executor-driven process.

    ``callbacks`` are the (file suffix, function) of the subscription and timer callbacks; what
    ``spin_once`` spends outside ``wait``, ``take`` and them is the executor's own. ``publish``
    (serialise + DDS write) is taken out of the callbacks' time when they publish.
    """
    per = max(per, 1)
    _, spin = _cumulative(stats, _SPIN_ONCE)
    _, wait = _cumulative(stats, _WAIT)
    _, take = _cumulative(stats, _TAKE)
    _, publish = _cumulative(stats, _PUBLISH)
    callback = sum(_cumulative(stats, cb)[1] for cb in callbacks)
    out = {
        "wait_idle_us": wait,
        "take_us": take,
        "user_code_us": max(callback - publish, 0.0) if publish_in_callbacks else callback,
        "publish_us": publish,
        "executor_us": max(spin - wait - take - callback, 0.0),
    }
    _, step = _cumulative(stats, _STEP)
    if step:
        _, ort = _cumulative(stats, _ORT_RUN)
        _, pre = _cumulative(stats, _PREPROCESS)
        out |= {"controller_step_us": step, "onnxruntime_run_us": ort, "preprocess_us": pre}
    return {k: v * 1e6 / per for k, v in out.items()}


def load_profile(path: Path) -> pstats.Stats:
    return pstats.Stats(str(path))


def top_functions(stats: pstats.Stats, n: int = 30) -> str:
    """The ``n`` functions with the largest cumulative time, as pstats prints them."""
    import io

    buf = io.StringIO()
    stats.stream = buf  # type: ignore[attr-defined]
    stats.sort_stats("cumulative").print_stats(n)
    return buf.getvalue()


def serialisation_costs(
    messages: dict[str, Any], iterations: int = 2000, warmup: int = 100
) -> dict[str, dict[str, Any]]:
    """p50 … max of ``rclpy.serialization`` serialise and deserialise for each message."""
    from rclpy.serialization import deserialize_message, serialize_message

    cases = []
    for name, msg in messages.items():
        data = serialize_message(msg)
        kind = type(msg)
        cases.append(
            Case(
                f"serialise_{name}",
                f"serialise {kind.__name__} ({len(data)} B)",
                serialize_message,
                [msg],
            )
        )
        cases.append(
            Case(
                f"deserialise_{name}",
                f"deserialise {kind.__name__} ({len(data)} B)",
                functools.partial(deserialize_message, message_type=kind),
                [data],
            )
        )
    return summaries(cases, run_interleaved(cases, iterations, warmup))


def executor_dispatch_cost(iterations: int = 2000, warmup: int = 200) -> dict[str, Any]:
    """One ``SingleThreadedExecutor.spin_once`` with one ready callback (a triggered guard
    condition, no DDS involved): the rclpy executor's own cost per dispatched callback, for a
    node with a single entity (the node's wait set is larger, so this is a lower bound)."""
    import time

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    context = Context()
    rclpy.init(context=context)
    try:
        node = Node("aisra_bench_executor_probe", context=context, start_parameter_services=False)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        guard = node.create_guard_condition(lambda: None)
        samples = np.empty(iterations, dtype=np.int64)
        clock = time.perf_counter_ns
        for i in range(warmup + iterations):
            guard.trigger()
            t0 = clock()
            executor.spin_once(timeout_sec=1.0)
            if i >= warmup:
                samples[i - warmup] = clock() - t0
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    return {
        "description": "rclpy spin_once dispatching one ready callback (no DDS)",
        **summarize(samples),
    }
