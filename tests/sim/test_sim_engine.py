"""The closed loop: physics, collisions as interventions, stuck detection, the score."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.driver import Command
from sim.engine import COLLISION, STUCK, SimConfig, Simulator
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
    s = ep.score()
    assert s["autonomy_pct"] == pytest.approx(100 * (1 - ep.interventions * 6 / 120), abs=1e-3)
    assert s["collisions_per_km"] == pytest.approx(ep.collisions / (ep.distance / 1000), rel=1e-3)
    assert s["mean_speed_mps"] == pytest.approx(ep.distance / 120, rel=1e-3)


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
