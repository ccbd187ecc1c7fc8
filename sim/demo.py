"""The whole job on a fresh machine: demonstrations → dataset → model → closed-loop score.

    python -m sim.demo --out demo_out        (what ``make demo`` runs)

1. ``aisra-sim record``: the scripted driver drives the built-in ``room`` and ``house`` worlds and
   three random ``clutter`` worlds; real ROS bags record ``/scan``, ``/joy``, ``/cmd_vel``,
   ``/odom``. The recordings take turns between the ``lds01`` laser profile (fitted to a real
   LDS-01) and the ``clean`` one (``--laser-profile``): a model trained under either alone drives
   well only under that one.
2. ``aisra-extract bag``: the bags become ``dataset.csv`` + ``scaler.json`` (labels from ``/joy``).
3. ``aisra-train``: the MLP is trained and exported as ``model.onnx`` + ``model.json``.
4. Two DAgger rounds (``--dagger-rounds``): ``aisra-sim record --policy`` lets the latest model
   drive (the teacher takes over at random 20 % of the scans) in the room, the house and two
   further clutter worlds while ``/joy`` records what the scripted driver would have done; all
   bags are extracted again and the model retrained. This shows the model the situations its
   own mistakes lead to, which the teacher alone never visits.
5. ``aisra-sim drive``: the model drives the ``corridor``, a world it never saw, through the
   node's decision path (:class:`aisra.control.Controller`), next to the scripted driver and the
   trivial baseline; the score table is printed, ``drive.json`` and ``trajectory.png`` written.
   The model before the DAgger round is scored too (``drive_round0/``).
6. ``aisra-sim suite``: a short benchmark suite (``--suite-worlds``, a handful of generated
   worlds it never saw, ``--suite-runs`` 2 runs each) scores the model, both teachers and the
   baseline on shared starts and prints the verdict (``suite/``).

Every stage is the project's own command-line tool, called in-process. The simulator is desktop
code: nothing on the robot imports this module.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from aisra.atomic import write_json

DEFAULT_TRAIN_WORLDS = ("room", "house", "clutter:1", "clutter:2", "clutter:3")
DEFAULT_DAGGER_WORLDS = ("room", "house", "clutter:4", "clutter:5")
DEFAULT_TEST_WORLD = "corridor"
# The lasers the demonstrations are recorded under, taking turns, and the training augmentation:
# the measured best on the full suite under both lasers (docs/studies/2026-12-20-demo-laser.md).
DEFAULT_LASER = "lds01,clean"
DEFAULT_AUGMENT = "none"
DEFAULT_SUITE_WORLDS = (
    "gen:rooms:easy:1",
    "gen:clutter:medium:1",
    "gen:maze:medium:1",
    "gen:rooms:hard:2",
)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m sim.demo", description="record, extract, train, drive: the whole job"
    )
    p.add_argument("--out", type=Path, default=Path("demo_out"), help="output directory")
    p.add_argument("--train-worlds", default=",".join(DEFAULT_TRAIN_WORLDS))
    p.add_argument("--test-world", default=DEFAULT_TEST_WORLD, help="the unseen world")
    p.add_argument("--minutes", type=float, default=15.0, help="demonstration per world")
    p.add_argument("--dagger-rounds", type=int, default=2, help="DAgger rounds after the first fit")
    p.add_argument("--dagger-worlds", default=",".join(DEFAULT_DAGGER_WORLDS))
    p.add_argument("--dagger-minutes", type=float, default=10.0, help="per world and round")
    p.add_argument("--beta", type=float, default=0.2, help="DAgger: chance the teacher drives")
    p.add_argument("--drive-minutes", type=float, default=10.0)
    p.add_argument(
        "--suite-worlds",
        default=",".join(DEFAULT_SUITE_WORLDS),
        help="the short suite's unseen worlds ('' to skip the suite)",
    )
    p.add_argument("--suite-runs", type=int, default=2, help="runs per suite world")
    p.add_argument("--suite-minutes", type=float, default=4.0, help="simulated minutes per run")
    p.add_argument("--jobs", type=int, default=2, help="processes for the suite")
    p.add_argument("--epochs", type=int, default=40)
    p.add_argument(
        "--patience",
        type=int,
        default=0,
        help="early stopping for aisra-train (0: train all --epochs, the study's setting, which "
        "the demo's figures use; the validation rows of a shuffled split are near copies of "
        "training rows, so they make a weak stopping signal)",
    )
    p.add_argument(
        "--laser-profile",
        default=DEFAULT_LASER,
        help="the laser the demonstrations and DAgger rounds are recorded under: a built-in "
        "profile name or a profile YAML ('plain': the simulator's plain model); several, "
        "comma-separated, take turns from recording to recording",
    )
    p.add_argument(
        "--augment",
        default=DEFAULT_AUGMENT,
        help="aisra-train's --augment (none, mirror, dropout, mirror,dropout)",
    )
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    return p


def _clear(out: Path) -> None:
    """Remove the demo's own outputs from an earlier run (nothing else under ``out``)."""
    ours = [out / "bags", out / "drive", out / "drive_round0", out / "suite"]
    ours += [*out.glob("dataset_round*"), *out.glob("model_round*")]
    for d in ours:
        if d.is_dir():
            shutil.rmtree(d)


