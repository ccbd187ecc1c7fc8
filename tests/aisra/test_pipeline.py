"""aisra.control's pipeline: sources, the order of its stages, the safety monitor for every
source, and the rear check. On the committed fixture model (see tests/aisra/test_control.py):
``forward``'s scene (its obstacle at 20°, 0.8 m, a wall at 2.5 m) makes the model say
``forward`` (0.15 m/s); beam 45° lies between two class sectors, so a return there does not
change the class (see tests/aisra/test_clearance.py for the sweep's geometry)."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

from aisra.clearance import CLEARANCE
from aisra.control import (
    BEHAVIOUR_STAGES,
    CLAMP,
    EVENT_STAGES,
    LOW_CONFIDENCE,
    REAR_CHECK,
    RECOVERY,
    SAFETY_STAGES,
    STAGES,
    STOP_ZONE,
    TEACHER,
    TELEOP,
    TURN_HOLD,
    UNUSABLE_SCAN,
    Controller,
)
from aisra.front_blind import FRONT_BLIND
from aisra.labels import CLASS_NAMES
from aisra.policy import OnnxPolicy
from aisra.settings import Settings
from harness.synthetic import canonical_geometry, class_ranges, forward_scene

G360 = canonical_geometry(360)
BACKING = {f"velocities.{n}": [-0.1, 0.0] for n in CLASS_NAMES}  # every class backs up


def wall_behind(distance: float) -> npt.NDArray[np.float32]:
    """``forward``'s scene with something ``distance`` m straight behind (beams 175°…185°)."""
    r = forward_scene()
    r[175:186] = distance
    return r


def test_the_stages_run_behaviour_first_and_the_safety_monitor_last() -> None:
    assert (*BEHAVIOUR_STAGES, *SAFETY_STAGES) == STAGES
    assert BEHAVIOUR_STAGES == (LOW_CONFIDENCE, "smoothing", TURN_HOLD, RECOVERY)
    assert SAFETY_STAGES == (CLAMP, STOP_ZONE, REAR_CHECK, FRONT_BLIND, CLEARANCE)
    assert set(EVENT_STAGES) == set(STAGES) - {"smoothing"}


def test_a_repeated_command_still_meets_the_stop_zone(policy: OnnxPolicy) -> None:
    """low_confidence ``last`` (a behaviour filter) repeats a forward command; the stop zone,
    after it, stops it when the wall has come near."""
    c = Controller(policy, Settings(min_confidence=0.995, low_confidence="last"))
    first = c.step(forward_scene(), G360, command=(0.15, 0.0))  # the last command: forward
    assert first.linear == 0.15
    near = forward_scene(b0=0.15, b1=0.15, b359=0.15)  # under the model's 0.995: repeats forward
    d = c.step(near, G360)
    assert (d.linear, d.reason) == (0.0, STOP_ZONE)
    assert c.stats.events[LOW_CONFIDENCE] == 1 and c.stats.events[STOP_ZONE] == 1


def test_a_turn_held_round_is_still_checked(policy: OnnxPolicy) -> None:
    """turn_hold turns a right turn round; the clamp, after it, still limits it."""
    c = Controller(policy, Settings(turn_hold=3, max_angular=0.5))
    left = c.step(class_ranges("left", G360, np.random.default_rng(1)), G360)
    assert (left.linear, left.angular, left.reason) == (0.0, 0.5, "")  # clamped in the table
    right = c.step(class_ranges("right", G360, np.random.default_rng(1)), G360)
    assert right.class_name == "right" and (right.linear, right.angular) == (0.0, 0.5)
    assert right.reason == TURN_HOLD


def test_the_last_stage_that_acts_names_the_reason(policy: OnnxPolicy) -> None:
    """A person's 0.5 m/s into a near wall: clamped to max_linear, then stopped; the decision
    says stop_zone, and both stages count it."""
    c = Controller(policy)
    d = c.step(forward_scene(b0=0.15), G360, command=(0.5, 0.2))
    assert (d.linear, d.angular, d.reason, d.source) == (0.0, 0.2, STOP_ZONE, TELEOP)
    assert c.stats.events[CLAMP] == 1 and c.stats.events[STOP_ZONE] == 1


@pytest.mark.parametrize("source", [TELEOP, TEACHER])
def test_a_given_command_passes_the_whole_safety_monitor(policy: OnnxPolicy, source: str) -> None:
    """The clearance sweep and front_blind act on a person's (or the teacher's) command as on
    the policy's: the return at 45°, 0.15 m is outside the stop sector but on the sweep."""
    sweep = Settings(clearance_distance=0.10, clearance_memory=0.0, clearance_turn=0.0)
    c = Controller(policy, sweep)
    d = c.step(forward_scene(b45=0.15), G360, command=(0.2, 0.0), source=source)
    assert (d.linear, d.reason, d.source) == (0.0, CLEARANCE, source)
    assert d.class_name == "forward"  # the model still ran: its class is in the decision
    blind = Settings(front_blind="stop")
    dark = forward_scene(**{f"b{b % 360}": 0.0 for b in range(-30, 31)})
    d = Controller(policy, blind).step(dark, G360, command=(0.2, 0.0), source=source)
    assert (d.linear, d.reason) == (0.0, FRONT_BLIND)


def test_a_given_command_on_an_unusable_scan_is_stopped(policy: OnnxPolicy) -> None:
    c = Controller(policy)
    d = c.step(np.full(360, np.nan, np.float32), G360, command=(0.2, 0.5))
    assert (d.linear, d.angular, d.reason, d.source) == (0.0, 0.0, UNUSABLE_SCAN, TELEOP)


def test_a_given_command_is_clamped(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(max_linear=0.1, max_angular=0.3))
    d = c.step(forward_scene(), G360, command=(-0.5, math.inf))
    assert (d.linear, d.angular, d.reason) == (-0.1, 0.0, CLAMP)


def test_backing_into_a_wall_inside_the_rear_check_is_stopped(policy: OnnxPolicy) -> None:
    backing = Settings().with_values(BACKING)
    c = Controller(policy, backing)
    assert c.step(wall_behind(1.0), G360).linear == -0.1  # nothing near behind
    d = c.step(wall_behind(0.15), G360)
    assert (d.linear, d.angular, d.reason) == (0.0, 0.0, REAR_CHECK)
    assert c.stats.events[REAR_CHECK] == 1
    person = c.step(wall_behind(0.15), G360, command=(-0.2, 0.4))  # the person too; turns stay
    assert (person.linear, person.angular, person.reason) == (0.0, 0.4, REAR_CHECK)
    off = Controller(policy, backing.with_values({"rear_stop_distance": 0.0}))
    assert off.step(wall_behind(0.15), G360).linear == -0.1


def test_the_rear_check_looks_behind_whatever_way_the_laser_faces(policy: OnnxPolicy) -> None:
    """A laser turned 180° (its 0 faces backwards): straight behind is its beam 0."""
    from aisra.mounting import Mounting

    turned = Mounting(math.pi, 0.0, 0.0, False).geometry(G360)
    backing = Controller(policy, Settings().with_values(BACKING))
    r = np.full(360, 2.5, np.float32)
    r[355:] = r[:6] = 0.15  # 0.15 m straight behind the robot
    assert (backing.step(r, turned).reason, backing.step(r, turned).linear) == (REAR_CHECK, 0.0)
