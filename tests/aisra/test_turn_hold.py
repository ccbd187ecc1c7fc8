"""aisra.control's turn hold: a turn on the spot keeps its direction against one the other way.

On the committed fixture model (tests/aisra/test_control.py): the ``left`` scene gives (0, +1)
rad/s, ``right``'s (0, −1), ``forward``'s (0.15 m/s, 0), ``stop``'s (0, 0).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

from aisra.clearance import CLEARANCE
from aisra.control import REASONS, TELEOP, TURN_HOLD, Controller
from aisra.errors import AisraError
from aisra.policy import OnnxPolicy
from aisra.settings import Settings
from harness.synthetic import canonical_geometry, class_ranges

G360 = canonical_geometry(360)


def scene(name: str) -> npt.NDArray[np.float32]:
    return class_ranges(name, G360, np.random.default_rng(3))


def drive(c: Controller, names: list[str]) -> list[tuple[str, float, str]]:
    """The class, angular speed and reason for each scene in turn."""
    out = []
    for name in names:
        d = c.step(scene(name), G360)
        out.append((d.class_name, d.angular, d.reason))
    return out


SWING = ["left", "right", "left", "right"]


def test_off_a_swinging_model_swings(policy: OnnxPolicy) -> None:
    assert Settings().turn_hold == 5  # shipped on: the measured setting
    c = Controller(policy, Settings(turn_hold=0))
    assert c.settings.turn_hold == 0 and TURN_HOLD in REASONS
    assert [a for _, a, _ in drive(c, SWING)] == [1.0, -1.0, 1.0, -1.0]
    assert c.stats.events["turn_hold"] == 0


def test_a_turn_the_other_way_keeps_the_first_direction(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(turn_hold=3))
    got = drive(c, SWING)
    assert got == [
        ("left", 1.0, ""),
        ("right", 1.0, TURN_HOLD),  # the class stays the model's; the turn is held
        ("left", 1.0, ""),
        ("right", 1.0, TURN_HOLD),
    ]
    assert c.stats.events["turn_hold"] == 2


def test_the_hold_lasts_turn_hold_scans_after_the_last_turn(policy: OnnxPolicy) -> None:
    # Two scans without a turn on the spot between: within 3 scans, still held ...
    c = Controller(policy, Settings(turn_hold=3))
    assert [a for _, a, _ in drive(c, ["left", "forward", "stop", "right"])][-1] == 1.0
    # ... three: the model's own direction again.
    c = Controller(policy, Settings(turn_hold=3))
    assert [a for _, a, _ in drive(c, ["left", "forward", "stop", "forward", "right"])][-1] == -1.0
    # turn_hold 1: only the very next scan.
    c = Controller(policy, Settings(turn_hold=1))
    assert [a for _, a, _ in drive(c, ["left", "right", "stop", "right"])] == [1.0, 1.0, 0.0, -1.0]


def test_a_turn_that_moves_is_not_held_and_does_not_hold(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(turn_hold=3))
    # forward_right moves: it goes out as predicted, and it is not a turn on the spot to keep.
    assert drive(c, ["left", "forward_right"])[-1] == ("forward_right", -0.8, "")
    c = Controller(policy, Settings(turn_hold=3))
    assert drive(c, ["forward_left", "right"])[-1] == ("right", -1.0, "")


def test_a_held_turn_does_not_renew_the_hold(policy: OnnxPolicy) -> None:
    """A model that keeps turning the other way gets its way after turn_hold scans."""
    c = Controller(policy, Settings(turn_hold=3))
    got = [a for _, a, _ in drive(c, ["left", "right", "right", "right", "right", "right"])]
    assert got == [1.0, 1.0, 1.0, 1.0, -1.0, -1.0]
    assert c.stats.events["turn_hold"] == 3


def test_the_clearance_turn_holds_but_is_never_turned_round(policy: OnnxPolicy) -> None:
    """The clearance check's turn away (on the spot) counts as a turn that went out, and a
    later turn the other way keeps to it; the check's own turn, towards the free side, is
    never turned round, whatever turned before it."""
    config = Settings(clearance_distance=0.1, clearance_memory=0.0, turn_hold=3)
    c = Controller(policy, config)
    blocked = scene("forward")
    blocked[45] = 0.15  # on the left, in the sweep's way: clearance turns right
    d = c.step(blocked, G360)
    assert (d.reason, d.linear, d.angular) == (CLEARANCE, 0.0, -1.0)
    assert drive(c, ["left"]) == [("left", -1.0, TURN_HOLD)]
    c = Controller(policy, config)
    assert drive(c, ["left"]) == [("left", 1.0, "")]
    d = c.step(blocked, G360)  # right after a left turn: still away from the return
    assert (d.reason, d.linear, d.angular) == (CLEARANCE, 0.0, -1.0)
    assert c.stats.events["turn_hold"] == 0


def test_reconfigure_keeps_the_memory_of_turns(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(turn_hold=0))
    drive(c, ["left"])
    c.reconfigure(Settings(turn_hold=3))  # the left turn that just went out counts
    assert drive(c, ["right"]) == [("right", 1.0, TURN_HOLD)]
    c.reconfigure(Settings(turn_hold=0))
    assert drive(c, ["right"]) == [("right", -1.0, "")]


def test_a_persons_command_is_what_is_kept(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(turn_hold=3))
    person = c.step(scene("left"), G360, command=(0.0, -0.5))  # the person turned right instead
    assert (person.linear, person.angular, person.source) == (0.0, -0.5, TELEOP)
    assert drive(c, ["left"]) == [("left", -1.0, TURN_HOLD)]  # held right, at the model's speed
    c.step(scene("left"), G360, command=(0.1, 0.0))  # then drove on: not a turn on the spot
    assert drive(c, ["left"]) == [("left", -1.0, TURN_HOLD)]  # the right turn was 2 scans ago


def test_reset_and_unusable_scans(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(turn_hold=3))
    c.step(scene("left"), G360)
    c.reset()  # the watchdog, re-enabling: no turn to keep
    assert drive(c, ["right"]) == [("right", -1.0, "")]
    c.step(np.zeros(360, dtype=np.float32), G360)  # unusable: a zero command went out
    c.step(np.zeros(360, dtype=np.float32), G360)
    c.step(np.zeros(360, dtype=np.float32), G360)
    assert drive(c, ["left"]) == [("left", 1.0, "")]


@pytest.mark.parametrize("bad", [-1, 1.5, True, "3"])
def test_turn_hold_must_be_a_count(policy: OnnxPolicy, bad: object) -> None:
    with pytest.raises(AisraError, match="turn_hold must be (an integer|in \\[0, ∞\\) scans)"):
        Controller(policy, Settings(turn_hold=bad))  # type: ignore[arg-type]


def test_a_predicted_step_counts_with_its_scaled_speed(policy: OnnxPolicy) -> None:
    """Riding through a dropout at ride_through_speed_scale 0, the predicted scan's left turn
    did not go out (0, 0 did): the next real scan's right turn is not held against it."""
    from aisra.forward import RideConfig, RideThrough

    class Predicts:
        beams, period, range_max, kind = 360, 0.2, G360.range_max, "scripted"

        def reset(self) -> None:
            pass

        def step(self, ranges: object, linear: float, angular: float) -> npt.NDArray[np.float32]:
            return scene("left")

    c = Controller(policy, Settings(turn_hold=3))
    ride = RideThrough(Predicts(), c, RideConfig(1.0, 0.0))
    ride.on_real(scene("forward"), 0.15, 0.0, now=0.0)
    d = ride.tick(0.2)
    assert d is not None and not isinstance(d, str)
    assert (d.class_name, d.linear, d.angular) == ("left", 0.0, 0.0)
    assert drive(c, ["right"]) == [("right", -1.0, "")]
