"""aisra.control: the decision logic, with a real ONNX policy trained on synthetic scans."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from aisra.control import (
    LOW_CONFIDENCE,
    STOP_ZONE,
    UNUSABLE_SCAN,
    ControlConfig,
    Controller,
    velocity_table,
)
from aisra.errors import AisraError
from aisra.labels import CLASS_NAMES
from aisra.policy import OnnxPolicy
from aisra.scan import ScanGeometry

pytest.importorskip("torch")
fixtures = pytest.importorskip("harness.synthetic")

G360 = fixtures.canonical_geometry(360)
# A 720-beam scan starting behind the robot, and a 180° scan centred ahead.
G720 = ScanGeometry(-math.pi, 2 * math.pi / 720, 720, 0.12, 3.5)
G180 = ScanGeometry(-math.pi / 2, math.pi / 180, 181, 0.12, 3.5)
# A scanner mounted upside down: beams run clockwise.
GCW = ScanGeometry(math.pi, -2 * math.pi / 360, 360, 0.12, 3.5)
FRONT_CLASSES = [c for c in CLASS_NAMES if math.cos(fixtures.class_bearing(c)) > 0.2]


@pytest.fixture(scope="module")
def policy(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> OnnxPolicy:
    cache = getattr(request.config, "cache", None)
    root = Path(cache.mkdir("aisra-models")) if cache else tmp_path_factory.mktemp("models")
    from harness.models import cached_synthetic_model

    return OnnxPolicy(cached_synthetic_model(root))


def scan(name: str, geometry: ScanGeometry = G360, seed: int = 1) -> np.ndarray:
    return fixtures.class_ranges(name, geometry, np.random.default_rng(seed))


def expected(policy: OnnxPolicy, name: str) -> tuple[float, float]:
    lin, ang = policy.meta.velocities[name]
    return lin, ang


@pytest.mark.parametrize("name", CLASS_NAMES)
def test_each_class_gets_its_velocity(policy: OnnxPolicy, name: str) -> None:
    c = Controller(policy)
    d = c.step(scan(name), G360)
    assert d.class_name == name
    assert d.class_index == policy.classes.index(name)
    assert (d.linear, d.angular) == expected(policy, name)
    assert d.reason == ""
    assert d.probabilities.shape == (len(policy.classes),)
    assert math.isclose(float(d.probabilities.sum()), 1.0, rel_tol=1e-4)


@pytest.mark.parametrize(
    "geometry", [G720, G180, GCW], ids=["720-beams", "180-degrees", "clockwise"]
)
def test_other_sensors_are_resampled(policy: OnnxPolicy, geometry: ScanGeometry) -> None:
    c = Controller(policy)
    names = FRONT_CLASSES if geometry is G180 else CLASS_NAMES
    got = [c.step(scan(n, geometry), geometry).class_name for n in names]
    assert got == list(names)


def all_forward() -> ControlConfig:
    """Every class drives forward, so the stop zone alone decides the linear part."""
    return ControlConfig(velocities={n: (0.1, 0.3) for n in CLASS_NAMES})


@pytest.mark.parametrize(
    "geometry", [G360, G720, G180, GCW], ids=["360", "720", "180", "clockwise"]
)
def test_stop_zone_suppresses_forward_motion(policy: OnnxPolicy, geometry: ScanGeometry) -> None:
    c = Controller(policy, all_forward())
    r = scan("left", geometry)
    ahead = int(np.argmin(np.abs(np.angle(np.exp(1j * angles(geometry))))))
    r[ahead] = 0.15
    d = c.step(r, geometry)
    assert d.linear == 0.0
    assert d.angular == 0.3  # turning stays allowed
    assert d.reason == STOP_ZONE
    assert d.nearest_front == pytest.approx(0.15)
    assert c.stats.stop_zone == 1


def angles(g: ScanGeometry) -> np.ndarray:
    return g.angle_min + np.arange(g.count) * g.angle_increment


def test_stop_zone_only_counts_valid_returns_in_the_sector(policy: OnnxPolicy) -> None:
    c = Controller(policy, all_forward())
    deg = np.degrees(angles(G360))
    for value, bearing in [(0.05, 0.0), (np.nan, 0.0), (0.0, 0.0), (np.inf, 10.0), (0.15, 45.0)]:
        r = scan("left")
        r[int(np.argmin(np.abs(deg - bearing)))] = value
        d = c.step(r, G360)
        assert (d.linear, d.reason) == (0.1, ""), (value, bearing)
    # The edge of the sector (30°) is inside; a narrower sector leaves it out.
    r = scan("left")
    r[30] = 0.19
    assert c.step(r, G360).reason == STOP_ZONE
    narrow = Controller(policy, ControlConfig(stop_half_angle=math.radians(20)))
    assert narrow.step(r, G360).reason != STOP_ZONE


def test_stop_zone_keeps_backing_away(policy: OnnxPolicy) -> None:
    c = Controller(policy, ControlConfig(velocities={n: (-0.1, 0.0) for n in CLASS_NAMES}))
    r = scan("forward")
    r[0] = 0.13
    d = c.step(r, G360)
    assert (d.linear, d.reason) == (-0.1, "")


def test_masks_are_made_once_per_geometry(policy: OnnxPolicy) -> None:
    c = Controller(policy)
    for _ in range(3):
        c.step(scan("forward", G360), G360)
        c.step(scan("forward", G720), G720)
    assert len(c._masks) == 2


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
    assert c.step(scan("forward"), G360).linear > 0
    for i, (name, (ranges, geometry)) in enumerate(UNUSABLE.items(), start=1):
        d = c.step(ranges, geometry)
        assert (d.linear, d.angular, d.reason, d.class_index) == (0.0, 0.0, UNUSABLE_SCAN, -1), name
        assert c.stats.unusable == i
    assert c.step(scan("left"), G360).class_name == "left"
    assert c.stats.scans == len(UNUSABLE) + 2


def ambiguous() -> np.ndarray:
    """A scan with the obstacles of two classes: the model is unsure."""
    return np.minimum(scan("forward"), scan("left"))


def test_low_confidence_stops_or_holds(policy: OnnxPolicy) -> None:
    unsure = Controller(policy).step(ambiguous(), G360).confidence
    sure = Controller(policy).step(scan("forward_left"), G360).confidence
    assert unsure < sure
    threshold = (unsure + sure) / 2
    stop = Controller(policy, ControlConfig(min_confidence=threshold))
    hold = Controller(policy, ControlConfig(min_confidence=threshold, low_confidence="hold"))
    for c in (stop, hold):
        assert c.step(scan("forward_left"), G360).reason == ""
    d = stop.step(ambiguous(), G360)
    assert (d.linear, d.angular, d.reason, d.class_index) == (0.0, 0.0, LOW_CONFIDENCE, -1)
    d = hold.step(ambiguous(), G360)
    assert (d.linear, d.angular, d.reason) == (*expected(policy, "forward_left"), LOW_CONFIDENCE)
    assert stop.stats.low_confidence == hold.stats.low_confidence == 1
    hold.stop()  # forgets the held command
    d = hold.step(ambiguous(), G360)
    assert (d.linear, d.angular, d.reason) == (0.0, 0.0, LOW_CONFIDENCE)


def test_smoothing_is_a_majority_vote(policy: OnnxPolicy) -> None:
    c = Controller(policy, ControlConfig(smoothing=3))
    seq = ["left", "right", "right", "left", "left", "stop"]
    got = [c.step(scan(n), G360).class_name for n in seq]
    # left | left,right → right (tie: newest) | right | right | left | left
    assert got == ["left", "right", "right", "right", "left", "left"]
    c.stop()
    assert c.step(scan("stop"), G360).class_name == "stop"


def test_velocities_are_scaled_and_clamped(policy: OnnxPolicy) -> None:
    cfg = ControlConfig(linear_scale=10.0, angular_scale=-10.0)
    c = Controller(policy, cfg)
    d = c.step(scan("forward_left"), G360)
    assert (d.linear, d.angular) == (cfg.max_linear, -cfg.max_angular)
    table = velocity_table(policy.classes, policy.meta.velocities, ControlConfig(linear_scale=0.5))
    i = policy.classes.index("forward")
    assert table[i, 0] == pytest.approx(0.5 * policy.meta.velocities["forward"][0])
    assert np.isfinite(table).all()


def test_overrides_replace_model_velocities(policy: OnnxPolicy) -> None:
    c = Controller(policy, ControlConfig(velocities={"left": (0.05, 0.5)}, angular_scale=2.0))
    assert (c.step(scan("left"), G360).linear, c.step(scan("left"), G360).angular) == (0.05, 1.0)
    assert c.step(scan("right"), G360).angular == 2.0 * policy.meta.velocities["right"][1]


@pytest.mark.parametrize(
    "config",
    [
        ControlConfig(stop_distance=math.nan),
        ControlConfig(stop_half_angle=30.0),
        ControlConfig(min_confidence=1.5),
        ControlConfig(low_confidence="drift"),  # type: ignore[arg-type]
        ControlConfig(smoothing=0),
        ControlConfig(max_linear=math.inf),
        ControlConfig(linear_scale=math.nan),
        ControlConfig(velocities={"sideways": (0.1, 0.0)}),
        ControlConfig(velocities={"left": (0.1, math.nan)}),
    ],
)
def test_bad_configs_are_refused(policy: OnnxPolicy, config: ControlConfig) -> None:
    with pytest.raises(AisraError):
        Controller(policy, config)
