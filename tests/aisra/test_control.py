"""aisra.control: the decision logic, on the committed hand-weighted ONNX fixture.

The model (``tests/fixtures/sector_model``, see ``harness/sector_model.py``) needs no torch: class
``k`` wins when the 25 canonical beams within 12° of ``20° + 40°·k`` are nearest on average. A
wall at 2.5 m with one sector at 0.8 m gives that class ``1 / (1 + 8·e^(−6.8)) = 0.99117``; two
such sectors give each ``1 / (2 + 7·e^(−6.8)) = 0.49806``. Its velocities are
:data:`aisra.labels.DEFAULT_VELOCITIES`. The stop sector (±30° of ahead) holds part of
forward's sector (8°…32°) and of stop's (328°…352°), no other.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import numpy.typing as npt
import pytest

from aisra.control import (
    LOW_CONFIDENCE,
    STOP_ZONE,
    STOPPED,
    UNUSABLE_SCAN,
    Controller,
    velocity_table,
)
from aisra.errors import AisraError
from aisra.labels import CLASS_NAMES
from aisra.policy import OnnxPolicy
from aisra.scan import ScanGeometry
from aisra.settings import Settings
from harness.synthetic import canonical_geometry, class_bearing, class_ranges

G360 = canonical_geometry(360)
# A 720-beam scan starting behind the robot, and a 180° scan centred ahead.
G720 = ScanGeometry(-math.pi, 2 * math.pi / 720, 720, 0.12, 3.5)
G180 = ScanGeometry(-math.pi / 2, math.pi / 180, 181, 0.12, 3.5)
# A scanner mounted upside down: beams run clockwise.
GCW = ScanGeometry(math.pi, -2 * math.pi / 360, 360, 0.12, 3.5)
# The classes whose bearing a 180° scanner sees: 20°, 60°, 300° and 340°.
FRONT_CLASSES = ["forward", "backward", "backward_right", "stop"]
# (linear m/s, angular rad/s) per class, as written in model.json (DEFAULT_VELOCITIES).
VELOCITIES = {
    "forward": (0.15, 0.0),
    "backward": (-0.10, 0.0),
    "left": (0.0, 1.0),
    "right": (0.0, -1.0),
    "forward_left": (0.10, 0.8),
    "forward_right": (0.10, -0.8),
    "backward_left": (-0.08, 0.8),
    "backward_right": (-0.08, -0.8),
    "stop": (0.0, 0.0),
}
ONE_SECTOR = 0.99117
TWO_SECTORS = 0.49806


def scan(name: str, geometry: ScanGeometry = G360, seed: int = 1) -> npt.NDArray[np.float32]:
    """``name``'s class scene with range noise, as any sensor of ``geometry`` sees it."""
    return class_ranges(name, geometry, np.random.default_rng(seed))


def scene(*names: str, wall: float = 2.5) -> npt.NDArray[np.float32]:
    """A noise-free 360-beam scene: ``wall`` all round, each named class's sector at 0.8 m."""
    r = np.full(360, wall, dtype=np.float32)
    for name in names:
        centre = 20 + 40 * CLASS_NAMES.index(name)
        r[centre - 12 : centre + 13] = 0.8
    return r


def angles(g: ScanGeometry) -> npt.NDArray[np.float64]:
    return g.angle_min + np.arange(g.count, dtype=np.float64) * g.angle_increment


def test_front_classes_are_the_ones_a_180_degree_scanner_sees() -> None:
    seen = [c for c in CLASS_NAMES if math.cos(class_bearing(c)) > 0.2]
    assert seen == FRONT_CLASSES


@pytest.mark.parametrize("name", CLASS_NAMES)
def test_each_class_gets_its_velocity(policy: OnnxPolicy, name: str) -> None:
    c = Controller(policy)
    d = c.step(scene(name), G360)
    assert d.class_name == name
    assert d.class_index == CLASS_NAMES.index(name)
    assert (d.linear, d.angular) == VELOCITIES[name]
    assert d.reason == ""
    assert d.probabilities.shape == (9,)
    assert d.confidence == pytest.approx(ONE_SECTOR, abs=1e-5)
    assert math.isclose(float(d.probabilities.sum()), 1.0, rel_tol=1e-5)
    # Within 30° of ahead lie part of forward's sector (8°…32°) and of stop's (328°…352°).
    assert d.nearest_front == pytest.approx(0.8 if name in ("forward", "stop") else 2.5)
    assert c.step(scan(name), G360).class_name == name  # and with range noise


