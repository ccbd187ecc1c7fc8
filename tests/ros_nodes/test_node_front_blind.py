"""The front-blind setting in the node over real DDS: a scan whose stop sector is all invalid.

The node runs the committed hand-weighted fixture model (``tests/fixtures/sector_model``): on
``forward_left``'s scene it predicts ``forward_left``, model.json's (0.10 m/s, 0.8 rad/s),
whatever the front shows. With every return within ±30° of ahead 0.0 (invalid) the stop zone
sees nothing: ``free`` drives forward, ``stop`` stops forward motion, ``slow`` scales it, each set
live from this process and acting on the next scan.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from aisra.front_blind import FRONT_BLIND

pytest.importorskip("rclpy")
pytestmark = pytest.mark.ros

from harness.client import Reply, ScanClient  # noqa: E402
from harness.process import NodeProcess  # noqa: E402
from harness.synthetic import canonical_geometry, class_ranges  # noqa: E402

G360 = canonical_geometry(360)
FRONT = np.r_[330:360, 0:31]  # the 61 beams within ±30° of ahead
TIMEOUT = 10.0


@pytest.fixture(scope="module")
def node(sector_node: NodeProcess) -> NodeProcess:
    return sector_node


def blind(invalid: int = 61) -> np.ndarray:
    r = class_ranges("forward_left", G360, np.random.default_rng(4))
    r[FRONT[:invalid]] = 0.0
    return r


def drive(client: ScanClient, ranges: np.ndarray) -> Reply:
    reply = client.request(ranges, G360, timeout=TIMEOUT)
    assert reply.prediction is not None
    return reply


def set_ok(client: ScanClient, values: dict[str, Any]) -> None:
    assert client.set_parameters(values) == [(True, "")] * len(values)


def test_free_drives_forward_stop_stops_slow_scales(client: ScanClient) -> None:
    assert client.get_parameters(["front_blind"]) == {"front_blind": "free"}
    free = drive(client, blind())
    assert (free.prediction.class_name, free.prediction.reason) == ("forward_left", "")
    assert (free.command.linear, free.command.angular) == pytest.approx((0.10, 0.8))
    try:
        set_ok(client, {"front_blind": "stop"})
        stop = drive(client, blind())
        assert (stop.prediction.class_name, stop.prediction.reason) == ("forward_left", FRONT_BLIND)
        assert (stop.command.linear, stop.command.angular) == pytest.approx((0.0, 0.8))
        # 48 of 61 invalid is below the default share 0.8: not blind
        assert drive(client, blind(48)).command.linear == pytest.approx(0.10)
        set_ok(client, {"front_blind": "slow", "front_blind_scale": 0.3})
        slow = drive(client, blind())
        assert slow.prediction.reason == FRONT_BLIND
        assert (slow.command.linear, slow.command.angular) == pytest.approx((0.03, 0.8))
        set_ok(client, {"front_blind_scans": 2})
        first, second = drive(client, blind(0)), drive(client, blind())
        assert (first.command.linear, second.command.linear) == pytest.approx((0.10, 0.10))
        assert drive(client, blind()).command.linear == pytest.approx(0.03)  # second in a row
    finally:
        set_ok(
            client,
            {
                "front_blind": "free",
                "front_blind_scale": 0.5,
                "front_blind_scans": 1,
            },
        )
    assert drive(client, blind()).command.linear == pytest.approx(0.10)


def test_bad_front_blind_values_are_refused(client: ScanClient) -> None:
    values: dict[str, Any] = {"front_blind": "brake", "front_blind_share": 0.0}
    before = client.get_parameters(list(values))
    for (name, _), (ok, reason) in zip(values.items(), client.set_parameters(values), strict=True):
        assert not ok and name in reason, (name, reason)
    assert client.get_parameters(list(values)) == before
    # out of the declared range: refused by rclpy
    ((ok, _),) = client.set_parameters({"front_blind_scale": 1.5})
    assert not ok
