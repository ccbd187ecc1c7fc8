"""``aisra-sim adapt``: the argument parser and the command (see :mod:`sim.adapt`)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from aisra.cli import add_command, positive_float
from aisra.errors import AisraError


def add_adapt_command(sub: Any) -> argparse.ArgumentParser:
    a = add_command(
        sub,
        "adapt",
        cmd_adapt,
        help="deploy a model where the teacher takes over, with and without on-line learning",
    )
    a.add_argument("--model", required=True, help="an ESN model directory")
    a.add_argument("--world", default="house", help="the deployment world")
    a.add_argument("--original-world", default="room", help="a world the model was trained in")
    a.add_argument("--minutes", type=positive_float, default=30.0)
    a.add_argument("--original-minutes", type=positive_float, default=10.0)
    a.add_argument(
        "--lambdas", default="1.0,0.999,0.995,0.99", help="forgetting factors, comma-separated"
    )
    a.add_argument("--alpha", type=positive_float, default=1.0, help="RLS P0 = I/alpha")
    a.add_argument("--max-drift", type=positive_float, default=math.inf)
    a.add_argument("--teacher", choices=("scripted", "explorer"), default="scripted")
    a.add_argument(
        "--laser-yaw",
        type=float,
        default=0.0,
        help="rad; the laser turned on the robot, unbeknown to the model (a shift)",
    )
    a.add_argument("--seed", type=int, default=1)
    a.add_argument("-o", "--out", default="adapt_out", help="directory for adapt.json + PNG")
    return a


def cmd_adapt(args: argparse.Namespace) -> int:
    from aisra.atomic import write_json
    from sim.adapt import plot_takeovers, run_adapt
    from sim.engine import SimConfig
    from sim.world import get_world

    try:
        lambdas = [float(x) for x in args.lambdas.split(",") if x.strip()]
    except ValueError:
        raise AisraError(f"--lambdas must be numbers, got {args.lambdas!r}") from None
    if not lambdas or not all(0.0 < x <= 1.0 for x in lambdas):
        raise AisraError("--lambdas must be in (0, 1]")
    cfg = SimConfig()
    out = Path(args.out)
    result = run_adapt(
        args.model,
        get_world(args.world),
        get_world(args.original_world),
        minutes=args.minutes,
        lambdas=lambdas,
        alpha=args.alpha,
        max_drift=args.max_drift,
        teacher=args.teacher,
        seed=args.seed,
        original_minutes=args.original_minutes,
        config=cfg,
        out_dir=out / "models",
        yaw_error=args.laser_yaw,
    )
    write_json(out / "adapt.json", result)
    plot_takeovers(result, out / "takeovers.png")
    for row in result["conditions"]:
        print(
            f"{row['condition']:>16}: {row['takeovers']:4d} takeovers, per minute "
            f"{row['takeovers_per_minute']}"
        )
    print(json.dumps({"wrote": [str(out / "adapt.json"), str(out / "takeovers.png")]}))
    return 0
