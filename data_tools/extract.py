"""``aisra-extract bag``: bags → labelled, split dataset with a train-only min-max scaler."""

from __future__ import annotations

import math
import sys
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import pandas as pd
from tqdm import tqdm

from aisra.artifact import sha256_file
from aisra.atomic import Staging, write_json
from aisra.errors import AisraError
from aisra.labels import CLASS_INDEX, CLASS_NAMES, parse_classes
from aisra.scan import DEFAULT_BEAMS, RANGE_MAX, InvalidValue, ScanGeometry
from data_tools import bagread
from data_tools.bagwrite import LASER_SCAN, TWIST
from data_tools.labelsource import LABEL_TYPES, LabelCollector, LabelOptions
from data_tools.scans import ScanBlock, ScanCollector
from data_tools.split import SPLIT_KINDS, SplitKind, block_ids, block_split, stratified_split
from data_tools.tables import range_columns, write_table

StampSource = Literal["receive", "header"]
OutputFormat = Literal["csv", "parquet"]
DROP_NO_LABEL = "no_label_within_tolerance"
DROP_FILTERED = "class_filtered"
DROP_UNUSABLE = "unusable_scan"


@dataclass(frozen=True)
class ExtractOptions:
    scan_topic: str = "/scan"
    labels: LabelOptions = field(default_factory=LabelOptions)
    tolerance: float = 0.1  # seconds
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

    def check(self) -> None:
        self.labels.check()
        if not (math.isfinite(self.tolerance) and self.tolerance >= 0):
            raise AisraError(f"--tolerance must be a number of seconds ≥ 0, got {self.tolerance}")
        if self.stamp not in ("receive", "header"):
            raise AisraError(f"--stamp must be receive or header, got {self.stamp!r}")
        if self.classes is not None:
            parse_classes(self.classes)
        if self.beams <= 0:
            raise AisraError(f"--beams must be positive, got {self.beams}")
        if self.invalid_value != RANGE_MAX and not (
            isinstance(self.invalid_value, float | int) and math.isfinite(self.invalid_value)
        ):
            raise AisraError(f"--invalid-value must be a number or range_max: {self.invalid_value}")
        if self.split not in SPLIT_KINDS:
            raise AisraError(f"--split must be one of {', '.join(SPLIT_KINDS)}")
        if not 0.0 < self.test_size < 1.0:
            raise AisraError(f"--test-size must be between 0 and 1, got {self.test_size}")
        if not (math.isfinite(self.block_seconds) and self.block_seconds > 0):
            raise AisraError(f"--block-seconds must be positive, got {self.block_seconds}")
        if self.format not in ("csv", "parquet"):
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


def read_bag(path: Path, name: str, options: ExtractOptions, quiet: bool) -> BagData:
    """Read the scan and label topics of one bag, streaming."""
    lo = options.labels
    with bagread.open_bag(path) as reader:
        if not reader.connections or reader.message_count == 0:
            raise AisraError("the bag has no messages", path)
        scan_conns = bagread.connections_for(
            reader, path, options.scan_topic, (LASER_SCAN,), "scan"
        )
        label_conns = bagread.connections_for(
            reader, path, lo.topic_name, LABEL_TYPES[lo.kind], "label"
        )
        if options.stamp == "header" and any(c.msgtype == TWIST for c in label_conns):
            raise AisraError(
                f"--stamp header: {lo.topic_name} is geometry_msgs/msg/Twist, which has no "
                "header; use --stamp receive",
                path,
            )
        n_scans = sum(c.msgcount for c in scan_conns)
        scans = ScanCollector(
            max(n_scans, 1), beams=options.beams, invalid_value=options.invalid_value
        )
        labels = LabelCollector(lo, path)
        scan_ids = {c.id for c in scan_conns}
        messages: Counter[str] = Counter()
        header = options.stamp == "header"
        total = n_scans + sum(c.msgcount for c in label_conns)
        with tqdm(
            total=total, desc=name, unit="msg", file=sys.stderr, disable=quiet, leave=False
        ) as bar:
            for i, (conn, t, msg) in enumerate(
                bagread.read_messages(reader, path, scan_conns + label_conns)
            ):
                stamp = bagread.stamp_ns(msg) if header else t
                if conn.id in scan_ids:
                    scans.add(stamp, msg)
                else:
                    labels.add(stamp, msg, conn.msgtype)
                messages[conn.topic] += 1
                if i % 4096 == 4095:
                    bar.update(4096)
            bar.update(total - bar.n)
        duration = reader.duration / 1e9
    block = scans.finish()
    return BagData(path, name, block, labels.frame(), dict(messages), duration)


