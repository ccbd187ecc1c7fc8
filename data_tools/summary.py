"""The printed summary of an extraction (the same figures as ``report.json``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from data_tools.dataset_format import REPORT_JSON
from data_tools.match import REASON_TEXT


def _reason(key: str) -> str:
    return REASON_TEXT.get(key, key.replace("_", " "))


def _matching(m: dict[str, Any] | None) -> list[str]:
    """The rule used, what it labelled, what the other rule would have; the hint if any."""
    if not m:
        return []
    (used, r), (other, o) = m["per_rule"].items()
    why = ", ".join(f"{_reason(k)} {v}" for k, v in r["dropped"].items())
    lines = [
        f"match {used} ({m['description']}): {r['labelled']} scans labelled, "
        f"{sum(r['dropped'].values())} not ({why}); --match {other} would label {o['labelled']}"
    ]
    if m.get("hint"):
        lines.append(m["hint"])
    return lines


def _frame_lines(b: dict[str, Any]) -> list[str]:
    """``    frame: …`` per scan frame of one bag: its mounting in the base frame and its source."""
    frames = b.get("frames") or {}
    lines = []
    for f in frames.get("scan_frames", []):
        if f["source"] == "none":
            continue  # said once, in the note below
        m = f["mounting"]
        text = f"yaw {m['yaw_deg']:.1f}°, x {m['x']:.3g} m, y {m['y']:.3g} m"
        text += ", upside down" if m["upside_down"] else ""
        if f["source"] == "options":
            where = "--laser-* options"
        elif f["source"] == "identity":
            where = "the scan frame is the base frame"
        else:
            where = f"{f['source']}: {' -> '.join(f['chain'])}"
        offset = ""
        if m["x"] or m["y"]:
            offset = (
                "; offset applied" if f["offset_applied"] else "; offset not applied (--reproject)"
            )
        conflict = ""
        if set(f["chain"]) & set(frames.get("static_conflicts", [])):
            conflict = "; /tf_static gave it more than once, differently: the last one is used"
        lines.append(
            f"    frame: {f['frame_id']!r} in {frames['base_frame']}: {text} ({where}){offset}"
            f"{conflict}"
        )
    return lines


def format_summary(report: dict[str, Any], out_dir: Path) -> str:
    s = report["scans"]
    lines = [f"read {len(report['bags'])} bag(s):"]
    for b in report["bags"]:
        msgs = ", ".join(f"{k} {v}" for k, v in b["messages"].items())
        rate = f", scans at {b['scan_rate_hz']} Hz" if b["scan_rate_hz"] else ""
        lines.append(f"  {b['name']}: {b['duration_s']:.1f} s, {msgs}{rate}")
        lines.extend(_frame_lines(b))
        if d := b.get("damage"):
            at = f" at byte {d['damaged_at_byte']:,}" if d["damaged_at_byte"] is not None else ""
            lost = "nothing lost" if d["complete"] else "the rest is lost"
            lines.append(
                f"    damaged: {d['problem']}{at}; {d['messages_recovered']} messages recovered, "
                f"the last at {d['last_good_message_utc']}; {lost}"
            )
    for g in report["geometry"]:
        lines.append(
            f"  geometry: {g['beams']} beams over {g['field_of_view_deg']}° from "
            f"{g['angle_min_deg']}°, {g['range_min']:.3g}–{g['range_max']:.3g} m "
            f"({g['scans']} scans)"
        )
    dropped = ", ".join(f"{_reason(k)} {v}" for k, v in s["dropped"].items())
    lines.append(f"scans: {s['read']} read, {s['kept']} kept; dropped: {dropped}")
    lines.extend(_matching(report.get("matching")))
    lines.append(f"invalid returns per scan: {report['invalid_returns_per_scan']:.1f} on average")
    classes = report["classes"]
    width = max(len(c) for c in classes)
    driven = (report.get("velocities") or {}).get("classes", {})
    head = f"  {'class':<{width}} {'train':>8} {'test':>8}"
    lines.append(head + (f" {'m/s':>7} {'rad/s':>7}  (median as driven)" if driven else ""))
    for c in classes:
        tr = report["splits"]["train"].get(c, 0)
        te = report["splits"]["test"].get(c, 0)
        row = f"  {c:<{width}} {tr:>8} {te:>8}"
        if v := driven.get(c):
            row += f" {v['linear']:>7.3f} {v['angular']:>7.3f}"
        lines.append(row)
    split = report.get("split", {})
    for note in split.get("notes", []):
        lines.append(f"note: {note}")
    said = set(split.get("train_only_classes", {}))  # the split's own note named these
    untested = [
        f"{c} ({report['splits']['train'].get(c, 0)} train)"
        for c in classes
        if c not in said
        and report["splits"]["train"].get(c, 0) > 0
        and not report["splits"]["test"].get(c, 0)
    ]
    if untested:
        lines.append(
            f"note: no test rows for {', '.join(untested)}: the test scores do not cover "
            f"{'it' if len(untested) == 1 else 'them'}"
        )
    frame = report.get("frame") or {}
    if frame.get("assumed_base"):
        lines.append(
            f"note: no transform from {frame['base_frame']} to the scan frame and no --laser-* "
            f"options, so the scans are taken as facing the robot's ahead: "
            f"{', '.join(frame['assumed_base'])}"
        )
    files = ", ".join(report["files"].values())
    lines.append(f"wrote {out_dir}/: {files}, {REPORT_JSON}")
    return "\n".join(lines)
