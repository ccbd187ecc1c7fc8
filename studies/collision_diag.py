"""Why a model collides: what it commanded and what it saw in the scans before every collision.

    python -m studies.collision_diag --model DIR [--laser-profile lds01] [--worlds W1,W2…]
        [--runs 1] [--seed 1000] [--minutes 3] [--params-file PATH] [--SETTING VALUE …]
        [--json OUT.json]

The model drives through :class:`aisra.control.Controller` (``sim.drive.PolicyDriver``, as in
``aisra-sim suite``: the same worlds, seeds ``seed + 100·world + run`` and settings, given as
there: ``--params-file`` and one option per live setting, :mod:`sim.settings_cli`) in
:class:`sim.engine.Simulator`; the last :data:`HISTORY` scans and commands before each collision
are kept. Per collision: the last command (class, reason, velocities); the contact bearing off
the heading (the nearest occupied beam, cast from the collision point with the last scan's yaw);
whether it lay outside the stop sector; the obstacle's beams (within ±:data:`OBSTACLE_HALF_DEG`°
of the contact bearing, nearer than :data:`OBSTACLE_NEAR_M` m from the last scan's pose), how
many of them were valid in each kept scan, and whether the obstacle was nearer than
``range_min``. The summary counts, over all collisions, what docs/reference/simulator.md ("The
clearance sweep") cites.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from aisra.cli import positive_float, positive_int, run_cli
from aisra.errors import AisraError
from aisra.mounting import wrap_angle

if TYPE_CHECKING:
    from aisra.settings import Settings

HISTORY = 6  # scans kept before each collision: the last one and the 5 before it
OBSTACLE_HALF_DEG = 15  # beams either side of the contact bearing that look at the obstacle
OBSTACLE_NEAR_M = 0.6  # true range (from the last scan's pose) for a beam to count as on it
FEW_VALID = 3  # "at most this many of the obstacle's beams valid in the last scan"
# The reduced suite of docs/reference/simulator.md: two worlds of each kind over the three levels.
DEFAULT_WORLDS = (
    "gen:rooms:easy:1,gen:clutter:easy:2,gen:maze:easy:1,gen:rooms:medium:2,"
    "gen:clutter:medium:1,gen:maze:medium:2,gen:clutter:hard:2,gen:rooms:hard:2"
)


@dataclass
class ScanLog:
    """A :class:`sim.engine.Observer` keeping every scan and command (row ``i`` of the
    episode's trajectory is scan ``i``)."""

    ranges: list[npt.NDArray[np.float32]] = field(default_factory=list)
    commands: list[tuple[str, float, float]] = field(default_factory=list)

    def on_scan(self, t: float, ranges: npt.NDArray[np.float32], cmd: Any, pose: Any) -> None:
        self.ranges.append(ranges.copy())
        self.commands.append((cmd.name, float(cmd.linear), float(cmd.angular)))

    def on_step(self, step: int, t: float, pose: Any, linear: float, angular: float) -> None:
        pass


def split_name(name: str) -> tuple[str, str]:
    """``PolicyDriver``'s command name → (class, reason): ``class``, ``class/reason`` or a bare
    reason (no class taken)."""
    from aisra.control import REASONS

    if "/" in name:
        cls, reason = name.split("/", 1)
        return cls, reason
    return ("", name) if name in REASONS else (name, "")


def diagnose_episode(episode: Any, log: ScanLog, laser: Any, stop_half_deg: float) -> list[dict]:
    """One row per collision of ``episode`` (a :class:`sim.engine.Episode` run with ``log`` as
    its observer; ``laser`` the simulator's :class:`sim.laser.Laser`)."""
    from aisra.scan import valid_returns

    cfg = laser.config
    geometry = cfg.base_geometry
    rows = []
    for j, event in enumerate(episode.events):
        # the scans of the segment the event ended (segments[j]: where put-down j starts)
        start, end = episode.segments[j], episode.segments[j + 1]
        if event.kind != "collision" or end == start:
            continue
        kept = range(max(start, end - HISTORY), end)
        last = end - 1
        _, x, y, yaw = episode.trajectory[last]
        true = laser.cast(*cfg.laser_pose(x, y, yaw))
        beam = int(np.argmin(laser.cast(*cfg.laser_pose(event.x, event.y, yaw))))
        bearing = math.degrees(wrap_angle(cfg.mount_yaw + float(laser.angles[beam])))
        idx = np.arange(-OBSTACLE_HALF_DEG, OBSTACLE_HALF_DEG + 1) * cfg.beams // 360 + beam
        idx = np.unique(idx % cfg.beams)
        near = idx[true[idx] < OBSTACLE_NEAR_M]
        valid = [int(valid_returns(log.ranges[i][near], geometry).sum()) for i in kept]
        name, linear, angular = log.commands[last]
        cls, reason = split_name(name)
        true_min = float(true[idx].min())
        rows.append(
            {
                "world": episode.world,
                "seed": episode.seed,
                "t": round(event.t, 2),
                "dark": event.dark,
                "class": cls,
                "reason": reason,
                "linear": round(linear, 3),
                "angular": round(angular, 3),
                "contact_bearing_deg": round(bearing, 1),
                "outside_stop_sector": abs(bearing) > stop_half_deg,
                "true_min_m": round(true_min, 3) if math.isfinite(true_min) else None,
                "below_range_min": true_min < geometry.range_min,
                "obstacle_beams": len(near),
                "valid_per_scan": valid,  # oldest first; the last is the last scan
                "classes_per_scan": [log.commands[i][0] for i in kept],
            }
        )
    return rows


def summarize(rows: Sequence[dict]) -> dict[str, Any]:
    """The counts over all collisions that docs/reference/simulator.md cites."""
    from aisra.control import FRONT_BLIND, STOP_ZONE

    def hidden_now(r: dict) -> bool:
        return r["obstacle_beams"] > 0 and r["valid_per_scan"][-1] == 0

    outside = [abs(r["contact_bearing_deg"]) for r in rows if r["outside_stop_sector"]]
    return {
        "collisions": len(rows),
        "dark": sum(r["dark"] for r in rows),
        "last_class": dict(Counter(r["class"] or r["reason"] for r in rows).most_common()),
        "forward_motion": sum(r["linear"] > 0 for r in rows),
        "stop_zone_or_front_blind_acted": sum(
            r["reason"] in (STOP_ZONE, FRONT_BLIND) for r in rows
        ),
        "outside_stop_sector": sum(r["outside_stop_sector"] for r in rows),
        "outside_stop_sector_deg": [min(outside), max(outside)] if outside else None,
        "below_range_min": sum(r["below_range_min"] for r in rows),
        "obstacle_invalid_in_last_scan": sum(hidden_now(r) for r in rows),
        "obstacle_few_valid_in_last_scan": sum(
            r["obstacle_beams"] > 0 and r["valid_per_scan"][-1] <= FEW_VALID for r in rows
        ),
        "obstacle_valid_in_previous_scans": sum(
            any(v > 0 for v in r["valid_per_scan"][:-1]) for r in rows
        ),
        "invalid_last_valid_before": sum(
            hidden_now(r) and any(v > 0 for v in r["valid_per_scan"][:-1]) for r in rows
        ),
    }


def _counts(stats: Any) -> dict[str, int]:
    """A :class:`aisra.control.ControlStats` flat: scans, unusable, then per event stage."""
    return {"scans": stats.scans, "unusable": stats.unusable, **stats.events}


def diagnose(
    model: Path | str,
    *,
    worlds: Sequence[str],
    laser_profile: str | None = None,
    runs: int = 1,
    minutes: float = 3.0,
    seed: int = 1000,
    settings: Settings | None = None,
    log: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Run the model in every world ``runs`` times with the controller's ``settings`` (the
    defaults when None); the collisions, per run and summed up (``log`` gets each run's line of
    ``per_run`` as it ends)."""
    from aisra.settings import Settings
    from sim.engine import SimConfig, Simulator
    from sim.profile_cli import laser_config
    from sim.suite import (
        DriverSpec,
        build_worlds,
        default_suite,
        make_driver,
        make_tasks,
        with_overrides,
    )

    if not Path(model, "model.json").is_file():
        raise AisraError("not a model directory (no model.json)", model)
    suite = with_overrides(default_suite(), runs=runs, minutes=minutes, seed=seed, worlds=worlds)
    config = SimConfig(laser=laser_config(laser_profile))
    chosen = settings or Settings()
    spec = DriverSpec("model", "model", str(model), chosen.changed())
    tasks = make_tasks(suite, build_worlds(suite, config), [spec], config)
    stop_half_deg = math.degrees(chosen.stop_half_angle)
    per_run, rows = [], []
    for task in tasks:
        sim = Simulator(task.world, task.config, seed=task.seed)
        driver = make_driver(task.driver, task.seed)
        scans = ScanLog()
        ep = sim.run(driver, task.minutes * 60.0, observer=scans)
        found = diagnose_episode(ep, scans, sim.laser, stop_half_deg)
        rows += found
        per_run.append(
            {
                "world": ep.world,
                "seed": ep.seed,
                "collisions": ep.collisions,
                "stuck": ep.interventions - ep.collisions,
                "distance_m": round(ep.distance, 1),
                "diagnosed": len(found),
                # scans, unusable ones, and per stage the commands it changed
                "controller": _counts(driver.controller.stats),
            }
        )
        if log is not None:
            log(per_run[-1])
    return {
        "model": str(model),
        "laser_profile": laser_profile,
        "worlds": list(worlds),
        "runs": runs,
        "minutes": minutes,
        "seed": seed,
        "settings": chosen.changed(),  # those not at their defaults
        "summary": summarize(rows),
        "per_run": per_run,
        "collisions": rows,
    }


def summary_text(result: dict[str, Any]) -> str:
    s = result["summary"]
    n = s["collisions"]
    classes = ", ".join(f"{v} {k}" for k, v in s["last_class"].items()) or "none"
    return "\n".join(
        [
            f"{n} collisions ({s['dark']} dark) in {len(result['per_run'])} runs",
            f"last command: {classes}; forward motion in {s['forward_motion']} of {n}",
            "stop zone or front_blind acted on the last scan: "
            f"{s['stop_zone_or_front_blind_acted']} of {n}",
            f"contact outside the stop sector: {s['outside_stop_sector']} of {n}"
            + (
                " ({:.0f}–{:.0f}° off the heading)".format(*s["outside_stop_sector_deg"])
                if s["outside_stop_sector_deg"]
                else ""
            ),
            f"obstacle nearer than range_min in the last scan: {s['below_range_min']} of {n}",
            f"obstacle's beams all invalid in the last scan: {s['obstacle_invalid_in_last_scan']}"
            f" of {n}; valid in one of the {HISTORY - 1} before: "
            f"{s['obstacle_valid_in_previous_scans']} of {n}; both: "
            f"{s['invalid_last_valid_before']} of {n}; at most {FEW_VALID} valid in the last "
            f"scan: {s['obstacle_few_valid_in_last_scan']} of {n}",
        ]
    )


def build_parser() -> argparse.ArgumentParser:
    from aisra.cli import common_options

    p = argparse.ArgumentParser(
        prog="python -m studies.collision_diag",
        description=(__doc__ or "").splitlines()[0],
        parents=[common_options(quiet=True)],
    )
    p.add_argument("--model", type=Path, required=True, help="the model directory")
    p.add_argument("--laser-profile", default=None, help="a profile YAML or lds01, clean")
    p.add_argument("--worlds", default=DEFAULT_WORLDS, help="comma-separated world specs")
    p.add_argument("--runs", type=positive_int, default=1, help="runs per world")
    p.add_argument("--minutes", type=positive_float, default=3.0)
    p.add_argument("--seed", type=int, default=1000, help="the suite seed")
    p.add_argument("--json", type=Path, default=None, help="write the report here")
    from sim.settings_cli import add_settings_options

    return add_settings_options(p)


def _run(args: argparse.Namespace) -> int:
    from sim.settings_cli import settings_from_args

    settings = settings_from_args(args)
    worlds = [w for w in args.worlds.split(",") if w]
    if not worlds:
        raise AisraError("--worlds names no world")

    def log(run: dict[str, Any]) -> None:
        if not args.quiet:
            print(
                f"{run['world']} seed {run['seed']}: {run['collisions']} collisions, "
                f"{run['stuck']} stuck, {run['distance_m']} m",
                file=sys.stderr,
            )

    result = diagnose(
        args.model,
        worlds=worlds,
        laser_profile=args.laser_profile,
        runs=args.runs,
        minutes=args.minutes,
        seed=args.seed,
        settings=settings,
        log=log,
    )
    print(summary_text(result))
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return run_cli(build_parser(), _run, argv)


if __name__ == "__main__":
    sys.exit(main())
