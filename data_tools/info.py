"""``aisra-extract info``: what a bag holds, without building anything."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from aisra.errors import AisraError
from aisra.scan import ScanGeometry
from data_tools import bagread, typestores
from data_tools.bagwrite import JOY, LASER_SCAN, ODOMETRY, TWIST, TWIST_STAMPED
from data_tools.match import SILENCE_S, gap_stats
from data_tools.tf import BagMountings

LABEL_MSGTYPES = (JOY, TWIST, TWIST_STAMPED, ODOMETRY)  # topics that can give labels
COMMAND_MSGTYPES = (JOY, TWIST, TWIST_STAMPED)  # of those, the ones a person sends

GEOMETRY_SAMPLE = 50  # scans read to describe the geometry
HELD_MAX_VALUES = 10  # a keyboard sends a few commands; a joystick's axes take many values
# A command topic "looks" held (at most HELD_MAX_VALUES distinct commands and gaps of SILENCE_S
# or more: a keyboard), streamed (more distinct values: a joystick) or unclear (few values, no
# long gaps); only the first two are printed.


def bag_info(
    path: Path, scan_topic: str = "/scan", base_frame: str = "base_link"
) -> dict[str, Any]:
    """Topics, types, counts, duration and (from the first scans) the scan geometry.

    Also the first scans' ``frame_id`` with its mounting in ``base_frame`` from the bag's
    transforms (as ``aisra-extract bag`` finds it), and for each command topic whether it
    looks held (few distinct values, long gaps: a keyboard) or streamed (a joystick).
    """
    with bagread.open_bag(path) as reader:
        duration = reader.duration / 1e9 if reader.message_count else 0.0
        info: dict[str, Any] = {
            "path": str(path),
            "messages": reader.message_count,
            "duration_s": round(duration, 3),
            "start_ns": reader.start_time if reader.message_count else None,
            "topics": [
                {
                    "topic": t.topic,
                    "type": t.msgtype,
                    "count": t.count,
                    "rate_hz": round(t.count / duration, 3) if duration > 0 else None,
                }
                for t in bagread.topics(reader)
            ],
            "scan": None,
            "label_topics": _label_gaps(reader, path),
        }
        conns = [c for c in reader.connections if c.topic == scan_topic and c.msgtype == LASER_SCAN]
        if conns:
            geometries: dict[ScanGeometry, int] = {}
            frame_ids: dict[str, int] = {}
            messages = bagread.read_messages(reader, path, conns)
            for i, (_, _, msg) in enumerate(messages):
                g = ScanGeometry.from_msg(msg)
                geometries[g] = geometries.get(g, 0) + 1
                frame = str(msg.header.frame_id)
                frame_ids[frame] = frame_ids.get(frame, 0) + 1
                if i + 1 >= GEOMETRY_SAMPLE:
                    break
            messages.close()  # the reader goes back to the start for the next read
            g = max(geometries, key=lambda k: geometries[k])
            info["scan"] = {
                "topic": scan_topic,
                "beams": g.count,
                "angle_min_deg": round(math.degrees(g.angle_min), 3),
                "angle_max_deg": round(math.degrees(g.angle_max), 3),
                "angle_increment_deg": round(math.degrees(g.angle_increment), 5),
                "field_of_view_deg": round(math.degrees(g.field_of_view), 2),
                "range_min": round(g.range_min, 4),
                "range_max": round(g.range_max, 4),
                "geometries_in_first_scans": len(geometries),
                "frames": _frames(reader, path, base_frame, list(frame_ids)),
            }
    if info["messages"] == 0:
        raise AisraError("the bag has no messages", path)
    return info


def _frames(reader: Any, path: Path, base_frame: str, frame_ids: list[str]) -> list[dict[str, Any]]:
    """Each scan frame's mounting in ``base_frame`` from the bag's transforms (or source none)."""
    mountings = BagMountings(reader, path, base_frame, None, frame_ids[0] if frame_ids else None)
    out = []
    for frame in frame_ids:
        r = mountings.get(frame)
        out.append(r.as_dict() | {"base_frame": mountings.base_frame})
    return out


def _command_value(msgtype: str, msg: Any) -> tuple[float, ...]:
    if msgtype == JOY:
        return tuple(round(float(a), 3) for a in msg.axes)
    twist = msg.twist if msgtype == TWIST_STAMPED else msg
    return (round(float(twist.linear.x), 3), round(float(twist.angular.z), 3))


def _label_gaps(reader: Any, path: Path) -> list[dict[str, Any]]:
    """Median and longest gap between the messages of each label-type topic (receive times).

    Command topics (Joy, Twist) are deserialised to count their distinct values (to 3
    decimals): few values and long gaps look like a keyboard whose command is held until the
    next one; the rest only has its stamps read.
    """
    conns = [c for c in reader.connections if c.msgtype in LABEL_MSGTYPES]
    if not conns:
        return []
    stamps: dict[str, list[int]] = {c.topic: [] for c in conns}
    values: dict[str, set[tuple[float, ...]]] = {}
    commands = [  # a type the bag leaves undefined: its stamps only
        c
        for c in conns
        if c.msgtype in COMMAND_MSGTYPES and not typestores.undefined(reader.typestore, c.msgtype)
    ]
    if commands:
        for conn, when, msg in bagread.read_messages(reader, path, commands):
            stamps[conn.topic].append(when)
            values.setdefault(conn.topic, set()).add(_command_value(conn.msgtype, msg))
    others = [c for c in conns if c not in commands]
    try:
        for conn, when, _ in reader.messages(connections=others) if others else ():
            stamps[conn.topic].append(when)
    except Exception as e:  # a damaged bag: the same one line as the other readers give
        raise AisraError(f"corrupt or truncated bag: {type(e).__name__}: {e}", path) from e
    out = []
    for topic in sorted(stamps):
        t = np.asarray(stamps[topic], dtype=np.int64)
        median, longest = gap_stats(t)
        silences = int((np.diff(np.sort(t)) >= int(SILENCE_S * 1e9)).sum()) if len(t) > 1 else 0
        out.append(
            {
                "topic": topic,
                "type": next(c.msgtype for c in conns if c.topic == topic),
                "count": len(t),
                "median_gap_s": median,
                "longest_gap_s": longest,
                "long_gaps": silences,  # gaps of SILENCE_S (1 s) or more
                "silent_at_end_s": round((reader.end_time - int(t.max())) / 1e9, 3),
            }
        )
        if topic in values:
            distinct = len(values[topic])
            looks = "streamed" if distinct > HELD_MAX_VALUES else "held" if silences else "unclear"
            out[-1] |= {"distinct_values": distinct, "looks": looks}
    return out


def format_info(info: dict[str, Any]) -> str:
    lines = [
        f"{info['path']}: {info['messages']} messages over {info['duration_s']:.1f} s",
        f"  {'topic':<28} {'type':<36} {'count':>8} {'rate':>9}",
    ]
    for t in info["topics"]:
        rate = f"{t['rate_hz']:.2f} Hz" if t["rate_hz"] is not None else "-"
        lines.append(f"  {t['topic']:<28} {t['type']:<36} {t['count']:>8} {rate:>9}")
    for t in info.get("label_topics", []):
        if t["median_gap_s"] is None:
            lines.append(f"  label topic {t['topic']}: {t['count']} message(s), no gaps to show")
            continue
        silences = t["long_gaps"]
        lines.append(
            f"  label topic {t['topic']}: gaps between messages {t['median_gap_s']:.3g} s median, "
            f"{t['longest_gap_s']:.3g} s longest, {silences} of {SILENCE_S:g} s or more, "
            f"last one {t['silent_at_end_s']:.3g} s before the end"
            + (
                "; commands held until the next one? see --match last"
                if silences and "looks" not in t
                else ""
            )
        )
        if t.get("looks") == "held":
            lines.append(
                f"    {t['topic']} looks held (a keyboard?): {t['distinct_values']} distinct "
                f"command(s), sent only when they change; try --match last"
            )
        elif t.get("looks") == "streamed":
            lines.append(
                f"    {t['topic']} looks streamed (a joystick?): {t['distinct_values']} distinct "
                "command(s); --match nearest suits it"
            )
    s = info["scan"]
    if s:
        lines.append(
            f"  scan {s['topic']}: {s['beams']} beams from {s['angle_min_deg']}° to "
            f"{s['angle_max_deg']}° (step {s['angle_increment_deg']}°, field of view "
            f"{s['field_of_view_deg']}°), ranges {s['range_min']}–{s['range_max']} m"
        )
        for f in s.get("frames", []):
            m = f["mounting"]
            if f["source"] == "none":
                where = f"no transform to {f['base_frame']} in the bag (give --laser-* options)"
            else:
                where = (
                    f"in {f['base_frame']}: yaw {m['yaw_deg']:.1f}°, x {m['x']:.3g} m, "
                    f"y {m['y']:.3g} m{', upside down' if m['upside_down'] else ''} "
                    f"({f['source']}: {' -> '.join(f['chain'])})"
                )
            lines.append(f"    frame_id {f['frame_id']!r}: {where}")
    else:
        lines.append("  no sensor_msgs/msg/LaserScan on the scan topic")
    return "\n".join(lines)