@pytest.mark.parametrize(
    "geometry", [G720, G180, GCW], ids=["720-beams", "180-degrees", "clockwise"]
)
def test_other_sensors_are_resampled(policy: OnnxPolicy, geometry: ScanGeometry) -> None:
    c = Controller(policy)
    names = FRONT_CLASSES if geometry is G180 else list(CLASS_NAMES)
    got = [c.step(scan(n, geometry), geometry).class_name for n in names]
    assert got == names


def all_forward() -> Settings:
    """Every class drives forward, so the stop zone alone decides the linear part."""
    # the stop zone alone: the clearance sweep (on by default) would also see 45°
    return Settings(velocities={n: (0.1, 0.3) for n in CLASS_NAMES}, clearance_distance=0.0)


@pytest.mark.parametrize(
    "geometry", [G360, G720, G180, GCW], ids=["360", "720", "180", "clockwise"]
)
def test_stop_zone_suppresses_forward_motion(policy: OnnxPolicy, geometry: ScanGeometry) -> None:
    c = Controller(policy, all_forward())
    r = scan("backward", geometry)  # its obstacle at 60° is in every field of view here
    ahead = int(np.argmin(np.abs(np.angle(np.exp(1j * angles(geometry))))))
    r[ahead] = 0.15
    d = c.step(r, geometry)
    assert d.class_name == "backward"
    assert d.linear == 0.0
    assert d.angular == 0.3  # turning stays allowed
    assert d.reason == STOP_ZONE
    assert d.nearest_front == pytest.approx(0.15)
    assert c.stats.events["stop_zone"] == 1


@pytest.mark.parametrize(("bearing", "turn"), [(5.0, -1.0), (-5.0, 1.0)])
def test_with_the_sweep_on_the_stop_zone_turns_away(
    policy: OnnxPolicy, bearing: float, turn: float
) -> None:
    # A policy that only drives forward, a post just left (or right) of straight ahead inside
    # the stop zone: standing would last for ever; it turns away, as the sweep does.
    forward = {n: (0.1, 0.0) for n in CLASS_NAMES}
    settings = Settings(velocities=forward, turn_hold=0)
    r = np.full(360, 2.0, dtype=np.float32)
    r[round(bearing) % 360] = 0.15
    d = Controller(policy, settings).step(r, G360)
    assert (d.linear, d.angular, d.reason) == (0.0, turn * settings.clearance_turn, STOP_ZONE)
    # with the sweep off the stop zone only stops (Nav2's collision monitor's stop zone)
    off = Controller(policy, replace(settings, clearance_distance=0.0)).step(r, G360)
    assert (off.linear, off.angular, off.reason) == (0.0, 0.0, STOP_ZONE)


def test_stop_zone_only_counts_valid_returns_in_the_sector(policy: OnnxPolicy) -> None:
    c = Controller(policy, all_forward())
    # Below range_min (0.12), NaN, a dropped 0.0 and +inf ahead; a near return at 45°, outside.
    for value, beam in [(0.05, 0), (np.nan, 0), (0.0, 0), (np.inf, 10), (0.15, 45)]:
        r = scene("left")
        r[beam] = value
        d = c.step(r, G360)
        assert (d.linear, d.reason, d.nearest_front) == (0.1, "", 2.5), (value, beam)
    # The edge of the sector (30°) is inside; a narrower sector leaves it out.
    r = scene("left")
    r[30] = 0.19
    d = c.step(r, G360)
    assert (d.reason, d.nearest_front) == (STOP_ZONE, pytest.approx(0.19))
    narrow = Controller(policy, Settings(stop_half_angle=math.radians(20)))
    d = narrow.step(r, G360)
    assert (d.reason, d.nearest_front) == ("", 2.5)


def test_a_zero_return_is_missing_even_where_range_min_is_zero(policy: OnnxPolicy) -> None:
    g = ScanGeometry(0.0, 2 * math.pi / 360, 360, 0.0, 3.5)
    r = scene("left")
    r[0] = 0.0
    r[1] = 0.1  # a real return, nearer than stop_distance
    d = Controller(policy, all_forward()).step(r, g)
    assert (d.reason, d.nearest_front) == (STOP_ZONE, pytest.approx(0.1))
    r[1] = 2.5
    d = Controller(policy, all_forward()).step(r, g)
    assert (d.linear, d.reason, d.nearest_front) == (0.1, "", 2.5)


