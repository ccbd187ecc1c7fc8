"""Extraction benchmark at the source study's scale.

Writes a synthetic bag (default 365,000 LDS-01 scans of 360 beams at 5 Hz plus joystick messages at
10 Hz, about 20 hours of driving), then measures in one run, each in a fresh process:

- the floor: ``rosbags`` opening the bag and deserialising every scan and joystick message;
- ``aisra-extract bag`` to CSV and to Parquet (``--match nearest``, the default), and to CSV
  with ``--match last`` (the latest joystick message before each scan, at most 1 s old);
- the matching step alone, both rules on the same stamps, in this process (best of 5);

and prints wall times, ratios to the floor and peak memory (max RSS of each process).

    python benchmarks/bench_extract.py                 # full size
    python benchmarks/bench_extract.py --scans 20000   # a quick look
    python benchmarks/bench_extract.py --steps match   # only the matching step (fast)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from data_tools.bagwrite import BAG_FORMATS, BagWriter

FLOOR_CODE = """
import sys
from pathlib import Path
from rosbags.highlevel import AnyReader
n = 0
with AnyReader([Path(sys.argv[1])]) as reader:
    for conn, t, raw in reader.messages():
        reader.deserialize(raw, conn.msgtype)
        n += 1
print(n)
"""


def write_bag(path: Path, fmt: str, scans: int, seed: int = 0) -> None:
    """LDS-01-like scans (mm resolution, ~2% missing returns) and a joystick at 10 Hz."""
    rng = np.random.default_rng(seed)
    base = rng.uniform(0.3, 3.4, size=(64, 360)).astype(np.float32)
    t0 = 1_700_000_000_000_000_000
    scan_ns, joy_ns = 200_000_000, 100_000_000
    patterns = [[0.0, 1.0], [1.0, 0.0], [-1.0, 0.0], [1.0, 1.0], [0.0, 0.0]]
    with BagWriter(path, fmt) as w:  # type: ignore[arg-type]
        for k in range(scans):
            t = t0 + k * scan_ns
            r = np.round(base[k % 64] + rng.normal(0, 0.01, 360).astype(np.float32), 3)
            r[rng.random(360) < 0.02] = 0.0
            w.write_scan(
                "/scan",
                t,
                r,
                angle_min=0.0,
                angle_increment=math.pi / 180,
                range_min=0.12,
                range_max=3.5,
            )
            axes = patterns[(k // 50) % len(patterns)]
            for j in range(2):
                w.write_joy(
                    "/joy", t + 40_000_000 + j * joy_ns, [axes[0], axes[1]] + [0.0] * 18, [0] * 17
                )


def time_matching(scans: int, repeat: int = 5) -> dict[str, dict[str, float]]:
    """Seconds of ``data_tools.match.match`` for each rule on this benchmark's stamps (best of N).

    The same stamps as :func:`write_bag` writes: a scan every 200 ms, two joystick messages
    40 and 140 ms after it; classes as the five axis patterns give them.
    """
    import pandas as pd

    from data_tools.match import MatchRule, match

    t0 = 1_700_000_000_000_000_000
    scan_ns = t0 + np.arange(scans, dtype=np.int64) * 200_000_000
    joy_ns = np.repeat(scan_ns, 2) + np.tile([40_000_000, 140_000_000], scans)
    classes = np.repeat((np.arange(scans) // 50) % 5, 2)
    labels = pd.DataFrame({"stamp_ns": joy_ns, "class_index": classes})
    out: dict[str, dict[str, float]] = {}
    for rule in (MatchRule("nearest", tolerance_s=0.1), MatchRule("last", max_age_s=1.0)):
        best = math.inf
        for _ in range(repeat):
            start = time.perf_counter()
            cls = match(scan_ns, labels, rule)
            best = min(best, time.perf_counter() - start)
        out[rule.kind] = {"seconds": round(best, 4), "labelled": int((cls >= 0).sum())}
    return out


def timed(cmd: list[str]) -> tuple[float, float]:
    """(wall seconds, peak RSS in MB) of a child process."""
    start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"benchmark step failed: {' '.join(cmd)}")
    return wall, usage.ru_maxrss / 1024


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--scans", type=int, default=365_000)
    p.add_argument("--format", choices=BAG_FORMATS, default="rosbag1")
    p.add_argument("--workdir", type=Path, default=None, help="keep the bag here")
    p.add_argument("--json", type=Path, default=None, help="also write the figures here")
    p.add_argument(
        "--steps",
        choices=("all", "match"),
        default="all",
        help="all: every step (default); match: only the matching step, no bag written",
    )
    args = p.parse_args(argv)

    matching = time_matching(args.scans)
    near, last = matching["nearest"]["seconds"], matching["last"]["seconds"]
    print(
        f"matching alone, {args.scans} scans × {2 * args.scans} joystick stamps (best of 5): "
        f"nearest {near:.3f} s, last {last:.3f} s ({100 * (last / near - 1):+.0f} %)"
    )
    if args.steps == "match":
        if args.json:
            args.json.write_text(json.dumps({"scans": args.scans, "matching": matching}, indent=2))
        return 0

    work = args.workdir or Path(tempfile.mkdtemp(prefix="aisra-bench-extract-"))
    work.mkdir(parents=True, exist_ok=True)
    bag = work / (
        f"study_{args.scans}.bag"
        if args.format == "rosbag1"
        else f"study_{args.scans}_{args.format}"
    )
    if not bag.exists():
        print(
            f"writing {bag} ({args.scans} scans, {2 * args.scans} joystick messages)…",
            file=sys.stderr,
        )
        t = time.perf_counter()
        write_bag(bag, args.format, args.scans)
        print(f"  written in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    size = sum(f.stat().st_size for f in ([bag] if bag.is_file() else bag.iterdir()))

    py = sys.executable
    extract = [py, "-m", "data_tools.cli", "bag", str(bag), "--quiet"]
    runs = {
        "floor (rosbags read + deserialise)": [py, "-c", FLOOR_CODE, str(bag)],
        "aisra-extract bag → CSV": [*extract, "-o", str(work / "csv")],
        "aisra-extract bag → Parquet": [*extract, "-o", str(work / "pq"), "--format", "parquet"],
        "aisra-extract bag → CSV, --match last": [
            *extract,
            "-o",
            str(work / "last"),
            "--match",
            "last",
        ],
    }
    results = {}
    for name, cmd in runs.items():
        print(f"running {name}…", file=sys.stderr)
        wall, rss = timed(cmd)
        results[name] = {"seconds": round(wall, 2), "peak_rss_mb": round(rss, 1)}
    floor = results["floor (rosbags read + deserialise)"]["seconds"]
    print(
        f"\nbag: {args.scans} scans + {2 * args.scans} joystick messages, {args.format}, "
        f"{size / 1e6:.0f} MB; {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores"
    )
    print(f"{'step':<40} {'wall s':>8} {'× floor':>8} {'peak MB':>9}")
    for name, r in results.items():
        r["ratio_to_floor"] = round(r["seconds"] / floor, 2)
        print(
            f"{name:<40} {r['seconds']:>8.1f} {r['ratio_to_floor']:>8.2f} {r['peak_rss_mb']:>9.0f}"
        )
    csv_size = (work / "csv" / "dataset.csv").stat().st_size
    pq_size = (work / "pq" / "dataset.parquet").stat().st_size
    print(f"dataset.csv {csv_size / 1e6:.0f} MB, dataset.parquet {pq_size / 1e6:.0f} MB")
    csv_s = results["aisra-extract bag → CSV"]["seconds"]
    last_s = results["aisra-extract bag → CSV, --match last"]["seconds"]
    print(f"--match last over --match nearest, CSV end to end: {100 * (last_s / csv_s - 1):+.1f} %")
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "scans": args.scans,
                    "format": args.format,
                    "bag_mb": size / 1e6,
                    "results": results,
                    "matching": matching,
                },
                indent=2,
            )
        )
    if args.workdir is None:
        shutil.rmtree(work)
    return 0


if __name__ == "__main__":
    sys.exit(main())
