"""The benchmark suite's cost: simulated seconds per wall second per core, and the default suite's
wall time.

1. **Per core**: in this process, one episode per driver (the model through
   ``aisra.control.Controller`` with onnxruntime on one thread, both scripted teachers, the
   baseline) in each of a few generated worlds, ``--seconds`` simulated each; the laser alone is
   timed too. Reported as simulated s per wall s (× real time).
2. **The default suite** (``--suite``): ``aisra-sim suite``'s own code (:func:`sim.suite.run_suite`)
   over the built-in 25-world suite, all four drivers, ``--jobs`` processes; its wall time and
   simulated s per wall s per core.

    python benchmarks/bench_suite.py --model demo_out/model_round2            # per core only
    python benchmarks/bench_suite.py --model demo_out/model_round2 --suite    # and the suite

The goals: ≥ 100× real time per core with the MLP in the loop, the default suite in under 15
minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

WORLDS = ("gen:rooms:medium:1", "gen:clutter:hard:2", "gen:maze:easy:1", "gen:hall:medium:1")
DEMO_MODEL = Path("demo_out") / "model_round2"
FIXTURE_MODEL = Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "sector_model"


def per_core(model: str | None, seconds: float) -> dict[str, object]:
    from sim.engine import Simulator
    from sim.suite import DriverSpec, make_driver
    from sim.world import get_world

    kinds = [*(["model"] if model else []), "scripted", "explorer", "baseline"]
    out: dict[str, object] = {}
    worlds = [get_world(w) for w in WORLDS]
    laser_sim = laser_wall = 0.0
    for world in worlds:  # the laser alone
        from sim.engine import Simulator as S

        sim = S(world, seed=1)
        n = 500
        t0 = time.perf_counter()
        for _ in range(n):
            sim.scan()
        laser_wall += time.perf_counter() - t0
        laser_sim += n * sim.config.laser.period
    out["laser_only_x"] = round(laser_sim / laser_wall, 1)
    out["scan_ms"] = round(1e3 * laser_wall / (500 * len(worlds)), 3)
    for kind in kinds:
        spec = DriverSpec(kind, kind, model if kind == "model" else None)
        sim_s = wall = 0.0
        for k, world in enumerate(worlds):
            ep = Simulator(world, seed=10 + k).run(make_driver(spec, 10 + k), seconds)
            sim_s += ep.elapsed
            wall += ep.wall_seconds
        out[f"{kind}_x"] = round(sim_s / wall, 1)
    return out


def whole_suite(model: str | None, jobs: int) -> dict[str, object]:
    from sim.suite import default_suite, driver_specs, run_suite

    suite = default_suite()
    drivers = driver_specs([model] if model else [], ["scripted", "explorer", "baseline"])
    t0 = time.perf_counter()
    report = run_suite(suite, drivers, jobs=jobs, quiet=False)
    wall = time.perf_counter() - t0
    t = report["timing"]
    return {
        "worlds": len(suite.worlds),
        "runs_per_world": suite.runs,
        "minutes_per_run": suite.minutes,
        "drivers": [d.name for d in drivers],
        "episodes": len(report["runs"]),
        "simulated_s": t["simulated_s"],
        "wall_s": round(wall, 1),
        "jobs": jobs,
        "sim_s_per_wall_s": round(t["simulated_s"] / wall, 1),
        "sim_s_per_wall_s_per_core_by_driver": t["sim_s_per_wall_s_per_core"],
        "headline": report["headline"],
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", help=f"a model directory (default {DEMO_MODEL}, else the fixture)")
    p.add_argument("--seconds", type=float, default=120.0, help="simulated s per episode")
    p.add_argument("--suite", action="store_true", help="also time the whole default suite")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    args = p.parse_args(argv)
    model = args.model
    if model is None:
        model = str(DEMO_MODEL if (DEMO_MODEL / "model.onnx").is_file() else FIXTURE_MODEL)
    np.seterr(all="ignore")
    result: dict[str, object] = {
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
        "load_average": list(os.getloadavg()),
        "model": model,
        "per_core": per_core(model, args.seconds),
    }
    if args.suite:
        result["default_suite"] = whole_suite(model, args.jobs)
        result["load_average_after"] = list(os.getloadavg())
    json.dump(result, sys.stdout, indent=2)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
