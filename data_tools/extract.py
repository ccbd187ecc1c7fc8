"""``aisra-extract bag``: bags → labelled, split dataset with a train-only min-max scaler."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import pandas as pd

from aisra.atomic import Staging
from aisra.errors import AisraError, ScanError
from aisra.labels import CLASS_INDEX, CLASS_NAMES, parse_classes
from aisra.mounting import Mounting, MountingError
from aisra.scan import DEFAULT_BEAMS, RANGE_MAX, InvalidValue, ScanGeometry, check_invalid_value
from aisra.stamps import stamp_to_ns
from data_tools import bagread
from data_tools.bagwrite import LASER_SCAN, TWIST
from data_tools.dataset_format import (
    BAG,
    LABEL,
    STAMP_NS,
    TABLE_FORMATS,
    TableFormat,
    range_columns,
    table_part,
    write_dataset,
)
from data_tools.labelsource import LABEL_TYPES, LabelCollector, LabelOptions, label_hint
from data_tools.match import (
    DROP_NO_LABEL,  # noqa: F401  (re-exported: the key of the nearest rule's drops)
    DROP_REASONS,
    MATCH_KINDS,
    MatchKind,
    MatchRule,
    alternative,
    classes_of,
    drop_counts,
    gaps,
    match,
    match_rows,
    matching_report,
)
from data_tools.progress import progress_bar
from data_tools.recorded import VELOCITIES_KEY, class_velocities
from data_tools.scaler import fit_scaler
from data_tools.scans import ScanBlock, ScanCollector, compact_rows
from data_tools.split import SPLIT_KINDS, SplitKind, block_ids, block_split, stratified_split
from data_tools.tables import write_table
from data_tools.tf import BagMountings, resolve

StampSource = Literal["receive", "header"]
OutputFormat = TableFormat
DROP_FILTERED = "class_filtered"
DROP_UNUSABLE = "unusable_scan"


@dataclass(frozen=True)
class ExtractOptions:
    scan_topic: str = "/scan"
    labels: LabelOptions = field(default_factory=LabelOptions)
    tolerance: float = 0.1  # seconds
    match: MatchKind = "nearest"
    max_age: float = 1.0  # seconds, --match last; math.inf: no limit
    stamp: StampSource = "receive"
    classes: tuple[str, ...] | None = None
    beams: int = DEFAULT_BEAMS
    invalid_value: InvalidValue = RANGE_MAX
    split: SplitKind = "stratified"
    test_size: float = 0.25
    seed: int = 42
    block_seconds: float = 10.0
    per_topic: bool = False
    format: OutputFormat = "csv"
    salvage: bool = True  # read the readable part of a damaged bag, with a warning
    # The laser's mounting: from the bag's static transforms, or by hand (radians, metres).
    base_frame: str = "base_link"
    laser_yaw: float | None = None
    laser_x: float | None = None
    laser_y: float | None = None
    laser_upside_down: bool = False
    reproject: bool = False  # apply the mounting offset (bearings and distances from the base)

    def manual_mounting(self) -> Mounting | None:
        """The ``--laser-*`` mounting, or None when none of those options was given."""
        given = (self.laser_yaw, self.laser_x, self.laser_y)
        if all(v is None for v in given) and not self.laser_upside_down:
            return None
        yaw, x, y = (0.0 if v is None else float(v) for v in given)
        return Mounting(yaw, x, y, self.laser_upside_down)

    def check(self) -> None:
        self.labels.check()
        if not self.base_frame.strip("/"):
            raise AisraError("--base-frame must name the robot's frame, e.g. base_link")
        try:
            manual = self.manual_mounting()
            if manual is not None:
                manual.check()
        except MountingError as e:
            raise AisraError(f"--{e.message.replace('laser_', 'laser-', 1)}") from None
        if not (math.isfinite(self.tolerance) and self.tolerance >= 0):
            raise AisraError(f"--tolerance must be a number of seconds ≥ 0, got {self.tolerance}")
        if self.match not in MATCH_KINDS:
            raise AisraError(f"--match must be one of {', '.join(MATCH_KINDS)}")
        if not self.max_age >= 0:  # also NaN; inf is allowed
            raise AisraError(
                f"--max-age must be a number of seconds ≥ 0 or inf, got {self.max_age}"
            )
        if self.stamp not in ("receive", "header"):
            raise AisraError(f"--stamp must be receive or header, got {self.stamp!r}")
        if self.classes is not None:
            parse_classes(self.classes)
        if self.beams <= 0:
            raise AisraError(f"--beams must be positive, got {self.beams}")
        try:
            check_invalid_value(self.invalid_value)
        except ScanError as e:
            raise AisraError(f"--invalid-value: {e.message}") from None
        if self.split not in SPLIT_KINDS:
            raise AisraError(f"--split must be one of {', '.join(SPLIT_KINDS)}")
        if not 0.0 < self.test_size < 1.0:
            raise AisraError(f"--test-size must be between 0 and 1, got {self.test_size}")
        if not (math.isfinite(self.block_seconds) and self.block_seconds > 0):
            raise AisraError(f"--block-seconds must be positive, got {self.block_seconds}")
        if self.format not in TABLE_FORMATS:
            raise AisraError(f"--format must be csv or parquet, got {self.format!r}")


@dataclass
class BagData:
    """What one bag gave: its scans, its label messages, and counts."""

    path: Path
    name: str
    scans: ScanBlock
    labels: pd.DataFrame
    messages: dict[str, int]
    duration_s: float
    damage: dict[str, Any] | None = None  # what was damaged and recovered (bagread salvage)
    frames: dict[str, Any] = field(default_factory=dict)  # the scan frames and their mountings


def read_bag(path: Path, name: str, options: ExtractOptions, quiet: bool) -> BagData:
    """Read the scan and label topics of one bag, streaming."""
    lo = options.labels
    with bagread.open_bag(path, salvage=options.salvage) as reader:
        if not reader.connections or reader.message_count == 0:
            raise AisraError("the bag has no messages", path)
        scan_conns = bagread.connections_for(
            reader, path, options.scan_topic, (LASER_SCAN,), "scan"
        )
        label_conns = bagread.connections_for(
            reader,
            path,
            lo.topic_name,
            LABEL_TYPES[lo.kind],
            "label",
            label_hint(reader.connections, lo.kind),
        )
        if options.stamp == "header" and any(c.msgtype == TWIST for c in label_conns):
            raise AisraError(
                f"--stamp header: {lo.topic_name} is geometry_msgs/msg/Twist, which has no "
                "header; use --stamp receive",
                path,
            )
        n_scans = sum(c.msgcount for c in scan_conns)
        mountings = BagMountings(
            reader,
            path,
            options.base_frame,
            options.manual_mounting(),
            _first_frame(reader, path, scan_conns),
        )
        scans = ScanCollector(
            max(n_scans, 1),
            beams=options.beams,
            invalid_value=options.invalid_value,
            mounting_for=mountings,
            reproject=options.reproject,
        )
        labels = LabelCollector(lo, path, sum(c.msgcount for c in label_conns))
        scan_ids = {c.id for c in scan_conns}
        header = options.stamp == "header"
        total = n_scans + sum(c.msgcount for c in label_conns)
        with progress_bar(total, name, unit="msg", quiet=quiet) as bar:
            for i, (conn, t, msg) in enumerate(
                bagread.read_messages(reader, path, scan_conns + label_conns)
            ):
                stamp = stamp_to_ns(msg.header.stamp) if header else t
                if conn.id in scan_ids:
                    scans.add(stamp, msg)
                else:
                    labels.add(stamp, msg, conn.msgtype)
                if i % 4096 == 4095:
                    bar.update(4096)
            bar.update(total - bar.n)
        duration = reader.duration / 1e9
        damage = bagread.damage_of(reader)
    block = scans.finish()
    messages = {options.scan_topic: len(block.stamps) + block.unusable, lo.topic_name: labels.n}
    return BagData(
        path,
        name,
        block,
        labels.frame(),
        messages,
        duration,
        damage.as_dict() if damage else None,
        _frames_report(mountings, block, options),
    )


def _first_frame(reader: Any, path: Path, scan_conns: list[Any]) -> str | None:
    """The ``frame_id`` of the bag's first scan (None without scans)."""
    messages = bagread.read_messages(reader, path, scan_conns)
    first = next(messages, None)
    close = getattr(messages, "close", None)
    if close is not None:
        close()  # let the reader go back to the start for the main pass
    return None if first is None else str(first[2].header.frame_id)


