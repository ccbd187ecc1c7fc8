"""The per-window figures that the node reports on ``/diagnostics`` (no rclpy here)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class LatencySummary(NamedTuple):
    scans: int
    p50_ms: float  # NaN when the window is empty
    p99_ms: float


class LatencyWindow:
    """Callback latencies since the last :meth:`take`, in a preallocated ring (newest kept)."""

    def __init__(self, capacity: int = 2048) -> None:
        self._ns = np.zeros(capacity, dtype=np.int64)
        self._count = 0

    def add(self, latency_ns: int) -> None:
        self._ns[self._count % self._ns.size] = latency_ns
        self._count += 1

    def take(self) -> LatencySummary:
        """The summary of the window so far, and start a new window."""
        n = self._count
        self._count = 0
        if n == 0:
            return LatencySummary(0, float("nan"), float("nan"))
        p50, p99 = np.percentile(self._ns[: min(n, self._ns.size)], (50, 99)) / 1e6
        return LatencySummary(n, float(p50), float(p99))
