"""Timing loops and latency summaries (``time.perf_counter_ns``, percentiles in microseconds)."""

from __future__ import annotations

import gc
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from ros_nodes.stats import percentiles

PERCENTILES = (50, 90, 99)
# The figures every summary holds, in the order of the table.
SUMMARY_KEYS = ("p50_us", "p90_us", "p99_us", "max_us")


def summarize(ns: npt.ArrayLike) -> dict[str, float | int]:
    """n, min, mean, p50, p90, p99 and max of durations given in nanoseconds, in microseconds."""
    us = np.asarray(ns, dtype=np.float64) / 1e3
    if us.size == 0:
        raise ValueError("no samples to summarize")
    p50, p90, p99 = percentiles(us, PERCENTILES)  # the node's own, so the figures compare
    return {
        "n": int(us.size),
        "min_us": float(us.min()),
        "mean_us": float(us.mean()),
        "p50_us": float(p50),
        "p90_us": float(p90),
        "p99_us": float(p99),
        "max_us": float(us.max()),
    }


@dataclass
class Case:
    """One timed path: ``fn`` is called with one input from ``inputs`` per iteration."""

    name: str
    description: str
    fn: Callable[[Any], object]
    inputs: Sequence[Any]


class Samples(NamedTuple):
    """Durations in ns, and per sample whether the kernel preempted the timing thread during
    it (an involuntary context switch; None where the kernel does not count them)."""

    ns: npt.NDArray[np.int64]
    preempted: npt.NDArray[np.bool_] | None


def involuntary_switches() -> Callable[[], int] | None:
    """The calling thread's count of involuntary context switches (``getrusage``), or None
    where ``RUSAGE_THREAD`` does not exist (not Linux)."""
    try:
        import resource

        who = resource.RUSAGE_THREAD
    except (ImportError, AttributeError):
        return None
    getrusage = resource.getrusage
    return lambda: getrusage(who).ru_nivcsw


def run_interleaved(
    cases: Sequence[Case],
    iterations: int,
    warmup: int,
    block: int = 250,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Samples]:
    """Time every case ``iterations`` times, after ``warmup`` untimed calls each.

    The cases take turns in blocks of ``block`` iterations, so that on a shared machine a burst
    of load from elsewhere falls on all of them alike and their ratios stay comparable. Each
    sample is one call, ``perf_counter_ns`` before and after; the input is picked outside the
    timed region, and so is the count of involuntary context switches read around each call.
    ``progress`` is called with the number of iterations done per block.
    """
    if iterations <= 0:
        raise ValueError("iterations must be positive")
    for case in cases:
        pool = case.inputs
        for i in range(warmup):
            case.fn(pool[i % len(pool)])
    switches = involuntary_switches()
    ns = {case.name: np.empty(iterations, dtype=np.int64) for case in cases}
    hit = {case.name: np.zeros(iterations, dtype=np.bool_) for case in cases}
    clock = time.perf_counter_ns
    # As the node does after start-up: collect, then keep what exists out of later collections
    # (the imported libraries' objects), so the collector's passes stay short.
    gc.collect()
    gc.freeze()
    for start in range(0, iterations, block):
        stop = min(start + block, iterations)
        for case in cases:
            fn, pool, out, m = case.fn, case.inputs, ns[case.name], len(case.inputs)
            if switches is None:
                for i in range(start, stop):
                    x = pool[i % m]
                    t0 = clock()
                    fn(x)
                    out[i] = clock() - t0
                continue
            preempted = hit[case.name]
            for i in range(start, stop):
                x = pool[i % m]
                s0 = switches()
                t0 = clock()
                fn(x)
                t1 = clock()
                out[i] = t1 - t0
                preempted[i] = switches() != s0
        if progress is not None:
            progress(stop - start)
    return {name: Samples(ns[name], None if switches is None else hit[name]) for name in ns}


def summaries(cases: Iterable[Case], samples: dict[str, Samples]) -> dict[str, dict[str, Any]]:
    """The summary of each case with its description, keyed by case name.

    Where preemptions were counted, ``preempted_share`` is the share of samples during which
    the kernel switched the timing thread out, and ``unpreempted`` the summary of the others:
    what the path costs when nothing else on the machine takes its CPU.
    """
    out: dict[str, dict[str, Any]] = {}
    for c in cases:
        s = samples[c.name]
        summary: dict[str, Any] = {"description": c.description, **summarize(s.ns)}
        if s.preempted is not None:
            summary["preempted_share"] = float(s.preempted.mean())
            if not s.preempted.all():
                summary["unpreempted"] = summarize(s.ns[~s.preempted])
        out[c.name] = summary
    return out