def _frames_report(
    mountings: BagMountings, block: ScanBlock, options: ExtractOptions
) -> dict[str, Any]:
    """``report.json``'s per-bag ``frames``: each scan frame, its mounting and where it came
    from, and what the bag's static transforms hold."""
    scan_frames = []
    for frame, n in block.frames.most_common():
        r = mountings.get(frame)
        entry = r.as_dict() | {
            "scans": n,
            "offset_applied": options.reproject and r.mounting.has_offset,
        }
        if r.source == "options":
            try:
                own = resolve(mountings.transforms, mountings.base_frame, frame)
            except AisraError:
                own = None
            entry["bag_transform"] = None if own is None else own.as_dict()
        scan_frames.append(entry)
    t = mountings.transforms
    return {
        "base_frame": mountings.base_frame,
        "scan_frames": scan_frames,
        "static_frames": t.frames,
        "static_conflicts": list(t.conflicts),
        "tf_constants_read": t.tf_read,
    }


def _frame_details(bags: list[BagData], options: ExtractOptions) -> dict[str, Any]:
    """``report.json``'s ``frame``: the grid is in the base frame; the mountings seen."""
    seen: dict[tuple[Any, ...], dict[str, Any]] = {}
    for b in bags:
        for f in b.frames.get("scan_frames", []):
            m = f["mounting"]
            key = (f["frame_id"], m["yaw_rad"], m["x"], m["y"], m["upside_down"], f["source"])
            entry = seen.setdefault(
                key,
                {"frame_id": f["frame_id"], "mounting": m, "source": f["source"], "bags": []},
            )
            entry["bags"].append(b.name)
    return {
        "grid": f"canonical beams in the robot's base frame {options.base_frame!r} "
        "(0 = the robot's ahead)",
        "base_frame": options.base_frame.lstrip("/"),
        "reprojected": options.reproject,
        "mountings": list(seen.values()),
        "assumed_base": sorted(
            {
                f"{b.name}: {f['frame_id']!r}"
                for b in bags
                for f in b.frames.get("scan_frames", [])
                if f["source"] == "none"
            }
        ),
    }


