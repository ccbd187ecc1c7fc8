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
  stop zone leaves it). Turning in place never moves the disc onto anything.

The defaults (0.1 m, 0.125 m, 0.4 s, 1 rad/s) are the setting measured best
(docs/studies/2026-12-19-shipped-defaults.md; first in docs/sim.md, "Policies under the
real-profile laser"); ``clearance_distance`` 0 turns the check off. The
scan period comes from the scan stamps when the caller gives them, else
:data:`DEFAULT_SCAN_PERIOD` (the LDS-01's 5 Hz); a stamp jump longer than the memory, a repeated
stamp, or a scan without a stamp from a caller that gives them (a predicted scan while riding
through a dropout) clears it, as does :meth:`Clearance.reset` (watchdog, re-enable). Per scan
it costs some 10–20 µs (numpy over the few dozen points within reach).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from aisra.forward import motion_over
from aisra.mounting import base_points
from aisra.scan import ScanGeometry, valid_returns

CLEARANCE = "clearance"  # a Decision's reason
DEFAULT_SCAN_PERIOD = 0.2  # s between scans when the caller gives no stamps (LDS-01, 5 Hz)
SWEEP_POSES = 4  # poses along the commanded arc at least, besides the current one


class Clearance:
    """Recent valid returns near the robot (base frame) and the sweep check over them."""

    def __init__(self) -> None:
        self._x = np.zeros(0, dtype=np.float64)
        self._y = np.zeros(0, dtype=np.float64)
        self._age = np.zeros(0, dtype=np.float64)
        self._stamp: float | None = None
        self._stamped = False  # the caller has given stamps: a scan without one is not real
        self.side = 1.0  # +1: the last points that blocked were to the right (turn left)

    def __len__(self) -> int:
        return int(self._x.size)

    def reset(self) -> None:
        self._x = self._y = self._age = np.zeros(0, dtype=np.float64)
        self._stamp = None

    def update(
        self,
        ranges: npt.NDArray[np.float32],
        geometry: ScanGeometry,
        last: tuple[float, float],
        stamp: float | None,
        reach: float,
        memory: float,
    ) -> None:
        """Move the remembered points by ``last`` (the command sent after the previous scan)
        over the period since it, forget those older than ``memory``, and add this scan's valid
        returns within ``reach`` of the base origin."""
        period = DEFAULT_SCAN_PERIOD
        if stamp is not None:
            prev, self._stamp, self._stamped = self._stamp, stamp, True
            period = math.nan if prev is None else stamp - prev
        elif self._stamped:
            # A scan without a stamp from a caller that gives them is a predicted one (riding
            # through a dropout): its period and the command that moved the robot are not
            # known here, so start afresh from it, and so does the next real scan.
            self._stamp, period = None, math.nan
        if memory > 0.0 and self._x.size:
            # A stamp jump, a repeated stamp (0 s: points would never age) or none before.
            if not 0.0 < period <= memory:
                self._x = self._y = self._age = np.zeros(0, dtype=np.float64)
            else:
                v, w = (np.asarray(x, dtype=np.float64) for x in last)
                dx, dy, dth = (float(d) for d in motion_over(v, w, period))
                c, s = math.cos(dth), math.sin(dth)
                px, py = self._x - dx, self._y - dy
                age = self._age + period
                keep = age <= memory + 1e-9
                self._x = (c * px + s * py)[keep]
                self._y = (-s * px + c * py)[keep]
                self._age = age[keep]
        bx, by = base_points(ranges, geometry)
        near = valid_returns(ranges, geometry)
        near &= bx * bx + by * by <= reach * reach
        x, y = bx[near].astype(np.float64), by[near].astype(np.float64)
        if memory > 0.0:
            self._x = np.concatenate((self._x, x))
            self._y = np.concatenate((self._y, y))
            self._age = np.concatenate((self._age, np.zeros(x.size)))
        else:
            self._x, self._y, self._age = x, y, np.zeros(x.size)

    def blocked(self, linear: float, angular: float, distance: float, half_width: float) -> bool:
        """Whether sweeping a disc of ``half_width`` along the arc of ``(linear, angular)`` for
        ``distance`` m of travel brings any point within the disc, nearer than it is now."""
        if linear <= 0.0 or distance <= 0.0 or not self._x.size:
            return False
        # Poses at most half a disc apart, so nothing slips between two of them; the motion
        # over time t at (v, w) is the motion over 1 s at (v·t, w·t).
        n = max(SWEEP_POSES, math.ceil(2.0 * distance / half_width)) if half_width > 0 else 1
        t = np.arange(1, n + 1, dtype=np.float64) * (distance / n / linear)
        dx, dy, _ = motion_over(linear * t, angular * t, 1.0)
        d2 = (self._x[None, :] - dx[:, None]) ** 2 + (self._y[None, :] - dy[:, None]) ** 2
        now = self._x * self._x + self._y * self._y
        hits = ((d2 < half_width * half_width) & (d2 < now[None, :])).any(axis=0)
        if not hits.any():
            return False
        self.side = -1.0 if float(self._y[hits].sum()) > 0.0 else 1.0
        return True


def reach_of(distance: float, half_width: float) -> float:
    """How far from the base origin a point can matter to the sweep (m)."""
    return distance + half_width + 0.05


__all__ = [
    "CLEARANCE",
    "DEFAULT_SCAN_PERIOD",
    "Clearance",
    "reach_of",
]
