"""``~/markers``: what the safety monitor looked at, as a visualization_msgs/MarkerArray for RViz.

The shapes are :func:`aisra.safety_geometry.safety_shapes`' (the simulator's snapshots draw the
same ones), in ``base_frame``, stamped with the scan's stamp. Namespace :data:`NAMESPACE`, one
marker per shape, always the same ids (:data:`IDS`), so each replaces the one sent before:

- ``stop_sector`` (LINE_STRIP, closed): red while a valid return is in it, else green;
- ``footprint`` (LINE_STRIP, closed): the clearance footprint swept along the checked command's
  arc, red when it blocked the command, else cyan;
- ``returns`` (POINTS): the current and remembered returns the sweep used, orange;
- ``rear_sector`` (LINE_STRIP, closed): as the stop sector; DELETE while the rear check is off;
- ``label`` (TEXT_VIEW_FACING above the robot): the class and its confidence, or the twist, the
  command that went out and the stage that changed it.

A message holds only the markers that changed, and all of them every :data:`REFRESH` s
(:class:`MarkerMaker`); each lives :data:`LIFETIME`, so the markers vanish when the node stops
answering scans. The message is written serialised (:mod:`ros_nodes.marker_cdr`: rclpy's
conversion of a message object costs more than the rest together), after
:func:`encoding_problem` has checked at the node's start that rclpy reads it back as written.
The node publishes at most about ``markers_rate`` messages a second (by scan stamp:
:class:`MarkerThrottle`) and only while someone subscribes.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import numpy.typing as npt

from aisra.safety_geometry import SafetyShapes
from ros_nodes.marker_cdr import CdrWriter, Color, MarkerFields, write_marker

NAMESPACE = "aisra"
IDS = {"stop_sector": 0, "footprint": 1, "returns": 2, "rear_sector": 3, "label": 4}
# visualization_msgs/Marker's constants (encoding_problem checks them against the message's)
LINE_STRIP, POINTS, TEXT_VIEW_FACING = 4, 8, 9
ADD, DELETE = 0, 2
KINDS = {
    "stop_sector": LINE_STRIP,
    "footprint": LINE_STRIP,
    "returns": POINTS,
    "rear_sector": LINE_STRIP,
    "label": TEXT_VIEW_FACING,
}
LINE_WIDTH = 0.008  # m
POINT_SIZE = 0.025  # m
TEXT_HEIGHT = 0.06  # m, of a capital letter
TEXT_Z = 0.35  # m above the base frame's origin
RED: Color = (0.95, 0.15, 0.1, 1.0)
GREEN: Color = (0.2, 0.85, 0.3, 1.0)
CYAN: Color = (0.1, 0.75, 0.95, 1.0)
ORANGE: Color = (1.0, 0.6, 0.0, 1.0)
WHITE: Color = (1.0, 1.0, 1.0, 1.0)


REFRESH = 2.0  # s by stamp: every marker again at least this often (a late RViz, a lost one)
LIFETIME = REFRESH + 1.0  # s: a marker not renewed (the node stopped) goes after this
_NO_POINTS = np.zeros((0, 2))


def _lifetime(seconds: float) -> tuple[int, int]:
    whole = math.floor(seconds)
    return int(whole), round((seconds - whole) * 1e9)


@cache
def _fields(name: str, color: Color, action: int) -> MarkerFields:
    """The fields of marker ``name``."""
    kind = KINDS[name]
    width = POINT_SIZE if kind == POINTS else LINE_WIDTH
    text = kind == TEXT_VIEW_FACING
    return MarkerFields(
        ns=NAMESPACE,
        id=IDS[name],
        type=kind,
        action=action,
        z=TEXT_Z if text else 0.0,
        scale=(width, POINT_SIZE, TEXT_HEIGHT if text else 0.0),
        color=color,
        lifetime=_lifetime(LIFETIME),
    )


def _closed(xy: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    return np.concatenate([xy, xy[:1]])


class MarkerMaker:
    """The MarkerArray of each scan's shapes, holding only what changed since the last one, as
    the serialised message (:mod:`ros_nodes.marker_cdr`) the node publishes.

    RViz keeps a marker until a message replaces it (same ``ns`` and ``id``) or its lifetime
    (:data:`LIFETIME`) ends, so a marker equal to the one last sent (the same points, colour and
    text) is left out, except that all are sent again every :data:`REFRESH` seconds of scan
    stamps (and on the first scan, and after :meth:`reset`); when nothing changed there is no
    message at all (None). Each message is one more DDS publish for the node, the larger part
    of the markers' cost (aisra-bench).
    """

    def __init__(self) -> None:
        self._sent: dict[str, object] = {}
        self._refreshed: float | None = None

    def reset(self) -> None:
        """Send everything with the next message."""
        self._sent.clear()
        self._refreshed = None

    def array(
        self, shapes: SafetyShapes, frame_id: str, stamp: tuple[int, int], seconds: float
    ) -> bytes | None:
        """The serialised MarkerArray of one scan's shapes that changed (see the class doc;
        None: none did); ``stamp``: the scan's (sec, nanosec), ``seconds`` the same in s."""
        last = self._refreshed
        if last is None or not 0.0 <= seconds - last < REFRESH:
            self._refreshed = seconds
            self._sent.clear()
        sent = self._sent
        out: list[tuple[MarkerFields, npt.NDArray[np.float64], str]] = []

        def add(
            name: str, key: object, color: Color, points: npt.NDArray[np.float64], text: str = ""
        ) -> None:
            if sent.get(name) != key:
                sent[name] = key
                outline = KINDS[name] == LINE_STRIP
                # a sector without points (the rear check off) is deleted
                action = DELETE if outline and not len(points) else ADD
                points = _closed(points) if outline and action == ADD else points
                out.append((_fields(name, color, action), points, text))

        stop, occupied = shapes.stop_sector, shapes.stop_occupied
        add("stop_sector", (stop.tobytes(), occupied), RED if occupied else GREEN, stop)
        foot, blocked = shapes.footprint, shapes.blocked
        add("footprint", (foot.tobytes(), blocked), RED if blocked else CYAN, foot)
        returns = shapes.returns
        add("returns", returns.tobytes(), ORANGE, returns)
        rear, occupied = shapes.rear_sector, shapes.rear_occupied
        add("rear_sector", (rear.tobytes(), occupied), RED if occupied else GREEN, rear)
        reason = bool(shapes.reason)
        add("label", (shapes.label, reason), RED if reason else WHITE, _NO_POINTS, shapes.label)
        if not out:
            return None
        w = CdrWriter()
        w.u32(len(out))
        for fields, points, text in out:
            write_marker(w, fields, frame_id, stamp, points, text)
        return bytes(w.buf)


