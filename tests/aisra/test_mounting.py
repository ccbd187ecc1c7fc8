"""aisra.mounting: a laser's mounting, scans in the base frame, the stop zone there."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aisra.control import STOP_ZONE, Controller
from aisra.mounting import (
    Mounting,
    MountingError,
    nearest_in,
    quaternion_matrix,
    wrap_angle,
)
from aisra.policy import OnnxPolicy
from aisra.scan import ScanGeometry, preprocess_scan
from aisra.settings import Settings
from harness.synthetic import class_ranges

G360 = ScanGeometry(0.0, 2 * math.pi / 360, 360, 0.12, 3.5)
# 720 beams from just off −π, so that no beam sits on a canonical bin's edge.
G720 = ScanGeometry(-math.pi + math.radians(0.1), 2 * math.pi / 720, 720, 0.12, 3.5)
G180 = ScanGeometry(-math.pi / 2, math.pi / 180, 181, 0.12, 3.5)


def quat_yaw(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def quat_roll(roll: float) -> tuple[float, float, float, float]:
    return (math.sin(roll / 2), 0.0, 0.0, math.cos(roll / 2))


def quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def one_return(geometry: ScanGeometry, beam: int, r: float = 0.5) -> np.ndarray:
    ranges = np.full(geometry.count, 3.0, dtype=np.float32)
    ranges[beam] = r
    return ranges


def test_quaternions_of_real_robots():
    # TurtleBot 4: yaw +90°; Neato: 180° (its quaternion z = −1); TurtleBot3: identity.
    m = Mounting.from_quaternion((0.004, 0.0, 0.2), quat_yaw(math.pi / 2))
    assert (m.yaw, m.x, m.y, m.upside_down) == (pytest.approx(math.pi / 2), 0.004, 0.0, False)
    neato = Mounting.from_quaternion((-0.1016, 0.0, 0.0889), (0.0, 0.0, -1.0, 1.3e-6))
    assert abs(wrap_angle(neato.yaw)) == pytest.approx(math.pi, abs=1e-5)
    assert Mounting.from_quaternion((-0.032, 0.0, 0.17), (0.0, 0.0, 0.0, 1.0)).yaw == 0.0
    assert Mounting().is_identity and not neato.is_identity


def test_upside_down_keeps_its_yaw_and_a_tilt_is_refused():
    m = Mounting.from_quaternion((0, 0, 0), quat_mul(quat_yaw(0.5), quat_roll(math.pi)))
    assert m.upside_down and m.yaw == pytest.approx(0.5)
    # A pitch of 180° is upside down too (facing backwards).
    pitch = (0.0, 1.0, 0.0, 0.0)
    m = Mounting.from_quaternion((0, 0, 0), pitch)
    assert m.upside_down and abs(m.yaw) == pytest.approx(math.pi)
    with pytest.raises(MountingError, match="tilted 30.0°"):
        Mounting.from_quaternion((0, 0, 0), quat_roll(math.radians(30)))
    assert Mounting.from_quaternion((0, 0, 0), quat_roll(math.radians(3))).upside_down is False
    with pytest.raises(MountingError):
        quaternion_matrix(0, 0, 0, 0)


@pytest.mark.parametrize("geometry", [G360, G720, G180], ids=["360", "720", "180deg"])
@pytest.mark.parametrize(
    ("mounting", "laser_deg", "base_deg"),
    [
        (Mounting(yaw=math.pi / 2), -90.0, 0.0),  # robot's ahead is the laser's right
        (Mounting(yaw=math.pi / 2), 0.0, 90.0),  # laser's ahead is the robot's left
        (Mounting(yaw=math.pi), 30.0, 210.0),
        (Mounting(upside_down=True), 40.0, 320.0),  # mirrored
        (Mounting(yaw=math.pi, upside_down=True), 40.0, 140.0),
    ],
)
def test_a_return_lands_at_its_bearing_in_the_base_frame(geometry, mounting, laser_deg, base_deg):
    angles = geometry.angle_min + np.arange(geometry.count) * geometry.angle_increment
    off = np.abs(np.mod(angles - math.radians(laser_deg) + math.pi, 2 * math.pi) - math.pi)
    beam = int(np.argmin(off))
    assert math.degrees(off[beam]) <= 0.5  # every sensor here sees every bearing used
    base = mounting.geometry(geometry)
    out = preprocess_scan(one_return(geometry, beam), base).ranges
    near = np.flatnonzero(out < 1.0)
    assert len(near) >= 1
    assert all(abs(((i - base_deg) + 180) % 360 - 180) <= 1 for i in near)


def test_the_transformed_geometry_is_cached_and_free_per_scan():
    m = Mounting(yaw=math.pi / 2)
    g = m.geometry(G360)
    assert g == m.geometry(G360) and hash(g) == hash(m.geometry(G360))
    assert not g.has_origin and g.angle_increment == G360.angle_increment
    assert m.geometry(G360, offset=True) == g  # no offset to apply


def test_reprojection_measures_from_the_base_origin():
    # Laser 0.1 m behind the base origin, facing backwards; an obstacle 1.0 m ahead of the base
    # is 1.1 m from the laser, at the laser's 180°.
    m = Mounting(yaw=math.pi, x=-0.1)
    ranges = one_return(G360, 180, 1.1)
    plain = preprocess_scan(ranges, m.geometry(G360)).ranges
    assert plain[0] == pytest.approx(1.1)
    moved = m.geometry(G360, offset=True)
    assert moved.has_origin and (moved.origin_x, moved.origin_y) == (-0.1, 0.0)
    out = preprocess_scan(ranges, moved)
    assert out.ranges[0] == pytest.approx(1.0, abs=1e-6)
    assert int(out.invalid) == 0
    # The stop zone's measure agrees: 1.0 m from the base, not 1.1 m from the laser.
    assert nearest_in(ranges, moved, 0.0, math.radians(30)) == pytest.approx(1.0, abs=1e-6)


def test_reprojection_with_a_tiny_offset_is_the_plain_resampling():
    rng = np.random.default_rng(3)
    for g in (G360, G720):
        base = Mounting(yaw=0.3).geometry(g)
        ranges = rng.uniform(0.2, 3.4, size=(5, g.count)).astype(np.float32)
        ranges[:, ::17] = 0.0  # missing returns
        plain = preprocess_scan(ranges, base)
        tiny = preprocess_scan(ranges, Mounting(yaw=0.3, x=1e-9).geometry(g, offset=True))
        np.testing.assert_allclose(tiny.ranges, plain.ranges, atol=1e-5)
        np.testing.assert_array_equal(tiny.invalid, plain.invalid)


def test_reprojection_of_a_coarse_sensor_leaves_no_gap():
    coarse = ScanGeometry(0.0, 2 * math.pi / 90, 90, 0.12, 3.5)
    out = preprocess_scan(
        np.full(90, 2.0, np.float32), Mounting(x=0.05).geometry(coarse, offset=True)
    )
    assert np.all(np.abs(out.ranges - 2.0) < 0.06)  # every canonical bin sees the wall


def test_reprojected_distances_never_pass_range_max():
    g = Mounting(x=-0.3).geometry(G360, offset=True)
    out = preprocess_scan(np.full(360, 3.45, np.float32), g, invalid_value=0.0)
    assert out.ranges.max() <= 3.5 and out.ranges.min() > 0


def test_controller_stops_for_the_robots_ahead_not_the_lasers(policy: OnnxPolicy):
    """A laser yawed +90°: a wall at the laser's −90° is ahead of the robot."""
    base = Mounting(yaw=math.pi / 2).geometry(G360)
    r = class_ranges("forward", base, np.random.default_rng(1))  # the robot's forward scene
    c = Controller(policy, Settings(clearance_distance=0.0))  # the stop zone alone
    d = c.step(r, base)
    assert (d.class_name, d.reason) == ("forward", "") and d.linear > 0
    ahead_of_robot = r.copy()
    ahead_of_robot[270] = 0.15  # laser beam 270 points at −90° of the laser: the robot's 0°
    d = c.step(ahead_of_robot, base)
    assert (d.class_name, d.reason, d.linear) == ("forward", STOP_ZONE, 0.0)
    ahead_of_laser = r.copy()
    ahead_of_laser[0] = 0.15  # the robot's left
    d = c.step(ahead_of_laser, base)
    assert d.reason == "" and d.linear > 0
    # The same scans read as if the laser faced forward: the old, unsafe behaviour.
    assert c.step(ahead_of_robot, G360).reason != STOP_ZONE


