"""``aisra-sim suite``: the benchmark's command line (registered by :mod:`sim.cli`)."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from aisra.cli import add_command, positive_float, positive_int
from aisra.errors import AisraError


def add_suite_command(sub: Any) -> argparse.ArgumentParser:
    s = add_command(
        sub,
        "suite",
        cmd_suite,
        help="benchmark drivers over many worlds, several runs each, with a verdict",
    )
    s.add_argument(
        "--suite",
        metavar="FILE",
        help="a suite YAML (worlds, runs, minutes, seed); default: the built-in 25-world suite",
    )
    s.add_argument(
        "--model",
        action="append",
        default=[],
        metavar="MODEL_DIR",
        help="a model to score (repeat for several)",
    )
    s.add_argument(
        "--drivers",
        default="scripted,explorer,baseline",
        help="reference drivers, comma-separated (scripted, explorer, baseline; '' for none)",
    )
    s.add_argument("--worlds", help="comma-separated worlds instead of the suite's")
    s.add_argument("--levels", help="keep only these levels (easy, medium, hard, custom)")
    s.add_argument("--runs", type=positive_int, help="runs per world and driver")
    s.add_argument("--minutes", type=positive_float, help="simulated minutes per run")
    s.add_argument("--seed", type=int, help="the suite's base seed")
    s.add_argument(
        "--jobs",
        type=positive_int,
        default=os.cpu_count() or 1,
        help="local worker processes (default: all cores)",
    )
    s.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the episodes on a Dask cluster (tcp://host:8786, or 'local' for a "
        "LocalCluster of --jobs workers), as aisra-train grid does",
    )
    s.add_argument("-o", "--out", default="suite_out", help="directory for suite.json, .md, PNGs")
    s.add_argument(
        "--laser-profile",
        metavar="PATH|NAME",
        help="the laser's sensor model for every episode: a profile YAML or a built-in name "
        "(lds01, clean); default: the plain LDS-01 model",
    )
    from sim.settings_cli import add_settings_options

    add_settings_options(s, several_files=True)
    return s


def _names(text: str | None) -> list[str]:
    return [] if not text else [t.strip() for t in text.split(",") if t.strip()]


def cmd_suite(args: argparse.Namespace) -> int:
    from pathlib import Path

    from sim.suite import (
        build_worlds,
        default_suite,
        driver_specs,
        load_suite,
        run_suite,
        with_overrides,
    )
    from sim.suite_report import summary_text, write_outputs

    if args.seed is not None and args.seed < 0:
        raise AisraError(f"--seed must be ≥ 0, got {args.seed}")
    suite = load_suite(args.suite) if args.suite else default_suite()
    suite = with_overrides(
        suite,
        runs=args.runs,
        minutes=args.minutes,
        seed=args.seed,
        worlds=_names(args.worlds),
        levels=_names(args.levels),
    )
    from sim.settings_cli import settings_variants

    drivers = driver_specs(args.model, _names(args.drivers), settings_variants(args))
    from sim.engine import SimConfig
    from sim.profile_cli import laser_config

    config = SimConfig(laser=laser_config(args.laser_profile))  # a bad profile stops here
    worlds = build_worlds(suite)  # unknown worlds and bad maps stop here, before any run

    def said(where: str) -> None:
        n = len(suite.worlds) * suite.runs * len(drivers)
        if not args.quiet:
            print(
                f"suite {suite.name!r}: {len(suite.worlds)} worlds × {suite.runs} runs × "
                f"{len(drivers)} drivers = {n} episodes of {suite.minutes:g} min on {where}",
                file=sys.stderr,
            )

    report = run_suite(
        suite,
        drivers,
        jobs=args.jobs,
        scheduler=args.scheduler,
        quiet=args.quiet,
        on_backend=said,
        config=config,
    )
    paths = write_outputs(report, worlds, Path(args.out))
    print(summary_text(report))
    t = report["timing"]
    print(
        f"{t['simulated_s']:.0f} simulated s in {t['wall_s']:.0f} s wall; wrote "
        + ", ".join(str(p) for p in paths)
    )
    return 0


__all__ = ["add_suite_command", "cmd_suite"]
