"""aisra.tracking: walkers tracked between scans, and the approach check against where they
will be, alone and through the Controller (``approach_time``).

The scenes are hand-made: the robot at the origin facing +x, a wall all round, and a walker (a
disc of 0.25 m, as ``sim.walkers``) crossing the robot's path 0.48 m ahead at 1 m/s from the
right. Its near side passes 0.23 m ahead: beyond the stop zone (0.2 m) and beyond the sweep
(0.1 m of travel and a 0.125 m disc reach 0.225 m) even when it is straight ahead; in 1 s at
0.15 m/s the disc reaches 0.275 m, into it: the approach check sees it coming where the
sweep does not.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from aisra.clearance import CLEARANCE, Clearance
from aisra.control import Controller
from aisra.labels import CLASS_NAMES
from aisra.policy import OnnxPolicy
from aisra.scan import ScanGeometry
from aisra.settings import Settings
from aisra.tracking import Movers
from harness.synthetic import canonical_geometry

G360 = canonical_geometry(360)
RADIUS = 0.25  # sim.walkers.WALKER_RADIUS
CROSS_X = 0.48  # the walker's path: its near side 0.23 m ahead, beyond the stop zone's 0.2 m


def disc_scan(
    cx: float, cy: float, geometry: ScanGeometry = G360, wall: float = 3.0
) -> npt.NDArray[np.float32]:
    """A scan from the origin of a wall ``wall`` m away all round and one disc at (cx, cy)."""
    a = geometry.angle_min + np.arange(geometry.count) * geometry.angle_increment
    ux, uy = np.cos(a), np.sin(a)
    b = ux * cx + uy * cy  # ray · centre
    disc = b * b - (cx * cx + cy * cy - RADIUS * RADIUS)
    with np.errstate(invalid="ignore"):
        t = np.where((disc >= 0) & (b > 0), b - np.sqrt(np.maximum(disc, 0.0)), np.inf)
    return np.minimum(t, wall).astype(np.float32)


def feed(m: Movers, centres: list[tuple[float, float]], period: float = 0.2) -> None:
    """The robot standing still, scans of the disc at ``centres`` one period apart."""
    for k, (cx, cy) in enumerate(centres):
        m.update(disc_scan(cx, cy), G360, None if k == 0 else (0.0, 0.0, 0.0), period)


def test_a_walker_is_tracked_with_its_velocity() -> None:
    m = Movers()
    feed(m, [(1.0, -1.0), (1.0, -0.8)])
    assert len(m) == 0  # matched once: not yet a mover
    feed_more = [(1.0, -0.6)]
    m.update(disc_scan(*feed_more[0]), G360, (0.0, 0.0, 0.0), 0.2)
    assert len(m) >= MIN_VISIBLE
    np.testing.assert_allclose(m.vx, 0.0, atol=0.15)  # the visible side's centroid shifts
    np.testing.assert_allclose(m.vy, 1.0, atol=0.15)  # 0.2 m in 0.2 s, along +y


MIN_VISIBLE = 10  # a 0.25 m disc about 1.2 m away covers some 25 beams of 1°


def test_what_stands_still_and_a_wall_are_not_movers() -> None:
    m = Movers()
    feed(m, [(1.0, 0.5)] * 4)  # a person standing
    assert len(m) == 0
    m = Movers()
    for k in range(4):  # only the wall, 1 m away all round, as the robot turns in place
        m.update(np.full(360, 1.0, np.float32), G360, None if k == 0 else (0.0, 0.0, 0.3), 0.2)
    assert len(m) == 0


def test_the_robot_s_own_motion_is_not_the_walker_s() -> None:
    """A person standing 1 m ahead while the robot drives at 0.2 m/s: the scans see them come
    0.04 m nearer each 0.2 s, and the robot's motion explains all of it."""
    m = Movers()
    for k in range(4):
        m.update(disc_scan(1.0 - 0.04 * k, 0.2), G360, None if k == 0 else (0.04, 0.0, 0.0), 0.2)
    assert len(m) == 0


def test_the_approach_blocks_a_path_a_walker_will_cross() -> None:
    """The walker crosses the robot's path at 1 m/s, now 0.8 m to its right: within 1 s it is
    in front of the robot."""
    m = Movers()
    feed(m, [(CROSS_X, -1.2), (CROSS_X, -1.0), (CROSS_X, -0.8)])
    assert len(m) > 0
    assert not m.approach(0.15, 0.0, 0.3, 0.125)  # in 0.3 s it is still to the side
    assert m.approach(0.15, 0.0, 1.0, 0.125)
    assert m.side == 1.0  # it is to the right now: turn left
    assert not m.approach(0.0, 1.0, 1.0, 0.125)  # turning in place moves the disc nowhere
    # walking away from the path instead: nothing to avoid
    m = Movers()
    feed(m, [(CROSS_X, -0.4), (CROSS_X, -0.6), (CROSS_X, -0.8)])
    assert len(m) > 0 and not m.approach(0.15, 0.0, 1.0, 0.125)


