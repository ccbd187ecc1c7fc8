"""The scripted driver and the baseline: their commands; 5 simulated minutes with no collision."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aisra.labels import CLASS_INDEX, DEFAULT_VELOCITIES, classify_joy, classify_motion
from sim.driver import BaselineDriver, ScriptedDriver, command
from sim.engine import Simulator
from sim.laser import LaserConfig
from sim.world import get_world


@pytest.mark.parametrize("name", sorted(DEFAULT_VELOCITIES))
def test_joy_axes_and_twist_name_the_same_class(name: str) -> None:
    cmd = command(name)
    axes = np.asarray([cmd.axes])
    assert int(classify_joy(axes)[0]) == CLASS_INDEX[name]
    assert int(classify_motion(cmd.linear, cmd.angular)) == CLASS_INDEX[name]
    assert (cmd.linear, cmd.angular) == DEFAULT_VELOCITIES[name]


def _scan_of(ranges_by_angle: dict[int, float]) -> np.ndarray:
    r = np.full(360, 3.0, dtype=np.float32)
    for deg, value in ranges_by_angle.items():
        r[deg % 360] = value
    return r


def test_scripted_driver_turns_in_place_when_blocked_and_keeps_turning() -> None:
    geometry = LaserConfig().geometry
    wall = {d: 0.3 / math.cos(math.radians(d)) for d in range(-40, 41)}
    open_right = dict(wall) | {d: 3.0 for d in range(-90, -45)}
    drv = ScriptedDriver(seed=0)
    first = drv.decide(_scan_of(wall), geometry)
    assert first.name in ("left", "right")
    assert first.linear == 0.0
    # while still blocked it keeps the direction it chose, whatever opens up elsewhere
    assert drv.decide(_scan_of(open_right), geometry).name == first.name
    # a clear way ahead ends the turn
    assert drv.decide(_scan_of({}), geometry).name.startswith("forward")


def test_scripted_driver_ignores_missing_returns_in_a_wall() -> None:
    geometry = LaserConfig().geometry
    wall = {d: 0.3 / math.cos(math.radians(d)) for d in range(-40, 41)}
    holes = wall | {0: 0.0, 1: 0.0, -7: 0.0}  # dropouts right ahead
    assert ScriptedDriver(seed=0).decide(_scan_of(holes), geometry).linear == 0.0


def test_baseline_goes_straight_or_turns_left() -> None:
    geometry = LaserConfig().geometry
    drv = BaselineDriver()
    assert drv.decide(_scan_of({}), geometry).name == "forward"
    assert drv.decide(_scan_of({10: 0.3}), geometry).name == "left"


@pytest.mark.parametrize(("world", "seed"), [("room", 11), ("house", 12), ("corridor", 13)])
def test_scripted_driver_drives_five_minutes_without_collision(world: str, seed: int) -> None:
    ep = Simulator(get_world(world), seed=seed).run(ScriptedDriver(seed=seed), 300.0)
    assert ep.collisions == 0
    assert ep.interventions == 0
    assert ep.distance > 25.0  # it explores rather than turning on the spot
    assert ep.classes.get("forward", 0) > 0
    assert ep.classes.get("forward_left", 0) + ep.classes.get("forward_right", 0) > 0
