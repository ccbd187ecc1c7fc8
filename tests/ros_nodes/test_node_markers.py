"""``~/markers`` over real DDS: frame, geometry and throttle of the RViz markers.

The node runs the committed fixture model with the shipped parameters (clearance sweep 0.10 m;
half-width 0.125 m, memory and turning off here). Hand-made scans, as
tests/ros_nodes/test_node_clearance.py: ``forward``'s scene gives ``forward`` (0.15 m/s, 0);
one return at 0°, 0.15 m lies in the stop sector (0.20 m within ±30°), so the stop zone stops
the robot and nothing is swept; one at 45°, 0.15 m, the point (0.106, 0.106), lies outside it
but inside the footprint swept 0.10 m ahead, so the sweep blocks. The expected shapes are
worked out here from the settings, not taken from the node's code.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("visualization_msgs")
pytestmark = pytest.mark.ros

from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from aisra.stamps import stamp_to_ns  # noqa: E402
from harness.client import ScanClient  # noqa: E402
from harness.process import NodeProcess  # noqa: E402
from harness.synthetic import canonical_geometry, forward_scene  # noqa: E402
from ros_nodes.interface import NODE_NAME  # noqa: E402

SECTOR_MODEL = Path(__file__).resolve().parents[1] / "fixtures" / "sector_model"
G360 = canonical_geometry(360)
TIMEOUT = 10.0
STOP_DISTANCE, HALF = 0.20, math.radians(30.0)
TRAVEL, HALF_WIDTH = 0.10, 0.125
T0 = 1_000_000_000_000  # ns: the scans' stamps, chosen here


@pytest.fixture(scope="module")
def node(config_yaml: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[NodeProcess]:
    params = {
        "model_dir": SECTOR_MODEL,
        "scan_timeout": 60.0,
        "clearance_half_width": HALF_WIDTH,
        "clearance_memory": 0.0,
        "clearance_turn": 0.0,
        "turn_hold": 0,
    }
    with NodeProcess(
        params_file=config_yaml, params=params, log_dir=tmp_path_factory.mktemp("ros-log")
    ) as n:
        yield n


class Markers:
    """The node's ~/markers, by stamp (ns)."""

    def __init__(self, client: ScanClient) -> None:
        self.client = client
        self.by_stamp: dict[int, MarkerArray] = {}
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.sub = client.node.create_subscription(
            MarkerArray, f"/{NODE_NAME}/markers", self._on, reliable
        )

    def _on(self, msg: MarkerArray) -> None:
        self.by_stamp[stamp_to_ns(msg.markers[0].header.stamp)] = msg

    def wait_connected(self) -> None:
        self.client.wait_for(
            lambda: True if self.sub.get_publisher_count() > 0 else None, TIMEOUT, "~/markers"
        )

    def of(self, stamp_ns: int) -> dict[str, Marker]:
        msg = self.client.wait_for(
            lambda: self.by_stamp.get(stamp_ns), TIMEOUT, f"the markers of scan {stamp_ns}"
        )
        names = {i: name for name, i in IDS.items()}
        return {names[m.id]: m for m in msg.markers}


IDS = {"stop_sector": 0, "footprint": 1, "returns": 2, "rear_sector": 3, "label": 4}


@pytest.fixture(scope="module")
def markers(client: ScanClient) -> Markers:
    m = Markers(client)
    m.wait_connected()
    return m


def xy(marker: Marker) -> np.ndarray:
    return np.array([(p.x, p.y) for p in marker.points])


def red(marker: Marker) -> bool:
    return marker.color.r > 0.5 and marker.color.g < 0.5


