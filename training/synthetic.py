"""Synthetic scans whose drive class is learnable from the ranges (tests and benchmarks).

The driver turns away from a close obstacle: an obstacle in the front-right sector means "left",
in the front-left sector "right", straight ahead "stop", a clear front "forward". Ranges are in
metres on the canonical grid (beam i at i*360/beams degrees, 0 ahead, counter-clockwise).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

OBSTACLE_SECTORS = {"left": -35.0, "right": 35.0, "stop": 0.0}  # centre angle, degrees
SECTOR_HALF_WIDTH = 20.0


def synthetic_scans(
    n: int,
    beams: int,
    classes: Sequence[str] = ("forward", "left", "right"),
    seed: int = 0,
    label_noise: float = 0.0,
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.str_]]:
    """``n`` scans of ``beams`` ranges and their labels; ``label_noise`` relabels that share at
    random (a driver's inconsistency), which caps the accuracy any model can reach."""
    rng = np.random.default_rng(seed)
    names = np.asarray(classes)
    labels = names[rng.integers(0, len(names), n)]
    x = rng.uniform(1.0, 3.5, size=(n, beams))
    angles = (np.arange(beams) * 360.0 / beams + 180.0) % 360.0 - 180.0
    for name, centre in OBSTACLE_SECTORS.items():
        rows = labels == name
        near = np.abs(angles - centre) <= SECTOR_HALF_WIDTH
        x[np.ix_(rows, near)] = rng.uniform(0.15, 0.6, size=(int(rows.sum()), int(near.sum())))
    if label_noise > 0:
        flip = rng.random(n) < label_noise
        labels = labels.copy()
        labels[flip] = names[rng.integers(0, len(names), int(flip.sum()))]
    return x.astype(np.float32), labels


__all__ = ["OBSTACLE_SECTORS", "synthetic_scans"]