def match_labels(
    scan_stamps: npt.NDArray[np.int64], labels: pd.DataFrame, tolerance_ns: int
) -> npt.NDArray[np.int64]:
    """Class index of the label message nearest each scan within the tolerance, else −1."""
    return match(scan_stamps, labels, MatchRule("nearest", tolerance_s=tolerance_ns / 1e9))


def _bag_names(paths: list[Path]) -> list[str]:
    names = [p.name for p in paths]
    if len(set(names)) == len(names):
        return names
    return [str(p) for p in paths]


def _geometry_report(bags: list[BagData]) -> list[dict[str, Any]]:
    seen: Counter[ScanGeometry] = Counter()
    for b in bags:
        seen.update(b.scans.geometries)
    rows = []
    for g, n in seen.most_common():
        rows.append(
            {
                "beams": g.count,
                "angle_min_deg": round(math.degrees(g.angle_min), 4),
                "angle_increment_deg": round(math.degrees(g.angle_increment), 6),
                "field_of_view_deg": round(math.degrees(g.field_of_view), 3),
                "range_min": g.range_min,
                "range_max": g.range_max,
                "scans": n,
            }
        )
    return rows


def _rate(stamps: npt.NDArray[np.int64]) -> float | None:
    if len(stamps) < 2:
        return None
    span = (stamps.max() - stamps.min()) / 1e9
    return round((len(stamps) - 1) / span, 3) if span > 0 else None


@dataclass
class _Kept:
    """The rows of one bag that stay in the dataset."""

    bag: BagData
    keep: npt.NDArray[np.intp]
    classes: npt.NDArray[np.int64]
    blocks: npt.NDArray[np.int64]
    # linear.x and angular.z of the label message of each kept row (NaN for joystick labels)
    twist: npt.NDArray[np.float64]


