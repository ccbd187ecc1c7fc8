"""The forward model of the laser measured in the simulator and on real recordings.

``python -m studies.forward_eval -o OUT [--world W]… [--bag BAG]…`` drives the scripted demonstrator
(:func:`simulate`), fits :class:`studies.forward_model.ESNForward` on the training time blocks,
and writes ``forward_eval.json`` (per predictor and horizon: median, p90 and mean per-beam error,
stop-zone flip share, on held-out time blocks; the predictors are copy, rigid and
:func:`learned_models`), ``forward_error_vs_horizon.png``, ``motion_check.json``
(:func:`studies.forward_model.rotation_agreement` per data set: does the motion source turn as
the laser does?) and, unless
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
from studies.forward_model import (
    ESNForward,
    LearnedForward,
    MLPForward,
    ScanSequence,
    block_split,
    evaluate,
    export,
    from_bag,
    plot_errors,
    rotation_agreement,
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


def learned_models(
    train: list[ScanSequence], units: int, ridge: float, seed: int
) -> dict[str, LearnedForward]:
    """The learned predictors compared, fitted on ``train``: the reservoir with a ridge readout
    and with an on-line RLS readout, and the small network, each on the copy and the rigid base
    (a correction to the geometry, targets clipped to ±0.1 m)."""
    out: dict[str, LearnedForward] = {}
    for suffix, base, clip in (("", "copy", 0.3), ("+rigid", "rigid", 0.1)):
        for name, readout in (("esn", "ridge"), ("esn-rls", "rls")):
            out[name + suffix] = ESNForward(
                units=units,
                ridge=ridge,
                readout=readout,
                base_kind=base,
                target_clip=clip,
                seed=seed,
            ).fit(train)
        out["mlp" + suffix] = MLPForward(base_kind=base, target_clip=clip, seed=seed).fit(train)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m studies.forward_eval", description=__doc__)
    p.add_argument("-o", "--out", type=Path, required=True, help="output directory")
    p.add_argument("--world", action="append", help="simulated world(s) (default: house)")
    p.add_argument("--seconds", type=float, default=900.0, help="simulated seconds per world")
    p.add_argument("--bag", action="append", type=Path, default=[], help="a recording too")
    p.add_argument("--motion", default="odom", choices=("odom", "cmd_vel"))
    p.add_argument("--units", type=int, default=300)
    p.add_argument("--ridge", type=float, default=3000.0)
    p.add_argument("--seed", type=int, default=0, help="the learned models' seed (reservoir, net)")
    p.add_argument("--no-export", action="store_true")
    a = p.parse_args(argv)
    results: dict[str, Any] = {}
    sim = [simulate(w, a.seconds, seed=i) for i, w in enumerate(a.world or ["house"])]
    parts = [block_split(s) for s in sim]
    models = learned_models([tr for tr, _ in parts], a.units, a.ridge, seed=a.seed)
    results["simulated (held-out blocks)"] = evaluate([te for _, te in parts], models)
    checks = {s.name: rotation_agreement(s) for s in sim}
    for bag in a.bag:
        seq = from_bag(bag, a.motion)
        tr, te = block_split(seq, block_seconds=10.0)
        bag_models = learned_models([tr], a.units, a.ridge, seed=a.seed + 1)
        results[f"{bag.name} (held-out blocks)"] = evaluate([te], bag_models)
        checks[bag.name] = rotation_agreement(seq)
    a.out.mkdir(parents=True, exist_ok=True)
    write_json(a.out / "forward_eval.json", results)
    write_json(a.out / "motion_check.json", checks)
    print(f"commanded against scan-matched rotation: {json.dumps(checks)}")
    plot_errors(results, a.out / "forward_error_vs_horizon.png")
    if not a.no_export:
        esn = models["esn"]
        assert isinstance(esn, ESNForward)
        meta = export(
            esn,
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
