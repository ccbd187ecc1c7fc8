"""A bag's static transforms, and the laser's mounting in the robot's base frame from them.

The transforms come from ``/tf_static`` (ROS 2 and ROS 1 ``tf2_msgs/TFMessage``; when a frame is
published more than once, the last one wins, as in tf2) and, when those do not reach the scan's
frame, from the edges of ``/tf`` (ROS 1 ``tf/tfMessage`` or ``tf2_msgs/TFMessage``) whose value
never changes in the bag: old ROS 1 drivers publish the laser's mounting there, at a rate,
beside the odometry's moving ``odom → base_link``, which is not static and is left out.

:func:`resolve` chains the transforms from the base frame to the scan's frame through any
intermediate frames (``base_footprint → base_link → laser_mount → laser``, or up and down a
tree) and gives the planar :class:`aisra.mounting.Mounting`. Frame names lose a leading ``/``
(ROS 1's ``/base_link`` is ``base_link``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.errors import AisraError
from aisra.mounting import Mounting, quaternion_matrix
from data_tools import bagread
from data_tools.bagread import BagReader

TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")
TF_STATIC = "/tf_static"
TF = "/tf"
_SAME = 1e-6  # a /tf edge is static when its values never move more than this


def frame_name(name: str) -> str:
    """A frame id without ROS 1's leading slash."""
    return name.lstrip("/")


@dataclass(frozen=True)
class Edge:
    """One transform parent → child: ``p_parent = rotation @ p_child + translation``."""

    parent: str
    child: str
    rotation: npt.NDArray[np.float64]
    translation: npt.NDArray[np.float64]
    topic: str

    def same_as(self, other: Edge) -> bool:
        return (
            self.parent == other.parent
            and bool(np.allclose(self.rotation, other.rotation, atol=_SAME))
            and bool(np.allclose(self.translation, other.translation, atol=_SAME))
        )


def edge_of(transform: Any, topic: str) -> Edge:
    """An :class:`Edge` from a geometry_msgs/TransformStamped (rosbags message)."""
    t, q = transform.transform.translation, transform.transform.rotation
    return Edge(
        frame_name(transform.header.frame_id),
        frame_name(transform.child_frame_id),
        quaternion_matrix(q.x, q.y, q.z, q.w),
        np.array([t.x, t.y, t.z], dtype=np.float64),
        topic,
    )


@dataclass
class Transforms:
    """The static transforms of one bag: each child frame's edge from its parent."""

    edges: dict[str, Edge] = field(default_factory=dict)
    conflicts: list[str] = field(default_factory=list)  # frames /tf_static gave differently
    tf_read: bool = False  # whether /tf's constant edges were looked at

    def add_static(self, edge: Edge) -> None:
        old = self.edges.get(edge.child)
        conflict = old is not None and old.topic == TF_STATIC and not old.same_as(edge)
        if conflict and edge.child not in self.conflicts:
            self.conflicts.append(edge.child)
        self.edges[edge.child] = edge  # the last one wins, as in tf2

    @property
    def frames(self) -> list[str]:
        return sorted(
            {e.child for e in self.edges.values()} | {e.parent for e in self.edges.values()}
        )

    def _to_root(self, frame: str) -> list[Edge]:
        chain, seen = [], {frame}
        while frame in self.edges:
            e = self.edges[frame]
            if e.parent in seen:
                break  # a loop in a broken tree: stop at it
            chain.append(e)
            seen.add(e.parent)
            frame = e.parent
        return chain

    def lookup(self, base: str, frame: str) -> tuple[npt.NDArray[np.float64], list[str]] | None:
        """The 4×4 transform base → frame (a point in ``frame`` to ``base``) and the frames
        it passes through, or None when they are not connected."""
        base, frame = frame_name(base), frame_name(frame)
        up_f, up_b = self._to_root(frame), self._to_root(base)
        path_f = [frame] + [e.parent for e in up_f]
        path_b = [base] + [e.parent for e in up_b]
        common = next((f for f in path_f if f in path_b), None)
        if common is None:
            return None
        i, j = path_f.index(common), path_b.index(common)
        t_common_frame = _compose(up_f[:i])  # common → frame
        t_common_base = _compose(up_b[:j])  # common → base
        chain = path_b[: j + 1] + list(reversed(path_f[:i]))
        return np.linalg.inv(t_common_base) @ t_common_frame, chain


def _compose(up: list[Edge]) -> npt.NDArray[np.float64]:
    """``up`` runs child → parent → …; the transform from the last parent down to the child."""
    m = np.eye(4)
    for e in up:
        step = np.eye(4)
        step[:3, :3], step[:3, 3] = e.rotation, e.translation
        m = step @ m
    return m


@dataclass(frozen=True)
class Resolved:
    """The mounting of one scan frame and where it came from."""

    frame: str
    mounting: Mounting
    source: str  # "tf_static", "tf", "tf_static+tf", "options", "none"
    chain: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {
            "frame_id": self.frame,
            "mounting": self.mounting.to_dict(),
            "source": self.source,
            "chain": self.chain,
        }


