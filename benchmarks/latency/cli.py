"""``aisra-bench``: the latency benchmark, per scan and (``--ros``) end to end through ROS 2."""

from __future__ import annotations

import argparse
import datetime as dt
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from aisra.atomic import write_json, write_text
from aisra.cli import common_options, positive_float, positive_int, run_cli
from aisra.errors import AisraError
from benchmarks.latency.markers import (
    markers_cpu_lines,
    markers_goal,
    markers_line,
    run_markers_cpu,
)
from benchmarks.latency.models import build_default_model, torch_available
from benchmarks.latency.per_scan import PerScanConfig, run_per_scan
from benchmarks.latency.platform_info import platform_info
from benchmarks.latency.report import (
    REFERENCES,
    add_ratios,
    controller_line,
    goals,
    markdown,
    text_table,
)
from data_tools.progress import progress_bar
from ros_nodes.params import EXECUTORS


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="aisra-bench",
        parents=[common_options()],
        description="Latency of the scan → command path: per scan in one process, and end to "
        "end through ROS 2 with --ros. Writes bench.json and bench.md to -o DIR.",
    )
    p.add_argument(
        "--model",
        type=Path,
        help="model directory (model.onnx + model.json); default: the 360-184-184-3 network "
        "with fixed random weights, exported into DIR/model (needs PyTorch)",
    )
    p.add_argument("-o", "--out", type=Path, default=Path("bench_out"), help="output directory")
    p.add_argument(
        "--scans", type=positive_int, default=10_000, help="timed scans per case (≥ 10,000)"
    )
    p.add_argument("--warmup", type=int, default=500, help="untimed scans per case first")
    p.add_argument(
        "--providers",
        help="onnxruntime execution providers in order, comma-separated "
        "(e.g. TensorrtExecutionProvider,CUDAExecutionProvider,CPUExecutionProvider)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the synthetic scans")
    p.add_argument("--ros", action="store_true", help="also run the end-to-end ROS 2 part")
    p.add_argument(
        "--ros-duration",
        type=positive_float,
        default=30.0,
        help="seconds of scans at each fixed rate (5 Hz, 200 Hz; default 30)",
    )
    p.add_argument(
        "--ramp-duration",
        type=positive_float,
        default=2.0,
        help="seconds at each step of the rate ramp",
    )
    p.add_argument("--no-profile", action="store_true", help="skip the node profile (--ros)")
    p.add_argument(
        "--executors",
        default="single",
        help="the node's rclpy executor(s), comma-separated: single (SingleThreadedExecutor), "
        "events (rclpy.experimental.EventsExecutor); two are run side by side, alternating "
        "(--ros; default single)",
    )
    p.add_argument(
        "--no-temporal",
        action="store_true",
        help="skip the rows of the models with memory (history, ESN 200/400/1000 units), "
        "which are built into DIR/temporal (needs PyTorch)",
    )
    from sim.settings_cli import add_settings_options

    return add_settings_options(p)  # the controller_step cases' settings


def check_args(args: argparse.Namespace) -> None:
    """What the argparse types leave: ``--scans`` and the durations are positive already."""
    if args.warmup < 0:
        raise AisraError("--warmup must be at least 0")
    executors = parse_executors(args.executors)
    args.executors = executors
    from sim.settings_cli import settings_from_args

    args.settings = settings_from_args(args)


def parse_executors(text: str) -> tuple[str, ...]:
    """``--executors``: names from the node's ``executor`` parameter, each once."""
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    bad = [n for n in names if n not in EXECUTORS]
    if not names or bad or len(set(names)) != len(names):
        raise AisraError(
            f"--executors must list distinct names of {', '.join(EXECUTORS)}, not {text!r}"
        )
    return names


def run(args: argparse.Namespace, argv: Sequence[str]) -> dict[str, Any]:
    """Everything the benchmark measures, as the dict written to ``bench.json``."""
    providers = (
        [s.strip() for s in args.providers.split(",") if s.strip()] if args.providers else None
    )
    info = platform_info()
    if args.model is None:
        if not torch_available():
            raise AisraError(
                "PyTorch is not installed, so the default network cannot be built: pass "
                "--model MODEL_DIR (model.onnx + model.json from aisra-train)"
            )
        model_dir = build_default_model(args.out / "model")
        model_note = "default 360-184-184-3 network, fixed random weights (not trained)"
    else:
        model_dir = args.model
        model_note = "given with --model"
    result: dict[str, Any] = {
        "created": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        "command": shlex.join(["aisra-bench", *argv]),
        "platform": info,
        "model": {"dir": str(model_dir), "note": model_note},
        "references": REFERENCES,
    }
    temporal = None
    if not args.no_temporal and torch_available():
        from benchmarks.latency.temporal import build_temporal_models

        temporal = build_temporal_models(args.out / "temporal", seed=args.seed)
    cfg = PerScanConfig(
        model_dir, args.scans, args.warmup, providers, args.seed, temporal, args.settings
    )
    with progress_bar(args.scans, "per scan", unit="scan", quiet=args.quiet) as bar:
        per_scan = run_per_scan(cfg, progress=bar.update)
    add_ratios(per_scan["cases"])
    result["per_scan"] = per_scan
    print(text_table(per_scan["cases"]))
    line = controller_line(per_scan["cases"])
    if line:
        print(line)
    for name, why in per_scan["skipped"].items():
        print(f"{name} skipped: {why}")
    line = markers_line(per_scan["cases"])
    if line:
        print(line)
    if args.ros:
        from benchmarks.latency.end_to_end import E2EConfig, run_end_to_end

        e2e = run_end_to_end(
            E2EConfig(
                model_dir,
                duration=args.ros_duration,
                ramp_duration=args.ramp_duration,
                providers=providers,
                profile=not args.no_profile,
                out_dir=args.out,
                seed=args.seed,
                executors=args.executors,
            ),
            quiet=args.quiet,
        )
        if "cases" in e2e:
            add_ratios(e2e["cases"])
            print()
            print(text_table(e2e["cases"]))
            for line in e2e.get("notes", []):
                print(line)
            from harness.synthetic import LDS01, room_ranges

            m = e2e["markers_cpu"] = run_markers_cpu(
                model_dir,
                room_ranges(LDS01, 64, seed=args.seed),
                args.ros_duration,
                {"use_stamped": True, **({"providers": providers} if providers else {})},
                quiet=args.quiet,
            )
            for line in markers_cpu_lines(m):
                print(line)
        else:
            print(f"end to end skipped: {e2e['skipped']}")
    else:
        e2e = {"skipped": "not asked for (run with --ros)"}
    result["end_to_end"] = e2e
    result["goals"] = goals(per_scan, e2e)
    result["goals"]["markers_5hz_cpu_le_10pct"] = markers_goal(per_scan, e2e)
    if temporal:
        from benchmarks.latency.temporal import esn_goal

        result["goals"]["esn400_controller_p50_le_2x_mlp"] = esn_goal(per_scan["cases"])
        from benchmarks.latency.adapt import adapt_goal

        result["goals"]["learning_on_command_p50_le_1.1x"] = adapt_goal(per_scan["cases"])
    info["load_average_end"] = platform_info()["load_average"]
    return result


def _main(args: argparse.Namespace, argv: Sequence[str]) -> int:
    check_args(args)
    result = run(args, argv)
    write_json(args.out / "bench.json", result)
    write_text(args.out / "bench.md", markdown(result))
    print(f"wrote {args.out / 'bench.json'} and {args.out / 'bench.md'}", file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    return run_cli(build_parser(), lambda args: _main(args, argv), argv)


if __name__ == "__main__":
    sys.exit(main())
