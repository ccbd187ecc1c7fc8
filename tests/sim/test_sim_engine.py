"""The closed loop: physics, collisions as interventions, stuck detection, the score."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.driver import Command
from sim.engine import COLLISION, STUCK, Episode, Event, SimConfig, Simulator
from sim.robot import Pose, RobotConfig, clip_command, integrate
from sim.world import World


class Constant:
    def __init__(self, linear: float, angular: float, name: str = "const") -> None:
        self.cmd = Command(name, linear, angular)
        self.name = name
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def decide(self, ranges, geometry) -> Command:
        return self.cmd


def open_world() -> World:
    grid = np.zeros((100, 100), dtype=bool)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    return World("open", grid, 0.05)


def test_integration_is_exact_for_lines_and_arcs() -> None:
    p = integrate(Pose(1.0, 2.0, 0.0), 0.2, 0.0, 0.5)
    assert (p.x, p.y, p.yaw) == pytest.approx((1.1, 2.0, 0.0))
    # a quarter circle of radius 0.5 m, in one step or in a hundred
    q = integrate(Pose(0.0, 0.0, 0.0), 0.5, 1.0, math.pi / 2)
    assert (q.x, q.y, q.yaw) == pytest.approx((0.5, 0.5, math.pi / 2))
    r = Pose(0.0, 0.0, 0.0)
    for _ in range(100):
        r = integrate(r, 0.5, 1.0, math.pi / 200)
    assert (r.x, r.y) == pytest.approx((0.5, 0.5))


def test_commands_are_clipped_to_the_burger_limits() -> None:
    cfg = RobotConfig()
    assert clip_command(1.0, -9.0, cfg) == (0.22, -2.84)
    assert clip_command(float("nan"), float("inf"), cfg) == (0.0, 0.0)


def test_driving_into_a_wall_is_a_collision_and_an_intervention() -> None:
    sim = Simulator(open_world(), SimConfig(stuck_seconds=0), seed=4)
    driver = Constant(0.22, 0.0)
    ep = sim.run(driver, 120.0)
    assert ep.collisions >= 3  # 5 m across at 0.22 m/s: a wall every ≤ 23 s
    assert all(e.kind == COLLISION for e in ep.events)
    assert driver.resets == 1 + ep.interventions
    assert len(ep.segments) == 1 + ep.interventions
    for e in ep.events:  # where it hit is within a radius of a wall
        assert min(e.x - 0.05, 4.95 - e.x, e.y - 0.05, 4.95 - e.y) < 0.105
    # Straight on at 0.22 m/s whenever it is not standing after a pick-up: speed × moving time.
    assert ep.time_turning_in_place == 0.0
    assert ep.distance == pytest.approx(0.22 * (120.0 - ep.time_stopped), rel=1e-9)
    assert ep.score()["autonomy_pct"] < 100.0


def test_driving_straight_covers_speed_times_time() -> None:
    # Put down at least 1 m from any wall, 0.1 m/s for 5 s: 0.5 m along the heading, no event.
    sim = Simulator(open_world(), SimConfig(reset_clearance=1.0), seed=6)
    ep = sim.run(Constant(0.1, 0.0), 5.0)
    assert ep.interventions == 0 and ep.time_stopped == 0.0
    assert ep.distance == pytest.approx(0.5, rel=1e-9)
    t0, x0, y0, yaw0 = ep.trajectory[0]
    assert t0 == 0.0
    end = sim.pose
    assert (end.x, end.y, end.yaw) == pytest.approx(
        (x0 + 0.5 * math.cos(yaw0), y0 + 0.5 * math.sin(yaw0), yaw0)
    )
    s = ep.score()
    assert (s["autonomy_pct"], s["mean_speed_mps"], s["distance_m"]) == (100.0, 0.1, 0.5)
    assert s["collisions_per_km"] == 0.0


def episode(events: list[str], distance: float, elapsed: float = 120.0) -> Episode:
    return Episode(
        world="w",
        driver="d",
        seed=0,
        elapsed=elapsed,
        trajectory=np.zeros((0, 4)),
        segments=[0],
        events=[Event(1.0, 0.0, 0.0, kind) for kind in events],
        distance=distance,
        time_stopped=10.0,
        time_turning_in_place=5.0,
        classes={"forward": 2, "left": 1},
    )


def test_score_of_a_known_episode() -> None:
    # 3 collisions and 1 stuck in 120 s over 24 m: each intervention costs 6 s of autonomy.
    s = episode([COLLISION, STUCK, COLLISION, COLLISION], distance=24.0).score()
    assert (s["interventions"], s["collisions"], s["stuck"]) == (4, 3, 1)
    assert s["autonomy_pct"] == pytest.approx(80.0)  # 1 − 24 s / 120 s
    assert s["collisions_per_km"] == pytest.approx(125.0)  # 3 per 0.024 km
    assert s["mean_speed_mps"] == pytest.approx(0.2)
    assert (s["elapsed_s"], s["time_stopped_s"], s["time_turning_in_place_s"]) == (120, 10, 5)
    assert s["commands"] == {"forward": 2, "left": 1}
    # 25 interventions would cost 150 s of 120: autonomy floors at 0, never negative.
    assert episode([COLLISION] * 25, distance=24.0).score()["autonomy_pct"] == 0.0
    assert episode([], distance=0.0).score()["autonomy_pct"] == 100.0
    assert episode([], distance=0.0).score()["collisions_per_km"] is None  # no distance


def test_turning_on_the_spot_is_stuck_and_counted() -> None:
    sim = Simulator(open_world(), SimConfig(stuck_seconds=20), seed=1)
    ep = sim.run(Constant(0.0, 1.0), 65.0)
    assert ep.collisions == 0
    assert [e.kind for e in ep.events] == [STUCK, STUCK, STUCK]
    # after each pick-up it stands still until the next scan; otherwise it turns
    assert ep.time_turning_in_place + ep.time_stopped == pytest.approx(65.0)
    assert ep.time_stopped <= 3 * 0.2 + 1e-9
    assert ep.distance == 0.0
    assert ep.score()["collisions_per_km"] is None


def test_same_seed_same_run() -> None:
    from sim.driver import ScriptedDriver
    from sim.world import get_world

    w = get_world("room")
    a = Simulator(w, seed=9).run(ScriptedDriver(seed=9), 30.0)
    b = Simulator(w, seed=9).run(ScriptedDriver(seed=9), 30.0)
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    assert a.score() | {"sim_speed_x": 0} == b.score() | {"sim_speed_x": 0}
