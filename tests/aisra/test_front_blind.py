"""aisra.front_blind through the Controller, on the committed hand-weighted fixture model.

Hand-worked: the scene is ``forward_left``'s (its obstacle at 180°, 0.8 m; a wall at 2.5 m), so
the model predicts ``forward_left`` = (0.10 m/s, 0.8 rad/s) with probability ≈ 0.99 whatever the
front shows. On the 360-beam canonical scan the stop sector (±30°) is the 61 beams at −30°…30°.
Setting 49 of them to 0.0 (invalid) makes the share 49/61 = 0.803 ≥ 0.8 (blind), 48 gives
48/61 = 0.787 (not blind). An invalid return is no obstacle for the stop zone, so without the
setting the robot drives on at 0.10 m/s.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt
import pytest

from aisra.control import FRONT_BLIND, STOP_ZONE, Controller
from aisra.errors import AisraError
from aisra.front_blind import invalid_share
from aisra.policy import OnnxPolicy
from aisra.settings import Settings
from harness.synthetic import canonical_geometry, class_ranges

G360 = canonical_geometry(360)
FRONT = np.r_[330:360, 0:31]  # the 61 beams within ±30° of ahead (beam i at i°)
assert FRONT.size == 61


def blind_scan(invalid: int = 61, value: float = 0.0) -> npt.NDArray[np.float32]:
    r = class_ranges("forward_left", G360, np.random.default_rng(3))
    r[FRONT[:invalid]] = value
    return r


def test_free_is_todays_behaviour(policy: OnnxPolicy) -> None:
    c = Controller(policy)
    assert c.settings.front_blind == "free"
    d = c.step(blind_scan(), G360)
    assert (d.class_name, d.reason) == ("forward_left", "")
    assert (d.linear, d.angular) == pytest.approx((0.10, 0.8))
    assert d.nearest_front == math.inf  # every front return invalid: the stop zone sees nothing


def test_stop_suppresses_forward_motion_and_keeps_turning(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(front_blind="stop"))
    d = c.step(blind_scan(), G360)
    assert (d.class_name, d.reason) == ("forward_left", FRONT_BLIND)
    assert (d.linear, d.angular) == pytest.approx((0.0, 0.8))
    assert c.stats.events["front_blind"] == 1 and c.stats.events["stop_zone"] == 0


def test_slow_scales_forward_speed(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(front_blind="slow", front_blind_scale=0.4))
    d = c.step(blind_scan(), G360)
    assert d.reason == FRONT_BLIND
    assert (d.linear, d.angular) == pytest.approx((0.04, 0.8))


def test_the_share_threshold_is_a_share_of_the_stop_sector(policy: OnnxPolicy) -> None:
    assert invalid_share(blind_scan(49), G360, FRONT) == pytest.approx(49 / 61)
    c = Controller(policy, Settings(front_blind="stop", front_blind_share=0.8))
    assert c.step(blind_scan(48), G360).linear == pytest.approx(0.10)  # 0.787: not blind
    assert c.step(blind_scan(49), G360).linear == 0.0  # 0.803: blind
    # Returns beyond range_max (3.5 m) are invalid too; a clear front is not blind.
    assert c.step(blind_scan(61, value=np.inf), G360).reason == FRONT_BLIND
    assert c.step(blind_scan(0), G360).reason == ""


def test_it_acts_after_front_blind_scans_in_a_row(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(front_blind="stop", front_blind_scans=3))
    linear = [c.step(s, G360).linear for s in [blind_scan()] * 4]
    assert linear == pytest.approx([0.10, 0.10, 0.0, 0.0])
    assert c.step(blind_scan(0), G360).linear == pytest.approx(0.10)  # a clear scan: run ends
    assert c.step(blind_scan(), G360).linear == pytest.approx(0.10)  # one blind scan again
    c.stop()  # the watchdog forgets the run
    assert c.step(blind_scan(), G360).linear == pytest.approx(0.10)


def test_the_stop_zone_comes_first(policy: OnnxPolicy) -> None:
    r = blind_scan()
    r[0] = 0.15  # one valid return straight ahead, inside the stop distance
    d = Controller(policy, Settings(front_blind="slow")).step(r, G360)
    assert (d.linear, d.reason) == (0.0, STOP_ZONE)


def test_backing_away_is_never_limited(policy: OnnxPolicy) -> None:
    cfg = Settings(front_blind="stop", velocities={"forward_left": (-0.08, 0.8)})
    d = Controller(policy, cfg).step(blind_scan(), G360)
    assert (d.linear, d.reason) == (pytest.approx(-0.08), "")


def test_a_live_change_acts_on_the_next_scan(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(front_blind_scans=2))
    c.step(blind_scan(), G360)
    c.reconfigure(dataclasses.replace(c.settings, front_blind="stop"))
    assert c.step(blind_scan(), G360).linear == 0.0  # the run was counted while free


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("front_blind", "brake", "front_blind must be one of free, slow, stop"),
        ("front_blind_share", 0.0, r"front_blind_share must be in \(0, 1\]"),
        ("front_blind_share", 1.5, r"front_blind_share must be in \(0, 1\]"),
        ("front_blind_scale", -0.1, r"front_blind_scale must be in \[0, 1\]"),
        ("front_blind_scale", math.nan, "front_blind_scale must be a number"),
        ("front_blind_scans", 0, r"front_blind_scans must be in \[1, ∞\)"),
        ("front_blind_scans", 2.0, "front_blind_scans must be an integer"),
    ],
)
def test_bad_settings_are_refused(
    policy: OnnxPolicy, field: str, value: object, message: str
) -> None:
    bad = dataclasses.replace(Settings(), **{field: value})
    with pytest.raises(AisraError, match=message):
        bad.validate()
    c = Controller(policy)
    with pytest.raises(AisraError, match=message):
        c.reconfigure(bad)
    assert c.settings.front_blind == "free"  # nothing changed