def test_a_stamp_jump_starts_the_tracks_afresh() -> None:
    m = Movers()
    feed(m, [(0.7, -1.2), (0.7, -1.0), (0.7, -0.8)])
    assert len(m) > 0
    m.update(disc_scan(0.7, -0.6), G360, None, math.nan)
    assert len(m) == 0


def drive(policy: OnnxPolicy, approach_time: float) -> list[tuple[str, float]]:
    """A closed loop: every class drives straight on at 0.15 m/s (and stands when blocked);
    the walker crosses 0.55 m ahead of the start at 1 m/s, from 1.2 m to the right; the scans
    (0.2 s apart) see it from where the robot has got to. Per scan: the decision's reason and
    the gap between the robot's centre and the walker's surface (m)."""
    ahead = {n: (0.15, 0.0) for n in CLASS_NAMES}
    settings = Settings(velocities=ahead, clearance_turn=0.0, approach_time=approach_time)
    c = Controller(policy, settings)
    x, out = 0.0, []
    for k in range(12):
        wx, wy = 0.55 - x, -1.2 + 0.2 * k
        d = c.step(disc_scan(wx, wy), G360, 0.2 * k)
        out.append((d.reason, math.hypot(wx, wy) - RADIUS))
        x += d.linear * 0.2
    return out


def test_through_the_controller_approach_time_keeps_away_from_the_walker(
    policy: OnnxPolicy,
) -> None:
    """Off (the default), the robot drives on until the stop zone stops it 0.2 m from the
    walker, who passes 0.15 m from its centre (inside a TurtleBot3's 0.105 m radius plus the
    margins); with approach_time 1 s it stops once the walker has been seen moving twice (the
    third scan, 0.69 m away, reason clearance), and the walker passes farther."""
    off, on = drive(policy, 0.0), drive(policy, 1.0)
    assert [r for r, _ in off[:5]] == [""] * 5 and "stop_zone" in [r for r, _ in off]
    assert [r for r, _ in on[:3]] == ["", "", CLEARANCE]
    assert min(g for _, g in off) < 0.16
    assert min(g for _, g in on) > 0.2


def test_reconfiguring_approach_time_forgets_the_tracks(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(approach_time=1.0))
    for k in range(3):
        c.step(disc_scan(CROSS_X, -1.2 + 0.2 * k), G360, 0.2 * k)
    assert len(c.clearance.movers) > 0
    c.reconfigure(Settings(approach_time=0.5))
    assert len(c.clearance.movers) == 0


def test_the_clearance_memory_alone_does_not_track() -> None:
    m = Clearance()
    for k in range(3):
        m.update(disc_scan(0.7, -1.2 + 0.2 * k), G360, (0.0, 0.0), 0.2 * k, 0.275, 0.4)
    assert len(m.movers) == 0


def beams_at(spans: list[tuple[int, int, float]], far: float = 3.0) -> npt.NDArray[np.float32]:
    """A G360 scan ``far`` m away (beyond the tracking range) but for ``(first, last, range)``
    spans of beams, both ends included."""
    r = np.full(360, far, dtype=np.float32)
    for first, last, at in spans:
        r[first : last + 1] = at
    return r


def centroid(first: int, last: int, at: float) -> tuple[float, float]:
    """The centroid of the points of beams ``first``…``last`` at ``at`` m (G360: beam j at j°)."""
    a = [math.radians(j) for j in range(first, last + 1)]
    return at * sum(map(math.cos, a)) / len(a), at * sum(map(math.sin, a)) / len(a)


