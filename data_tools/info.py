"""``aisra-extract info``: what a bag holds, without building anything."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from aisra.errors import AisraError
from aisra.scan import ScanGeometry
from data_tools import bagread
from data_tools.bagwrite import LASER_SCAN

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


def format_info(info: dict[str, Any]) -> str:
    lines = [
        f"{info['path']}: {info['messages']} messages over {info['duration_s']:.1f} s",
        f"  {'topic':<28} {'type':<36} {'count':>8} {'rate':>9}",
    ]
    for t in info["topics"]:
        rate = f"{t['rate_hz']:.2f} Hz" if t["rate_hz"] is not None else "-"
        lines.append(f"  {t['topic']:<28} {t['type']:<36} {t['count']:>8} {rate:>9}")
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
