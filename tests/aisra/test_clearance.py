"""aisra.clearance: the sweep along the commanded motion, alone and through the Controller.

Hand-worked, on the committed fixture model (see tests/aisra/test_control.py): the scene is
``forward``'s (its obstacle at 20°, 0.8 m; a wall at 2.5 m), so the model predicts ``forward`` =
(0.15 m/s, 0 rad/s) whatever one beam in a gap between the class sectors shows (beam 45° lies
between forward's 8°…32° and backward's 48°…72°, beam 120° between left's and right's).

One return at 45°, 0.15 m is the point (0.106, 0.106): outside the stop sector (±30°), 0.15 m
from the base origin now, 0.106 m from it after 0.10 m of straight travel: inside the 0.125 m
disc, so the sweep (0.10 m, half-width 0.125 m) blocks forward motion. The same return at 120°
(behind the robot's side) is not approached and does not block.
"""

from __future__ import annotations

import math
import timeit

import numpy as np
import pytest

from aisra.clearance import CLEARANCE, Clearance
from aisra.control import Controller
from aisra.errors import AisraError
from aisra.policy import OnnxPolicy
from aisra.settings import Settings
from harness.synthetic import canonical_geometry, forward_scene

G360 = canonical_geometry(360)
# the sweep alone: no memory, no turning away
ON = Settings(
    clearance_distance=0.10, clearance_half_width=0.125, clearance_memory=0.0, clearance_turn=0.0
)
REMEMBER = Settings(
    clearance_distance=0.10, clearance_half_width=0.125, clearance_memory=0.3, clearance_turn=0.0
)


def test_on_by_default_with_the_measured_setting(policy: OnnxPolicy) -> None:
    """The shipped defaults are the setting measured best (docs/studies/2026-12-19-shipped-
    defaults.md; the half-width: docs/studies/2026-12-20-recovery-and-margin.md); 0 m turns the
    sweep off, and then only the stop zone looks ahead."""
    c = Controller(policy)
    assert (c.settings.clearance_distance, c.settings.clearance_half_width) == (0.1, 0.14)
    assert (c.settings.clearance_memory, c.settings.clearance_turn) == (0.4, 1.0)
    assert c.step(forward_scene(b45=0.15), G360).reason == CLEARANCE
    c = Controller(policy, Settings(clearance_distance=0.0))
    d = c.step(forward_scene(b45=0.15), G360)
    assert (d.class_name, d.reason) == ("forward", "")
    assert (d.linear, d.angular) == pytest.approx((0.15, 0.0))
    assert d.nearest_front == pytest.approx(0.8, abs=0.1)  # the stop zone does not see 45°


def test_one_beam_in_the_corridor_blocks_forward_motion(policy: OnnxPolicy) -> None:
    c = Controller(policy, ON)
    d = c.step(forward_scene(b45=0.15), G360)
    assert (d.class_name, d.reason) == ("forward", CLEARANCE)
    assert (d.linear, d.angular) == (0.0, 0.0)
    assert c.stats.events["clearance"] == 1 and c.stats.events["stop_zone"] == 0
    # two beams side by side: the same
    assert c.step(forward_scene(b44=0.15, b45=0.15), G360).reason == CLEARANCE


def test_clearance_turn_turns_away_from_what_blocks(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(clearance_distance=0.10, clearance_memory=0.0))
    d = c.step(forward_scene(b45=0.15), G360)  # the point is on the left: turn right
    assert (d.reason, d.linear, d.angular) == (CLEARANCE, 0.0, -1.0)
    d = c.step(forward_scene(b315=0.15), G360)  # on the right: turn left
    assert (d.reason, d.linear, d.angular) == (CLEARANCE, 0.0, 1.0)
    assert c.step(forward_scene(), G360).angular == 0.0  # nothing in the way: as predicted
    capped = Controller(policy, Settings(clearance_distance=0.1, clearance_turn=5.0))
    assert capped.step(forward_scene(b45=0.15), G360).angular == -2.84  # at most max_angular


def test_what_the_motion_does_not_approach_does_not_block(policy: OnnxPolicy) -> None:
    c = Controller(policy, ON)
    assert c.step(forward_scene(b120=0.15), G360).linear == pytest.approx(0.15)  # behind the side
    assert c.step(forward_scene(b45=0.30), G360).linear == pytest.approx(0.15)  # too far to reach
    assert c.step(forward_scene(b90=0.20), G360).linear == pytest.approx(0.15)  # beside, 0.20 m
    assert c.step(forward_scene(b45=0.15), G360).linear == 0.0
    assert c.step(forward_scene(b45=0.0), G360).linear == pytest.approx(0.15)  # no memory: gone


