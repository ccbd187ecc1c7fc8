"""Writing real ROS bags with ``rosbags``: ROS 1 ``.bag``, ROS 2 sqlite3 and mcap.

Used by the simulator's recorder, the benchmarks and the tests, so that every bag the project
makes is one that ``rosbags`` (and ROS itself) reads like any recording.
"""

from __future__ import annotations

import dataclasses
import shutil
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from aisra.errors import AisraError

BagFormat = Literal["rosbag1", "sqlite3", "mcap"]
BAG_FORMATS: tuple[BagFormat, ...] = ("rosbag1", "sqlite3", "mcap")

LASER_SCAN = "sensor_msgs/msg/LaserScan"
JOY = "sensor_msgs/msg/Joy"
TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
TF1_MESSAGE = "tf/msg/tfMessage"  # ROS 1's older type on /tf


def format_for_path(path: Path | str) -> BagFormat:
    """The conventional format of a path: ``.bag`` is ROS 1, ``.mcap`` mcap, else sqlite3."""
    p = Path(path)
    return "rosbag1" if p.suffix == ".bag" else "mcap" if p.suffix == ".mcap" else "sqlite3"


def _build(typestore: Typestore, msgtype: str, **fields: Any) -> Any:
    """A message of ``msgtype``; fields the store's definition lacks (ROS 1 ``seq``) default."""
    cls = typestore.types[msgtype]
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    defaults = {"seq": 0}
    values = {k: v for k, v in fields.items() if k in names}
    values |= {k: defaults[k] for k in names if k not in values and k in defaults}
    return cls(**values)