def read_static(reader: BagReader, path: Path, *, with_tf: bool = False) -> Transforms:
    """``/tf_static``'s transforms (and, with ``with_tf``, ``/tf``'s constant edges)."""
    out = Transforms()
    _read_into(out, reader, path, TF_STATIC)
    if with_tf:
        read_tf_constants(out, reader, path)
    return out


def _conns(reader: BagReader, topic: str) -> list[Any]:
    return [c for c in reader.connections if c.topic == topic and c.msgtype in TF_TYPES]


def _read_into(out: Transforms, reader: BagReader, path: Path, topic: str) -> None:
    conns = _conns(reader, topic)
    if not conns:
        return
    for _, _, msg in bagread.read_messages(reader, path, conns):
        for t in msg.transforms:
            out.add_static(edge_of(t, TF_STATIC))


def read_tf_constants(out: Transforms, reader: BagReader, path: Path) -> None:
    """Add ``/tf``'s edges whose value never changes in the bag (not over /tf_static's)."""
    out.tf_read = True
    conns = _conns(reader, TF)
    if not conns:
        return
    first: dict[str, Edge] = {}
    moving: set[str] = set()
    for _, _, msg in bagread.read_messages(reader, path, conns):
        for t in msg.transforms:
            child = frame_name(t.child_frame_id)
            if child in moving or child in out.edges:
                continue
            e = edge_of(t, TF)
            seen = first.get(child)
            if seen is None:
                first[child] = e
            elif not seen.same_as(e):
                moving.add(child)
    for child, e in first.items():
        if child not in moving and child not in out.edges:
            out.edges[child] = e


def resolve(transforms: Transforms, base: str, frame: str) -> Resolved | None:
    """The mounting of ``frame`` in ``base`` from the bag's transforms, or None."""
    if frame_name(frame) == frame_name(base):
        return Resolved(frame, Mounting(), "identity", [frame_name(base)])
    found = transforms.lookup(base, frame)
    if found is None:
        return None
    m, chain = found
    try:
        mounting = Mounting.from_matrix(m[:3, :3], m[:3, 3])
    except AisraError as e:
        raise AisraError(
            f"the transform {' -> '.join(chain)} cannot be used: {e.message}"
        ) from None
    used = {transforms.edges[f].topic for f in _chain_children(transforms, chain)}
    source = "+".join(t.lstrip("/") for t in (TF_STATIC, TF) if t in used) or "tf_static"
    return Resolved(frame, _clean(mounting), source, chain)


def _chain_children(transforms: Transforms, chain: list[str]) -> list[str]:
    """The frames of ``chain`` whose own edge was used (each link's child)."""
    out = []
    for a, b in itertools.pairwise(chain):
        if b in transforms.edges and transforms.edges[b].parent == a:
            out.append(b)
        elif a in transforms.edges and transforms.edges[a].parent == b:
            out.append(a)
    return out


def _clean(m: Mounting) -> Mounting:
    """Round away float dust (a yaw of 1e-17, an offset of −0.0)."""

    def r(v: float, digits: int) -> float:
        v = round(v, digits)
        return 0.0 if v == 0 else v

    yaw = r(m.yaw, 12)
    if math.isclose(abs(yaw), math.pi, abs_tol=1e-9):
        yaw = math.pi
    return Mounting(yaw, r(m.x, 9), r(m.y, 9), m.upside_down)


class BagMountings:
    """The mounting of each scan frame of one bag (resolved once per frame).

    ``manual`` (the ``--laser-*`` options) is used for every frame when given. Otherwise the
    bag's ``/tf_static`` is read up front, and ``/tf``'s constant edges too when those do not
    reach the bag's first scan frame (``first_frame``); a frame nothing resolves is taken as the
    base frame (source ``none``), which the summary notes.
    """

    def __init__(
        self,
        reader: BagReader,
        path: Path,
        base_frame: str,
        manual: Mounting | None,
        first_frame: str | None,
    ) -> None:
        self.base_frame = frame_name(base_frame)
        self.manual = manual
        self.transforms = read_static(reader, path)
        if manual is None and first_frame is not None:
            try:
                found = resolve(self.transforms, base_frame, first_frame)
            except AisraError as e:
                raise AisraError(e.message, path) from None
            if found is None:
                read_tf_constants(self.transforms, reader, path)
        self.path = path
        self.resolved: dict[str, Resolved] = {}

    def __call__(self, frame_id: str) -> Mounting:
        return self.get(frame_id).mounting

    def get(self, frame_id: str) -> Resolved:
        r = self.resolved.get(frame_id)
        if r is None:
            if self.manual is not None:
                r = Resolved(frame_id, self.manual, "options", [])
            else:
                try:
                    r = resolve(self.transforms, self.base_frame, frame_id)
                except AisraError as e:
                    raise AisraError(e.message, self.path) from None
                if r is None:
                    r = Resolved(frame_id, Mounting(), "none", [])
            self.resolved[frame_id] = r
        return r


__all__ = [
    "TF_TYPES",
    "BagMountings",
    "Edge",
    "Resolved",
    "Transforms",
    "frame_name",
    "read_static",
    "read_tf_constants",
    "resolve",
]
