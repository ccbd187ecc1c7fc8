"""``aisra-extract``: ``bag`` builds a dataset from bags, ``info`` describes a bag."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from aisra.cli import add_command, run_cli
from aisra.errors import AisraError, ScanError
from aisra.labels import parse_classes
from aisra.scan import DEFAULT_BEAMS, RANGE_MAX, InvalidValue, check_invalid_value
from data_tools.dataset_format import TABLE_FORMATS
from data_tools.extract import ExtractOptions, extract
from data_tools.info import bag_info, format_info
from data_tools.labelsource import DEFAULT_TOPICS, LABEL_KINDS, LabelOptions
from data_tools.summary import format_summary


def _invalid_value(text: str) -> InvalidValue:
    """argparse ``type=`` for ``--invalid-value``: a finite number or ``range_max``."""
    try:
        return check_invalid_value(text if text == RANGE_MAX else float(text))
    except (ScanError, ValueError):
        raise argparse.ArgumentTypeError(f"must be a finite number or {RANGE_MAX}") from None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="aisra-extract", description="Turn ROS bags into AISRA datasets."
    )
    sub = p.add_subparsers(dest="command", required=True)

    b = add_command(sub, "bag", cmd_bag, help="bags → dataset.csv, scaler.json, report.json")
    b.add_argument("bags", nargs="+", type=Path, metavar="BAG")
    b.add_argument("-o", "--output", type=Path, required=True, metavar="DIR")
    b.add_argument("--scan-topic", default="/scan")
    b.add_argument("--labels", choices=LABEL_KINDS, default="joy", help="label source")
    for kind in LABEL_KINDS:
        b.add_argument(
            f"--{kind.replace('_', '-')}-topic",
            dest=f"{kind}_topic",
            default=DEFAULT_TOPICS[kind],
            help=f"topic of the {kind} label source (default {DEFAULT_TOPICS[kind]})",
        )
    b.add_argument("--joy-linear-axis", type=int, default=1)
    b.add_argument("--joy-angular-axis", type=int, default=0)
    b.add_argument("--deadzone", type=float, default=0.1, help="joystick deadzone")
    b.add_argument("--linear-threshold", type=float, default=0.02, help="m/s, Twist/Odometry")
    b.add_argument("--angular-threshold", type=float, default=0.1, help="rad/s, Twist/Odometry")
    b.add_argument("--tolerance", type=float, default=0.1, help="seconds (default 0.1)")
    b.add_argument(
        "--match",
        choices=("nearest", "last"),
        default="nearest",
        help="nearest: the label nearest in time within --tolerance (default); last: the latest "
        "label before the scan, at most --max-age old (commands held until the next one)",
    )
    b.add_argument(
        "--max-age",
        type=float,
        default=1.0,
        help="seconds, --match last (default 1; inf: no limit)",
    )
    b.add_argument("--stamp", choices=("receive", "header"), default="receive")
    b.add_argument("--classes", default=None, help="keep only these, e.g. forward,left,right")
    b.add_argument("--beams", type=int, default=DEFAULT_BEAMS)
    b.add_argument("--invalid-value", type=_invalid_value, default=RANGE_MAX)
    b.add_argument("--split", choices=("stratified", "blocks"), default="stratified")
    b.add_argument("--test-size", type=float, default=0.25)
    b.add_argument("--seed", type=int, default=42)
    b.add_argument("--block-seconds", type=float, default=10.0)
    b.add_argument("--per-topic", action="store_true", help="also write scans and labels tables")
    b.add_argument("--format", choices=TABLE_FORMATS, default="csv")
    m = b.add_argument_group(
        "the laser's mounting",
        "Scans are resampled in the robot's base frame. The mounting of each scan's frame_id comes "
        "from the bag's static transforms (/tf_static, and /tf's constant ones); the --laser-* "
        "options give it by hand (for every bag) instead. With neither, the scan frame is taken "
        "as the base frame, and the summary says so.",
    )
    m.add_argument("--base-frame", default="base_link", help="the robot's frame (base_footprint…)")
    m.add_argument("--laser-yaw", type=float, help="rad, the laser's yaw on the robot, CCW")
    m.add_argument("--laser-x", type=float, help="m, the laser's offset ahead of the base origin")
    m.add_argument("--laser-y", type=float, help="m, the laser's offset to the left")
    m.add_argument("--laser-upside-down", action="store_true", help="the laser is upside down")
    m.add_argument(
        "--reproject",
        action="store_true",
        help="apply the mounting offset: bearings and distances from the base origin",
    )
    b.add_argument(
        "--no-salvage",
        dest="salvage",
        action="store_false",
        help="refuse a damaged bag (default: read it up to the damage, with a warning)",
    )

    i = add_command(
        sub,
        "info",
        cmd_info,
        help="topics, counts, duration and scan geometry of a bag",
        quiet=False,
    )
    i.add_argument("bags", nargs="+", type=Path, metavar="BAG")
    i.add_argument("--scan-topic", default="/scan")
    i.add_argument("--base-frame", default="base_link", help="the robot's frame, for the mounting")
    i.add_argument("--json", action="store_true", help="print JSON")

    lib = add_command(
        sub,
        "masks",
        cmd_masks,
        help="bags → a mask library (.npz): which returns were invalid, without the ranges",
        quiet=False,
    )
    lib.add_argument("bags", nargs="+", type=Path, metavar="BAG")
    lib.add_argument("-o", "--output", type=Path, required=True, metavar="LIB.npz")
    lib.add_argument("--scan-topic", default="/scan")
    return p


def cmd_info(args: argparse.Namespace) -> int:
    for path in args.bags:
        info = bag_info(path, args.scan_topic, args.base_frame)
        print(json.dumps(info, indent=2) if args.json else format_info(info))
    return 0


def cmd_masks(args: argparse.Namespace) -> int:
    from data_tools.mask_library import library_from_bags, save_library

    out: Path = args.output
    if out.suffix != ".npz":
        raise AisraError("the mask library must be an .npz file", out)
    if out.exists():
        raise AisraError("exists already; not overwriting", out)
    lib = library_from_bags(args.bags, args.scan_topic)
    save_library(lib, out)
    summary = {
        "library": str(out),
        "scans": len(lib),
        "beams": lib.beams,
        "recordings": len(lib.names),
        "invalid_share": round(float(lib.masks.mean()), 4),
    }
    print(json.dumps(summary))
    return 0


def cmd_bag(args: argparse.Namespace) -> int:
    options = ExtractOptions(
        scan_topic=args.scan_topic,
        labels=LabelOptions(
            kind=args.labels,
            topic=getattr(args, f"{args.labels}_topic"),
            linear_axis=args.joy_linear_axis,
            angular_axis=args.joy_angular_axis,
            deadzone=args.deadzone,
            linear_threshold=args.linear_threshold,
            angular_threshold=args.angular_threshold,
        ),
        tolerance=args.tolerance,
        match=args.match,
        max_age=args.max_age,
        stamp=args.stamp,
        classes=parse_classes(args.classes) if args.classes is not None else None,
        beams=args.beams,
        invalid_value=args.invalid_value,
        split=args.split,
        test_size=args.test_size,
        seed=args.seed,
        block_seconds=args.block_seconds,
        per_topic=args.per_topic,
        format=args.format,
        salvage=args.salvage,
        base_frame=args.base_frame,
        laser_yaw=args.laser_yaw,
        laser_x=args.laser_x,
        laser_y=args.laser_y,
        laser_upside_down=args.laser_upside_down,
        reproject=args.reproject,
    )
    report = extract(list(args.bags), args.output, options, quiet=args.quiet)
    print(format_summary(report, args.output))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli(build_parser(), argv=argv)


if __name__ == "__main__":
    sys.exit(main())

__all__ = ["AisraError", "build_parser", "main"]
