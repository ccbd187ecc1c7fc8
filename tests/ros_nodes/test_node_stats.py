"""The latency window behind /diagnostics, and the project's one percentile."""

from __future__ import annotations

import math

import pytest

from ros_nodes.stats import LatencyWindow, percentiles


def test_percentiles_interpolate_linearly_between_ranks() -> None:
    # Sorted 10, 20, 30, 40: the q-th percentile sits at rank 3·q/100.
    x = [40, 10, 30, 20]
    assert percentiles(x, (0, 50, 90, 100)).tolist() == pytest.approx([10.0, 25.0, 37.0, 40.0])
    assert percentiles([7.5], (1, 50, 99)).tolist() == [7.5, 7.5, 7.5]
    with pytest.raises(ValueError, match="no samples"):
        percentiles([], (50,))


def test_window_percentiles_and_reset() -> None:
    w = LatencyWindow(capacity=8)
    empty = w.take()
    assert empty.scans == 0 and math.isnan(empty.p50_ms) and math.isnan(empty.p99_ms)
    for ns in (1_000_000, 3_000_000, 2_000_000):
        w.add(ns)
    s = w.take()
    assert s.scans == 3
    assert s.p50_ms == 2.0
    assert s.p99_ms == pytest.approx(2.98)  # rank 2·0.99 = 1.98: 2 ms + 0.98 · (3 − 2) ms
    assert w.take().scans == 0  # take() starts a new window


def test_window_keeps_the_newest_when_full() -> None:
    w = LatencyWindow(capacity=4)
    for ns in range(1, 11):
        w.add(ns * 1_000_000)
    s = w.take()
    assert s.scans == 10  # every scan counted, the percentiles over the newest 4: 7…10 ms
    assert s.p50_ms == pytest.approx(8.5)
    assert s.p99_ms == pytest.approx(9.97)  # rank 3·0.99 = 2.97: 9 ms + 0.97 ms
