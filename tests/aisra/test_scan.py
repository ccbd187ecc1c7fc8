from __future__ import annotations

import math

import numpy as np
import pytest

from aisra.errors import ScanError
from aisra.scan import ScanGeometry, preprocess_scan, valid_returns

DEG = math.pi / 180


def lds01(count: int = 360, angle_min: float = 0.0, fov: float = 2 * math.pi) -> ScanGeometry:
    return ScanGeometry(angle_min, fov / count, count, 0.12, 3.5)


def test_360_beams_from_zero_are_kept_as_they_are():
    g = lds01()
    r = np.linspace(0.2, 3.4, 360).astype(np.float32)
    out = preprocess_scan(r, g)
    np.testing.assert_array_equal(out.ranges, r)
    assert out.ranges.dtype == np.float32
    assert out.invalid == 0


@pytest.mark.parametrize(
    ("bad", "why"),
    [
        (0.0, "LDS-01 missing return"),
        (np.nan, "nan"),
        (np.inf, "inf"),
        (-np.inf, "-inf"),
        (0.05, "below range_min"),
        (3.6, "above range_max"),
    ],
)
def test_invalid_returns_become_range_max_and_are_counted(bad, why):
    r = np.full(360, 1.0, dtype=np.float32)
    r[[3, 100, 359]] = bad
    out = preprocess_scan(r, lds01())
    assert out.invalid == 3, why
    assert out.ranges[[3, 100, 359]].tolist() == pytest.approx([3.5] * 3)
    assert np.count_nonzero(out.ranges == 1.0) == 357


def test_invalid_value_can_be_set():
    r = np.full(360, 1.0, dtype=np.float32)
    r[7] = 0.0
    out = preprocess_scan(r, lds01(), invalid_value=0.0)
    assert out.ranges[7] == 0.0
    assert np.isfinite(out.ranges).all()


def test_angle_min_minus_pi_is_rotated_onto_the_grid():
    # 360 beams from −π: sensor beam j points at j° − 180°, i.e. canonical beam (j + 180) % 360.
    g = lds01(angle_min=-math.pi)
    r = (1.0 + np.arange(360) / 1000).astype(np.float32)
    out = preprocess_scan(r, g).ranges
    j = np.arange(360)
    np.testing.assert_allclose(out[(j + 180) % 360], r, rtol=0, atol=0)


def test_720_beams_take_the_nearest_return_in_each_bin():
    g = ScanGeometry(0.0, math.pi / 360, 720, 0.1, 12.0)
    r = np.full(720, 5.0, dtype=np.float32)
    r[20] = 0.7  # at 10°: bin [9.5°, 10.5°)
    r[21] = 0.9  # at 10.5°: bin [10.5°, 11.5°)
    r[40], r[41] = 2.0, 1.5  # at 20° and 20.5°: bins 20 and 21
    r[42] = 1.2  # at 21°: bin 21 with 20.5°, the nearer return wins
    out = preprocess_scan(r, g).ranges
    assert out.shape == (360,)
    assert out[10] == pytest.approx(0.7)
    assert out[11] == pytest.approx(0.9)
    assert out[20] == pytest.approx(2.0)
    assert out[21] == pytest.approx(1.2)
    assert np.count_nonzero(out < 5.0) == 4


def test_1947_beams_over_the_circle():
    n = 1947
    g = ScanGeometry(-math.pi, 2 * math.pi / n, n, 0.15, 16.0)
    angles = -math.pi + np.arange(n) * g.angle_increment
    # An obstacle 1.0 m away between 40° and 50° to the left, else 8 m.
    r = np.where((angles > 40 * DEG) & (angles < 50 * DEG), 1.0, 8.0).astype(np.float32)
    out = preprocess_scan(r, g).ranges
    near = np.flatnonzero(out < 2)
    assert near.min() in (40, 41) and near.max() in (49, 50)
    assert np.all(out[np.r_[0:39, 52:360]] == 8.0)