def _names(spec: str) -> list[str]:
    return [w.strip() for w in spec.split(",") if w.strip()]


class StageFailed(Exception):
    def __init__(self, stage: str, status: int) -> None:
        super().__init__(f"demo: stage {stage!r} failed with status {status}")
        self.status = status


def _run(stage: str, main: Callable[[list[str]], int], argv: list[str], timings: dict) -> None:
    print(f"\n== {stage}: {' '.join(argv)}", flush=True)
    t0 = time.perf_counter()
    status = main(argv)
    timings[stage] = round(time.perf_counter() - t0, 1)
    if status != 0:
        raise StageFailed(stage, status)


def run_demo(args: argparse.Namespace) -> int:
    from data_tools.cli import main as extract
    from sim.cli import main as sim
    from training.cli import main as train

    out: Path = args.out
    worlds = _names(args.train_worlds)
    dagger_worlds = _names(args.dagger_worlds)
    if args.test_world in worlds or args.test_world in dagger_worlds:
        print(
            f"demo: the test world {args.test_world!r} must not be a training world",
            file=sys.stderr,
        )
        return 2
    _clear(out)
    bags_dir = out / "bags"
    bags_dir.mkdir(parents=True, exist_ok=True)
    quiet = ["--quiet"] if args.quiet else []
    lasers = _names(args.laser_profile) or ["plain"]

    def laser(k: int) -> list[str]:
        """The --laser-profile option of the k-th recording (the profiles take turns)."""
        name = lasers[k % len(lasers)]
        return [] if name == "plain" else ["--laser-profile", name]

    augment = [] if args.augment == "none" else ["--augment", args.augment]
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    bags = []
    for k, world in enumerate(worlds):
        bag = bags_dir / f"{world.replace(':', '_')}.bag"
        argv = ["record", "--world", world, "--minutes", str(args.minutes)]
        argv += ["--seed", str(args.seed + k), "-o", str(bag), *laser(k), *quiet]
        _run(f"record {world}", sim, argv, timings)
        bags.append(str(bag))
    test_seed = str(args.seed + 100)
    rounds = max(0, args.dagger_rounds)
    for r in range(rounds + 1):
        dataset, model = out / f"dataset_round{r}", out / f"model_round{r}"
        _run(f"extract round {r}", extract, ["bag", *bags, "-o", str(dataset), *quiet], timings)
        argv = [str(dataset), "-o", str(model), "--epochs", str(args.epochs), "--seed", "0"]
        argv += ["--patience", str(args.patience)] if args.patience > 0 else ["--study"]
        _run(f"train round {r}", train, [*argv, *augment, *quiet], timings)
        if r == rounds:
            break
        if r == 0:
            argv = ["drive", "--model", str(model), "--world", args.test_world, "--no-reference"]
            argv += ["--minutes", str(args.drive_minutes), "--seed", test_seed]
            _run("drive round 0", sim, [*argv, "-o", str(out / "drive_round0"), *quiet], timings)
        for k, world in enumerate(dagger_worlds):
            bag = bags_dir / f"dagger{r + 1}_{world.replace(':', '_')}.bag"
            argv = ["record", "--world", world, "--minutes", str(args.dagger_minutes)]
            argv += ["--seed", str(args.seed + 50 * (r + 1) + k), "--policy", str(model)]
            argv += ["--beta", str(args.beta), "-o", str(bag), *laser(k), *quiet]
            _run(f"dagger {r + 1} {world}", sim, argv, timings)
            bags.append(str(bag))
    drive = out / "drive"
    argv = ["drive", "--model", str(model), "--world", args.test_world]
    argv += ["--minutes", str(args.drive_minutes), "--seed", test_seed, "-o", str(drive)]
    _run("drive", sim, [*argv, *quiet], timings)
    suite_worlds = _names(args.suite_worlds)
    clash = set(suite_worlds) & (set(worlds) | set(dagger_worlds))
    if clash:
        print(
            f"demo: suite world(s) {', '.join(sorted(clash))} are training worlds", file=sys.stderr
        )
        return 2
    suite_report = None
    if suite_worlds and args.suite_runs > 0:
        argv = ["suite", "--model", str(model), "--worlds", ",".join(suite_worlds)]
        argv += ["--runs", str(args.suite_runs), "--minutes", str(args.suite_minutes)]
        argv += ["--jobs", str(max(1, args.jobs)), "-o", str(out / "suite")]
        _run("suite", sim, [*argv, *quiet], timings)
        suite_report = json.loads((out / "suite" / "suite.json").read_text(encoding="utf-8"))
    total = round(time.perf_counter() - t0, 1)
    report = json.loads((drive / "drive.json").read_text(encoding="utf-8"))
    summary = {
        "train_worlds": worlds,
        "dagger_worlds": dagger_worlds if rounds else [],
        "dagger_rounds": rounds,
        "test_world": args.test_world,
        "laser_profile": args.laser_profile,
        "augment": args.augment,
        "demonstration_minutes_per_world": args.minutes,
        "drive_minutes": args.drive_minutes,
        "seconds": timings | {"total": total},
        "results": report["results"],
        "suite": None
        if suite_report is None
        else {
            "worlds": suite_worlds,
            "runs": args.suite_runs,
            "minutes": args.suite_minutes,
            "headline": suite_report["headline"],
            "coverage_pct": {
                n: v["coverage_pct"]["mean"] for n, v in suite_report["overall"].items()
            },
            "interventions_per_run": {
                n: v["interventions"]["mean"] for n, v in suite_report["overall"].items()
            },
        },
        "files": {
            "bags": bags,
            "dataset": str(dataset),
            "model": str(model),
            "drive_round0": str(out / "drive_round0") if rounds else None,
            "drive_json": str(drive / "drive.json"),
            "trajectory_png": str(drive / "trajectory.png"),
            "suite_json": None if suite_report is None else str(out / "suite" / "suite.json"),
        },
    }
    write_json(out / "summary.json", summary)
    print(f"\n== done in {total:.0f} s: " + ", ".join(f"{k} {v:.0f} s" for k, v in timings.items()))
    print(f"   model trained on {', '.join(worlds)}; scored in the unseen {args.test_world}")
    print(f"   see {out / 'summary.json'} and {drive / 'trajectory.png'}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return run_demo(args)
    except StageFailed as e:
        print(str(e), file=sys.stderr)
        return e.status or 1
    except KeyboardInterrupt:
        print("demo: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
