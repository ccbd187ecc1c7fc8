"""aisra.forward: the geometric baseline on hand-made scenes, and the ride-through's rules."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from aisra.control import STOP_ZONE, Controller
from aisra.errors import AisraError
from aisra.forward import (
    STOP,
    PeriodMeter,
    RideConfig,
    RideThrough,
    RigidForward,
    rigid_predict,
)
from aisra.policy import OnnxPolicy
from aisra.scan import canonical_angles
from aisra.settings import Settings

RMAX = 3.5
SIGNED = np.where(
    canonical_angles(360) > math.pi, canonical_angles(360) - 2 * math.pi, canonical_angles(360)
)


def wall_ahead(d: float) -> np.ndarray:
    """An infinite wall x = d in front of the robot; nothing behind (range_max)."""
    c = np.cos(SIGNED)
    r = np.where(c > 1e-9, d / np.maximum(c, 1e-9), RMAX)
    return np.minimum(r, RMAX)


def test_rigid_motion_towards_a_wall_is_exact() -> None:
    now, later = wall_ahead(1.0), wall_ahead(1.0 - 0.2 * 0.2)
    pred = rigid_predict(now, 0.2, 0.0, 0.2, RMAX)
    seen = (now < RMAX) & (later < RMAX - 0.05)
    assert seen.sum() > 100
    np.testing.assert_allclose(pred[seen], later[seen], atol=1e-9)
    assert pred[0] == pytest.approx(0.96, abs=1e-12)
    # behind the robot nothing was seen and nothing is predicted
    assert np.all(pred[np.abs(SIGNED) > math.radians(100)] == RMAX)


def test_rigid_rotation_by_one_beam_shifts_the_scan() -> None:
    now = wall_ahead(0.7)
    pred = rigid_predict(now, 0.0, math.radians(1.0) / 0.2, 0.2, RMAX)
    want = np.roll(now, -1)  # turning left: what was at +1° is now ahead
    seen = (now < RMAX) & (want < RMAX - 0.05)
    np.testing.assert_allclose(pred[seen], want[seen], atol=1e-9)


def test_rigid_arc_towards_a_wall_matches_the_moved_wall() -> None:
    v, w, dt = 0.2, 1.0, 0.2
    pred = rigid_predict(wall_ahead(1.2), v, w, dt, RMAX)
    # after the arc the wall x = 1.2 (old frame) is at distance 1.2 − dx along the old x axis
    th = w * dt
    dx, dy = v / w * math.sin(th), v / w * (1 - math.cos(th))
    bearings = SIGNED + th  # beam directions in the old frame
    c = np.cos(bearings)
    want = np.where(c > 1e-9, (1.2 - dx) / np.maximum(c, 1e-9), np.inf)
    seen = (want < 3.0) & (np.abs(SIGNED) < math.radians(60))
    np.testing.assert_allclose(pred[seen], want[seen], atol=1e-9)
    assert dy > 0


def test_rigid_batch_equals_rows() -> None:
    rows = np.stack([wall_ahead(1.0), wall_ahead(2.0)])
    both = rigid_predict(rows, [0.1, 0.2], [0.0, -0.5], 0.2, RMAX)
    for i, (v, w) in enumerate([(0.1, 0.0), (0.2, -0.5)]):
        np.testing.assert_array_equal(both[i], rigid_predict(rows[i], v, w, 0.2, RMAX))


def test_rigid_forward_steps_rigid_predict_and_takes_no_guessed_geometry() -> None:
    model = RigidForward(360, 0.2, RMAX)
    out = model.step(wall_ahead(1.0), 0.2, 0.0)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, rigid_predict(wall_ahead(1.0), 0.2, 0.0, 0.2, RMAX), atol=1e-6)
    with pytest.raises(TypeError):
        RigidForward()  # type: ignore[call-arg]
    for bad in ((0, 0.2, RMAX), (360, 0.0, RMAX), (360, math.inf, RMAX), (360, 0.2, -1.0)):
        with pytest.raises(AisraError, match="rigid forward model"):
            RigidForward(*bad)


def test_period_meter_is_the_median_of_the_first_gaps() -> None:
    meter = PeriodMeter(gaps=5)
    # 5 Hz with jitter, one late scan (a short dropout) and a clock that stood still once
    times = [10.0, 10.21, 10.40, 10.40, 10.59, 11.50, 11.70]
    got = [meter.add(t) for t in times]
    assert got[:-1] == [None] * 6  # the repeated time is not a gap: 5 gaps only at the last
    assert got[-1] == pytest.approx(0.2)  # median of 0.21, 0.19, 0.19, 0.91, 0.20
    assert meter.add(12.5) == pytest.approx(0.2)  # once measured it stays
    back = PeriodMeter(gaps=2)
    assert [back.add(t) for t in (5.0, 1.0, 1.1, 1.2)] == [None, None, None, pytest.approx(0.1)]
    with pytest.raises(ValueError):
        PeriodMeter(gaps=0)


# -- the ride-through, on a clock of our own -----------------------------------------------


def forward_scene() -> np.ndarray:
    """The sector model's 'forward' scene: wall at 2.5 m, forward's sector (8°…32°) at 0.8 m."""
    r = np.full(360, 2.5, dtype=np.float32)
    r[8:33] = 0.8
    return r


@dataclass
class Scripted:
    """A forward model that predicts whatever it is told (to show the bound holds anyway)."""

    out: np.ndarray
    beams: int = 360
    period: float = 0.2
    range_max: float = RMAX
    kind: str = "scripted"
    calls: int = 0

    def reset(self) -> None:
        pass

    def step(self, ranges, linear, angular):  # type: ignore[no-untyped-def]
        self.calls += 1
        return self.out.copy()


def drive(ride: RideThrough, t0: float, t1: float, dt: float) -> list[tuple[float, object]]:
    out = []
    t = t0
    while t <= t1 + 1e-9:
        a = ride.tick(t)
        if a is not None:
            out.append((t, a))
        t = round(t + dt, 9)
    return out


@pytest.mark.parametrize("horizon", [0.0, 0.3, 1.0, 2.5])
def test_ride_time_never_exceeds_the_horizon(policy: OnnxPolicy, horizon: float) -> None:
    ctl = Controller(policy)
    ride = RideThrough(Scripted(forward_scene()), ctl, RideConfig(horizon, 0.5))
    ride.on_real(forward_scene(), 0.22, 0.0, now=0.0)
    actions = drive(ride, 0.0, 10.0, 0.01)
    blind = [(t, a) for t, a in actions if a != STOP]
    stops = [t for t, a in actions if a == STOP]
    assert len(stops) == 1  # once, then nothing until a real scan
    assert len(blind) == math.floor(horizon / 0.2 + 1e-9)
    assert stops[0] - 0.2 <= horizon + 1e-9  # from the first blind step to the stop
    assert ride.ride_time <= horizon + 1e-9
    assert ride.dropouts == (1 if horizon >= 0 else 0)
    for _, a in blind:
        assert a.linear == pytest.approx(0.5 * ctl.table[0][0])


def test_blind_commands_are_scaled_and_stop_zone_acts_on_predicted_ranges(
    policy: OnnxPolicy,
) -> None:
    ctl = Controller(policy, Settings(stop_distance=0.2))
    wall = forward_scene()
    near = wall.copy()
    near[0] = 0.1  # the model predicts an obstacle 10 cm ahead
    ride = RideThrough(Scripted(near), ctl, RideConfig(1.0, 0.5))
    ride.on_real(wall, 0.22, 0.0, now=0.0)
    d = ride.tick(0.2)
    assert d is not None and d != STOP
    assert d.reason == STOP_ZONE and d.linear == 0.0  # type: ignore[union-attr]
    assert d.nearest_front == pytest.approx(0.1)  # type: ignore[union-attr]


def test_the_first_real_scan_ends_blind_driving(policy: OnnxPolicy) -> None:
    ctl = Controller(policy)
    model = Scripted(forward_scene())
    ride = RideThrough(model, ctl, RideConfig(1.0, 0.5))
    ride.on_real(forward_scene(), 0.22, 0.0, now=0.0)
    assert ride.tick(0.19) is None  # not yet a scan period
    assert ride.tick(0.2) not in (None, STOP)
    assert ride.tick(0.4) not in (None, STOP)
    assert ride.riding
    ride.on_real(forward_scene(), 0.22, 0.0, now=0.45)
    assert not ride.riding
    assert ride.tick(0.5) is None and ride.tick(0.64) is None  # a period after the real one
    assert ride.ride_steps == 2 and ride.dropouts == 1
    assert ride.ride_time == pytest.approx(0.25)
    # a new dropout gets the whole horizon again
    acts = drive(ride, 0.65, 5.0, 0.01)
    assert sum(a != STOP for _, a in acts) == 5 and ride.dropouts == 2


def test_without_a_real_scan_nothing_is_driven(policy: OnnxPolicy) -> None:
    ride = RideThrough(RigidForward(360, 0.2, RMAX), Controller(policy), RideConfig(1.0, 0.5))
    assert drive(ride, 0.0, 3.0, 0.05) == []
    assert not ride.holds_watchdog(1.0)
    ride.on_real(forward_scene(), 0.0, 0.0, now=0.0)
    assert ride.holds_watchdog(1.1) and not ride.holds_watchdog(1.3)
    # a clock that went back (a simulator restarted, a bag looped) does not hold the watchdog
    ride.on_real(forward_scene(), 0.0, 0.0, now=50.0)
    assert ride.holds_watchdog(50.5) and not ride.holds_watchdog(10.0)


def test_ride_config_is_checked() -> None:
    with pytest.raises(Exception, match="ride_through_speed_scale"):
        RideConfig(1.0, 1.5).validate()
    with pytest.raises(Exception, match="ride_through_horizon"):
        RideConfig(math.nan, 0.5).validate()