def test_180_degree_scan_leaves_the_back_half_invalid():
    # 512 beams over −90°…+90°, as the Hokuyo in ../shared: canonical 91°…269° are unseen.
    inc = 0.00613592315
    g = ScanGeometry(-math.pi / 2, inc, 512, 0.02, 5.6)
    r = np.full(512, 2.0, dtype=np.float32)
    out = preprocess_scan(r, g).ranges
    ahead = np.r_[0:90, 271:360]
    assert np.all(out[ahead] == 2.0)
    assert np.all(out[91:270] == pytest.approx(5.6))


def test_coarse_sensor_is_upsampled_by_nearest_beam():
    g = ScanGeometry(0.0, 2 * DEG, 180, 0.12, 3.5)
    r = (1.0 + np.arange(180) / 100).astype(np.float32)
    out = preprocess_scan(r, g).ranges
    np.testing.assert_array_equal(out[0::2], r)
    assert np.isin(out[1::2], r).all()  # every odd beam copies one of its two neighbours


def test_clockwise_sensor_is_mirrored():
    g = ScanGeometry(0.0, -DEG, 360, 0.12, 3.5)  # beam j at −j°
    r = (1.0 + np.arange(360) / 1000).astype(np.float32)
    out = preprocess_scan(r, g).ranges
    np.testing.assert_array_equal(out[(-np.arange(360)) % 360], r)


def test_a_block_of_scans_equals_scans_one_by_one():
    rng = np.random.default_rng(0)
    g = ScanGeometry(-math.pi, 2 * math.pi / 719, 719, 0.1, 12.0)
    block = rng.uniform(0, 13, size=(7, 719)).astype(np.float32)
    block[rng.random(block.shape) < 0.1] = np.nan
    together = preprocess_scan(block, g)
    for i in range(7):
        alone = preprocess_scan(block[i], g)
        np.testing.assert_array_equal(together.ranges[i], alone.ranges)
        assert together.invalid[i] == alone.invalid


def test_other_beam_counts():
    g = lds01()
    out = preprocess_scan(np.full(360, 1.0), g, beams=90)
    assert out.ranges.shape == (90,)
    assert np.all(out.ranges == 1.0)


@pytest.mark.parametrize(
    "geometry",
    [
        ScanGeometry(0.0, 0.0, 360, 0.1, 3.5),
        ScanGeometry(float("nan"), 0.01, 360, 0.1, 3.5),
        ScanGeometry(0.0, float("inf"), 360, 0.1, 3.5),
        ScanGeometry(0.0, 0.01, 0, 0.1, 3.5),
        ScanGeometry(0.0, 0.01, 360, 0.1, 0.0),
    ],
)
def test_unusable_geometry_is_a_scan_error(geometry):
    with pytest.raises(ScanError):
        preprocess_scan(np.ones(max(geometry.count, 1)), geometry)


def test_ranges_must_match_the_geometry():
    with pytest.raises(ScanError, match="ranges"):
        preprocess_scan(np.ones(359), lds01())


def test_valid_returns_is_the_one_definition():
    g = lds01()  # 0.12 … 3.5 m
    r = np.array([0.12, 3.5, 1.0, 0.0, np.nan, np.inf, -np.inf, 0.11, 3.51, -1.0], np.float32)
    expected = [True, True, True, False, False, False, False, False, False, False]
    assert valid_returns(r, g).tolist() == expected
    # Where range_min says 0 (or less), a 0.0 is still a missing return; tiny returns count.
    for range_min in (0.0, -1.0):
        g0 = ScanGeometry(0.0, 2 * math.pi / 10, 10, range_min, 3.5)
        r0 = np.array([0.0, 1e-3, -0.5, 3.5, np.nan, 2.0, 0.0, 1.0, 1.0, 1.0], np.float32)
        assert valid_returns(r0, g0).tolist() == [
            False, True, False, True, False, True, False, True, True, True
        ]  # fmt: skip
    # A block of scans: one mask per scan; preprocess_scan counts exactly its invalid entries.
    block = np.stack([r, r[::-1]])
    mask = valid_returns(block, ScanGeometry(0.0, 2 * math.pi / 10, 10, 0.12, 3.5))
    assert mask.shape == (2, 10) and mask.sum(axis=1).tolist() == [3, 3]
    pre = preprocess_scan(block, ScanGeometry(0.0, 2 * math.pi / 10, 10, 0.12, 3.5), beams=10)
    assert pre.invalid.tolist() == [7, 7]