def _twist(labels: pd.DataFrame, rows: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
    """``(len(rows), 2)``: the matched label messages' linear.x and angular.z (NaN without)."""
    out = np.full((len(rows), 2), np.nan)
    if "linear_x" in labels and "angular_z" in labels and len(rows):
        out[:, 0] = labels["linear_x"].to_numpy(dtype=np.float64)[rows]
        out[:, 1] = labels["angular_z"].to_numpy(dtype=np.float64)[rows]
    return out


def _match_all(
    bags: list[BagData], options: ExtractOptions, dropped: dict[str, int]
) -> tuple[list[_Kept], dict[str, Any]]:
    rule = MatchRule(options.match, options.tolerance, options.max_age)
    other = alternative(rule)
    labelled = {rule.kind: 0, other.kind: 0}
    unlabelled: dict[MatchKind, dict[str, int]] = {
        k: dict.fromkeys(DROP_REASONS[k], 0) for k in (rule.kind, other.kind)
    }
    timing = []
    wanted = set(options.classes) if options.classes is not None else set(CLASS_NAMES)
    keep_index = np.array([CLASS_INDEX[c] for c in CLASS_NAMES if c in wanted])
    kept = []
    block_offset = 0
    for bag in bags:
        s = bag.scans
        dropped[DROP_UNUSABLE] += s.unusable
        rows = match_rows(s.stamps, bag.labels, rule)
        cls = classes_of(rows, bag.labels)
        for r, c in ((rule, cls), (other, match(s.stamps, bag.labels, other))):
            for k, v in drop_counts(c, r.kind).items():
                unlabelled[r.kind][k] += v
            labelled[r.kind] += int((c >= 0).sum())
        timing.append((bag.name, gaps(bag.labels["stamp_ns"].to_numpy(), s.stamps)))
        no_label = cls < 0
        filtered = ~no_label & ~np.isin(cls, keep_index)
        for k, v in drop_counts(cls, rule.kind).items():
            dropped[k] += v
        dropped[DROP_FILTERED] += int(filtered.sum())
        keep = np.flatnonzero(~no_label & ~filtered)
        start = int(s.stamps.min()) if len(s.stamps) else 0
        blocks = block_ids(s.stamps, start, options.block_seconds) + block_offset
        block_offset = int(blocks.max()) + 1 if len(blocks) else block_offset
        kept.append(_Kept(bag, keep, cls[keep], blocks[keep], _twist(bag.labels, rows[keep])))
    lo = options.labels
    return kept, matching_report(rule, labelled, unlabelled, timing, lo.topic_name, lo.kind)


def extract(
    paths: list[Path],
    out_dir: Path,
    options: ExtractOptions,
    *,
    quiet: bool = False,
) -> dict[str, Any]:
    """Run the whole extraction; returns the report (also written as ``report.json``)."""
    options.check()
    if not paths:
        raise AisraError("no bag given")
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise AisraError("output path exists and is not a folder", out_dir)
    names = _bag_names(paths)
    bags = [read_bag(p, n, options, quiet) for p, n in zip(paths, names, strict=True)]

    dropped = dict.fromkeys((*DROP_REASONS[options.match], DROP_FILTERED, DROP_UNUSABLE), 0)
    parts, matching = _match_all(bags, options, dropped)
    scans_read = sum(len(b.scans.stamps) + b.scans.unusable for b in bags)
    kept = sum(len(p.keep) for p in parts)
    if kept == 0:
        reasons = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in dropped.items() if v)
        where = bags[0].path if len(bags) == 1 else f"{len(bags)} bags"
        raise AisraError(
            f"no scan was kept out of {scans_read} read ({reasons or 'no scans'}); "
            f"check {_match_options(options)}, --stamp and --classes",
            where,
        )
    assert kept + sum(dropped.values()) == scans_read

    class_names = np.asarray(CLASS_NAMES)
    labels = class_names[np.concatenate([p.classes for p in parts])]
    blocks = np.concatenate([p.blocks for p in parts])
    if options.split == "stratified":
        split = stratified_split(labels, options.test_size, options.seed)
    else:
        split = block_split(labels, blocks, options.test_size, options.seed)
    is_test = split.is_test

    ext = options.format
    with Staging() as stage:
        extra_files = {}
        if options.per_topic:  # before the dropped rows are squeezed out
            _write_per_topic(bags, out_dir, stage, ext)
            extra_files = {"scans": f"scans.{ext}", "labels": f"labels.{ext}"}
        tables, train_parts, row = [], [], 0
        for p in parts:
            n = compact_rows(p.bag.scans.ranges, p.keep)
            x = p.bag.scans.ranges[:n]
            test = is_test[row : row + n]
            train_parts.append(x[~test])
            tables.append(
                table_part(
                    stamp_ns=p.bag.scans.stamps[p.keep],
                    bag=p.bag.name,
                    block=p.blocks,
                    ranges=x,
                    label=labels[row : row + n],
                    is_test=test,
                )
            )
            row += n
        scaler = fit_scaler(train_parts)
        del train_parts
        invalid = np.concatenate([b.scans.invalid for b in bags])
        details: dict[str, Any] = {
            "bags": [
                {
                    "path": str(b.path),
                    "name": b.name,
                    "duration_s": round(b.duration_s, 3),
                    "messages": b.messages,
                    "scan_rate_hz": _rate(b.scans.stamps),
                    "damage": b.damage,
                    "frames": b.frames,
                }
                for b in bags
            ],
            "messages_read": dict(sum((Counter(b.messages) for b in bags), Counter())),
            "scans": {"read": scans_read, "kept": kept, "dropped": dropped},
            "matching": matching,
            "split": split.report(options.split),
            "invalid_returns_per_scan": round(float(invalid.mean()), 3) if len(invalid) else 0.0,
            "geometry": _geometry_report(bags),
            "frame": _frame_details(bags, options),
            "options": _options_dict(options),
        }
        if options.labels.kind != "joy":  # a twist: the classes' velocities as driven
            twist = np.concatenate([p.twist for p in parts])
            details[VELOCITIES_KEY] = {
                "source": f"{options.labels.topic_name}: median linear.x, angular.z of train rows",
                "classes": class_velocities(labels, twist, ~is_test),
            }
        report = write_dataset(
            out_dir,
            tables,
            ext,
            scaler,
            invalid_value=options.invalid_value,
            extra_files=extra_files,
            details=details,
            place=stage.path,
        )
        stage.commit()
    return report


