"""The latency window behind /diagnostics."""

from __future__ import annotations

import math

import numpy as np

from ros_nodes.stats import LatencyWindow


def test_window_percentiles_and_reset() -> None:
    w = LatencyWindow(capacity=8)
    assert math.isnan(w.take().p50_ms)
    for ns in (1_000_000, 3_000_000, 2_000_000):
        w.add(ns)
    s = w.take()
    assert s.scans == 3
    assert s.p50_ms == 2.0
    assert s.p99_ms == float(np.percentile([1, 2, 3], 99))
    assert w.take().scans == 0  # take() starts a new window


def test_window_keeps_the_newest_when_full() -> None:
    w = LatencyWindow(capacity=4)
    for ns in range(1, 11):
        w.add(ns * 1_000_000)
    s = w.take()
    assert s.scans == 10
    assert s.p50_ms == float(np.percentile([7, 8, 9, 10], 50))
