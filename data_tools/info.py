"""``aisra-extract info``: what a bag holds, without building anything."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from aisra.errors import AisraError
from aisra.scan import ScanGeometry
from data_tools import bagread
from data_tools.bagwrite import JOY, LASER_SCAN, ODOMETRY, TWIST, TWIST_STAMPED
from data_tools.match import SILENCE_S, gap_stats

LABEL_MSGTYPES = (JOY, TWIST, TWIST_STAMPED, ODOMETRY)  # topics that can give labels

GEOMETRY_SAMPLE = 50  # scans read to describe the geometry


def bag_info(path: Path, scan_topic: str = "/scan") -> dict[str, Any]:
    """Topics, types, counts, duration and (from the first scans) the scan geometry."""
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
            for i, (_, _, msg) in enumerate(bagread.read_messages(reader, path, conns)):
                g = ScanGeometry.from_msg(msg)
                geometries[g] = geometries.get(g, 0) + 1
                if i + 1 >= GEOMETRY_SAMPLE:
                    break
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
            }
    if info["messages"] == 0:
        raise AisraError("the bag has no messages", path)
    return info


def _label_gaps(reader: Any, path: Path) -> list[dict[str, Any]]:
    """Median and longest gap between the messages of each label-type topic (receive times).

    Reads only the stamps of those topics (nothing is deserialised).
    """
    conns = [c for c in reader.connections if c.msgtype in LABEL_MSGTYPES]
    if not conns:
        return []
    stamps: dict[str, list[int]] = {c.topic: [] for c in conns}
    try:
        for conn, t, _ in reader.messages(connections=conns):
            stamps[conn.topic].append(t)
    except Exception as e:  # a damaged bag: the same one line as the other readers give
        raise AisraError(f"corrupt or truncated bag: {type(e).__name__}: {e}", path) from e
    out = []
    for topic in sorted(stamps):
        t = np.asarray(stamps[topic], dtype=np.int64)
        median, longest = gap_stats(t)
        silences = int((np.diff(np.sort(t)) >= SILENCE_S * 1e9).sum()) if len(t) > 1 else 0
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
            + ("; commands held until the next one? see --match last" if silences else "")
        )
    s = info["scan"]
    if s:
        lines.append(
            f"  scan {s['topic']}: {s['beams']} beams from {s['angle_min_deg']}° to "
            f"{s['angle_max_deg']}° (step {s['angle_increment_deg']}°, field of view "
            f"{s['field_of_view_deg']}°), ranges {s['range_min']}–{s['range_max']} m"
        )
    else:
        lines.append("  no sensor_msgs/msg/LaserScan on the scan topic")
    return "\n".join(lines)