def _write_per_topic(bags: list[BagData], out_dir: Path, stage: Staging, ext: str) -> None:
    """``scans`` (every usable scan read) and ``labels`` (raw label fields), keyed by stamp."""
    beams = bags[0].scans.ranges.shape[1]
    scans = [
        {
            STAMP_NS: b.scans.stamps,
            BAG: np.full(len(b.scans.stamps), b.name),
            **dict(zip(range_columns(beams), b.scans.ranges.T, strict=True)),
        }
        for b in bags
    ]
    write_table(scans, stage.path(out_dir / f"scans.{ext}"), ext)
    frames = []
    for b in bags:
        f = b.labels.copy()
        f.insert(1, BAG, b.name)
        f[LABEL] = np.asarray(CLASS_NAMES)[f.pop("class_index").to_numpy()]
        frames.append(f)
    labels = pd.concat(frames, ignore_index=True)
    columns = {k: labels[k].to_numpy() for k in labels.columns}
    write_table([columns], stage.path(out_dir / f"labels.{ext}"), ext)


def _match_options(options: ExtractOptions) -> str:
    if options.match == "last":
        return f"--max-age ({options.max_age} s)"
    return f"--tolerance ({options.tolerance} s) or --match last"


def _options_dict(options: ExtractOptions) -> dict[str, Any]:
    d = asdict(options)
    if math.isinf(d["max_age"]):
        d["max_age"] = None  # JSON has no infinity: null is no limit
    d["labels"]["topic"] = options.labels.topic_name
    if d["classes"] is not None:
        d["classes"] = list(d["classes"])
    return d
