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
    from sim.adapt import RULES

    a = add_command(
        sub,
        "adapt",
        cmd_adapt,
        help="deploy a model where the teacher takes over, with and without on-line learning",
    )
    a.add_argument("--model", required=True, help="an ESN or MLP model directory")
    a.add_argument("--world", default="house", help="the deployment world")
    a.add_argument("--original-world", default="room", help="a world the model was trained in")
    a.add_argument("--minutes", type=positive_float, default=30.0)
    a.add_argument("--original-minutes", type=positive_float, default=10.0)
    a.add_argument(
        "--lambdas", default="1.0", help="forgetting factors, comma-separated (e.g. 1.0,0.999)"
    )
    a.add_argument("--alpha", type=positive_float, default=1.0, help="RLS P0 = I/alpha")
    a.add_argument("--max-drift", type=positive_float, default=math.inf)
    from aisra.settings import Settings

    node = Settings()
    a.add_argument(
        "--replay",
        type=int,
        default=node.adapt_replay,
        help="rehearsal scans replayed per correction (0: none; the node's adapt_replay)",
    )
    a.add_argument(
        "--accept-every",
        type=int,
        default=node.adapt_accept_every,
        help="corrections per acceptance test (0: every update kept; adapt_accept_every)",
    )
    a.add_argument(
        "--tolerance",
        type=float,
        default=node.adapt_tolerance,
        help="share of rehearsal scans an accepted block may change (adapt_tolerance)",
    )
    a.add_argument("--teacher", choices=("scripted", "explorer"), default="scripted")
    a.add_argument(
        "--rule",
        choices=RULES,
        default="disagree",
        help="when the teacher takes over: disagree (its class differs for 3 scans, or forward "
        "near an obstacle and differs), outcome (forward within 0.3 m of an obstacle, or no "
        "forward motion for 20 scans; see sim/adapt.py TakeoverRule)",
    )
    a.add_argument(
        "--laser-yaw",
        type=float,
        default=0.0,
        help="rad; the laser turned on the robot, unbeknown to the model (a shift)",
    )
    a.add_argument("--seed", type=int, default=1)
    a.add_argument("-o", "--out", default="adapt_out", help="directory for adapt.json + PNG")
    from sim.settings_cli import add_settings_options

    # the controller's; the learner's are --lambdas, --alpha and --max-drift above
    add_settings_options(a)
    add_adapt_plot_command(sub)
    add_adapt_compare_command(sub)
    return a


def add_adapt_compare_command(sub: Any) -> argparse.ArgumentParser:
    a = add_command(
        sub,
        "adapt-compare",
        cmd_adapt_compare,
        help="several adapt.json (deployments × seeds) → adapted against unadapted, paired",
        quiet=False,
    )
    a.add_argument("results", nargs="+", type=Path, metavar="ADAPT_JSON")
    a.add_argument(
        "--condition", default=None, help="an adapted condition, e.g. 'adapt λ=1' (default: all)"
    )
    a.add_argument("-o", "--output", type=Path, default=None, metavar="JSON")
    return a


def add_adapt_plot_command(sub: Any) -> argparse.ArgumentParser:
    a = add_command(
        sub,
        "adapt-plot",
        cmd_adapt_plot,
        help="several adapt.json (seeds, shifts, models) → one PNG of the mean takeovers/minute",
        quiet=False,
    )
    a.add_argument("results", nargs="+", type=Path, metavar="ADAPT_JSON")
    a.add_argument("-o", "--output", type=Path, required=True, metavar="PNG")
    return a


def read_adapt_result(path: Path) -> dict[str, Any]:
    """An ``adapt.json``; one-line errors naming the file."""
    from data_tools.dataset_format import read_json_object

    data = read_json_object(path, missing="no such file")
    if not isinstance(data.get("conditions"), list):
        raise AisraError("not an adapt.json of aisra-sim adapt (no conditions)", path)
    return data


def cmd_adapt_plot(args: argparse.Namespace) -> int:
    from sim.adapt import plot_takeovers_mean

    results = [read_adapt_result(p) for p in args.results]
    plot_takeovers_mean(results, args.output)
    print(json.dumps({"wrote": str(args.output), "results": len(results)}))
    return 0


def cmd_adapt_compare(args: argparse.Namespace) -> int:
    from aisra.atomic import write_json
    from sim.adapt_compare import compare, conditions_of, format_compare, goals

    results = [read_adapt_result(p) for p in args.results]
    names = [args.condition] if args.condition else conditions_of(results)
    out = []
    for name in names:
        try:
            c = compare(results, name)
        except ValueError as e:
            raise AisraError(f"--condition {name!r}: {e}") from None
        out.append(c | {"goals": goals(c)})
        print(format_compare(c) + "\n")
    if args.output:
        write_json(args.output, {"results": [str(p) for p in args.results], "compared": out})
        print(json.dumps({"wrote": str(args.output)}))
    return 0


def cmd_adapt(args: argparse.Namespace) -> int:
    from aisra.atomic import write_json
    from sim.adapt import TakeoverRule, plot_takeovers, run_adapt
    from sim.engine import SimConfig
    from sim.settings_cli import settings_from_args
    from sim.world import get_world

    try:
        lambdas = [float(x) for x in args.lambdas.split(",") if x.strip()]
    except ValueError:
        raise AisraError(f"--lambdas must be numbers, got {args.lambdas!r}") from None
    if not lambdas or not all(0.0 < x <= 1.0 for x in lambdas):
        raise AisraError("--lambdas must be in (0, 1]")
    settings = settings_from_args(args)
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
        rule=TakeoverRule(kind=args.rule),
        settings=settings,
        replay=args.replay,
        accept_every=args.accept_every,
        tolerance=args.tolerance,
    )
    write_json(out / "adapt.json", result)
    plot_takeovers(result, out / "takeovers.png")
    for row in result["conditions"]:
        line = (
            f"{row['condition']:>16}: {row['takeovers']:4d} takeovers, turning on the spot "
            f"{row['score']['time_turning_in_place_s']:.0f} s"
        )
        if "paired" in row:
            p = row["paired"]
            line += (
                f"; {p['takeovers_difference']:+d} takeovers against no adaptation (same start "
                f"and seed), kept {row['kept']} undone {row['undone']} update blocks, "
                f"original-world autonomy {p['original_autonomy_difference']:+.1f} points"
            )
        print(line)
    print(json.dumps({"wrote": [str(out / "adapt.json"), str(out / "takeovers.png")]}))
    return 0