def encoding_problem() -> str | None:
    """Why rclpy would not read ``~/markers`` as :class:`MarkerMaker` writes them (this ROS
    distribution's ``visualization_msgs/Marker`` is not the one :mod:`ros_nodes.marker_cdr`
    lays out), or None: a sample is written, read back and compared field by field."""
    from rclpy.serialization import deserialize_message, serialize_message
    from visualization_msgs.msg import Marker, MarkerArray

    kinds = {LINE_STRIP: Marker.LINE_STRIP, POINTS: Marker.POINTS}
    kinds |= {TEXT_VIEW_FACING: Marker.TEXT_VIEW_FACING, ADD: Marker.ADD, DELETE: Marker.DELETE}
    if any(ours != theirs for ours, theirs in kinds.items()):
        return "visualization_msgs/Marker's type and action constants are not the ones written"
    square = np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 0.5]])
    shapes = SafetyShapes(
        stop_sector=square,
        stop_occupied=True,
        rear_sector=-square,
        rear_occupied=False,
        footprint=square * 2.0,
        sweep=square,
        sweep_command=(0.1, 0.0),
        blocked=False,
        returns=square + 1.0,
        label="forward 95%",
        reason="",
    )
    data = MarkerMaker().array(shapes, "base_link", (12, 345), 0.0)
    assert data is not None
    why = "visualization_msgs/Marker is not laid out as in Humble, Jazzy and Kilted"
    try:
        msg = deserialize_message(data, MarkerArray)
    except Exception as e:  # rclpy raises what the rmw layer does
        return f"{why}: rclpy cannot read the markers written ({e})"
    expected = {"stop_sector": square, "footprint": square * 2.0, "rear_sector": -square}
    markers = {m.id: m for m in msg.markers}
    for name, ident in IDS.items():
        m = markers.get(ident)
        if m is None:
            return f"{why}: marker {name} did not read back"
        xy = np.array([(p.x, p.y) for p in m.points]).reshape(-1, 2)
        if name == "returns":
            want = shapes.returns
        else:
            want = _closed(expected[name]) if name in expected else _NO_POINTS
        if (
            m.header.frame_id != "base_link"
            or (m.header.stamp.sec, m.header.stamp.nanosec) != (12, 345)
            or m.ns != NAMESPACE
            or m.type != KINDS[name]
            or xy.shape != want.shape
            or not np.allclose(xy, want)
        ):
            return f"{why}: marker {name} read back otherwise than written"
    if markers[IDS["label"]].text != shapes.label or len(serialize_message(msg)) != len(data):
        return f"{why}: the label, or the message's length, read back otherwise than written"
    return None


# A scan this share of a period after the last one drawn is drawn: a laser at markers_rate
# whose stamps jitter (a 5 Hz LDS-01's do by a few ms) gets every scan drawn, not every other.
PERIOD_SLACK = 0.9


class MarkerThrottle:
    """About ``rate_hz`` marker messages a second at most (:data:`PERIOD_SLACK`), by the scans'
    stamps (the node's clock whatever it is: a bag's, a simulator's); a stamp that goes back
    starts afresh."""

    def __init__(self) -> None:
        self._last: float | None = None

    def due(self, stamp: float, rate_hz: float) -> bool:
        """Whether the scan stamped ``stamp`` (s) gets markers; if so it counts as sent."""
        if rate_hz <= 0.0:
            return False
        last = self._last
        if last is not None and 0.0 <= stamp - last < PERIOD_SLACK / rate_hz:
            return False
        self._last = stamp
        return True

    def reset(self) -> None:
        self._last = None


__all__ = [
    "IDS",
    "LIFETIME",
    "NAMESPACE",
    "REFRESH",
    "MarkerMaker",
    "MarkerThrottle",
    "encoding_problem",
]