def test_stop_zone_keeps_backing_away(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(velocities={n: (-0.1, 0.0) for n in CLASS_NAMES}))
    r = scene("forward")
    r[0] = 0.13
    d = c.step(r, G360)
    assert (d.linear, d.reason, d.nearest_front) == (-0.1, "", pytest.approx(0.13))


def test_masks_are_made_once_per_geometry(policy: OnnxPolicy) -> None:
    c = Controller(policy)
    for _ in range(3):
        c.step(scan("forward", G360), G360)
        c.step(scan("forward", G720), G720)
    assert len(c._sectors) == 4  # the front and the rear sector of each


UNUSABLE = {
    "empty": (np.zeros(0, np.float32), ScanGeometry(0.0, 0.01, 0, 0.12, 3.5)),
    "all-nan": (np.full(360, np.nan, np.float32), G360),
    "all-out-of-range": (np.r_[np.zeros(180), np.full(180, 9.0)].astype(np.float32), G360),
    "zero-increment": (np.ones(360, np.float32), ScanGeometry(0.0, 0.0, 360, 0.12, 3.5)),
    "nan-angle-min": (np.ones(360, np.float32), ScanGeometry(math.nan, 0.0175, 360, 0.12, 3.5)),
    "nan-range-max": (np.ones(360, np.float32), ScanGeometry(0.0, 0.0175, 360, 0.12, math.nan)),
    "count-mismatch": (np.ones(100, np.float32), G360),
    "two-dimensional": (np.ones((2, 360), np.float32), G360),
}


def test_unusable_scans_stop_and_are_counted(policy: OnnxPolicy) -> None:
    c = Controller(policy)
    assert c.step(scene("forward"), G360).linear == 0.15
    for i, (name, (ranges, geometry)) in enumerate(UNUSABLE.items(), start=1):
        d = c.step(ranges, geometry)
        assert (d.linear, d.angular, d.reason, d.class_index) == (0.0, 0.0, UNUSABLE_SCAN, -1), name
        assert d.probabilities.size == 0 and d.nearest_front == math.inf
        assert c.stats.unusable == i
    assert c.step(scene("left"), G360).class_name == "left"
    assert c.stats.scans == len(UNUSABLE) + 2


def test_low_confidence_stops_or_holds(policy: OnnxPolicy) -> None:
    ambiguous = scene("forward", "left")  # two obstacles: each class about one half
    assert Controller(policy).step(ambiguous, G360).confidence == pytest.approx(
        TWO_SECTORS, abs=1e-5
    )
    stop = Controller(policy, Settings(min_confidence=0.75))
    hold = Controller(policy, Settings(min_confidence=0.75, low_confidence="last"))
    for c in (stop, hold):
        assert c.step(scene("forward_left"), G360).reason == ""
    d = stop.step(ambiguous, G360)
    assert (d.linear, d.angular, d.reason, d.class_index) == (0.0, 0.0, LOW_CONFIDENCE, -1)
    assert d.probabilities.shape == (9,)  # the unsure prediction is still reported
    d = hold.step(ambiguous, G360)
    assert (d.linear, d.angular, d.reason, d.class_index) == (0.10, 0.8, LOW_CONFIDENCE, -1)
    assert stop.stats.events["low_confidence"] == hold.stats.events["low_confidence"] == 1
    hold.stop()  # forgets the held command
    d = hold.step(ambiguous, G360)
    assert (d.linear, d.angular, d.reason) == (0.0, 0.0, LOW_CONFIDENCE)


def test_a_held_command_still_meets_the_stop_zone(policy: OnnxPolicy) -> None:
    hold = Controller(policy, Settings(min_confidence=0.75, low_confidence="last"))
    assert hold.step(scene("forward_left"), G360).linear == 0.10
    r = scene("forward", "left")
    r[0] = 0.15
    d = hold.step(r, G360)
    assert (d.linear, d.angular, d.reason) == (0.0, 0.8, STOP_ZONE)


