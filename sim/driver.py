"""Drivers that need no model: the scripted demonstrator and the trivial baseline.

The scripted driver stands in for the person with the joystick. It follows gaps: for a fan of
headings it measures how far a corridor as wide as the robot (plus a margin) is free, steers
toward the most open heading near a slowly wandering preference, and turns in place when the way
ahead is blocked. It decides once per scan and always drives one of the nine classes at that
class's velocity (:data:`aisra.labels.DEFAULT_VELOCITIES`), so a model trained on its
demonstrations commands exactly what its teacher did. Its gamepad axes are the class's Twist
divided by the joystick scales (teleop_twist_joy style: axis 1 linear, axis 0 angular, +left).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from aisra.labels import (
    BURGER_MAX_ANGULAR,
    BURGER_MAX_LINEAR,
    DEFAULT_JOY_ANGULAR_AXIS,
    DEFAULT_JOY_LINEAR_AXIS,
    DEFAULT_VELOCITIES,
)
from aisra.scan import ScanGeometry, canonical_angles, preprocess_scan

JOY_AXES = 8  # a gamepad: two sticks, two triggers, the d-pad
JOY_BUTTONS = 11
JOY_SCALE_LINEAR = BURGER_MAX_LINEAR  # m/s at full stick
JOY_SCALE_ANGULAR = BURGER_MAX_ANGULAR  # rad/s at full stick


@dataclass(frozen=True)
class Command:
    """One decision: the drive class, the Twist it commands and the stick that produces it.

    ``teacher`` is what the demonstrator would have done, when someone else drove (DAgger).
    """

    name: str
    linear: float
    angular: float
    teacher: Command | None = None

    @property
    def label(self) -> Command:
        """The demonstrated command: the teacher's when there is one, else this one."""
        return self.teacher or self

    @property
    def axes(self) -> list[float]:
        """Gamepad axes that teleop_twist_joy (with the Burger's limits as scales) maps back
        onto this command."""
        axes = [0.0] * JOY_AXES
        axes[DEFAULT_JOY_LINEAR_AXIS] = self.linear / JOY_SCALE_LINEAR
        axes[DEFAULT_JOY_ANGULAR_AXIS] = self.angular / JOY_SCALE_ANGULAR
        return axes

    @property
    def buttons(self) -> list[int]:
        return [0] * JOY_BUTTONS


def command(name: str) -> Command:
    linear, angular = DEFAULT_VELOCITIES[name]
    return Command(name, linear, angular)


def clean_ranges(ranges: npt.ArrayLike, geometry: ScanGeometry) -> npt.NDArray[np.float64]:
    """Canonical 360-beam ranges with missing returns filled from their neighbours.

    Invalid returns become ``range_max`` (the shared preprocessing); a window minimum over ±2
    beams then closes the holes that single missing returns leave in a wall.
    """
    pre = preprocess_scan(ranges, geometry).ranges.astype(np.float64)
    padded = np.concatenate([pre[-2:], pre, pre[:2]])
    windows = np.lib.stride_tricks.sliding_window_view(padded, 5)
    return windows.min(axis=1)


class GapFinder:
    """Free path length along a fan of headings, for a corridor of half-width ``half_width``."""

    def __init__(self, half_width: float, headings_deg: npt.ArrayLike, beams: int = 360) -> None:
        self.half_width = half_width
        self.headings = np.radians(np.asarray(headings_deg, dtype=np.float64))
        a = canonical_angles(beams)
        self._cos = np.cos(a)
        self._sin = np.sin(a)
        ch, sh = np.cos(self.headings)[:, None], np.sin(self.headings)[:, None]
        # Per heading and beam: the along-track and cross-track parts of a unit range.
        self._along = self._cos[None, :] * ch + self._sin[None, :] * sh
        self._cross = -self._cos[None, :] * sh + self._sin[None, :] * ch

    def free(self, r: npt.NDArray[np.float64], horizon: float) -> npt.NDArray[np.float64]:
        along = self._along * r[None, :]
        cross = np.abs(self._cross * r[None, :])
        blocked = (along > 0) & (cross < self.half_width) & (r[None, :] < horizon)
        depth = np.where(
            blocked, along - np.sqrt(np.maximum(self.half_width**2 - cross**2, 0)), np.inf
        )
        return np.minimum(depth.min(axis=1), horizon)