def match_labels(
    scan_stamps: npt.NDArray[np.int64], labels: pd.DataFrame, tolerance_ns: int
) -> npt.NDArray[np.int64]:
    """Class index of the label message nearest each scan within the tolerance, else −1."""
    if len(scan_stamps) == 0:
        return np.zeros(0, dtype=np.int64)
    if labels.empty:
        return np.full(len(scan_stamps), -1, dtype=np.int64)
    order = np.argsort(scan_stamps, kind="stable")
    left = pd.DataFrame({"stamp_ns": scan_stamps[order]})
    merged = pd.merge_asof(
        left,
        labels[["stamp_ns", "class_index"]],
        on="stamp_ns",
        direction="nearest",
        tolerance=tolerance_ns,
    )
    out = np.empty(len(scan_stamps), dtype=np.int64)
    out[order] = merged["class_index"].fillna(-1).to_numpy(dtype=np.int64)
    return out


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


def _histogram(labels: npt.NDArray[np.str_]) -> dict[str, int]:
    counts = Counter(labels.tolist())
    return {c: counts[c] for c in CLASS_NAMES if counts[c]}


def fit_scaler(x: npt.NDArray[np.float32], chunk: int = 16384) -> dict[str, Any]:
    """scikit-learn's ``MinMaxScaler`` fitted chunk by chunk (bounded memory), as a dict."""
    from sklearn.preprocessing import MinMaxScaler

    from aisra.scaler import scaler_to_dict

    scaler = MinMaxScaler()
    for start in range(0, len(x), chunk):
        scaler.partial_fit(x[start : start + chunk])
    return scaler_to_dict(scaler)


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
    names = _bag_names(paths)
    bags = [read_bag(p, n, options, quiet) for p, n in zip(paths, names, strict=True)]

    tolerance_ns = round(options.tolerance * 1e9)
    keep_classes = (
        set(parse_classes(options.classes)) if options.classes is not None else set(CLASS_NAMES)
    )
    keep_index = np.array([CLASS_INDEX[c] for c in CLASS_NAMES if c in keep_classes])
    dropped = {DROP_NO_LABEL: 0, DROP_FILTERED: 0, DROP_UNUSABLE: 0}
    parts: list[tuple[BagData, npt.NDArray[np.intp], npt.NDArray[np.int64], npt.NDArray[np.int64]]]
    parts = []
    block_offset = 0
    for bag in bags:
        s = bag.scans
        dropped[DROP_UNUSABLE] += s.unusable
        cls = match_labels(s.stamps, bag.labels, tolerance_ns)
        no_label = cls < 0
        filtered = ~no_label & ~np.isin(cls, keep_index)
        dropped[DROP_NO_LABEL] += int(no_label.sum())
        dropped[DROP_FILTERED] += int(filtered.sum())
        keep = np.flatnonzero(~no_label & ~filtered)
        start = int(s.stamps.min()) if len(s.stamps) else 0
        blocks = block_ids(s.stamps, start, options.block_seconds) + block_offset
        block_offset = int(blocks.max()) + 1 if len(blocks) else block_offset
        parts.append((bag, keep, cls, blocks))
    scans_read = sum(len(b.scans.stamps) + b.scans.unusable for b in bags)
    kept = sum(len(p[1]) for p in parts)
    if kept == 0:
        reasons = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in dropped.items() if v)
        where = bags[0].path if len(bags) == 1 else f"{len(bags)} bags"
        raise AisraError(
            f"no scan was kept out of {scans_read} read ({reasons or 'no scans'}); "
            f"check --tolerance ({options.tolerance} s), --stamp and --classes",
            where,
        )

    # Assemble the kept rows of every bag in bag order (one copy of the kept ranges).
    # Column-major, so that each range column is contiguous and goes to Arrow without a copy.
    x = np.empty((options.beams, kept), dtype=np.float32).T
    stamps = np.empty(kept, dtype=np.int64)
    blocks_all = np.empty(kept, dtype=np.int64)
    cls_all = np.empty(kept, dtype=np.int64)
    bag_index = np.empty(kept, dtype=np.int64)
    row = 0
    for b, (bag, keep, cls, blocks) in enumerate(parts):
        n = len(keep)
        x[row : row + n] = bag.scans.ranges[keep]
        stamps[row : row + n] = bag.scans.stamps[keep]
        blocks_all[row : row + n] = blocks[keep]
        cls_all[row : row + n] = cls[keep]
        bag_index[row : row + n] = b
        row += n
    labels = np.asarray(CLASS_NAMES, dtype=object)[cls_all].astype(str)
    if options.split == "stratified":
        is_test = stratified_split(labels, options.test_size, options.seed)
    else:
        is_test = block_split(labels, blocks_all, options.test_size, options.seed)
    scaler = fit_scaler(x[~is_test])
    split = np.where(is_test, "test", "train")

    invalid = np.concatenate([b.scans.invalid for b in bags])
    report: dict[str, Any] = {
        "bags": [
            {
                "path": str(b.path),
                "name": b.name,
                "duration_s": round(b.duration_s, 3),
                "messages": b.messages,
                "scan_rate_hz": _rate(b.scans.stamps),
            }
            for b in bags
        ],
        "messages_read": dict(sum((Counter(b.messages) for b in bags), Counter())),
        "scans": {"read": scans_read, "kept": kept, "dropped": dropped},
        "invalid_returns_per_scan": round(float(invalid.mean()), 3) if len(invalid) else 0.0,
        "classes": [c for c in CLASS_NAMES if c in set(labels.tolist())],
        "splits": {
            "train": _histogram(labels[~is_test]),
            "test": _histogram(labels[is_test]),
        },
        "geometry": _geometry_report(bags),
        "preprocessing": {"beams": options.beams, "invalid_value": options.invalid_value},
        "options": _options_dict(options),
    }
    assert kept + sum(dropped.values()) == scans_read

    data = {
        "stamp_ns": stamps,
        "bag": np.asarray(names)[bag_index],
        "block": blocks_all,
        **dict(zip(range_columns(options.beams), x.T, strict=True)),
        "label": labels,
        "split": split,
    }
    ext = options.format
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise AisraError("output path exists and is not a folder", out_dir)
    with Staging() as stage:
        dataset_path = out_dir / f"dataset.{ext}"
        tmp = stage.path(dataset_path)
        write_table(data, tmp, ext)
        report["files"] = {"dataset": dataset_path.name, "scaler": "scaler.json"}
        report["dataset_sha256"] = sha256_file(tmp)
        if options.per_topic:
            _write_per_topic(bags, out_dir, stage, ext)
            report["files"] |= {"scans": f"scans.{ext}", "labels": f"labels.{ext}"}
        write_json(stage.path(out_dir / "scaler.json"), scaler)
        write_json(stage.path(out_dir / "report.json"), report)
        stage.commit()
    return report


