"""A ``visualization_msgs/MarkerArray`` written as the serialised bytes rclpy publishes as they are.

rclpy's ``publish`` of a message object converts it to C field by field: for one Marker, with
its nested texture and mesh messages, some tens of µs, and per point more; most of what a marker
message cost the node in Python (``aisra-bench``, issue 27). ``Publisher.publish`` also takes
the serialised message as ``bytes`` (``publish_raw``), so :mod:`ros_nodes.markers` writes them
here with :mod:`struct` and numpy, the points as one array.

The layout is the Marker of ROS 2 Humble, Jazzy and Kilted (with ``texture``, ``uv_coordinates``
and ``mesh_file``, which Foxy's lacks) in little-endian CDR (XCDR1, the encapsulation every ROS 2
rmw layer shares): a 4-byte encapsulation header; each primitive aligned to its own size,
counted from after the header; a string as a uint32 length that counts its terminating NUL, the
bytes and the NUL; a sequence as a uint32 count and its elements.
:func:`ros_nodes.markers.encoding_problem` checks at the node's start that rclpy reads back what
is written here, and the tests compare it with rclpy's own serialisation.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from functools import cache
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little endian
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_IDS = struct.Struct("<iii")  # id, type, action
_POSE_AND_SCALE = struct.Struct("<10d")  # position, orientation (x, y, z, w), scale
_COLOR_LIFETIME_LOCKED = struct.Struct("<4fiI?")  # colour, lifetime, frame_locked

Color = tuple[float, float, float, float]  # r, g, b, a


class MarkerFields(NamedTuple):
    """What of a Marker the node sets; every other field is its default (zero, empty)."""

    ns: str
    id: int
    type: int
    action: int
    z: float  # the pose's position (0, 0, z), orientation identity
    scale: tuple[float, float, float]
    color: Color
    lifetime: tuple[int, int]  # sec, nanosec


class CdrWriter:
    """Appends CDR fields to one serialised message (:data:`ENCAPSULATION` first)."""

    def __init__(self) -> None:
        self.buf = bytearray(ENCAPSULATION)

    def align(self, size: int) -> None:
        pad = -(len(self.buf) - len(ENCAPSULATION)) % size
        if pad:
            self.buf += bytes(pad)

    def u32(self, value: int) -> None:
        self.align(4)
        self.buf += _U32.pack(value)

    def string(self, text: str) -> None:
        data = text.encode()
        self.u32(len(data) + 1)
        self.buf += data
        self.buf.append(0)

    def packed(self, layout: struct.Struct, align: int, *values: object) -> None:
        self.align(align)
        self.buf += layout.pack(*values)

    def points(self, xy: npt.NDArray[np.float64]) -> None:
        """A ``geometry_msgs/Point[]`` of ``(n, 2)`` x, y (z 0)."""
        n = len(xy)
        self.u32(n)
        if n:
            self.align(8)
            xyz = np.zeros((n, 3), dtype="<f8")
            xyz[:, :2] = xy
            self.buf += xyz.tobytes()


def _after_points(w: CdrWriter) -> None:
    """colors, texture_resource, texture, uv_coordinates: all empty."""
    w.u32(0)
    w.string("")
    w.packed(_STAMP, 4, 0, 0)
    w.string("")
    w.string("")
    w.u32(0)
    w.u32(0)


def _after_text(w: CdrWriter) -> None:
    """mesh_resource, mesh_file, mesh_use_embedded_materials: empty, False."""
    w.string("")
    w.string("")
    w.u32(0)
    w.buf.append(0)


def _constant(write: Callable[[CdrWriter], None]) -> bytes:
    """The bytes of a run of fields without 8-byte members written from a 4-aligned offset:
    the same wherever such an offset falls."""
    w = CdrWriter()
    write(w)
    return bytes(w.buf[len(ENCAPSULATION) :])


_AFTER_POINTS = _constant(_after_points)
_AFTER_TEXT = _constant(_after_text)


@cache
def _head(fields: MarkerFields, frame_id: str, offset: int) -> bytes:
    """A marker's fields from its frame_id to frame_locked, written after a stamp that ends at
    ``offset`` modulo 8 (what aligns the pose's doubles); a node's few are kept."""
    w = CdrWriter()
    w.buf += bytes(offset)
    w.string(frame_id)
    w.string(fields.ns)
    w.packed(_IDS, 4, fields.id, fields.type, fields.action)
    w.packed(_POSE_AND_SCALE, 8, 0.0, 0.0, fields.z, 0.0, 0.0, 0.0, 1.0, *fields.scale)
    w.packed(_COLOR_LIFETIME_LOCKED, 4, *fields.color, *fields.lifetime, False)
    return bytes(w.buf[len(ENCAPSULATION) + offset :])


def write_marker(
    w: CdrWriter,
    fields: MarkerFields,
    frame_id: str,
    stamp: tuple[int, int],
    points: npt.NDArray[np.float64],
    text: str = "",
) -> None:
    """One Marker: ``fields``, the header (``frame_id``, ``stamp`` sec, nanosec), the points
    (``(n, 2)``) and the text."""
    w.packed(_STAMP, 4, *stamp)
    w.buf += _head(fields, frame_id, (len(w.buf) - len(ENCAPSULATION)) % 8)
    w.points(points)
    w.align(4)
    w.buf += _AFTER_POINTS
    w.string(text)
    w.align(4)
    w.buf += _AFTER_TEXT


__all__ = ["ENCAPSULATION", "CdrWriter", "Color", "MarkerFields", "write_marker"]
