"""Returns that move between scans (walkers), and where they will be.

The clearance sweep (:mod:`aisra.clearance`) assumes a static world: a person walking into the
robot's path is where the last scan saw them. :class:`Movers` tracks what moves, per scan:

1. the valid returns within :data:`TRACK_RANGE` of the base origin, in beam order, are cut into
   clusters wherever two consecutive points are more than :data:`CLUSTER_GAP` apart; a
   cluster of fewer than :data:`MIN_POINTS` points, or wider than :data:`MAX_EXTENT` (the
   diagonal of its bounding box: a wall, a shelf), is not tracked;
2. the previous scan's clusters are moved into the new robot frame by the command sent over
   the scan period (:func:`aisra.clearance.motion_of`, as the clearance memory is), and each
   cluster is matched with the nearest of them within what :data:`MAX_SPEED` allows (mutual
   nearest neighbours, of sizes within a factor of two); the cluster's velocity is its
   centroid's displacement over the period, averaged with the matched cluster's;
3. a cluster matched twice in a row with a speed of at least :data:`MIN_SPEED` both times is a
   mover: its points and its velocity are kept for the check.

:meth:`Movers.approach` is Nav2's collision monitor's approach zone (the footprint simulated
along the command for ``time_before_collision`` in ``simulation_time_step`` steps) against the
movers advanced by their velocities: the disc of ``clearance_half_width`` is moved along the
command's arc every :data:`APPROACH_STEP` s up to ``approach_time`` s; a step at which a mover's
point is within the disc and nearer than it is now blocks the command (forward motion is
suppressed, as the sweep does, reason ``clearance``). ``approach_time`` 0 turns it off, and
nothing here runs.

An unusable period (the first scan, a stamp jump, a predicted scan) starts the tracks afresh.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from aisra.forward import motion_over
from aisra.mounting import base_points
from aisra.scan import ScanGeometry, valid_returns

FloatArray = npt.NDArray[np.float64]

TRACK_RANGE = 2.0  # m from the base origin: a walker at 1.2 m/s is 1.2 m nearer in 1 s
CLUSTER_GAP = 0.15  # m between consecutive points of one cluster
MIN_POINTS = 5  # fewer is noise, or a surface grazed at its rim
MAX_EXTENT = 0.8  # m, a cluster's bounding box diagonal: a person is some 0.5 m across
MAX_SPEED = 1.6  # m/s: the gate for matching a cluster with the previous scan's
GATE = 0.15  # m on top of MAX_SPEED · period (the centroid shifts as the view changes)
MIN_SPEED = 0.2  # m/s: slower is static (the sweep's business) or the view changing
APPROACH_STEP = 0.1  # s between the simulated poses (Nav2's simulation_time_step)
_EMPTY = np.zeros(0, dtype=np.float64)
_EMPTY.flags.writeable = False


class Movers:
    """The clusters of the last scan, with velocities, and the movers among them."""

    def __init__(self) -> None:
        self.reset()
        self._poses: dict[tuple[float, float, float], tuple[FloatArray, FloatArray, FloatArray]]
        self._poses = {}
        self.side = 1.0  # +1: the last mover that blocked was to the right (turn left)

    def reset(self) -> None:
        self._cx = self._cy = self._vx = self._vy = _EMPTY  # per cluster
        self._count = np.zeros(0, dtype=np.intp)  # per cluster: its points
        self._moving = np.zeros(0, dtype=np.bool_)  # per cluster: fast at the last match
        self._matched = np.zeros(0, dtype=np.bool_)  # per cluster: it has a velocity
        # the movers' points and velocities (base frame, m and m/s)
        self.x = self.y = self.vx = self.vy = _EMPTY

    def __len__(self) -> int:
        """The number of points of movers."""
        return int(self.x.size)

    def update(
        self,
        ranges: npt.NDArray[np.float32],
        geometry: ScanGeometry,
        motion: tuple[float, float, float] | None,
        period: float,
        masked: npt.NDArray[np.float32] | None = None,
    ) -> None:
        """This scan's clusters, matched with the last scan's moved by ``motion`` (the robot's
        ``(dx, dy, dθ)`` over ``period`` s; None: no usable period, start afresh).
        ``masked``: the ranges with every invalid return +inf, when the caller has them."""
        cx, cy, count, points = self._clusters(ranges, geometry, masked)
        n = cx.size
        vx = vy = np.zeros(n)
        moving = np.zeros(n, dtype=np.bool_)
        movers = np.zeros(n, dtype=np.bool_)
        if motion is not None and n and self._cx.size and period > 0.0:
            dx, dy, dth = motion
            c, s = math.cos(dth), math.sin(dth)
            px, py = self._cx - dx, self._cy - dy
            ox, oy = c * px + s * py, -s * px + c * py  # last scan's centroids, robot frame now
            match = _match(cx, cy, count, ox, oy, self._count, MAX_SPEED * period + GATE)
            ok = match >= 0
            j = np.where(ok, match, 0)
            vx = np.where(ok, (cx - ox[j]) / period, 0.0)
            vy = np.where(ok, (cy - oy[j]) / period, 0.0)
            # the matched cluster's velocity, turned into this frame, smooths the estimate
            pvx = c * self._vx[j] + s * self._vy[j]
            pvy = -s * self._vx[j] + c * self._vy[j]
            seen = ok & self._matched[j]
            vx = np.where(seen, 0.5 * (vx + pvx), vx)
            vy = np.where(seen, 0.5 * (vy + pvy), vy)
            moving = ok & (vx * vx + vy * vy >= MIN_SPEED * MIN_SPEED)
            movers = moving & self._moving[j]
            matched = ok
        else:
            matched = np.zeros(n, dtype=np.bool_)
        self._cx, self._cy, self._vx, self._vy = cx, cy, vx, vy
        self._count, self._moving, self._matched = count, moving, matched
        if not np.count_nonzero(movers):
            self.x = self.y = self.vx = self.vy = _EMPTY
            return
        px, py, owner = points
        keep = movers[owner]
        self.x, self.y = px[keep], py[keep]
        self.vx, self.vy = vx[owner[keep]], vy[owner[keep]]

    @staticmethod
    def _clusters(
        ranges: npt.NDArray[np.float32],
        geometry: ScanGeometry,
        masked: npt.NDArray[np.float32] | None,
    ) -> tuple[
        FloatArray,
        FloatArray,
        npt.NDArray[np.intp],
        tuple[FloatArray, FloatArray, npt.NDArray[np.intp]],
    ]:
        """Centroids and sizes of the trackable clusters, and their points with each one's
        cluster."""
        no = np.zeros(0, dtype=np.intp)
        none = (_EMPTY, _EMPTY, no, (_EMPTY, _EMPTY, no))
        bound = TRACK_RANGE + math.hypot(geometry.origin_x, geometry.origin_y)
        if masked is None:
            near = ranges <= bound
            near &= valid_returns(ranges, geometry)
        else:
            near = masked <= bound
        beams = near.nonzero()[0]
        if beams.size < MIN_POINTS:
            return none
        bx, by = base_points(ranges, geometry)
        x, y = bx[beams].astype(np.float64), by[beams].astype(np.float64)
        ex, ey = x[1:] - x[:-1], y[1:] - y[:-1]
        cut = (ex * ex + ey * ey > CLUSTER_GAP * CLUSTER_GAP).nonzero()[0]
        starts = np.empty(cut.size + 1, dtype=np.intp)
        starts[0] = 0
        starts[1:] = cut + 1
        count = np.empty_like(starts)
        count[:-1] = starts[1:] - starts[:-1]
        count[-1] = x.size - starts[-1]
        big = count >= MIN_POINTS
        if not np.count_nonzero(big):
            return none
        # the diagonal of the cluster's bounding box (a ring of wall round the robot is wide)
        w = np.maximum.reduceat(x, starts) - np.minimum.reduceat(x, starts)
        h = np.maximum.reduceat(y, starts) - np.minimum.reduceat(y, starts)
        ok = big & (w * w + h * h <= MAX_EXTENT * MAX_EXTENT)
        if not np.count_nonzero(ok):
            return none
        cx = np.add.reduceat(x, starts)[ok] / count[ok]
        cy = np.add.reduceat(y, starts)[ok] / count[ok]
        cluster = np.repeat(np.cumsum(ok) - 1, count)  # per point: its trackable cluster
        inside = np.repeat(ok, count)
        return cx, cy, count[ok], (x[inside], y[inside], cluster[inside])

    def approach(self, linear: float, angular: float, horizon: float, half_width: float) -> bool:
        """Whether the disc of ``half_width`` moving along ``(linear, angular)`` meets a mover's
        point, advanced by its velocity, within ``horizon`` s, nearer than it is now."""
        if linear <= 0.0 or horizon <= 0.0 or not self.x.size:
            return False
        t, px, py = self._steps(linear, angular, horizon)
        ex = self.x + self.vx * t - px
        ey = self.y + self.vy * t - py
        d2 = ex * ex + ey * ey
        limit = self.x * self.x + self.y * self.y
        np.minimum(limit, half_width * half_width, out=limit)
        inside = d2 < limit
        if not np.count_nonzero(inside):
            return False
        hits = inside.any(axis=0)
        self.side = -1.0 if float(self.y[hits].sum()) > 0.0 else 1.0
        return True

    def _steps(
        self, linear: float, angular: float, horizon: float
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Times ``(m, 1)`` of the simulated poses and the poses (made once per command)."""
        key = (linear, angular, horizon)
        found = self._poses.get(key)
        if found is None:
            m = max(1, math.ceil(horizon / APPROACH_STEP - 1e-9))
            t = np.arange(1, m + 1, dtype=np.float64) * (horizon / m)
            dx, dy, _ = motion_over(linear * t, angular * t, 1.0)
            if len(self._poses) >= 64:
                self._poses.clear()
            found = self._poses[key] = (t[:, None], dx[:, None], dy[:, None])
        return found


def _match(
    cx: FloatArray,
    cy: FloatArray,
    count: npt.NDArray[np.intp],
    ox: FloatArray,
    oy: FloatArray,
    old_count: npt.NDArray[np.intp],
    gate: float,
) -> npt.NDArray[np.intp]:
    """Each cluster's match among the last scan's (-1: none): mutual nearest neighbours within
    ``gate`` m, of sizes within a factor of two (a wall's edge that comes into view is not a
    person who moved)."""
    d2 = (cx[:, None] - ox[None, :]) ** 2 + (cy[:, None] - oy[None, :]) ** 2
    nearest = d2.argmin(axis=1)
    rows = np.arange(cx.size)
    ratio = count / old_count[nearest]
    ok = (d2.argmin(axis=0)[nearest] == rows) & (d2[rows, nearest] <= gate * gate)
    ok &= (ratio >= 0.5) & (ratio <= 2.0)
    return np.where(ok, nearest, -1)


__all__ = ["APPROACH_STEP", "Movers"]
