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
(:class:`MarkerMaker`: rclpy's cost is per marker and per point); each lives :data:`LIFETIME`,
so the markers vanish when the node stops answering scans. The node publishes at most about
``markers_rate`` messages a second (by scan stamp: :class:`MarkerThrottle`) and only while
someone subscribes.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from aisra.safety_geometry import SafetyShapes

NAMESPACE = "aisra"
IDS = {"stop_sector": 0, "footprint": 1, "returns": 2, "rear_sector": 3, "label": 4}
LINE_WIDTH = 0.008  # m
POINT_SIZE = 0.025  # m
TEXT_HEIGHT = 0.06  # m, of a capital letter
TEXT_Z = 0.35  # m above the base frame's origin
RED = ColorRGBA(r=0.95, g=0.15, b=0.1, a=1.0)
GREEN = ColorRGBA(r=0.2, g=0.85, b=0.3, a=1.0)
CYAN = ColorRGBA(r=0.1, g=0.75, b=0.95, a=1.0)
ORANGE = ColorRGBA(r=1.0, g=0.6, b=0.0, a=1.0)
WHITE = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)


REFRESH = 2.0  # s by stamp: every marker again at least this often (a late RViz, a lost one)
LIFETIME = REFRESH + 1.0  # s: a marker not renewed (the node stopped) goes after this
CACHED_OUTLINES = 128  # point lists kept (sectors, and the footprint of each command)


def _duration(seconds: float) -> Duration:
    whole = math.floor(seconds)
    return Duration(sec=int(whole), nanosec=round((seconds - whole) * 1e9))


class MarkerMaker:
    """The MarkerArray of each scan's shapes, holding only what changed since the last one.

    RViz keeps a marker until a message replaces it (same ``ns`` and ``id``) or its lifetime
    (:data:`LIFETIME`) ends, so a marker equal to the one last sent (the same points, colour and
    text) is left out, except that all are sent again every :data:`REFRESH` seconds of scan
    stamps (and on the first scan, and after :meth:`reset`); when nothing changed there is no
    message at all (None). Each message is one more DDS publish for the node, the larger part
    of the markers' cost (aisra-bench); building and serialising one costs tens of µs a marker
    in rclpy, most of it per marker and per point: the markers are made once and reused, and
    the point lists of the cached polygons (:mod:`aisra.safety_geometry`) too.
    """

    def __init__(self) -> None:
        life = _duration(LIFETIME)
        self._markers: dict[str, Marker] = {}
        for name, kind in (
            ("stop_sector", Marker.LINE_STRIP),
            ("footprint", Marker.LINE_STRIP),
            ("returns", Marker.POINTS),
            ("rear_sector", Marker.LINE_STRIP),
            ("label", Marker.TEXT_VIEW_FACING),
        ):
            m = Marker(ns=NAMESPACE, id=IDS[name], type=kind, lifetime=life)
            m.pose.orientation.w = 1.0
            m.scale.x = POINT_SIZE if kind == Marker.POINTS else LINE_WIDTH
            m.scale.y = POINT_SIZE
            self._markers[name] = m
        label = self._markers["label"]
        label.pose.position.z = TEXT_Z
        label.scale.z = TEXT_HEIGHT
        self._markers["returns"].color = ORANGE
        self._outlines: dict[bytes, list[Point]] = {}
        self._sent: dict[str, object] = {}
        self._refreshed: float | None = None

    def reset(self) -> None:
        """Send everything with the next message."""
        self._sent.clear()
        self._refreshed = None

    def _outline(self, xy: npt.NDArray[np.float64]) -> tuple[bytes, list[Point]]:
        key = xy.tobytes()
        pts = self._outlines.get(key)
        if pts is None:
            pts = [Point(x=x, y=y) for x, y in xy.tolist()]
            pts.append(pts[0])  # closed
            if len(self._outlines) >= CACHED_OUTLINES:
                self._outlines.clear()
            self._outlines[key] = pts
        return key, pts

    def array(
        self, shapes: SafetyShapes, frame_id: str, stamp: Time, seconds: float
    ) -> MarkerArray | None:
        """The markers of one scan's shapes that changed (see the class doc; None: none did);
        ``seconds``: the scan's stamp."""
        last = self._refreshed
        full = last is None or not 0.0 <= seconds - last < REFRESH
        if full:
            self._refreshed = seconds
            self._sent.clear()
        out: list[Marker] = []
        sent = self._sent
        markers = self._markers

        def add(name: str, key: object) -> Marker | None:
            if sent.get(name) == key:
                return None
            sent[name] = key
            m = markers[name]
            m.header.frame_id = frame_id
            m.header.stamp = stamp
            out.append(m)
            return m

        stop_color = RED if shapes.stop_occupied else GREEN
        key, pts = self._outline(shapes.stop_sector)
        if (m := add("stop_sector", (key, shapes.stop_occupied))) is not None:
            m.color, m.points = stop_color, pts
        key, pts = self._outline(shapes.footprint)
        if (m := add("footprint", (key, shapes.blocked))) is not None:
            m.color, m.points = (RED if shapes.blocked else CYAN), pts
        returns = shapes.returns
        if (m := add("returns", returns.tobytes())) is not None:
            m.points = [Point(x=x, y=y) for x, y in returns.tolist()]
        if shapes.rear_sector.size:
            key, pts = self._outline(shapes.rear_sector)
            if (m := add("rear_sector", (key, shapes.rear_occupied))) is not None:
                m.action = Marker.ADD
                m.color, m.points = (RED if shapes.rear_occupied else GREEN), pts
        elif (m := add("rear_sector", "deleted")) is not None:
            m.action, m.points = Marker.DELETE, []
        if (m := add("label", (shapes.label, bool(shapes.reason)))) is not None:
            m.color, m.text = (RED if shapes.reason else WHITE), shapes.label
        return MarkerArray(markers=out) if out else None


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


__all__ = ["IDS", "LIFETIME", "NAMESPACE", "REFRESH", "MarkerMaker", "MarkerThrottle"]
