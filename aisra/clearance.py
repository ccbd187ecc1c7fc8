"""A clearance check along the commanded motion, over valid returns now and a moment ago.

The stop zone (:mod:`aisra.control`) looks only at the valid returns within ``stop_half_angle``
of straight ahead in the current scan. Under a real low-cost laser (issue 17: two thirds of the
returns invalid, in holes that persist) the robot's collisions are mostly not with what is
straight ahead: it drives forward or curves past a corner or along a wall 40–90° off its heading,
and in the last scan before contact the obstacle's beams are invalid (the surface is nearer than
``range_min``, or in a hole) although they returned a scan or two before. The scripted teacher
(``sim.driver``) survives the same laser because it checks a corridor as wide as the robot along
each heading, so any beam that still returns from an obstacle blocks the way.

:class:`Clearance` does that for the command about to be sent:

- the points of the scan's valid returns (in the base frame, :func:`aisra.mounting.base_points`)
  within reach of the check are kept for ``clearance_memory`` seconds, each scan moved into the
  new robot frame by the previous command's motion over the scan period
  (:func:`aisra.forward.motion_over`, the rigid-motion predictor's kinematics);
- before a command with forward motion goes out, the footprint (a disc of radius
  ``clearance_half_width``) is swept along the command's arc for ``clearance_distance`` metres of
  travel (a few poses); if any current or remembered point comes within the disc at a pose of the
  sweep and nearer than it is now (the motion approaches it), forward motion is suppressed
  (linear 0, turning kept), reason :data:`CLEARANCE`; a command that does not turn then turns
  in place at ``clearance_turn`` rad/s away from the points that block (0: it stands, as the
  stop zone leaves it). Turning in place never moves the disc onto anything;
- with ``approach_time`` > 0 (1 s by default) the returns that move between scans are tracked
  (:class:`aisra.tracking.Movers`, after the robot's own motion is taken out as for the memory)
  and the footprint is also moved along the command for that long against where they will be
  (:meth:`aisra.tracking.Movers.approach`), blocking the same way.

The defaults (0.1 m, 0.125 m, 0.4 s, 1 rad/s) are the setting measured best
(docs/studies/2026-12-19-shipped-defaults.md; first in docs/reference/simulator.md, "Policies under
the real-profile laser"); ``clearance_distance`` 0 turns the check off. The
scan period comes from the scan stamps when the caller gives them, else
:data:`DEFAULT_SCAN_PERIOD` (the LDS-01's 5 Hz); a stamp jump longer than the memory, a repeated
stamp, or a scan without a stamp from a caller that gives them (a predicted scan while riding
through a dropout) clears it, as does :meth:`Clearance.reset` (watchdog, re-enable).

Cost: a scan with nothing within reach and an empty memory costs a comparison (the caller gives
the nearest valid return); the memory is kept oldest scan first in one pair of arrays, aged scan
by scan and not moved while the robot stands; each command's sweep poses are made once. With
points near, a few dozen numpy calls over a few dozen points (10–20 µs).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from aisra.forward import motion_over
from aisra.mounting import base_points
from aisra.scan import ScanGeometry, valid_returns
from aisra.tracking import Movers

CLEARANCE = "clearance"  # a Decision's reason
DEFAULT_SCAN_PERIOD = 0.2  # s between scans when the caller gives no stamps (LDS-01, 5 Hz)
SWEEP_POSES = 4  # poses along the commanded arc at least, besides the current one
_EMPTY = np.zeros(0, dtype=np.float64)
_EMPTY.flags.writeable = False
MAX_TRACK_PERIOD = 1.0  # s: a longer gap between scans starts the walkers' tracks afresh
POSE_CACHE = 64  # sweeps kept per Clearance (a policy's commands are a few table rows)


def motion_of(linear: float, angular: float, period: float) -> tuple[float, float, float]:
    """:func:`aisra.forward.motion_over` for one pair of Python floats, without numpy's
    per-call cost: the same formula, so the same values to the bit."""
    th = angular * period
    if abs(angular) < 1e-9:
        return linear * period, 0.0, th
    return linear / angular * math.sin(th), linear / angular * (1.0 - math.cos(th)), th


class Clearance:
    """Recent valid returns near the robot (base frame) and the sweep check over them.

    The points are kept oldest scan first, in one pair of arrays, with each scan's age and
    count of points beside them (all of a scan's points have the same age, and an older scan's
    is never less than a newer one's, so what is forgotten is always a prefix).
    """

    def __init__(self) -> None:
        self._x: npt.NDArray[np.float64] = _EMPTY
        self._y: npt.NDArray[np.float64] = _EMPTY
        self._ages: list[float] = []  # s, per remembered scan, oldest first
        self._counts: list[int] = []  # its points
        self._stamp: float | None = None
        self._stamped = False  # the caller has given stamps: a scan without one is not real
        self._poses: dict[
            tuple[float, float, float, float],
            tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]],
        ] = {}
        self.side = 1.0  # +1: the last points that blocked were to the right (turn left)
        self.movers = Movers()  # what moves between scans (approach_time > 0)

    def __len__(self) -> int:
        return int(self._x.size)

    def reset(self) -> None:
        self._forget()
        self._stamp = None
        self.movers.reset()

    def _forget(self) -> None:
        self._x = self._y = _EMPTY
        self._ages, self._counts = [], []

    def update(
        self,
        ranges: npt.NDArray[np.float32],
        geometry: ScanGeometry,
        last: tuple[float, float],
        stamp: float | None,
        reach: float,
        memory: float,
        masked: npt.NDArray[np.float32] | None = None,
        closest: float = 0.0,
        track: bool = False,
    ) -> None:
        """Move the remembered points by ``last`` (the command sent after the previous scan)
        over the period since it, forget those older than ``memory``, and add this scan's valid
        returns within ``reach`` of the base origin (``masked``: the ranges with every invalid
        return (:func:`aisra.scan.valid_returns`) +inf, and ``closest`` their minimum, when the
        caller has them already). ``track``: also track what moves (:attr:`movers`)."""
        period = DEFAULT_SCAN_PERIOD
        if stamp is not None:
            prev, self._stamp, self._stamped = self._stamp, stamp, True
            period = math.nan if prev is None else stamp - prev
        elif self._stamped:
            # A scan without a stamp from a caller that gives them is a predicted one (riding
            # through a dropout): its period and the command that moved the robot are not
            # known here, so start afresh from it, and so does the next real scan.
            self._stamp, period = None, math.nan
        if track:
            usable = 0.0 < period <= MAX_TRACK_PERIOD
            motion = motion_of(float(last[0]), float(last[1]), period) if usable else None
            self.movers.update(ranges, geometry, motion, period, masked)
        if memory > 0.0 and self._x.size:
            # A stamp jump, a repeated stamp (0 s: points would never age) or none before.
            if not 0.0 < period <= memory:
                self._forget()
            else:
                self._age(period, memory)
                self._move(float(last[0]), float(last[1]), period)
        # A return farther from the laser than reach + the laser's offset (and a margin for
        # float32 rounding) is farther from the base origin than reach: only the few nearer
        # ones are turned into points, and none when the nearest is beyond.
        bound = (reach + math.hypot(geometry.origin_x, geometry.origin_y)) * 1.001 + 1e-6
        x = y = _EMPTY
        if closest <= bound:
            x, y = self._near(ranges, geometry, reach, masked, bound)
        if memory <= 0.0:
            self._x, self._y = x, y
            self._ages, self._counts = [0.0], [x.size]
        elif x.size:
            self._ages.append(0.0)
            self._counts.append(x.size)
            if self._x.size:
                x, y = np.concatenate((self._x, x)), np.concatenate((self._y, y))
            self._x, self._y = x, y

    def _age(self, period: float, memory: float) -> None:
        """Age every remembered scan by ``period``; forget those older than ``memory``."""
        ages = self._ages = [a + period for a in self._ages]
        drop = 0
        while drop < len(ages) and ages[drop] > memory + 1e-9:
            drop += 1
        if drop:
            n = sum(self._counts[:drop])
            del ages[:drop], self._counts[:drop]
            self._x, self._y = self._x[n:], self._y[n:]

    def _move(self, linear: float, angular: float, period: float) -> None:
        """Express the points in the robot's frame after ``(linear, angular)`` for ``period``."""
        dx, dy, dth = motion_of(linear, angular, period)
        if dx == 0.0 and dy == 0.0 and dth == 0.0:
            return  # the robot stood: the points are where they were
        c, s = math.cos(dth), math.sin(dth)
        px, py = self._x - dx, self._y - dy
        self._x = c * px + s * py
        self._y = -s * px + c * py

    @staticmethod
    def _near(
        ranges: npt.NDArray[np.float32],
        geometry: ScanGeometry,
        reach: float,
        masked: npt.NDArray[np.float32] | None,
        bound: float,
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """The points of the valid returns within ``reach`` of the base origin, from those
        within ``bound`` of the laser."""
        if masked is None:
            candidate = ranges <= bound
            candidate &= valid_returns(ranges, geometry)
        else:
            candidate = masked <= bound
        if not np.count_nonzero(candidate):
            return _EMPTY, _EMPTY
        beams = np.flatnonzero(candidate)
        bx, by = base_points(ranges, geometry)
        bx, by = bx[beams], by[beams]
        near = bx * bx + by * by <= reach * reach
        return bx[near].astype(np.float64), by[near].astype(np.float64)

    def blocked(
        self,
        linear: float,
        angular: float,
        distance: float,
        half_width: float,
        approach_time: float = 0.0,
    ) -> bool:
        """Whether sweeping a disc of ``half_width`` along the arc of ``(linear, angular)`` for
        ``distance`` m of travel brings any point within the disc, nearer than it is now; or,
        with ``approach_time`` > 0, the disc moving along the command for that long meets a
        mover where it will be (:meth:`aisra.tracking.Movers.approach`)."""
        if linear <= 0.0 or distance <= 0.0:
            return False
        if self._swept(linear, angular, distance, half_width):
            return True
        if approach_time > 0.0 and self.movers.approach(linear, angular, approach_time, half_width):
            self.side = self.movers.side
            return True
        return False

    def _swept(self, linear: float, angular: float, distance: float, half_width: float) -> bool:
        """The sweep over the current and remembered points."""
        if not self._x.size:
            return False
        dx, dy = self._sweep(linear, angular, distance, half_width)
        x, y = self._x, self._y
        d2 = x - dx
        d2 *= d2
        ey = y - dy
        ey *= ey
        d2 += ey
        # within the disc and nearer than now, at some pose: d2 < min(now, half_width²)
        limit = x * x + y * y
        np.minimum(limit, half_width * half_width, out=limit)
        inside = d2 < limit
        if not np.count_nonzero(inside):
            return False
        hits = inside.any(axis=0)
        self.side = -1.0 if float(y[hits].sum()) > 0.0 else 1.0
        return True

    def turn_away(self, linear: float, distance: float, half_width: float) -> float:
        """The way to turn on the spot (+1 left, -1 right) away from what the sweep straight
        ahead at ``linear`` meets; where it meets nothing, the way of the last block."""
        self._swept(linear, 0.0, distance, half_width)
        return self.side

    def points(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """The current and remembered points the sweep checks (base frame, m; do not modify)."""
        return self._x, self._y

    def sweep_poses(
        self, linear: float, angular: float, distance: float, half_width: float
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """The centres ``(x, y)`` of the sweep's discs for a command with ``linear`` > 0 (the
        current pose left out), as :meth:`blocked` checks them."""
        dx, dy = self._sweep(linear, angular, distance, half_width)
        return dx[:, 0], dy[:, 0]

    def _sweep(
        self, linear: float, angular: float, distance: float, half_width: float
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """The sweep's poses ``(n, 1)`` for one command (made once per command)."""
        key = (linear, angular, distance, half_width)
        poses = self._poses.get(key)
        if poses is None:
            # Poses at most half a disc apart, so nothing slips between two of them; the motion
            # over time t at (v, w) is the motion over 1 s at (v·t, w·t).
            n = max(SWEEP_POSES, math.ceil(2.0 * distance / half_width)) if half_width > 0 else 1
            t = np.arange(1, n + 1, dtype=np.float64) * (distance / n / linear)
            dx, dy, _ = motion_over(linear * t, angular * t, 1.0)
            if len(self._poses) >= POSE_CACHE:  # a person's commands vary: bound it
                self._poses.clear()
            poses = self._poses[key] = (dx[:, None], dy[:, None])
        return poses


def reach_of(distance: float, half_width: float) -> float:
    """How far from the base origin a point can matter to the sweep (m)."""
    return distance + half_width + 0.05


__all__ = [
    "CLEARANCE",
    "DEFAULT_SCAN_PERIOD",
    "Clearance",
    "motion_of",
    "reach_of",
]