def test_low_confidence_predictions_do_not_vote(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(smoothing=3, min_confidence=0.75, turn_hold=0))
    seq = [scene("right"), scene("forward", "left"), scene("forward", "left"), scene("left")]
    got = [(d.class_name, d.reason) for d in (c.step(r, G360) for r in seq)]
    # right | unsure | unsure | right,left → left (tie: newest)
    assert got == [("right", ""), ("", LOW_CONFIDENCE), ("", LOW_CONFIDENCE), ("left", "")]


def test_smoothing_is_a_majority_vote(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(smoothing=3))
    seq = ["left", "right", "right", "left", "left", "stop"]
    got = [c.step(scan(n), G360).class_name for n in seq]
    # left | left,right → right (tie: newest) | right | right | left | left
    assert got == ["left", "right", "right", "right", "left", "left"]
    c.stop()
    assert c.step(scan("stop"), G360).class_name == "stop"


def test_watchdog_stop_and_reset(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(smoothing=3))
    for name in ("left", "left", "right"):
        c.step(scene(name), G360)
    assert c.step(scene("right"), G360).class_name == "right"  # left,right,right
    d = c.stop()
    assert (d.linear, d.angular, d.class_index, d.class_name, d.reason) == (
        0.0,
        0.0,
        -1,
        "",
        STOPPED,
    )
    assert d.probabilities.size == 0 and d.nearest_front == math.inf
    assert c.stop("watchdog").reason == "watchdog"
    # The vote window is gone: a single "left" wins at once, where the old window said right.
    assert c.step(scene("left"), G360).class_name == "left"
    c.step(scene("left"), G360)
    before = (
        c.stats.scans,
        c.stats.events["low_confidence"],
        c.stats.unusable,
        c.stats.events["stop_zone"],
    )
    c.reset()
    assert c.step(scene("forward"), G360).class_name == "forward"
    assert (
        c.stats.scans,
        c.stats.events["low_confidence"],
        c.stats.unusable,
        c.stats.events["stop_zone"],
    ) == (
        before[0] + 1,
        *before[1:],
    )  # the counters stay


def test_velocities_are_scaled_and_clamped(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(linear_scale=10.0, angular_scale=-10.0))
    d = c.step(scene("forward_left"), G360)
    assert (d.linear, d.angular) == (0.22, -2.84)  # 1.0 and −8.0 clamped to the Burger's limits
    c = Controller(policy, Settings(max_linear=0.05, max_angular=0.5))
    d = c.step(scene("backward_right"), G360)
    assert (d.linear, d.angular) == (-0.05, -0.5)
    table = velocity_table(policy.classes, policy.meta.velocities, Settings(linear_scale=0.5))
    assert table.shape == (9, 2)
    assert table[CLASS_NAMES.index("forward")].tolist() == pytest.approx([0.075, 0.0])
    assert table[CLASS_NAMES.index("backward")].tolist() == pytest.approx([-0.05, 0.0])
    assert table[CLASS_NAMES.index("left")].tolist() == pytest.approx([0.0, 1.0])


def test_unknown_model_velocities_are_zero_not_nan() -> None:
    table = velocity_table(["forward", "left"], {"forward": [math.inf, 0.1]}, Settings())
    assert table.tolist() == [[0.22, 0.1], [0.0, 0.0]]  # +inf clamps; no velocity means stand


def test_overrides_replace_model_velocities(policy: OnnxPolicy) -> None:
    c = Controller(policy, Settings(velocities={"left": (0.05, 0.5)}, angular_scale=2.0))
    d = c.step(scene("left"), G360)
    assert (d.linear, d.angular) == (0.05, 1.0)
    d = c.step(scene("right"), G360)
    assert (d.linear, d.angular) == (0.0, -2.0)  # the model's (0, −1), scaled


@pytest.mark.parametrize(
    "config",
    [
        Settings(stop_distance=math.nan),
        Settings(stop_half_angle=30.0),
        Settings(min_confidence=1.5),
        Settings(low_confidence="drift"),  # type: ignore[arg-type]
        Settings(smoothing=0),
        Settings(max_linear=math.inf),
        Settings(linear_scale=math.nan),
        Settings(velocities={"sideways": (0.1, 0.0)}),
        Settings(velocities={"left": (0.1, math.nan)}),
    ],
)
def test_bad_configs_are_refused(policy: OnnxPolicy, config: Settings) -> None:
    with pytest.raises(AisraError):
        Controller(policy, config)