def _write_per_topic(bags: list[BagData], out_dir: Path, stage: Staging, ext: str) -> None:
    """``scans`` (every usable scan read) and ``labels`` (raw label fields), keyed by stamp."""
    n = sum(len(b.scans.stamps) for b in bags)
    beams = bags[0].scans.ranges.shape[1]
    ranges = np.concatenate([b.scans.ranges for b in bags]) if n else np.zeros((0, beams))
    scans = {
        "stamp_ns": np.concatenate([b.scans.stamps for b in bags]),
        "bag": [b.name for b in bags for _ in range(len(b.scans.stamps))],
        **dict(zip(range_columns(beams), ranges.T, strict=True)),
    }
    write_table(scans, stage.path(out_dir / f"scans.{ext}"), ext)
    frames = []
    for b in bags:
        f = b.labels.copy()
        f.insert(1, "bag", b.name)
        f["label"] = np.asarray(CLASS_NAMES, dtype=object)[f.pop("class_index").to_numpy()]
        frames.append(f)
    labels = pd.concat(frames, ignore_index=True)
    write_table(
        {k: labels[k].to_numpy() for k in labels.columns},
        stage.path(out_dir / f"labels.{ext}"),
        ext,
    )


def _options_dict(options: ExtractOptions) -> dict[str, Any]:
    d = asdict(options)
    d["labels"]["topic"] = options.labels.topic_name
    if d["classes"] is not None:
        d["classes"] = list(d["classes"])
    return d
