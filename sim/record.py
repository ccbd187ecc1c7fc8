"""Recording demonstrations: the scripted driver drives, a real ROS bag records it.

Topics, as on the robot: ``/scan`` (sensor_msgs/LaserScan, 5 Hz), ``/joy`` (sensor_msgs/Joy)
and ``/cmd_vel`` (geometry_msgs/Twist) once per decision, ``/odom`` (nav_msgs/Odometry, 10 Hz);
with the laser mounted otherwise than facing forward at the base origin
(``LaserConfig.mount_yaw``, ``mount_x``, ``mount_y``), ``/tf_static`` (tf2_msgs/TFMessage) holds
``base_link → base_scan`` at the start, as a robot's ``robot_state_publisher`` records it.
A scan is stamped when it is taken; the driver's reaction to it follows ``reaction`` seconds
later on ``/joy``, and the teleop node's Twist ``teleop_delay`` after that, so each scan's nearest
command is the one it caused. Header stamps equal the bag's receive times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from aisra.errors import AisraError
from aisra.labels import CLASS_INDEX
from aisra.scan import ScanGeometry
from sim.driver import Command, ScriptedDriver
from sim.engine import Driver, Episode, Progress, SimConfig, Simulator
from sim.robot import Pose
from sim.world import World

START_NS = 1_767_225_600 * 1_000_000_000  # 2026-01-01T00:00:00Z, the recording's clock origin
SCAN_TOPIC = "/scan"
JOY_TOPIC = "/joy"
CMD_VEL_TOPIC = "/cmd_vel"
ODOM_TOPIC = "/odom"
TF_STATIC_TOPIC = "/tf_static"
BASE_FRAME = "base_link"
SCAN_FRAME = "base_scan"
LASER_HEIGHT = 0.17  # m, the Burger's LDS-01 above base_link (for /tf_static only)


@dataclass(frozen=True)
class RecordTiming:
    reaction: float = 0.010  # s from a scan to the joystick message it caused
    teleop_delay: float = 0.002  # s from /joy to /cmd_vel
    odom_every: int = 5  # physics steps per /odom message (10 Hz at dt = 0.02 s)


class BagRecorder:
    """An engine observer that writes every scan, decision and odometry sample to a bag."""

    def __init__(self, writer: Any, sim: Simulator, timing: RecordTiming | None = None) -> None:
        self.writer = writer
        self.timing = timing or RecordTiming()
        self.laser = sim.config.laser
        self.start_ns = START_NS
        self.counts = {"scan": 0, "joy": 0, "cmd_vel": 0, "odom": 0}
        self.labels: dict[str, int] = {}  # demonstrated classes, as /joy names them
        c = self.laser
        if c.mount_yaw or c.mount_x or c.mount_y:
            half = c.mount_yaw / 2.0
            writer.write_tf(
                TF_STATIC_TOPIC,
                self.start_ns,
                [
                    (
                        BASE_FRAME,
                        SCAN_FRAME,
                        (c.mount_x, c.mount_y, LASER_HEIGHT),
                        (0.0, 0.0, math.sin(half), math.cos(half)),
                    )
                ],
            )
            self.counts["tf_static"] = 1

    def _ns(self, t: float) -> int:
        return self.start_ns + round(t * 1e9)

    def on_scan(self, t: float, ranges: npt.NDArray[np.float32], cmd: Command, pose: Pose) -> None:
        w, c, tm = self.writer, self.laser, self.timing
        w.write_scan(
            SCAN_TOPIC,
            self._ns(t),
            ranges,
            angle_min=c.angle_min,
            angle_increment=c.angle_increment,
            range_min=c.range_min,
            range_max=c.range_max,
            scan_time=c.period,
            frame_id=SCAN_FRAME,
        )
        label = cmd.label
        w.write_joy(JOY_TOPIC, self._ns(t + tm.reaction), label.axes, label.buttons)
        self.labels[label.name] = self.labels.get(label.name, 0) + 1
        w.write_twist(
            CMD_VEL_TOPIC, self._ns(t + tm.reaction + tm.teleop_delay), cmd.linear, cmd.angular
        )
        self.counts["scan"] += 1
        self.counts["joy"] += 1
        self.counts["cmd_vel"] += 1

    def on_step(self, step: int, t: float, pose: Pose, linear: float, angular: float) -> None:
        if step % self.timing.odom_every:
            return
        self.writer.write_odom(
            ODOM_TOPIC,
            self._ns(t),
            x=pose.x,
            y=pose.y,
            yaw=pose.yaw,
            linear=linear,
            angular=angular,
        )
        self.counts["odom"] += 1


def record(
    world: World,
    out: Path | str,
    *,
    minutes: float,
    seed: int,
    fmt: str | None = None,
    config: SimConfig | None = None,
    progress: Progress | None = None,
    learner: Driver | None = None,
    beta: float = 0.5,
    teacher: str = "scripted",
) -> tuple[Episode, BagRecorder]:
    """Drive the scripted driver in ``world`` for ``minutes`` and write the bag ``out``.

    ``teacher`` is ``"scripted"`` (gap following) or ``"explorer"`` (with a memory of where it
    has been, :class:`sim.explorer.ExplorerDriver`).

    With a ``learner`` (DAgger): each scan the teacher's command is executed with chance
    ``beta``, the learner's otherwise, and ``/joy`` always records the teacher's; ``/cmd_vel``
    records what was executed.
    """
    from data_tools.bagwrite import BagWriter

    sim = Simulator(world, config, seed=seed)
    driver: Driver = ScriptedDriver(seed=seed)
    if teacher == "explorer":
        from sim.explorer import ExplorerDriver

        driver = ExplorerDriver(seed=seed)
    elif teacher != "scripted":
        raise AisraError(f"unknown teacher {teacher!r}; choose scripted or explorer")
    if learner is not None:
        driver = DaggerDriver(driver, learner, beta, seed)
    with BagWriter(out, fmt) as writer:  # type: ignore[arg-type]
        recorder = BagRecorder(writer, sim)
        episode = sim.run(driver, minutes * 60.0, observer=recorder, progress=progress)
    return episode, recorder


class DaggerDriver:
    """Executes the teacher's command with chance ``beta``, else the learner's; the teacher's
    is always attached as the label (the dataset aggregation of DAgger, Ross et al. 2011)."""

    name = "dagger"

    def __init__(self, teacher: Driver, learner: Driver, beta: float, seed: int) -> None:
        if not 0.0 <= beta <= 1.0:
            raise AisraError(f"beta must be in [0, 1], got {beta}")
        self.teacher = teacher
        self.learner = learner
        self.beta = beta
        self.rng = np.random.default_rng(seed + 7919)

    def reset(self) -> None:
        self.teacher.reset()
        self.learner.reset()

    def decide(self, ranges: npt.NDArray[np.float32], geometry: ScanGeometry) -> Command:
        taught = self.teacher.decide(ranges, geometry)
        learned = self.learner.decide(ranges, geometry)
        done = taught if self.rng.random() < self.beta else learned
        return Command(done.name, done.linear, done.angular, teacher=taught)


def label_counts(recorder: BagRecorder) -> dict[str, int]:
    """The demonstrated class counts, in canonical class order."""
    labels = recorder.labels
    return {k: labels[k] for k in sorted(labels, key=CLASS_INDEX.__getitem__)}
