"""The clearance sweep in the node over real DDS (aisra.clearance), set live from this process.

The node runs the committed fixture model (``tests/fixtures/sector_model``): on ``forward``'s
scene it predicts ``forward`` (0.15 m/s, 0 rad/s) whatever one beam at 45° (between the class
sectors) shows. A return there at 0.15 m, the point (0.106, 0.106), is outside the stop sector
(±30°) but inside the 0.125 m disc swept 0.10 m ahead: with ``clearance_distance`` 0.1 forward
motion stops (reason ``clearance``; memory and turning set to 0); with ``clearance_memory`` 1.0
the next scan, in which the beam returns nothing, still stops (the robot stood in between); with
``clearance_turn`` 1.0 the robot turns right, away from it. ``turn_hold`` (aisra.control), also
set live: ``left``'s scene gives (0, +1) rad/s, ``right``'s (0, −1).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from aisra.clearance import CLEARANCE

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from harness.client import Reply, ScanClient  # noqa: E402
from harness.process import NodeProcess  # noqa: E402
from harness.synthetic import canonical_geometry, class_ranges  # noqa: E402

G360 = canonical_geometry(360)
TIMEOUT = 10.0


@pytest.fixture(scope="module")
def node(sector_node: NodeProcess) -> NodeProcess:
    return sector_node


def scene(beam45: float | None = None) -> np.ndarray:
    r = class_ranges("forward", G360, np.random.default_rng(5))
    if beam45 is not None:
        r[45] = beam45
    return r


def drive(client: ScanClient, ranges: np.ndarray) -> Reply:
    reply = client.request(ranges, G360, timeout=TIMEOUT)
    assert reply.prediction is not None
    return reply


def said(reply: Reply) -> tuple[str, str]:
    """The prediction's class and reason."""
    assert reply.prediction is not None
    return reply.prediction.class_name, reply.prediction.reason


def set_ok(client: ScanClient, values: dict[str, Any]) -> None:
    assert client.set_parameters(values) == [(True, "")] * len(values)


def test_the_sweep_stops_turns_and_remembers(client: ScanClient) -> None:
    assert client.get_parameters(["clearance_distance"]) == {"clearance_distance": 0.0}
    off = drive(client, scene(0.15))
    assert said(off) == ("forward", "")
    assert off.command.linear == pytest.approx(0.15)
    try:
        set_ok(client, {"clearance_distance": 0.1, "clearance_memory": 0.0, "clearance_turn": 0.0})
        on = drive(client, scene(0.15))
        assert said(on) == ("forward", CLEARANCE)
        assert (on.command.linear, on.command.angular) == pytest.approx((0.0, 0.0))
        assert drive(client, scene(0.0)).command.linear == pytest.approx(0.15)  # no memory
        set_ok(client, {"clearance_memory": 1.0})
        assert said(drive(client, scene(0.15))) == ("forward", CLEARANCE)
        remembered = drive(client, scene(0.0))  # invalid now, seen a moment ago
        assert said(remembered) == ("forward", CLEARANCE)
        assert (remembered.command.linear, remembered.command.angular) == pytest.approx((0, 0))
        set_ok(client, {"clearance_turn": 1.0, "clearance_memory": 0.0})
        turn = drive(client, scene(0.15))
        assert (turn.command.linear, turn.command.angular) == pytest.approx((0.0, -1.0))
    finally:
        set_ok(client, {"clearance_distance": 0.0, "clearance_turn": 1.0, "clearance_memory": 0.4})
    assert drive(client, scene(0.15)).command.linear == pytest.approx(0.15)


def test_bad_clearance_values_are_refused(client: ScanClient) -> None:
    ((ok, _),) = client.set_parameters({"clearance_memory": 5.0})  # beyond the declared range
    assert not ok
    assert client.get_parameters(["clearance_memory"]) == {"clearance_memory": 0.4}


def test_turn_hold_keeps_a_turn_on_the_spot(client: ScanClient) -> None:
    """``turn_hold`` set live: the model's left turn right after its right turn goes out as a
    right turn (reason ``turn_hold``, counted in /diagnostics); 0 again: as predicted."""
    left, right = (class_ranges(k, G360, np.random.default_rng(5)) for k in ("left", "right"))
    assert client.get_parameters(["turn_hold"]) == {"turn_hold": 0}
    drive(client, left)
    assert drive(client, right).command.angular == pytest.approx(-1.0)
    try:
        set_ok(client, {"turn_hold": 3})  # the right turn that just went out counts
        held = drive(client, left)
        assert said(held) == ("left", "turn_hold")
        assert (held.command.linear, held.command.angular) == pytest.approx((0.0, -1.0))
        client.diagnostics.clear()
        diag = client.wait_for(lambda: client.diagnostics[-1] if client.diagnostics else None, 5)
        assert int(diag["turn_hold_events"]) >= 1
    finally:
        set_ok(client, {"turn_hold": 0})
    drive(client, left)
    assert drive(client, right).command.angular == pytest.approx(-1.0)