class BagWriter:
    """A bag open for writing; ``write_*`` serialise messages and append them.

    The bag is written under a temporary name and moved to ``path`` on a clean close, so an
    interrupted recording leaves nothing under the final name.
    """

    def __init__(self, path: Path | str, fmt: BagFormat | None = None) -> None:
        self.path = Path(path)
        self.format: BagFormat = fmt or format_for_path(path)
        if self.format not in BAG_FORMATS:
            raise AisraError(f"unknown bag format {self.format!r}", path)
        if self.path.exists():
            raise AisraError("exists already; not overwriting", path)
        # rosbags names a ROS 2 bag's files after its folder, so the bag is written under its
        # own name inside a hidden staging folder and moved out when complete.
        self._stage = self.path.with_name(f".{self.path.name}.part")
        if self._stage.exists():
            _remove(self._stage)
        self._stage.mkdir(parents=True)
        self._tmp = self._stage / self.path.name
        self.is_ros1 = self.format == "rosbag1"
        self.typestore = get_typestore(Stores.ROS1_NOETIC if self.is_ros1 else Stores.ROS2_JAZZY)
        if self.is_ros1:  # Noetic's store lacks the TF messages; their definition is one line
            for name in (TF_MESSAGE, TF1_MESSAGE):
                self.typestore.register(
                    get_types_from_msg("geometry_msgs/TransformStamped[] transforms", name)
                )
        self._writer: Writer1 | Writer2
        if self.is_ros1:
            self._writer = Writer1(self._tmp)
        else:
            plugin = StoragePlugin.MCAP if self.format == "mcap" else StoragePlugin.SQLITE3
            self._writer = Writer2(self._tmp, version=9, storage_plugin=plugin)
        self._connections: dict[str, Any] = {}
        self._writer.open()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def close(self) -> None:
        self._writer.close()
        self._tmp.rename(self.path)
        self._stage.rmdir()

    def abort(self) -> None:
        try:
            self._writer.close()
        finally:
            _remove(self._stage)

    def write(self, topic: str, msgtype: str, timestamp_ns: int, msg: Any) -> None:
        """Append ``msg`` on ``topic`` with receive time ``timestamp_ns``."""
        conn = self._connections.get(topic)
        if conn is None:
            conn = self._writer.add_connection(topic, msgtype, typestore=self.typestore)
            self._connections[topic] = conn
        if self.is_ros1:
            data = self.typestore.serialize_ros1(msg, msgtype)
        else:
            data = self.typestore.serialize_cdr(msg, msgtype)
        self._writer.write(conn, int(timestamp_ns), data)

    # Message builders ---------------------------------------------------------------------

    def header(self, stamp_ns: int, frame_id: str = "") -> Any:
        ts = self.typestore
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        stamp = _build(ts, "builtin_interfaces/msg/Time", sec=sec, nanosec=nsec)
        return _build(ts, "std_msgs/msg/Header", stamp=stamp, frame_id=frame_id)

    def vector3(self, x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Any:
        return _build(self.typestore, "geometry_msgs/msg/Vector3", x=x, y=y, z=z)

    def twist(self, linear: float, angular: float) -> Any:
        return _build(
            self.typestore,
            TWIST,
            linear=self.vector3(float(linear)),
            angular=self.vector3(z=float(angular)),
        )

    def write_scan(
        self,
        topic: str,
        timestamp_ns: int,
        ranges: npt.ArrayLike,
        *,
        angle_min: float,
        angle_increment: float,
        range_min: float,
        range_max: float,
        stamp_ns: int | None = None,
        frame_id: str = "base_scan",
        scan_time: float = 0.2,
    ) -> None:
        r = np.asarray(ranges, dtype=np.float32)
        msg = _build(
            self.typestore,
            LASER_SCAN,
            header=self.header(timestamp_ns if stamp_ns is None else stamp_ns, frame_id),
            angle_min=float(angle_min),
            angle_max=float(angle_min + (len(r) - 1) * angle_increment),
            angle_increment=float(angle_increment),
            time_increment=float(scan_time / max(len(r), 1)),
            scan_time=float(scan_time),
            range_min=float(range_min),
            range_max=float(range_max),
            ranges=r,
            intensities=np.zeros(0, dtype=np.float32),
        )
        self.write(topic, LASER_SCAN, timestamp_ns, msg)

    def write_joy(
        self,
        topic: str,
        timestamp_ns: int,
        axes: Sequence[float],
        buttons: Sequence[int] = (),
        stamp_ns: int | None = None,
    ) -> None:
        msg = _build(
            self.typestore,
            JOY,
            header=self.header(timestamp_ns if stamp_ns is None else stamp_ns),
            axes=np.asarray(axes, dtype=np.float32),
            buttons=np.asarray(buttons, dtype=np.int32),
        )
        self.write(topic, JOY, timestamp_ns, msg)

    def write_twist(
        self,
        topic: str,
        timestamp_ns: int,
        linear: float,
        angular: float,
        *,
        stamped: bool = False,
        stamp_ns: int | None = None,
    ) -> None:
        twist = self.twist(linear, angular)
        if stamped:
            hdr = self.header(timestamp_ns if stamp_ns is None else stamp_ns, "base_link")
            msg = _build(self.typestore, TWIST_STAMPED, header=hdr, twist=twist)
            self.write(topic, TWIST_STAMPED, timestamp_ns, msg)
        else:
            self.write(topic, TWIST, timestamp_ns, twist)

    def write_tf(
        self,
        topic: str,
        timestamp_ns: int,
        transforms: Sequence[tuple[str, str, Sequence[float], Sequence[float]]],
        *,
        msgtype: str = TF_MESSAGE,
    ) -> None:
        """One TF message: ``(parent, child, (x, y, z), (qx, qy, qz, qw))`` per transform, e.g.
        on ``/tf_static`` (``msgtype`` ``tf/msg/tfMessage`` for a ROS 1 ``/tf`` of old)."""
        ts = self.typestore
        items = []
        for parent, child, (x, y, z), (qx, qy, qz, qw) in transforms:
            tr = _build(
                ts,
                "geometry_msgs/msg/Transform",
                translation=self.vector3(float(x), float(y), float(z)),
                rotation=_build(
                    ts,
                    "geometry_msgs/msg/Quaternion",
                    x=float(qx),
                    y=float(qy),
                    z=float(qz),
                    w=float(qw),
                ),
            )
            items.append(
                _build(
                    ts,
                    "geometry_msgs/msg/TransformStamped",
                    header=self.header(timestamp_ns, parent),
                    child_frame_id=child,
                    transform=tr,
                )
            )
        self.write(topic, msgtype, timestamp_ns, _build(ts, msgtype, transforms=items))

    def write_odom(
        self,
        topic: str,
        timestamp_ns: int,
        *,
        x: float,
        y: float,
        yaw: float,
        linear: float,
        angular: float,
        stamp_ns: int | None = None,
    ) -> None:
        ts = self.typestore
        point = _build(ts, "geometry_msgs/msg/Point", x=float(x), y=float(y), z=0.0)
        quat = _build(
            ts,
            "geometry_msgs/msg/Quaternion",
            x=0.0,
            y=0.0,
            z=float(np.sin(yaw / 2)),
            w=float(np.cos(yaw / 2)),
        )
        pose = _build(ts, "geometry_msgs/msg/Pose", position=point, orientation=quat)
        cov = np.zeros(36, dtype=np.float64)
        msg = _build(
            ts,
            ODOMETRY,
            header=self.header(timestamp_ns if stamp_ns is None else stamp_ns, "odom"),
            child_frame_id="base_footprint",
            pose=_build(ts, "geometry_msgs/msg/PoseWithCovariance", pose=pose, covariance=cov),
            twist=_build(
                ts,
                "geometry_msgs/msg/TwistWithCovariance",
                twist=self.twist(linear, angular),
                covariance=cov,
            ),
        )
        self.write(topic, ODOMETRY, timestamp_ns, msg)


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)