def test_a_return_seen_last_scan_and_invalid_now_is_remembered(policy: OnnxPolicy) -> None:
    c = Controller(policy, REMEMBER)
    stamps = iter(np.arange(10) * 0.2)
    assert c.step(forward_scene(b45=0.15), G360, next(stamps)).reason == CLEARANCE
    # the beam returns nothing now; the robot did not move (linear 0): still blocked
    assert c.step(forward_scene(b45=0.0), G360, next(stamps)).reason == CLEARANCE
    # 0.4 s after it was seen (memory 0.3 s) it is forgotten
    d = c.step(forward_scene(b45=0.0), G360, next(stamps))
    assert (d.reason, d.linear) == ("", pytest.approx(0.15))
    # the watchdog's stop forgets too
    c.step(forward_scene(b45=0.15), G360, next(stamps))
    c.stop()
    assert c.step(forward_scene(b45=0.0), G360, next(stamps)).linear == pytest.approx(0.15)


def test_reconfiguring_the_sweep_forgets_what_it_remembered(policy: OnnxPolicy) -> None:
    c = Controller(policy, REMEMBER)
    assert c.step(forward_scene(b45=0.15), G360).reason == CLEARANCE
    c.reconfigure(Settings(clearance_distance=0.0))  # off
    assert c.step(forward_scene(b45=0.15), G360).reason == ""
    c.reconfigure(REMEMBER)  # on again: what was seen while it was off is not remembered
    assert c.step(forward_scene(b45=0.0), G360).reason == ""


def test_without_stamps_the_memory_counts_scan_periods(policy: OnnxPolicy) -> None:
    c = Controller(policy, REMEMBER)  # 0.2 s a scan: a return is kept for one scan after it
    reasons = [c.step(s, G360).reason for s in (forward_scene(b45=0.15), *[forward_scene()] * 2)]
    assert reasons == [CLEARANCE, CLEARANCE, ""]


def test_remembered_points_move_with_the_commands_sent() -> None:
    """A return 0.30 m ahead: out of the sweep's reach (0.30 − 0.10 = 0.20 m > 0.125 m). After
    0.2 s at 0.5 m/s it is 0.20 m ahead (0.10 m after the sweep: blocked); after turning 90° left
    in place instead it is to the right and blocks nothing."""
    ahead = np.zeros(360, dtype=np.float32)
    ahead[0] = 0.30
    blank = np.zeros(360, dtype=np.float32)
    for last, blocked in (
        ((0.0, 0.0), False),
        ((0.5, 0.0), True),
        ((0.0, math.pi / 2 / 0.2), False),
    ):
        m = Clearance()
        m.update(ahead, G360, (0.0, 0.0), 0.0, reach=0.5, memory=0.5)
        m.update(blank, G360, last, 0.2, reach=0.5, memory=0.5)
        assert len(m) == 1
        assert m.blocked(0.15, 0.0, 0.10, 0.125) is blocked
    # a stamp jump longer than the memory clears it
    m.update(ahead, G360, (0.0, 0.0), 5.0, reach=0.5, memory=0.5)
    m.update(blank, G360, (0.0, 0.0), 6.0, reach=0.5, memory=0.5)
    assert len(m) == 0


def test_a_repeated_stamp_or_a_predicted_scan_starts_the_memory_afresh() -> None:
    ahead = np.zeros(360, dtype=np.float32)
    ahead[0] = 0.20
    m = Clearance()
    for _ in range(5):  # the same stamp again and again: points would never age
        m.update(ahead, G360, (0.0, 0.0), 1.0, reach=0.5, memory=0.5)
    assert len(m) == 1
    m.update(ahead, G360, (0.0, 0.0), 1.2, reach=0.5, memory=0.5)
    assert len(m) == 2  # a real period: remembered and moved
    # Stamped scans, then one without a stamp (a predicted scan riding through a dropout):
    # only its own returns; and the next real scan does not move them over the whole gap.
    m.update(ahead, G360, (0.15, 0.0), None, reach=0.5, memory=0.5)
    assert len(m) == 1
    m.update(np.zeros(360, dtype=np.float32), G360, (0.15, 0.0), 2.0, reach=0.5, memory=0.5)
    assert len(m) == 0
    # a caller that never gives stamps counts scan periods instead (the simulator)
    m = Clearance()
    m.update(ahead, G360, (0.0, 0.0), None, reach=0.5, memory=0.5)
    m.update(ahead, G360, (0.0, 0.0), None, reach=0.5, memory=0.5)
    assert len(m) == 2


def test_a_long_sweep_leaves_no_gap_between_its_poses() -> None:
    """At 1 m of travel four poses would be 0.25 m apart, a whole disc: a return 0.05 m off the
    path between two of them, and one just beside the robot, must still block."""
    for beam, r in ((8, 0.378), (63, 0.134)):  # ≈ (0.374, 0.053) and (0.061, 0.119)
        scan = np.zeros(360, dtype=np.float32)
        scan[beam] = r
        m = Clearance()
        m.update(scan, G360, (0.0, 0.0), None, reach=1.5, memory=0.0)
        assert m.blocked(0.15, 0.0, 1.0, 0.125)


