"""aisra.safety_geometry: the shapes the markers and the simulator's snapshots draw.

Hand-worked on the committed fixture model, as tests/aisra/test_clearance.py: ``forward``'s
scene (obstacle at 20°, 0.8 m) gives ``forward`` = (0.15 m/s, 0). One return at 45°, 0.15 m is
the point (0.106, 0.106): outside the stop sector, inside the 0.125 m disc swept 0.10 m ahead,
so the sweep blocks. One return at 0°, 0.15 m is inside the stop sector (0.20 m): the stop zone
stops the robot before the sweep.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest

from aisra.control import Controller, Decision
from aisra.policy import OnnxPolicy
from aisra.safety_geometry import (
    CONFIDENCE_STEP,
    SafetyShapes,
    decision_label,
    safety_shapes,
    sector_polygon,
    swept_footprint,
)
from aisra.settings import Settings
from harness.synthetic import canonical_geometry, forward_scene

G360 = canonical_geometry(360)
SWEEP = Settings(
    clearance_distance=0.10, clearance_half_width=0.125, clearance_memory=0.0, clearance_turn=0.0
)


def inside(points: npt.NDArray[np.float64], polygon: npt.NDArray[np.float64]) -> list[bool]:
    """Ray casting: whether each point lies inside the closed ``polygon``."""
    out = []
    x0, y0 = polygon[:, 0], polygon[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    for px, py in points:
        crosses = (y0 > py) != (y1 > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            xs = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
        out.append(bool(np.count_nonzero(crosses & (px < xs)) % 2))
    return out


def step(policy: OnnxPolicy, ranges: npt.NDArray[np.float32], settings: Settings = SWEEP):
    c = Controller(policy, settings)
    d = c.step(ranges, G360)
    return d, safety_shapes(c, d)


def test_the_stop_sector_is_the_wedge_of_the_settings() -> None:
    p = sector_polygon(0.2, 0.0, math.radians(30.0))
    assert p[0].tolist() == [0.0, 0.0]
    r = np.hypot(p[1:, 0], p[1:, 1])
    a = np.arctan2(p[1:, 1], p[1:, 0])
    np.testing.assert_allclose(r, 0.2)
    assert a.min() == pytest.approx(-math.radians(30.0))
    assert a.max() == pytest.approx(math.radians(30.0))
    assert np.all(np.diff(a) > 0)  # counter-clockwise
    rear = sector_polygon(0.3, math.pi, 0.5)
    off = np.abs(
        np.mod(np.arctan2(rear[1:, 1], rear[1:, 0]) - math.pi + math.pi, 2 * math.pi) - math.pi
    )
    assert off.max() == pytest.approx(0.5)


def test_a_return_in_the_stop_sector_marks_it_and_nothing_is_swept(policy: OnnxPolicy) -> None:
    d, shapes = step(policy, forward_scene(b0=0.15))
    assert d.reason == "stop_zone" and d.linear == 0.0
    assert shapes.stop_occupied and not shapes.blocked
    assert inside(np.array([[0.15, 0.0]]), shapes.stop_sector) == [True]
    assert shapes.sweep.shape == (0, 2)  # the stop zone ended the monitor before the sweep
    assert shapes.sweep_command[0] == 0.0
    # the standing robot's disc
    np.testing.assert_allclose(np.hypot(*shapes.footprint.T), SWEEP.clearance_half_width)


def test_the_sweep_that_blocked_holds_the_return_that_blocked_it(policy: OnnxPolicy) -> None:
    d, shapes = step(policy, forward_scene(b45=0.15))
    assert d.reason == "clearance" and d.linear == 0.0
    assert shapes.blocked and not shapes.stop_occupied
    assert shapes.sweep_command == (pytest.approx(0.15), 0.0)
    point = np.array([0.15 * math.cos(math.pi / 4), 0.15 * math.sin(math.pi / 4)])
    # the return the sweep used, in the base frame, is inside the swept outline
    assert np.min(np.hypot(*(shapes.returns - point).T)) < 1e-6
    assert inside(point[None, :], shapes.footprint) == [True]
    assert inside(point[None, :], shapes.stop_sector) == [False]
    # the disc centres go straight ahead, to the swept distance
    assert np.allclose(shapes.sweep[:, 1], 0.0)
    assert shapes.sweep[-1, 0] == pytest.approx(SWEEP.clearance_distance)
    # the outline of a straight sweep is the stadium around it
    xs, ys = shapes.footprint.T
    assert xs.min() == pytest.approx(-0.125, abs=1e-3) and xs.max() == pytest.approx(0.225)
    assert ys.min() == pytest.approx(-0.125) and ys.max() == pytest.approx(0.125)


def test_a_clear_sweep_is_not_blocked(policy: OnnxPolicy) -> None:
    d, shapes = step(policy, forward_scene(b120=0.15))  # behind the robot's side
    assert d.reason == "" and d.linear == pytest.approx(0.15)
    assert not shapes.blocked and len(shapes.returns) == 1
    assert inside(shapes.returns, shapes.footprint) == [False]  # 0.15 m away, not approached


def test_an_arc_outline_keeps_the_half_width_from_the_arc() -> None:
    v, w, dist, hw = 0.2, 1.5, 0.3, 0.1
    outline = swept_footprint(v, w, dist, hw)
    t = np.linspace(0.0, dist / v, 2001)
    cx, cy = (w and v / w * np.sin(w * t)), v / w * (1.0 - np.cos(w * t))
    d = np.hypot(outline[:, None, 0] - cx[None, :], outline[:, None, 1] - cy[None, :]).min(axis=1)
    np.testing.assert_allclose(d, hw, atol=1e-4)
    # it bends the way the robot turns (left, counter-clockwise)
    assert outline[:, 1].mean() > 0.0


def test_the_rear_sector_marks_a_return_behind(policy: OnnxPolicy) -> None:
    _, shapes = step(policy, forward_scene(b180=0.15))
    assert shapes.rear_occupied and not shapes.stop_occupied
    assert inside(np.array([[-0.15, 0.0]]), shapes.rear_sector) == [True]
    _, off = step(policy, forward_scene(b180=0.15), SWEEP.with_values({"rear_stop_distance": 0.0}))
    assert off.rear_sector.shape == (0, 2) and not off.rear_occupied


def test_the_label_names_the_class_confidence_command_and_reason(policy: OnnxPolicy) -> None:
    d, shapes = step(policy, forward_scene(b45=0.15))
    first, second = shapes.label.split("\n")
    step_ = round(d.confidence / CONFIDENCE_STEP) * CONFIDENCE_STEP
    assert first == f"forward {step_:.0%}"
    assert second == "+0.00 m/s +0.00 rad/s [clearance]"
    c = Controller(policy, SWEEP)
    teleop = c.step(forward_scene(), G360, command=(0.1, 0.5))
    assert decision_label(teleop).startswith("teleop (model: forward")
    assert decision_label(c.stop()).startswith("stopped")


@pytest.mark.parametrize(
    ("confidence", "shown"), [(0.93, "95%"), (0.97, "95%"), (0.98, "100%"), (0.51, "50%")]
)
def test_the_label_shows_the_confidence_in_steps(confidence: float, shown: str) -> None:
    # a label that changes only when the confidence moves a step is resent less often
    probabilities = np.array([confidence, 1.0 - confidence], dtype=np.float32)
    d = Decision(0.15, 0.0, 0, "forward", probabilities, "", math.inf)
    assert decision_label(d).split("\n")[0] == f"forward {shown}"


def test_moved_shapes_are_rotated_then_translated(policy: OnnxPolicy) -> None:
    _, shapes = step(policy, forward_scene(b45=0.15))
    moved: SafetyShapes = shapes.moved(1.0, 2.0, math.pi / 2)
    np.testing.assert_allclose(moved.stop_sector[0], [1.0, 2.0])
    # straight ahead of a robot facing +y is +y
    np.testing.assert_allclose(moved.sweep[-1], [1.0, 2.0 + SWEEP.clearance_distance], atol=1e-12)
    np.testing.assert_allclose(
        moved.returns[0], [1.0 - 0.15 / math.sqrt(2), 2.0 + 0.15 / math.sqrt(2)], atol=1e-6
    )
    assert moved.label == shapes.label and moved.blocked == shapes.blocked


def test_an_unusable_scan_has_only_the_sectors(policy: OnnxPolicy) -> None:
    c = Controller(policy, SWEEP)
    c.step(forward_scene(b45=0.15), G360)
    bad = np.zeros(360, dtype=np.float32)  # every return invalid
    d = c.step(bad, G360)
    shapes = safety_shapes(c, d)
    assert d.reason == "unusable_scan"
    assert shapes.returns.shape == (0, 2) and shapes.sweep.shape == (0, 2)
    assert not (shapes.blocked or shapes.stop_occupied or shapes.rear_occupied)
    assert shapes.label.startswith("unusable_scan")
