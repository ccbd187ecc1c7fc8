"""ros_nodes.marker_cdr and MarkerMaker's bytes against rclpy's own (de)serialisation.

Each case's expected MarkerArray is built here as rclpy message objects from the shapes, as
ros_nodes.markers' module doc describes the markers; the bytes written must read back as that
message and be as long as rclpy's serialisation of it. The frame ids, labels and point counts
vary so that the 4- and 8-byte alignments fall at every offset.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("visualization_msgs")

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from aisra.safety_geometry import SafetyShapes
from ros_nodes import marker_cdr, markers


def shapes(n_returns: int, rear: bool, label: str, blocked: bool) -> SafetyShapes:
    rng = np.random.default_rng(n_returns)
    tri = np.array([[0.0, 0.0], [0.3, -0.1], [0.3, 0.1]])
    return SafetyShapes(
        stop_sector=tri,
        stop_occupied=n_returns % 2 == 1,
        rear_sector=-tri if rear else np.zeros((0, 2)),
        rear_occupied=rear and blocked,
        footprint=rng.normal(size=(5 + n_returns, 2)),
        sweep=tri,
        sweep_command=(0.15, 0.0),
        blocked=blocked,
        returns=rng.uniform(-1.0, 1.0, size=(n_returns, 2)),
        label=label,
        reason="clearance" if blocked else "",
    )


def color(rgba: tuple[float, float, float, float]) -> ColorRGBA:
    return ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def expected(s: SafetyShapes, frame_id: str, sec: int, nanosec: int) -> MarkerArray:
    def marker(name: str, kind: int, rgba: tuple[float, float, float, float]) -> Marker:
        m = Marker(ns="aisra", id=markers.IDS[name], type=kind, color=color(rgba))
        m.header.frame_id = frame_id
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nanosec
        m.pose.orientation.w = 1.0
        m.lifetime = Duration(sec=3, nanosec=0)
        m.scale.x = markers.POINT_SIZE if kind == Marker.POINTS else markers.LINE_WIDTH
        m.scale.y = markers.POINT_SIZE
        return m

    def points(xy: np.ndarray, closed: bool) -> list[Point]:
        pts = [Point(x=float(x), y=float(y)) for x, y in xy]
        return pts + pts[:1] if closed else pts

    stop = marker(
        "stop_sector", Marker.LINE_STRIP, markers.RED if s.stop_occupied else markers.GREEN
    )
    stop.points = points(s.stop_sector, True)
    foot = marker("footprint", Marker.LINE_STRIP, markers.RED if s.blocked else markers.CYAN)
    foot.points = points(s.footprint, True)
    ret = marker("returns", Marker.POINTS, markers.ORANGE)
    ret.points = points(s.returns, False)
    if s.rear_sector.size:
        rear = marker(
            "rear_sector", Marker.LINE_STRIP, markers.RED if s.rear_occupied else markers.GREEN
        )
        rear.points = points(s.rear_sector, True)
    else:
        rear = marker("rear_sector", Marker.LINE_STRIP, markers.GREEN)
        rear.action = Marker.DELETE
    label = marker("label", Marker.TEXT_VIEW_FACING, markers.RED if s.reason else markers.WHITE)
    label.text = s.label
    label.pose.position.z = markers.TEXT_Z
    label.scale.z = markers.TEXT_HEIGHT
    return MarkerArray(markers=[stop, foot, ret, rear, label])


CASES = [
    (0, False, "forward 95%", False, "base_link"),
    (1, True, "left 60%\n+0.00 m/s +0.80 rad/s", True, "b"),
    (2, True, "", False, "base_footprint"),
    (3, False, "stop: stop_zone", True, "robot1/base_link"),
    (7, True, "x" * 41, False, "ab"),
]


@pytest.mark.parametrize(("n", "rear", "label", "blocked", "frame_id"), CASES)
def test_the_bytes_read_back_as_the_markers_and_are_as_long_as_rclpys(
    n: int, rear: bool, label: str, blocked: bool, frame_id: str
) -> None:
    s = shapes(n, rear, label, blocked)
    data = markers.MarkerMaker().array(s, frame_id, (1_700_000_000 + n, 123_456_789), 0.0)
    assert data is not None
    want = serialize_message(expected(s, frame_id, 1_700_000_000 + n, 123_456_789))
    # (read back through rclpy too: the colours are float32 on the wire)
    assert deserialize_message(data, MarkerArray) == deserialize_message(want, MarkerArray)
    assert len(data) == len(want)


def test_a_layout_rclpy_reads_otherwise_is_found(monkeypatch: pytest.MonkeyPatch) -> None:
    assert markers.encoding_problem() is None
    # one byte short at the end of every marker: the layout of another Marker definition
    monkeypatch.setattr(marker_cdr, "_AFTER_TEXT", marker_cdr._AFTER_TEXT[:-1])
    problem = markers.encoding_problem()
    assert problem is not None and "visualization_msgs/Marker" in problem


def test_an_empty_string_and_a_sequence_are_laid_out_as_cdr() -> None:
    w = marker_cdr.CdrWriter()
    w.buf.append(1)  # one byte in: the count is aligned to 4, the doubles to 8
    w.string("")
    w.points(np.array([[1.0, 2.0]]))
    body = bytes(w.buf[4:])
    assert body[:12] == b"\x01\x00\x00\x00" + b"\x01\x00\x00\x00" + b"\x00\x00\x00\x00"
    assert body[12:16] == b"\x01\x00\x00\x00"  # one point, at offset 12
    assert np.frombuffer(body[16:], "<f8").tolist() == [1.0, 2.0, 0.0]  # at offset 16


@pytest.mark.parametrize("store", ["ROS2_HUMBLE", "ROS2_JAZZY", "ROS2_KILTED"])
def test_humble_jazzy_and_kilted_read_the_bytes_as_written(store: str) -> None:
    typesys = pytest.importorskip("rosbags.typesys")
    typestore = typesys.get_typestore(getattr(typesys.Stores, store))
    s = shapes(3, True, "left 55%", True)
    data = markers.MarkerMaker().array(s, "base_link", (7, 8), 0.0)
    assert data is not None
    msg = typestore.deserialize_cdr(data, "visualization_msgs/msg/MarkerArray")
    got = {m.id: m for m in msg.markers}
    assert sorted(got) == sorted(markers.IDS.values())
    ret = got[markers.IDS["returns"]]
    assert [(p.x, p.y, p.z) for p in ret.points] == [(x, y, 0.0) for x, y in s.returns]
    assert got[markers.IDS["label"]].text == "left 55%"
    assert got[markers.IDS["label"]].mesh_use_embedded_materials is False
    assert all(m.header.frame_id == "base_link" and m.header.stamp.sec == 7 for m in msg.markers)
