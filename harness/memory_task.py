"""A driving task only memory can solve: which way to go is shown, then hidden.

Each episode: ``cue`` scans with an obstacle on one side (left or right, at random), the driver
turning away from it (``right`` / ``left``); then ``hold`` scans of an empty room during which the
driver keeps turning the same way; then ``rest`` empty-room scans driving ``forward``. During the
hold the scans are identical whichever way the driver turns, so a memoryless model can only
guess; a model that remembers the cue gets them right. Scans are metres on the canonical
full-circle grid (:func:`harness.synthetic.canonical_geometry`), 10 Hz stamps.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.scan import TWO_PI

WALL = 2.5  # m
OBSTACLE = 0.6  # m
CUE_BEARING = math.radians(60.0)
HALF_WIDTH = math.radians(20.0)
PERIOD_NS = 100_000_000  # 10 Hz


def cue_scan(beams: int, side: int, rng: np.random.Generator, noise: float) -> npt.NDArray[Any]:
    """One scan: ``side`` +1 obstacle on the left, −1 on the right, 0 none."""
    angles = np.arange(beams) * (TWO_PI / beams)
    r = np.full(beams, WALL) + noise * rng.standard_normal(beams)
    if side:
        off = np.abs(np.mod(angles - side * CUE_BEARING + math.pi, TWO_PI) - math.pi)
        r[off <= HALF_WIDTH] = OBSTACLE
    return r.astype(np.float32)


def memory_episodes(
    episodes: int,
    beams: int = 36,
    cue: int = 3,
    hold: int = 6,
    rest: int = 3,
    seed: int = 0,
    noise: float = 0.01,
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.str_], npt.NDArray[np.int64], npt.NDArray[Any]]:
    """``(ranges, labels, stamps_ns, phase)`` for ``episodes`` back-to-back episodes.

    ``phase`` is 0 on cue scans, 1 on hold scans (where only memory tells), 2 on rest scans.
    """
    rng = np.random.default_rng(seed)
    scans, labels, phase = [], [], []
    for _ in range(episodes):
        side = int(rng.choice([-1, 1]))
        turn = "right" if side > 0 else "left"
        for _ in range(cue):
            scans.append(cue_scan(beams, side, rng, noise))
            labels.append(turn)
            phase.append(0)
        for _ in range(hold):
            scans.append(cue_scan(beams, 0, rng, noise))
            labels.append(turn)
            phase.append(1)
        for _ in range(rest):
            scans.append(cue_scan(beams, 0, rng, noise))
            labels.append("forward")
            phase.append(2)
    n = len(scans)
    stamps = np.arange(n, dtype=np.int64) * PERIOD_NS
    return np.stack(scans), np.asarray(labels), stamps, np.asarray(phase)


__all__ = ["cue_scan", "memory_episodes"]