def test_every_marker_is_in_the_base_frame_with_the_scans_stamp(
    client: ScanClient, markers: Markers
) -> None:
    stamp = T0
    client.request(forward_scene(), G360, stamp_ns=stamp, timeout=TIMEOUT)
    got = client.wait_for(lambda: markers.by_stamp.get(stamp), TIMEOUT, "the markers")
    assert {m.id for m in got.markers} == set(IDS.values())
    for m in got.markers:
        assert m.header.frame_id == "base_link"
        assert stamp_to_ns(m.header.stamp) == stamp
        assert m.ns == "aisra"
        assert m.pose.orientation.w == 1.0


def test_the_stop_sector_matches_the_stop_zone_and_nothing_is_swept(
    client: ScanClient, markers: Markers
) -> None:
    stamp = T0 + 1_000_000_000
    reply = client.request(forward_scene(b0=0.15), G360, stamp_ns=stamp, timeout=TIMEOUT)
    assert reply.prediction is not None and reply.prediction.reason == "stop_zone"
    got = markers.of(stamp)
    sector = got["stop_sector"]
    assert sector.type == Marker.LINE_STRIP and red(sector)
    p = xy(sector)
    assert p[0].tolist() == [0.0, 0.0] and p[-1].tolist() == [0.0, 0.0]  # closed at the origin
    arc = p[1:-1]
    np.testing.assert_allclose(np.hypot(arc[:, 0], arc[:, 1]), STOP_DISTANCE, atol=1e-9)
    bearings = np.arctan2(arc[:, 1], arc[:, 0])
    assert bearings.min() == pytest.approx(-HALF) and bearings.max() == pytest.approx(HALF)
    # nothing swept: the disc where the robot stands, not red
    foot = xy(got["footprint"])
    np.testing.assert_allclose(np.hypot(foot[:, 0], foot[:, 1]), HALF_WIDTH, atol=1e-9)
    assert not red(got["footprint"])
    assert "stop_zone" in got["label"].text
    assert got["label"].type == Marker.TEXT_VIEW_FACING


def test_the_sweep_that_blocks_is_red_and_holds_the_return(
    client: ScanClient, markers: Markers
) -> None:
    stamp = T0 + 2_000_000_000
    reply = client.request(forward_scene(b45=0.15), G360, stamp_ns=stamp, timeout=TIMEOUT)
    assert reply.prediction is not None and reply.prediction.reason == "clearance"
    got = markers.of(stamp)
    assert not red(got["stop_sector"])  # the return is outside it
    foot = got["footprint"]
    assert red(foot)
    outline = xy(foot)
    # the stadium of a disc swept straight ahead: x from -hw to travel + hw, |y| <= hw, and every
    # vertex half a width from the segment the centre travels
    assert outline[:, 0].min() == pytest.approx(-HALF_WIDTH, abs=2e-3)
    assert outline[:, 0].max() == pytest.approx(TRAVEL + HALF_WIDTH, abs=1e-9)
    nearest_x = np.clip(outline[:, 0], 0.0, TRAVEL)
    d = np.hypot(outline[:, 0] - nearest_x, outline[:, 1])
    np.testing.assert_allclose(d, HALF_WIDTH, atol=1e-9)
    point = (0.15 * math.cos(math.pi / 4), 0.15 * math.sin(math.pi / 4))
    returns = xy(got["returns"])
    assert got["returns"].type == Marker.POINTS
    assert np.hypot(*(returns - point).T).min() < 1e-6
    label = got["label"].text
    assert label.startswith("forward ") and "[clearance]" in label


def test_the_rear_sector_is_drawn_behind(client: ScanClient, markers: Markers) -> None:
    stamp = T0 + 3_000_000_000
    client.request(forward_scene(b180=0.15), G360, stamp_ns=stamp, timeout=TIMEOUT)
    rear = markers.of(stamp)["rear_sector"]
    assert rear.action == Marker.ADD and red(rear)
    arc = xy(rear)[1:-1]
    assert arc[:, 0].max() < 0.0  # all behind the robot
    np.testing.assert_allclose(np.hypot(arc[:, 0], arc[:, 1]), 0.20, atol=1e-9)


