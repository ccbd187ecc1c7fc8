"""``aisra-sim``: record demonstration bags, score policies in closed loop, export maps."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from aisra.cli import add_command, positive_float, run_cli
from aisra.errors import AisraError
from data_tools.progress import progress_bar
from sim.world import BUILTIN_WORLDS


def _world_help() -> str:
    return (
        f"a built-in world ({', '.join(BUILTIN_WORLDS)}), clutter:SEED, gen:KIND:LEVEL:SEED "
        "(a generated suite world) or a ROS map_server YAML"
    )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="aisra-sim", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--world", default="room", help=_world_help())
    common.add_argument("--seed", type=int, default=1, help="seeds start pose, noise, driver")
    laser = argparse.ArgumentParser(add_help=False)
    laser.add_argument(
        "--laser-profile",
        metavar="PATH|NAME",
        help="the laser's sensor model: a profile YAML (aisra-sim laser-profile) or a built-in "
        "name (lds01, clean); default: the plain LDS-01 model (1 %% independent dropouts)",
    )
    laser.add_argument(
        "--laser-yaw",
        type=float,
        default=0.0,
        help="rad; the laser's yaw on the robot (CCW; recordings get the matching /tf_static)",
    )
    laser.add_argument(
        "--laser-x", type=float, default=0.0, help="m; the laser's offset ahead of the base"
    )

    r = add_command(
        sub, "record", cmd_record, parents=[common, laser], help="record a demonstration bag"
    )
    r.add_argument("--minutes", type=positive_float, default=30.0)
    r.add_argument("-o", "--output", required=True, help="the bag to write (must not exist)")
    r.add_argument(
        "--format",
        choices=("rosbag1", "sqlite3", "mcap"),
        help="bag format (default from the name: .bag → rosbag1, .mcap → mcap, else sqlite3)",
    )
    r.add_argument(
        "--policy",
        metavar="MODEL_DIR",
        help="DAgger: let this model drive (see --beta) while /joy records the scripted "
        "driver's commands",
    )
    r.add_argument("--beta", type=float, default=0.5, help="DAgger: chance the teacher drives")
    r.add_argument(
        "--teacher",
        choices=("scripted", "explorer"),
        default="scripted",
        help="the demonstrator: gap following, or the explorer with a memory of where it was",
    )

    d = add_command(
        sub, "drive", cmd_drive, parents=[common, laser], help="score drivers in closed loop"
    )
    d.add_argument("--model", help="a model directory (model.onnx + model.json)")
    d.add_argument("--minutes", type=positive_float, default=10.0)
    d.add_argument("-o", "--out", default="drive_out", help="directory for drive.json + PNG")
    d.add_argument("--ros", action="store_true", help="drive the model through the ROS 2 node")
    d.add_argument("--no-reference", action="store_true", help="skip scripted and baseline")
    d.add_argument(
        "--snapshots",
        type=int,
        nargs="?",
        const=4,
        default=0,
        metavar="N",
        help="draw the safety layer's shapes (as ~/markers) at N moments of the model's drive "
        "into the PNG (default N: 4)",
    )
    d.add_argument(
        "--stuck-seconds",
        type=float,
        default=30.0,
        help="no progress this long is an intervention (0: never)",
    )

    from sim.settings_cli import add_settings_options

    add_settings_options(r)  # the model of --policy
    add_settings_options(d)

    m = add_command(
        sub, "map", cmd_map, parents=[common], help="write a world as a map_server YAML + PGM"
    )
    m.add_argument("-o", "--output", required=True, help="the YAML to write")

    s = add_command(
        sub, "speed", cmd_speed, parents=[common, laser], help="measure the simulator's speed"
    )
    s.add_argument("--seconds", type=positive_float, default=300.0, help="simulated seconds")

    from sim.suite_cli import add_suite_command

    add_suite_command(sub)

    from sim.profile_cli import add_profile_command

    add_profile_command(sub)

    from sim.adapt_cli import add_adapt_command

    add_adapt_command(sub)
    return p


def _progress(args: argparse.Namespace, total: float, desc: str) -> Any:
    return progress_bar(total, desc, unit="sim s", quiet=args.quiet)


def _sim_config(args: argparse.Namespace, **kw: Any) -> Any:
    """The SimConfig of a command: its ``--laser-profile`` (if any) applied to the laser."""
    from dataclasses import replace

    from sim.engine import SimConfig
    from sim.profile_cli import laser_config

    laser = replace(
        laser_config(getattr(args, "laser_profile", None)),
        mount_yaw=getattr(args, "laser_yaw", 0.0),
        mount_x=getattr(args, "laser_x", 0.0),
    )
    return SimConfig(laser=laser, **kw)


def cmd_record(args: argparse.Namespace) -> int:
    from sim.record import label_counts, record
    from sim.settings_cli import settings_from_args
    from sim.world import get_world

    world = get_world(args.world)
    settings = settings_from_args(args)  # a bad file or setting stops here
    learner = None
    if args.policy:
        from sim.drive import PolicyDriver

        learner = PolicyDriver(args.policy, settings)
    if Path(args.output).exists():
        raise AisraError("exists already; not overwriting", args.output)
    with _progress(args, args.minutes * 60, f"record {world.name}") as bar:
        episode, recorder = record(
            world,
            args.output,
            minutes=args.minutes,
            seed=args.seed,
            fmt=args.format,
            progress=bar,
            learner=learner,
            beta=args.beta,
            teacher=args.teacher,
            config=_sim_config(args),
        )
    summary = {
        "bag": str(args.output),
        "world": world.name,
        "minutes": args.minutes,
        "seed": args.seed,
        "driven_by": args.teacher if learner is None else f"dagger (beta {args.beta})",
        "teacher": args.teacher,
        "laser_profile": args.laser_profile,
        "messages": recorder.counts,
        "labels": label_counts(recorder),
        **({"settings": settings.changed()} if learner is not None else {}),
        "collisions": episode.collisions,
        "distance_m": round(episode.distance, 1),
        "sim_speed_x": episode.score()["sim_speed_x"],
    }
    print(json.dumps(summary))
    return 0


def cmd_drive(args: argparse.Namespace) -> int:
    from aisra.atomic import write_json
    from sim.drive import (
        PolicyDriver,
        drive_report,
        reference_drivers,
        run_drivers,
        score_table,
    )
    from sim.engine import Driver
    from sim.plot import plot_episodes
    from sim.settings_cli import settings_from_args
    from sim.world import get_world

    if args.stuck_seconds < 0:
        raise AisraError("--stuck-seconds must be 0 (off) or positive")
    if args.ros and not args.model:
        raise AisraError("--ros needs --model")
    if args.snapshots < 0:
        raise AisraError(f"--snapshots must be 0 (off) or a count, got {args.snapshots}")
    if args.snapshots and (not args.model or args.ros):
        raise AisraError("--snapshots needs --model, driven here (not --ros)")
    world = get_world(args.world)
    config = _sim_config(args, stuck_seconds=args.stuck_seconds)
    settings = settings_from_args(args)
    drivers: list[Driver] = []
    ros_session = None
    if args.model:
        if args.ros:
            from sim.ros_driver import RosNodeDriver

            ros_session = RosNodeDriver(args.model, settings)
            drivers.append(ros_session)
        else:
            from sim.snapshots import SnapshotRecorder

            recorder = SnapshotRecorder() if args.snapshots else None
            drivers.append(PolicyDriver(args.model, settings, recorder))
    if not args.no_reference:
        drivers.extend(reference_drivers(args.seed))
    if not drivers:
        raise AisraError("nothing to drive: give --model or drop --no-reference")
    try:
        with _progress(args, args.minutes * 60 * len(drivers), f"drive {world.name}") as bar:
            episodes = run_drivers(
                world, drivers, minutes=args.minutes, seed=args.seed, config=config, progress=bar
            )
    finally:
        if ros_session is not None:
            ros_session.close()
    out = Path(args.out)
    report = drive_report(
        episodes,
        world=world,
        minutes=args.minutes,
        seed=args.seed,
        model=args.model,
        config=config,
    )
    if args.model:
        from sim.settings_cli import driving_parameters

        report["control"] = driving_parameters(settings)  # the live settings, as parameters
        report["settings_changed"] = settings.changed()
        report["params_file"] = None if args.params_file is None else str(args.params_file)
        report["through"] = "ros2 node over DDS" if args.ros else "aisra.control.Controller"
    snapshots = {}
    if args.snapshots:
        model = drivers[0]
        assert isinstance(model, PolicyDriver) and model.recorder is not None
        episode = next(ep for ep in episodes if ep.driver == model.name)
        snapshots[model.name] = model.recorder.choose(episode, args.snapshots)
        report["snapshots"] = [s.summary() for s in snapshots[model.name]]
    write_json(out / "drive.json", report)
    plot_episodes(world, episodes, out / "trajectory.png", snapshots)
    print(score_table([ep.score() for ep in episodes]))
    print(f"wrote {out / 'drive.json'} and {out / 'trajectory.png'}")
    return 0


def cmd_map(args: argparse.Namespace) -> int:
    from sim.world import get_world, save_map_yaml

    world = get_world(args.world)
    path = save_map_yaml(world, args.output)
    print(f"wrote {path} and {path.with_suffix('.pgm')}")
    return 0


def cmd_speed(args: argparse.Namespace) -> int:
    from sim.driver import ScriptedDriver
    from sim.engine import Simulator
    from sim.world import get_world

    world = get_world(args.world)
    config = _sim_config(args)
    sim = Simulator(world, config, seed=args.seed)
    n = max(1, round(args.seconds * sim.config.laser.rate_hz))
    t0 = time.perf_counter()
    for _ in range(n):
        sim.scan()
    laser_wall = time.perf_counter() - t0
    episode = Simulator(world, config, seed=args.seed).run(
        ScriptedDriver(seed=args.seed), args.seconds
    )
    result = {
        "world": world.name,
        "laser_profile": args.laser_profile,
        "scans": n,
        "scan_ms": round(1e3 * laser_wall / n, 3),
        "laser_only_x": round(args.seconds / laser_wall, 1),
        "closed_loop_x": round(args.seconds / episode.wall_seconds, 1),
        "note": "simulated s per wall s; closed loop = laser + physics + scripted driver",
    }
    print(json.dumps(result))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    try:
        return run_cli(build_parser(), argv=argv)
    except Exception as e:  # a bug, not bad input: still one line (the traceback with --debug)
        if "--debug" in (sys.argv[1:] if argv is None else list(argv)):
            raise
        print(
            f"aisra-sim: internal error: {type(e).__name__}: {e} (please report it; --debug "
            "shows the traceback)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
