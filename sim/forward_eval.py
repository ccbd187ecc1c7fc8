"""The forward model of the laser measured in the simulator and on real recordings.

``python -m sim.forward_eval -o OUT [--world W]… [--bag BAG]…`` drives the scripted demonstrator
(:func:`simulate`), fits :class:`training.forward_model.ESNForward` on the training time blocks,
and writes ``forward_eval.json`` (per predictor and horizon: median, p90 and mean per-beam error,
stop-zone flip share, on held-out time blocks), ``forward_error_vs_horizon.png`` and, unless
``--no-export``, the exported model directory ``forward_model/`` (kind ``forward_esn``).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from aisra.atomic import write_json
from training.forward_model import (
    ESNForward,
    ScanSequence,
    block_split,
    evaluate,
    export,
    from_bag,
    plot_errors,
)


def simulate(world: str = "house", seconds: float = 600.0, seed: int = 0) -> ScanSequence:
    """The scripted demonstrator driving ``seconds`` in a simulated world, every scan kept."""
    from sim.driver import ScriptedDriver
    from sim.engine import Simulator
    from sim.robot import Pose, clip_command
    from sim.world import get_world

    sim = Simulator(get_world(world), seed=seed)
    scans: list[Any] = []
    cmds: list[tuple[float, float]] = []

    class Rec:
        def on_scan(self, t: float, ranges: Any, cmd: Any, pose: Pose) -> None:
            scans.append(np.asarray(ranges, dtype=np.float64))
            cmds.append(clip_command(cmd.linear, cmd.angular, sim.config.robot))

        def on_step(self, step: int, t: float, pose: Pose, linear: float, angular: float) -> None:
            pass

    ep = sim.run(ScriptedDriver(seed=seed), seconds, observer=Rec())
    laser = sim.config.laser
    r = np.asarray(scans)
    r = np.where((r >= laser.range_min) & (r <= laser.range_max), r, laser.range_max)
    starts = np.zeros(len(r), dtype=bool)
    starts[[s for s in ep.segments if s < len(r)]] = True
    return ScanSequence(
        f"sim:{world}:{seed}",
        r,
        np.asarray(cmds),
        starts,
        laser.period,
        laser.range_max,
        {"interventions": ep.interventions},
    )


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim.forward_eval", description=__doc__)
    p.add_argument("-o", "--out", type=Path, required=True, help="output directory")
    p.add_argument("--world", action="append", help="simulated world(s) (default: house)")
    p.add_argument("--seconds", type=float, default=900.0, help="simulated seconds per world")
    p.add_argument("--bag", action="append", type=Path, default=[], help="a recording too")
    p.add_argument("--motion", default="odom", choices=("odom", "cmd_vel"))
    p.add_argument("--units", type=int, default=300)
    p.add_argument("--ridge", type=float, default=3000.0)
    p.add_argument("--no-export", action="store_true")
    a = p.parse_args(argv)
    results: dict[str, Any] = {}
    sim = [simulate(w, a.seconds, seed=i) for i, w in enumerate(a.world or ["house"])]
    parts = [block_split(s) for s in sim]
    train = [tr for tr, _ in parts]
    model = ESNForward(units=a.units, ridge=a.ridge).fit(train)
    hybrid = ESNForward(units=a.units, ridge=a.ridge, base_kind="rigid", target_clip=0.1).fit(train)
    models = {"esn": model, "esn+rigid": hybrid}
    results["simulated (held-out blocks)"] = evaluate([te for _, te in parts], models)
    for bag in a.bag:
        seq = from_bag(bag, a.motion)
        tr, te = block_split(seq, block_seconds=10.0)
        bag_models = {
            "esn": ESNForward(units=a.units, ridge=a.ridge, seed=1).fit([tr]),
            "esn+rigid": ESNForward(
                units=a.units, ridge=a.ridge, seed=1, base_kind="rigid", target_clip=0.1
            ).fit([tr]),
        }
        results[f"{bag.name} (held-out blocks)"] = evaluate([te], bag_models)
    a.out.mkdir(parents=True, exist_ok=True)
    write_json(a.out / "forward_eval.json", results)
    plot_errors(results, a.out / "forward_error_vs_horizon.png")
    if not a.no_export:
        meta = export(
            model,
            a.out / "forward_model",
            parts[0][1],
            metrics=results["simulated (held-out blocks)"],
            training={"worlds": a.world or ["house"], "seconds": a.seconds},
        )
        print(f"wrote {a.out / 'forward_model'} parity {meta['parity']}")
    json.dump(results, sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
