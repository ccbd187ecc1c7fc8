"""Ray casting against hand-computed distances, and the laser model's invalid returns."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aisra.scan import preprocess_scan
from sim.laser import Laser, LaserConfig
from sim.world import World

RES = 0.05
# A 4 m × 4 m square room: 80 × 80 cells with a one-cell wall, so the free inside spans
# [0.05, 3.95] m on both axes.
INNER = (0.05, 3.95)


def square_room() -> World:
    grid = np.zeros((80, 80), dtype=bool)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    return World("square", grid, RES)


def expected(x: float, y: float, theta: np.ndarray) -> np.ndarray:
    """Distance from (x, y) along each angle to the inside of the square room's walls."""
    lo, hi = INNER
    dx, dy = np.cos(theta), np.sin(theta)
    with np.errstate(divide="ignore"):
        tx = np.where(dx > 1e-12, (hi - x) / dx, np.where(dx < -1e-12, (lo - x) / dx, np.inf))
        ty = np.where(dy > 1e-12, (hi - y) / dy, np.where(dy < -1e-12, (lo - y) / dy, np.inf))
    return np.minimum(tx, ty)


@pytest.mark.parametrize(("x", "y", "yaw"), [(1.0, 1.5, 0.0), (2.0, 2.0, 0.7), (0.4, 3.3, -2.0)])
def test_ranges_match_hand_computed_distances(x: float, y: float, yaw: float) -> None:
    laser = Laser(square_room(), LaserConfig(range_max=10.0))
    got = laser.cast(x, y, yaw)
    want = expected(x, y, yaw + laser.angles)
    np.testing.assert_allclose(got, want, atol=1e-9)


def test_axis_beams_by_hand() -> None:
    laser = Laser(square_room(), LaserConfig(range_max=3.5))
    r = laser.cast(1.0, 1.5, 0.0)
    # ahead (east) 3.95 − 1.0, left (north) 3.95 − 1.5, behind 1.0 − 0.05, right 1.5 − 0.05
    assert r[0] == pytest.approx(2.95)
    assert r[90] == pytest.approx(2.45)
    assert r[180] == pytest.approx(0.95)
    assert r[270] == pytest.approx(1.45)
    # 45° to the left: the north wall at 2.45 / sin 45° = 3.465 m, within range
    assert r[45] == pytest.approx(2.45 * math.sqrt(2))
    # 30° to the left: the east wall at 2.95 / cos 30° = 3.406 m
    assert r[30] == pytest.approx(2.95 / math.cos(math.radians(30)))
    # turned to face north, beam 0 now sees the north wall
    assert laser.cast(1.0, 1.5, math.pi / 2)[0] == pytest.approx(2.45)


def test_beyond_range_max_is_no_return() -> None:
    laser = Laser(square_room(), LaserConfig(range_max=1.0))
    r = laser.cast(1.0, 1.5, 0.0)
    assert r[180] == pytest.approx(0.95)
    assert np.isinf(r[0]) and np.isinf(r[90]) and np.isinf(r[270])
    scan = laser.scan(1.0, 1.5, 0.0, np.random.default_rng(0))
    assert scan[0] == 0.0 and scan[90] == 0.0  # LDS-01 reports nothing seen as 0.0


def test_dropouts_are_zero_at_the_configured_rate() -> None:
    laser = Laser(square_room(), LaserConfig(dropout=0.2, noise_std=0.0, range_max=10.0))
    rng = np.random.default_rng(3)
    scans = np.stack([laser.scan(2.0, 2.0, 0.0, rng) for _ in range(50)])
    rate = float((scans == 0.0).mean())
    assert 0.16 < rate < 0.24
    true = laser.cast(2.0, 2.0, 0.0).astype(np.float32)
    valid = scans != 0.0
    np.testing.assert_allclose(scans[valid], np.broadcast_to(true, scans.shape)[valid], rtol=1e-6)
    # the shared preprocessing counts and replaces them
    pre = preprocess_scan(scans, laser.config.geometry)
    np.testing.assert_array_equal(pre.invalid, (scans == 0.0).sum(axis=1))
    assert (pre.ranges[~valid] == laser.config.range_max).all()


def test_noise_is_gaussian_with_the_configured_spread() -> None:
    laser = Laser(square_room(), LaserConfig(noise_std=0.02, dropout=0.0, range_max=10.0))
    rng = np.random.default_rng(5)
    true = laser.cast(2.0, 2.0, 0.3)
    err = np.stack([laser.scan(2.0, 2.0, 0.3, rng) - true for _ in range(40)])
    assert abs(float(err.mean())) < 0.002
    assert float(err.std()) == pytest.approx(0.02, rel=0.1)


def test_returns_below_range_min_are_invalid() -> None:
    laser = Laser(square_room(), LaserConfig(noise_std=0.0, dropout=0.0))
    scan = laser.scan(0.15, 2.0, 0.0, np.random.default_rng(0))  # 0.10 m from the west wall
    assert scan[180] == 0.0
    assert scan[90] == pytest.approx(1.95)  # the north wall
    assert scan[0] == 0.0  # the east wall at 3.8 m is beyond range_max 3.5 m