@dataclass(frozen=True)
class ScriptedConfig:
    radius: float = 0.105
    margin: float = 0.08  # m kept free either side of the footprint
    block_distance: float = 0.50  # turn in place when the way ahead is shorter than this…
    block_spread: float = 0.35  # …less up to this much, drawn afresh for every approach
    clear_distance: float = 0.90  # …until it is at least this long again
    side_distance: float = 0.22  # veer away from anything this near at the sides
    horizon: float = 0.90  # steer round what is nearer than this in the way ahead
    fan_deg: float = 45.0  # steer toward headings within this of ahead
    straight_deg: float = 12.0  # targets within this of ahead are driven straight
    wander_change: float = 0.01  # per decision, the chance the preferred side flips
    tie: float = 0.05  # m: free paths this close count as equal (the preference decides)


class ScriptedDriver:
    """The demonstrator: gap following with a wandering preference (seeded).

    Like a person with a d-pad it drives straight while the way is open, curves toward the most
    open heading when something comes into its way, turns on the spot when the way ahead closes
    (toward the side that is more open, keeping that direction until the way is clear), and veers
    away from anything brushing its sides. How near it lets an obstacle come before it turns
    varies from one approach to the next (as a person's would), so the demonstrations also show
    what to do nearer to a wall than usual. Its randomness is a preferred side that flips now and
    then and decides between equally open choices, so what it does stays a function of what it
    sees, which is what a single-scan policy can learn.
    """

    name = "scripted"

    def __init__(self, config: ScriptedConfig | None = None, seed: int = 0) -> None:
        self.config = config or ScriptedConfig()
        c = self.config
        self.rng = np.random.default_rng(seed)
        self.gaps = GapFinder(c.radius + c.margin, np.arange(-c.fan_deg, c.fan_deg + 0.1, 7.5))
        self.turn_gaps = GapFinder(c.radius + c.margin, np.arange(-150, 151, 15.0))
        self._ahead = int(np.argmin(np.abs(self.gaps.headings)))
        angles = canonical_angles(360)
        signed = np.where(angles > math.pi, angles - 2 * math.pi, angles)
        self._left = (signed > math.radians(25)) & (signed < math.radians(110))
        self._right = (signed < -math.radians(25)) & (signed > -math.radians(110))
        self._turning = 0  # +1 left, -1 right, 0 driving
        self._side = 1.0 if self.rng.random() < 0.5 else -1.0  # the preferred side
        self._block = self._draw_block()

    def _draw_block(self) -> float:
        c = self.config
        return c.block_distance - c.block_spread * float(self.rng.random())

    def reset(self) -> None:
        self._turning = 0

    def decide(self, ranges: npt.ArrayLike, geometry: ScanGeometry) -> Command:
        c = self.config
        r = clean_ranges(ranges, geometry)
        if self.rng.random() < c.wander_change:
            self._side = -self._side
        free = self.gaps.free(r, max(c.horizon, c.clear_distance))
        ahead = float(free[self._ahead])
        if self._turning:
            if ahead < c.clear_distance:
                return command("left" if self._turning > 0 else "right")
            self._turning = 0
            self._block = self._draw_block()
        if ahead < self._block:
            # Turn towards the side that opens up most; keep that direction until clear.
            around = self.turn_gaps.free(r, 3.0)
            heads = self.turn_gaps.headings
            left_open = float(around[heads > 0].max())
            right_open = float(around[heads < 0].max())
            if abs(left_open - right_open) <= c.tie:
                self._turning = int(self._side)
            else:
                self._turning = 1 if left_open > right_open else -1
            return command("left" if self._turning > 0 else "right")
        near_left = float(r[self._left].min()) < c.side_distance
        near_right = float(r[self._right].min()) < c.side_distance
        if near_left and not near_right:
            return command("forward_right")
        if near_right and not near_left:
            return command("forward_left")
        if ahead >= c.horizon:
            return command("forward")
        capped = np.minimum(free, c.horizon)
        best = capped.max()
        candidates = self.gaps.headings[capped >= best - c.tie]
        # among the equally open headings: the one nearest ahead, on the preferred side if tied
        key = np.abs(candidates) - 1e-3 * self._side * np.sign(candidates)
        target = float(candidates[int(np.argmin(key))])
        if abs(target) <= math.radians(c.straight_deg):
            return command("forward")
        return command("forward_left" if target > 0 else "forward_right")


class BaselineDriver:
    """The trivial baseline: straight ahead; turn left in place while anything is near in front."""

    name = "baseline"

    def __init__(self, block_distance: float = 0.35, half_angle: float = math.radians(30)):
        self.block_distance = block_distance
        a = canonical_angles(360)
        self.front = np.minimum(a, 2 * math.pi - a) <= half_angle

    def reset(self) -> None:
        pass

    def decide(self, ranges: npt.ArrayLike, geometry: ScanGeometry) -> Command:
        r = clean_ranges(ranges, geometry)
        blocked = float(r[self.front].min()) < self.block_distance
        return command("left" if blocked else "forward")
