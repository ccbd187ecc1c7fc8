"""ROS time stamps (``builtin_interfaces/Time``: ``sec`` + ``nanosec``) as integer nanoseconds.

One place for the conversion that bags, the node's messages and the test client all need. The
stamp may be an rclpy message, a rosbags message or anything with ``sec`` and ``nanosec``.
"""

from __future__ import annotations

from typing import Any

NS_PER_S = 1_000_000_000


def stamp_to_ns(stamp: Any) -> int:
    """A stamp's time in nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp(ns: int, stamp: Any) -> Any:
    """Set ``stamp``'s ``sec`` and ``nanosec`` from ``ns`` (nanoseconds ≥ 0); return it."""
    stamp.sec, stamp.nanosec = divmod(int(ns), NS_PER_S)
    return stamp