def test_markers_are_throttled_to_the_rate_by_scan_stamp(
    client: ScanClient, markers: Markers
) -> None:
    start = T0 + 10_000_000_000
    stamps = [start + k * 50_000_000 for k in range(9)]  # 20 Hz for 0.4 s
    for k, s in enumerate(stamps):  # a return beside the robot that moves: new markers each
        client.request(forward_scene(b120=0.15 + 0.01 * k), G360, stamp_ns=s, timeout=TIMEOUT)
    markers.of(stamps[-1])  # 0.4 s after the first: due; the earlier ones came before it
    got = sorted(s for s in markers.by_stamp if s >= start)
    assert got == [stamps[0], stamps[4], stamps[8]]  # at most 5 Hz


def test_a_rate_of_zero_turns_them_off_live(client: ScanClient, markers: Markers) -> None:
    start = T0 + 20_000_000_000
    assert client.set_parameters({"markers_rate": 0.0}) == [(True, "")]
    for k in range(3):
        client.request(forward_scene(), G360, stamp_ns=start + k * 1_000_000_000, timeout=TIMEOUT)
    assert client.set_parameters({"markers_rate": 5.0}) == [(True, "")]
    last = start + 3_000_000_000
    client.request(forward_scene(), G360, stamp_ns=last, timeout=TIMEOUT)
    markers.of(last)
    assert sorted(s for s in markers.by_stamp if s >= start) == [last]


def test_the_throttle_keeps_a_laser_at_the_rate_and_thins_a_faster_one() -> None:
    from ros_nodes.markers import MarkerThrottle

    t = MarkerThrottle()
    jittered = [0.0, 0.199, 0.401, 0.598, 0.8]  # a 5 Hz laser's stamps, a few ms off
    assert [t.due(s, 5.0) for s in jittered] == [True] * 5
    t.reset()
    assert [t.due(k * 0.05, 5.0) for k in range(9)] == [k % 4 == 0 for k in range(9)]
    assert t.due(0.1, 5.0)  # a stamp that goes back (a bag replayed) starts afresh
    assert not any(MarkerThrottle().due(k * 1.0, 0.0) for k in range(3))  # 0: off


def test_a_message_holds_what_changed_and_everything_every_refresh() -> None:
    from rclpy.serialization import deserialize_message

    from aisra.control import Controller
    from aisra.policy import OnnxPolicy
    from aisra.safety_geometry import safety_shapes
    from aisra.settings import Settings
    from ros_nodes.markers import REFRESH, MarkerMaker

    c = Controller(OnnxPolicy(SECTOR_MODEL), Settings(clearance_memory=0.0))
    maker = MarkerMaker()

    def ids(ranges: np.ndarray, seconds: float) -> set[int]:
        shapes = safety_shapes(c, c.step(ranges, G360))
        data = maker.array(shapes, "base_link", (0, 0), seconds)
        if data is None:
            return set()
        msg = deserialize_message(data, MarkerArray)
        assert all(m.header.frame_id == "base_link" for m in msg.markers)
        return {m.id for m in msg.markers}

    assert ids(forward_scene(), 0.0) == set(IDS.values())  # the first: all of them
    assert ids(forward_scene(), 0.2) == set()  # nothing changed: no message
    # the stop zone: its sector red, nothing swept, one return near the robot
    changed = ids(forward_scene(b0=0.15), 0.4)
    assert changed == {IDS["stop_sector"], IDS["footprint"], IDS["returns"], IDS["label"]}
    assert ids(forward_scene(b0=0.15), 0.6) == set()
    assert ids(forward_scene(b0=0.16), 0.8) == {IDS["returns"]}  # the return moved
    assert ids(forward_scene(b0=0.15), REFRESH) == set(IDS.values())  # the refresh
    maker.reset()
    assert ids(forward_scene(b0=0.15), REFRESH + 0.2) == set(IDS.values())