def test_controller_with_an_offset_measures_the_stop_distance_from_the_base(policy: OnnxPolicy):
    # Laser 0.1 m ahead of the base origin: a return 0.15 m ahead of the laser is 0.25 m from
    # the base, beyond stop_distance 0.20.
    m = Mounting(x=0.1)
    base = m.geometry(G360, offset=True)
    r = class_ranges("forward", m.geometry(G360), np.random.default_rng(1))
    r[0] = 0.15
    assert Controller(policy).step(r, m.geometry(G360)).reason == STOP_ZONE
    d = Controller(policy).step(r, base)
    assert d.reason == "" and d.nearest_front == pytest.approx(0.25, abs=1e-6)


def test_an_offset_scan_with_nan_and_inf_returns_is_read_as_with_no_returns(policy: OnnxPolicy):
    """NaN and ±inf are invalid returns like any other, on the offset (reprojecting) path too:
    the same ranges as with those beams at 0.0 (the LDS-01's no-return), and the controller
    decides, never raises."""
    m = Mounting(x=-0.08)
    base = m.geometry(G360, offset=True)
    r = class_ranges("forward", m.geometry(G360), np.random.default_rng(3))
    bad = r.copy()
    bad[[10, 50, 200]] = np.nan
    bad[[11, 300]] = np.inf
    bad[12] = -np.inf
    missing = r.copy()
    missing[[10, 50, 200, 11, 300, 12]] = 0.0
    got = preprocess_scan(bad, base)
    np.testing.assert_array_equal(got.ranges, preprocess_scan(missing, base).ranges)
    assert int(got.invalid) == int(preprocess_scan(missing, base).invalid)
    d = Controller(policy).step(bad, base)
    assert d.reason != "unusable_scan" and np.isfinite(d.linear)
