"""aisra.recovery and the controller's recovery stage: no way made → turn to open space, drive.

On the committed fixture model (tests/aisra/test_control.py): ``stop``'s scene gives (0, 0),
so a robot shown it keeps standing; its wall is 2.5 m round, and a gap cut into it (3.4 m) is
the one open heading.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from aisra.control import REASONS, RECOVERY, STOP_ZONE, TELEOP, Controller
from aisra.policy import OnnxPolicy
from aisra.recovery import ALIGNED, DRIVE_SCANS, FORWARD_SHARE, Recovery, open_heading
from aisra.settings import Settings
from harness.synthetic import canonical_geometry, class_ranges

G360 = canonical_geometry(360)
WINDOW = 10


def standing(gap_at: int) -> npt.NDArray[np.float32]:
    """``stop``'s scene with a gap in its wall 20° wide centred on beam (degree) ``gap_at``."""
    r = class_ranges("stop", G360, np.random.default_rng(3))
    r[np.arange(gap_at - 10, gap_at + 11) % 360] = 3.4
    return r


def test_the_open_heading_is_the_longest_corridor_and_the_nearest_ahead_of_equals() -> None:
    # a pocket 0.5 m deep: walls ahead and to the left, open to the right (−90°)
    ys = np.linspace(-2.0, 0.6, 60)
    x = np.concatenate([np.full(60, 0.5), np.linspace(-2.0, 0.5, 60)])
    y = np.concatenate([ys, np.full(60, 0.6)])
    heading, length = open_heading(x, y, 0.125, 3.5)
    # of the free corridors (−180° to about −80°), the one nearest straight ahead
    assert -math.pi / 2 <= heading <= -math.radians(75)
    assert length == 3.5  # nothing meets it within the laser's range
    # nothing anywhere: every corridor is as long; the one straight ahead
    assert open_heading(np.zeros(0), np.zeros(0), 0.125, 3.5) == (0.0, 3.5)


def test_recovery_starts_only_when_the_window_shows_no_way_made() -> None:
    rec = Recovery()
    for k in range(WINDOW):
        assert not rec.due(WINDOW)  # not yet a full window
        rec.sent(0.15 if k < FORWARD_SHARE * WINDOW else 0.0, recovering=False, changed=False)
    assert not rec.due(WINDOW)  # a fifth went forward: making way
    rec.sent(0.0, recovering=False, changed=False)  # the oldest forward one drops out
    assert rec.due(WINDOW)
    assert rec.command(-1.0, 1.0, 0.15) == (0.0, -1.0)  # turns right, towards −1 rad
    assert rec.due(WINDOW) and rec.command(-0.5, 1.0, 0.15) == (0.0, -1.0)
    assert rec.command(-0.1, 1.0, 0.15) == (0.15, 0.0)  # within ALIGNED: drives
    assert not rec.due(WINDOW)  # driving needs no heading
    rec.sent(0.0, recovering=True, changed=True)  # the monitor stopped the drive: it ends
    assert rec.phase == "idle" and not rec.due(WINDOW)  # and the count starts afresh


def test_a_robot_that_stands_turns_to_the_gap_drives_and_the_monitor_ends_it(
    policy: OnnxPolicy,
) -> None:
    assert Settings().recovery_scans == 40 and RECOVERY in REASONS  # shipped on
    c = Controller(policy, Settings(recovery_scans=WINDOW, clearance_turn=0.8))
    for _ in range(WINDOW):
        d = c.step(standing(270), G360)
        assert (d.class_name, d.linear, d.angular, d.reason) == ("stop", 0.0, 0.0, "")
    d = c.step(standing(270), G360)  # ten scans without way: to the gap, right
    assert (d.linear, d.angular, d.reason, d.class_index) == (0.0, -0.8, RECOVERY, -1)
    d = c.step(standing(0), G360)  # the robot has turned: the gap is ahead
    assert (d.linear, d.angular, d.reason) == (0.15, 0.0, RECOVERY)
    for _ in range(DRIVE_SCANS - 2):
        assert c.step(standing(0), G360).reason == RECOVERY
    blocked = standing(0)
    blocked[0] = 0.15  # a return in the stop sector: the monitor stops the drive
    d = c.step(blocked, G360)
    assert (d.linear, d.reason) == (0.0, STOP_ZONE)
    d = c.step(standing(0), G360)  # the recovery has ended: the policy's command again
    assert (d.class_name, d.reason) == ("stop", "")
    assert c.stats.events[RECOVERY] == 1 + DRIVE_SCANS  # the turn, the drive


def test_a_person_driving_starts_the_count_afresh_and_is_never_replaced(
    policy: OnnxPolicy,
) -> None:
    c = Controller(policy, Settings(recovery_scans=WINDOW))
    for _ in range(WINDOW - 1):
        c.step(standing(270), G360)
    d = c.step(standing(270), G360, command=(0.0, 0.0), source=TELEOP)
    assert d.reason == ""  # a person's standing still is theirs
    for _ in range(WINDOW - 1):
        assert c.step(standing(270), G360).reason == ""  # the window is not full again yet
    assert c.step(standing(270), G360).reason == ""
    assert c.step(standing(270), G360).reason == RECOVERY


def test_off_a_standing_robot_stands(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(recovery_scans=0))
    assert all(c.step(standing(270), G360).reason == "" for _ in range(3 * WINDOW))
    assert c.stats.events[RECOVERY] == 0


def test_a_turn_that_finds_no_heading_ahead_gives_up() -> None:
    rec = Recovery()
    for _ in range(WINDOW):
        rec.sent(0.0, recovering=False, changed=False)
    turns = 0
    while rec.due(WINDOW) and rec.command(2.0, 1.0, 0.15) is not None:
        turns += 1  # the heading never comes round (the world does not turn here)
    assert turns == 40 and rec.phase == "idle"
    assert abs(2.0) > 2 * ALIGNED
