"""The printed summary of an extraction (the same figures as ``report.json``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def format_summary(report: dict[str, Any], out_dir: Path) -> str:
    s = report["scans"]
    lines = [f"read {len(report['bags'])} bag(s):"]
    for b in report["bags"]:
        msgs = ", ".join(f"{k} {v}" for k, v in b["messages"].items())
        rate = f", scans at {b['scan_rate_hz']} Hz" if b["scan_rate_hz"] else ""
        lines.append(f"  {b['name']}: {b['duration_s']:.1f} s, {msgs}{rate}")
    for g in report["geometry"]:
        lines.append(
            f"  geometry: {g['beams']} beams over {g['field_of_view_deg']}° from "
            f"{g['angle_min_deg']}°, {g['range_min']:.3g}–{g['range_max']:.3g} m "
            f"({g['scans']} scans)"
        )
    dropped = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in s["dropped"].items())
    lines.append(f"scans: {s['read']} read, {s['kept']} kept; dropped: {dropped}")
    lines.append(f"invalid returns per scan: {report['invalid_returns_per_scan']:.1f} on average")
    classes = report["classes"]
    width = max(len(c) for c in classes)
    lines.append(f"  {'class':<{width}} {'train':>8} {'test':>8}")
    for c in classes:
        tr = report["splits"]["train"].get(c, 0)
        te = report["splits"]["test"].get(c, 0)
        lines.append(f"  {c:<{width}} {tr:>8} {te:>8}")
    files = ", ".join(report["files"].values())
    lines.append(f"wrote {out_dir}/: {files}, report.json")
    return "\n".join(lines)
