"""The per-window figures that the node reports on ``/diagnostics`` (no rclpy here).

:func:`percentiles` is the project's one percentile: the node's latency window and the latency
benchmark's summaries (``benchmarks.latency.timing``) both use it, so their figures compare.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt


def percentiles(samples: npt.ArrayLike, qs: Sequence[float]) -> npt.NDArray[np.float64]:
    """The ``qs`` percentiles (0–100) of ``samples``, as float64 in the samples' unit.

    Linear interpolation between the two nearest ranks (numpy's default, Hyndman and Fan's
    type 7): the q-th percentile of sorted ``x[0..n-1]`` sits at rank ``(n − 1)·q / 100``.
    Raises :class:`ValueError` when there are no samples.
    """
    x = np.asarray(samples, dtype=np.float64)
    if x.size == 0:
        raise ValueError("no samples to take percentiles of")
    out: npt.NDArray[np.float64] = np.percentile(x, qs)
    return out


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
        p50, p99 = percentiles(self._ns[: min(n, self._ns.size)], (50, 99)) / 1e6
        return LatencySummary(n, float(p50), float(p99))