def test_the_clusters_of_a_hand_made_scan() -> None:
    """Beams 1° apart: at 1 m consecutive points are 0.017 m apart, one cluster; from 1 m to
    1.2 m, 0.2 m apart (more than CLUSTER_GAP), two. An invalid return is skipped (the points
    either side of it are consecutive); 4 points are too few; 71 points at 1.5 m span 1.7 m,
    too wide; beyond TRACK_RANGE nothing counts."""
    spans = [(10, 14, 1.0), (30, 33, 1.0), (50, 120, 1.5), (200, 209, 1.0), (210, 219, 1.2)]
    r = beams_at([*spans, (295, 305, 1.0)])
    r[300] = 0.0  # no return
    m = Movers()
    m.update(r, G360, None, 0.2)
    tracks = m._tracks
    # points in beam order: 5, 4, 71, then 10, 10 and 10 (the 11 beams less the invalid one)
    assert [(t.size, t.start) for t in tracks] == [(5, 0), (10, 80), (10, 90), (10, 100)]
    want = [centroid(10, 14, 1.0), centroid(200, 209, 1.0), centroid(210, 219, 1.2)]
    a = [math.radians(j) for j in (*range(295, 300), *range(301, 306))]
    want.append((sum(map(math.cos, a)) / 10, sum(map(math.sin, a)) / 10))
    for t, (cx, cy) in zip(tracks, want, strict=True):
        assert math.isclose(t.cx, cx, abs_tol=1e-6) and math.isclose(t.cy, cy, abs_tol=1e-6)
        assert (t.vx, t.vy, t.matched, t.moving) == (0.0, 0.0, False, False)
    assert len(m) == 0
    # a ring of wall 1 m round the robot is one cluster, too wide; no returns near: none
    for ranges in (np.full(360, 1.0, np.float32), np.full(360, 2.5, np.float32)):
        m.update(ranges, G360, (0.0, 0.0, 0.0), 0.2)
        assert m._tracks == [] and len(m) == 0


def test_a_mover_s_velocity_worked_out_by_hand() -> None:
    """Ten beams at 1 m, 5 beams (0.087 m) further round each 0.2 s, while the robot drives
    0.01 m and turns 0.02 rad a period: the first match's velocity is the centroid's shift over
    the period, the last scan's centroid moved into the new frame; the second's is the mean of
    that and the first, turned into the new frame; both fast, the cluster is a mover."""
    dx, dy, dth, p = 0.01, 0.0, 0.02, 0.2
    c, s = math.cos(dth), math.sin(dth)
    centres = [centroid(10 + 5 * k, 19 + 5 * k, 1.0) for k in range(3)]

    def shift(k: int) -> tuple[float, float]:
        """The centroid's displacement from scan k - 1 to scan k, over the period (m/s)."""
        px, py = centres[k - 1][0] - dx, centres[k - 1][1] - dy
        return (centres[k][0] - (c * px + s * py)) / p, (centres[k][1] - (-s * px + c * py)) / p

    m = Movers()
    for k in range(3):
        m.update(
            beams_at([(10 + 5 * k, 19 + 5 * k, 1.0)]), G360, None if k == 0 else (dx, dy, dth), p
        )
        if k == 1:
            (t,) = m._tracks
            assert t.matched and t.moving and len(m) == 0  # fast once: not yet a mover
            assert math.isclose(t.vx, shift(1)[0], abs_tol=1e-5)
            assert math.isclose(t.vy, shift(1)[1], abs_tol=1e-5)
    v1, v2 = shift(1), shift(2)
    want = (0.5 * (v2[0] + c * v1[0] + s * v1[1]), 0.5 * (v2[1] - s * v1[0] + c * v1[1]))
    assert len(m) == 10
    np.testing.assert_allclose(m.vx, want[0], atol=1e-5)
    np.testing.assert_allclose(m.vy, want[1], atol=1e-5)
    a = np.radians(np.arange(20, 30))
    np.testing.assert_allclose(m.x, np.cos(a), atol=1e-6)  # the last scan's points
    np.testing.assert_allclose(m.y, np.sin(a), atol=1e-6)


def test_the_matching_rules() -> None:
    """A cluster is matched with the nearest of the last scan's only when it is the nearest of
    this scan's to that one too, within the gate, and of a size within a factor of two."""
    m = Movers()
    m.update(beams_at([(10, 14, 1.0)]), G360, None, 0.2)  # 5 points
    m.update(beams_at([(10, 20, 1.0)]), G360, (0.0, 0.0, 0.0), 0.2)  # 11: more than twice
    assert [t.matched for t in m._tracks] == [False]
    m.update(beams_at([(10, 20, 1.0), (60, 70, 1.0)]), G360, (0.0, 0.0, 0.0), 0.2)
    assert [t.matched for t in m._tracks] == [True, False]  # the second is beyond the gate
    # two clusters either side of the last scan's one (centroid 15°), at 5° and at 26°, both
    # nearest to it and within the gate: only the nearer is its match
    m.update(beams_at([(0, 10, 1.0), (21, 31, 1.0)]), G360, (0.0, 0.0, 0.0), 0.2)
    assert [t.matched for t in m._tracks] == [True, False]
    # the gate: 1.6 m/s · 0.2 s + 0.15 m = 0.47 m; a jump 0.5 m further out is not matched
    m.update(beams_at([(0, 10, 1.5)]), G360, (0.0, 0.0, 0.0), 0.2)
    assert [t.matched for t in m._tracks] == [False]
