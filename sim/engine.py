"""The closed loop: laser → driver → diff-drive physics, with collisions and interventions.

Time advances in fixed physics steps (``RobotConfig.dt``); every ``1 / rate_hz`` seconds the laser
scans, the driver decides, and its command holds until the next scan. A collision (the footprint
overlapping an occupied cell) is an intervention: the robot is put back on a random free pose.
So is being stuck: staying within ``stuck_distance`` of one point for ``stuck_seconds`` (0 disables
it), as when a policy stops in front of a wall or dithers in a corner.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from aisra.scan import ScanGeometry
from sim.driver import Command
from sim.laser import Laser, LaserConfig
from sim.robot import Pose, RobotConfig, clip_command, integrate
from sim.walkers import Walkers, robot_drove_into
from sim.world import World

INTERVENTION_SECONDS = 6.0  # the autonomy metric's charge per intervention
COLLISION = "collision"
STUCK = "stuck"
WALKER_HIT = "walker_hit"  # a walker ran into a robot that stood still: not the robot's fault
INTERVENTIONS = (COLLISION, STUCK)


class Driver(Protocol):
    name: str

    def reset(self) -> None: ...

    def decide(self, ranges: npt.NDArray[np.float32], geometry: ScanGeometry) -> Command: ...


class Progress(Protocol):
    def update(self, n: float = 1) -> object: ...


class Observer(Protocol):
    """Sees every scan and every physics step (the bag recorder is one)."""

    def on_scan(
        self, t: float, ranges: npt.NDArray[np.float32], cmd: Command, pose: Pose
    ) -> None: ...

    def on_step(self, step: int, t: float, pose: Pose, linear: float, angular: float) -> None: ...


@dataclass(frozen=True)
class SimConfig:
    robot: RobotConfig = field(default_factory=RobotConfig)
    laser: LaserConfig = field(default_factory=LaserConfig)
    reset_clearance: float = 0.35  # m from any obstacle, for start and reset poses
    stuck_seconds: float = 30.0
    stuck_distance: float = 0.25


@dataclass
class Event:
    t: float
    x: float
    y: float
    kind: str
    dark: bool = False  # a collision with a dark surface of the laser profile (beam_dropouts)
    walker: bool = False  # a collision: the robot drove into a walker (not a wall)


@dataclass
class Episode:
    """What happened in one run, and its score."""

    world: str
    driver: str
    seed: int
    elapsed: float
    trajectory: npt.NDArray[np.float64]  # (n, 4): t, x, y, yaw at each scan
    segments: list[int]  # trajectory row indices where the robot was put down afresh
    events: list[Event]
    distance: float
    time_stopped: float
    time_turning_in_place: float
    classes: dict[str, int]
    wall_seconds: float = 0.0

    @property
    def collisions(self) -> int:
        return sum(e.kind == COLLISION for e in self.events)

    @property
    def interventions(self) -> int:
        return sum(e.kind in INTERVENTIONS for e in self.events)

    @property
    def dark_collisions(self) -> int:
        """Collisions with a dark surface (one the laser profile makes return nothing)."""
        return sum(e.kind == COLLISION and e.dark for e in self.events)

    @property
    def walker_collisions(self) -> int:
        """Collisions with a walker (the robot drove into one), a part of :attr:`collisions`."""
        return sum(e.kind == COLLISION and e.walker for e in self.events)

    @property
    def walker_hits(self) -> int:
        return sum(e.kind == WALKER_HIT for e in self.events)

    def score(self) -> dict[str, Any]:
        """The closed-loop metrics (autonomy as in NVIDIA's end-to-end driving work, ≥ 0)."""
        elapsed = self.elapsed
        autonomy = 100.0 * (1.0 - self.interventions * INTERVENTION_SECONDS / elapsed)
        km = self.distance / 1000.0
        return {
            "driver": self.driver,
            "world": self.world,
            "seed": self.seed,
            "elapsed_s": round(elapsed, 3),
            "collisions": self.collisions,
            "dark_collisions": self.dark_collisions,
            "walker_collisions": self.walker_collisions,
            "stuck": self.interventions - self.collisions,
            "interventions": self.interventions,
            "walker_hits": self.walker_hits,
            "autonomy_pct": round(max(0.0, autonomy), 3),
            "distance_m": round(self.distance, 3),
            "collisions_per_km": None if km <= 0 else round(self.collisions / km, 3),
            "mean_speed_mps": round(self.distance / elapsed, 4),
            "time_stopped_s": round(self.time_stopped, 2),
            "time_turning_in_place_s": round(self.time_turning_in_place, 2),
            "commands": dict(sorted(self.classes.items())),
            "sim_speed_x": (
                None if self.wall_seconds <= 0 else round(elapsed / self.wall_seconds, 1)
            ),
        }


class Simulator:
    """One robot with one laser in one world, seeded."""

    def __init__(
        self,
        world: World,
        config: SimConfig | None = None,
        seed: int = 0,
        walkers: Walkers | None = None,
    ) -> None:
        self.world = world
        self.config = config or SimConfig()
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.laser = Laser(world, self.config.laser)
        self.geometry = self.config.laser.base_geometry  # the drivers see the robot's frame
        self.walkers = walkers if walkers is not None and len(walkers) else None
        self.pose = Pose(0.0, 0.0, 0.0)
        self.put_down()

    def put_down(self, t: float = 0.0) -> None:
        """Put the robot on a random free pose (the start, and every intervention), clear of
        the walkers at time ``t``."""
        clearance = self.config.reset_clearance
        for _ in range(100):
            self.pose = Pose(*self.world.free_pose(self.rng, clearance))
            if self.walkers is None or self.walkers.clear_of(
                self.pose.x, self.pose.y, clearance, t
            ):
                return

    def scan(self, t: float = 0.0) -> npt.NDArray[np.float32]:
        p = self.pose
        discs = None if self.walkers is None else self.walkers.discs(t)
        return self.laser.scan(p.x, p.y, p.yaw, self.rng, discs)

    def run(
        self,
        driver: Driver,
        seconds: float,
        observer: Observer | None = None,
        progress: Progress | None = None,
    ) -> Episode:
        """Drive ``driver`` for ``seconds`` of simulated time; ``progress`` gets sim seconds."""
        import time

        cfg = self.config
        dt = cfg.robot.dt
        per_scan = max(1, round(self.config.laser.period / dt))
        n_steps = round(seconds / dt)
        stuck_steps = round(cfg.stuck_seconds / dt) if cfg.stuck_seconds > 0 else 0
        traj: list[tuple[float, float, float, float]] = []
        segments = [0]
        events: list[Event] = []
        classes: Counter[str] = Counter()
        distance = stopped = in_place = 0.0
        linear = angular = 0.0
        checkpoint = (self.pose.x, self.pose.y, 0)
        driver.reset()
        wall0 = time.perf_counter()
        per_second = max(1, round(1.0 / dt))
        for step in range(n_steps):
            t = step * dt
            if progress is not None and step % per_second == per_second - 1:
                progress.update(1)
            if step % per_scan == 0:
                ranges = self.scan(t)
                cmd = driver.decide(ranges, self.geometry)
                linear, angular = clip_command(cmd.linear, cmd.angular, cfg.robot)
                classes[cmd.name] += 1
                traj.append((t, self.pose.x, self.pose.y, self.pose.yaw))
                if observer is not None:
                    observer.on_scan(t, ranges, cmd, self.pose)
            if observer is not None:
                observer.on_step(step, t, self.pose, linear, angular)
            new = integrate(self.pose, linear, angular, dt)
            kind = ""
            dark = walker = False
            if self.world.collides(new.x, new.y, cfg.robot.radius):
                kind = COLLISION
                dark = self.laser.dark_within(new.x, new.y, cfg.robot.radius)
            elif self.walkers is not None and len(
                met := self.walkers.overlapping(new.x, new.y, cfg.robot.radius, t + dt)
            ):
                p = self.pose
                kind = COLLISION if robot_drove_into(p.x, p.y, p.yaw, linear, met) else WALKER_HIT
                walker = kind == COLLISION
            elif stuck_steps:
                # Stuck: within stuck_distance of one point for stuck_seconds.
                if math.hypot(new.x - checkpoint[0], new.y - checkpoint[1]) > cfg.stuck_distance:
                    checkpoint = (new.x, new.y, step)
                elif step - checkpoint[2] >= stuck_steps:
                    kind = STUCK
            if kind:
                events.append(Event(t + dt, new.x, new.y, kind, dark, walker))
                self.put_down(t + dt)
                driver.reset()
                linear = angular = 0.0
                checkpoint = (self.pose.x, self.pose.y, step)
                segments.append(len(traj))
                stopped += dt  # the step in which it was picked up
                continue
            distance += math.hypot(new.x - self.pose.x, new.y - self.pose.y)
            if abs(linear) < 0.01:
                if abs(angular) < 0.05:
                    stopped += dt
                else:
                    in_place += dt
            self.pose = new
        wall = time.perf_counter() - wall0
        return Episode(
            world=self.world.name,
            driver=driver.name,
            seed=self.seed,
            elapsed=n_steps * dt,
            trajectory=np.asarray(traj, dtype=np.float64).reshape(-1, 4),
            segments=segments,
            events=events,
            distance=distance,
            time_stopped=stopped,
            time_turning_in_place=in_place,
            classes=dict(classes),
            wall_seconds=wall,
        )