def test_the_command_sent_is_what_moves_the_memory(policy: OnnxPolicy) -> None:
    """A person's command that went out instead of the policy's (``command=``) moves the
    remembered returns by its own motion."""
    far = forward_scene(b0=0.26)  # 0.26 m ahead: 0.16 m after the sweep, clear of it
    fast = REMEMBER.with_values({"max_linear": 0.5})
    for person, reason in ((None, ""), ((0.5, 0.0), CLEARANCE)):
        c = Controller(policy, fast)
        d = c.step(far, G360, 0.0, command=person)
        assert d.reason == ""  # 0.15 m/s (0.03 m) or the person's 0.5 m/s (0.10 m in 0.2 s)
        assert d.linear == (0.15 if person is None else 0.5)
        assert c.step(forward_scene(), G360, 0.2).reason == reason


def test_an_arc_is_swept_along_its_curve() -> None:
    """A return at 60°, 0.22 m, i.e. (0.110, 0.191): straight ahead for 0.20 m passes 0.19 m
    from it; curving left at (0.15 m/s, 1.5 rad/s: radius 0.10 m) for 0.20 m (2 rad) runs into
    it (at 1.5 rad the centre is at (0.100, 0.093), 0.098 m from it)."""
    side = np.zeros(360, dtype=np.float32)
    side[60] = 0.22
    m = Clearance()
    m.update(side, G360, (0.0, 0.0), None, reach=0.5, memory=0.0)
    assert not m.blocked(0.15, 0.0, 0.20, 0.125)
    assert m.blocked(0.15, 1.5, 0.20, 0.125)
    assert not m.blocked(0.15, -1.5, 0.20, 0.125)  # curving away
    assert not m.blocked(0.0, 1.5, 0.20, 0.125)  # turning in place: a disc sweeps nothing


@pytest.mark.parametrize(
    ("distance", "half_width", "memory", "says"),
    [
        (-0.1, 0.125, 0.0, "clearance_distance"),
        (0.1, math.nan, 0.0, "clearance_half_width"),
        (0.1, 0.125, 5.0, "clearance_memory"),
        (True, 0.125, 0.0, "clearance_distance"),
        (0.1, 0.125, 0.0, "clearance_turn"),
    ],
)
def test_bad_settings_are_refused(
    distance: float, half_width: float, memory: float, says: str
) -> None:
    turn = -1.0 if says == "clearance_turn" else 0.0
    with pytest.raises(AisraError, match=says):
        Settings(
            clearance_distance=distance,
            clearance_half_width=half_width,
            clearance_memory=memory,
            clearance_turn=turn,
        ).validate()


def test_it_costs_microseconds_per_scan() -> None:
    """Update + sweep on a full scan with 0.6 s of memory: well under a millisecond."""
    rng = np.random.default_rng(0)
    r = (0.15 + rng.random(360) * 0.5).astype(np.float32)
    m = Clearance()

    def one() -> None:
        m.update(r, G360, (0.15, 0.0), None, reach=0.3, memory=0.6)
        m.blocked(0.15, 0.0, 0.10, 0.125)

    one()
    per_scan = min(timeit.repeat(one, number=200, repeat=3)) / 200
    assert per_scan < 1e-3


def test_the_scalar_motion_is_the_vectorised_one_to_the_bit() -> None:
    """The memory moves by :func:`aisra.clearance.motion_of` (Python floats, no numpy call);
    it must be :func:`aisra.forward.motion_over` exactly, straight and turning."""
    from aisra.clearance import motion_of
    from aisra.forward import motion_over

    rng = np.random.default_rng(2)
    cases: list[tuple[float, ...]] = [(0.15, 0.0, 0.2), (0.0, 1.0, 0.2), (-0.1, 5e-10, 0.2)]
    cases += [
        tuple(float(x) for x in rng.uniform((-0.3, -3, 0.05), (0.3, 3, 0.5))) for _ in range(500)
    ]
    for v, w, period in cases:
        expected = tuple(float(d) for d in motion_over(np.asarray(v), np.asarray(w), period))
        assert motion_of(v, w, period) == expected, (v, w, period)


def test_the_remembered_points_age_out_scan_by_scan() -> None:
    """Three scans 0.2 s apart with 0.5 s of memory: the first scan's point is forgotten at
    the fourth (0.6 s old), the others kept, moved by the commands sent."""
    m = Clearance()
    for k, beam in enumerate((0, 90, 270)):
        scan = np.zeros(360, dtype=np.float32)
        scan[beam] = 0.2
        m.update(scan, G360, (0.1, 0.0), 0.2 * k, reach=0.5, memory=0.5)
    assert len(m) == 3
    m.update(np.zeros(360, dtype=np.float32), G360, (0.1, 0.0), 0.6, reach=0.5, memory=0.5)
    x, y = m.points()
    # the 90° point seen at 0.2 s, moved back 0.04 m; the 270° one seen at 0.4 s, 0.02 m
    np.testing.assert_allclose(x, [-0.04, -0.02], atol=1e-6)
    np.testing.assert_allclose(y, [0.2, -0.2], atol=1e-6)
