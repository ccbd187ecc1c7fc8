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

Cost, per scan: a dozen numpy calls over the returns within reach (the points of one geometry's
rays made once; x and y in one flat run, so that one call covers both), none more when no
cluster is long enough; the few clusters (a handful a scan) are then matched and given their
velocities in Python floats, with the same operations in the same order as numpy's, so the
same values to the bit.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import NamedTuple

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
_NO_POINTS = np.zeros((2, 0), dtype=np.float64)
_NO_POINTS.flags.writeable = False


class _Rays(NamedTuple):
    """What turning one geometry's scans into points needs, made once per geometry."""

    geometry: ScanGeometry
    unit: npt.NDArray[np.float32]  # (2, count): base_points' rays (x, y of a 1 m return)
    origin: tuple[float, float] | None  # the rays' origin (m); None: the base origin
    bound: float  # m from the laser: farther returns are beyond TRACK_RANGE of the base


class _Track(NamedTuple):
    """A trackable cluster of one scan: its points are ``points[:, start : start + size]``
    of its scan's points (:meth:`Movers._clusters`)."""

    cx: float  # centroid, base frame (m)
    cy: float
    size: int  # its points
    start: int
    vx: float = 0.0  # velocity (m/s; 0 unless matched)
    vy: float = 0.0
    matched: bool = False  # it has a velocity
    moving: bool = False  # fast at its match


class Movers:
    """The clusters of the last scan, with velocities, and the movers among them."""

    def __init__(self) -> None:
        self.reset()
        self._poses: dict[tuple[float, float, float], tuple[FloatArray, FloatArray, FloatArray]]
        self._poses = {}
        self._rays: _Rays | None = None
        self.side = 1.0  # +1: the last mover that blocked was to the right (turn left)

    def reset(self) -> None:
        self._tracks: list[_Track] = []  # the last scan's clusters, with their velocities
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
        clusters, points = self._clusters(ranges, geometry, masked)
        old, self._tracks = self._tracks, clusters  # the matched ones get velocities below
        if motion is None or not clusters or not old or not period > 0.0:  # NaN: not usable
            self.x = self.y = self.vx = self.vy = _EMPTY
            return
        dx, dy, dth = motion
        c, s = math.cos(dth), math.sin(dth)
        moved = []  # last scan's centroids, robot frame now
        for t in old:
            px, py = t.cx - dx, t.cy - dy
            moved.append((c * px + s * py, -s * px + c * py))
        movers = []
        for i, j in enumerate(_match(clusters, old, moved, MAX_SPEED * period + GATE)):
            if j < 0:
                continue
            k, o = clusters[i], old[j]
            vx, vy = (k.cx - moved[j][0]) / period, (k.cy - moved[j][1]) / period
            if o.matched:  # its velocity, turned into this frame, smooths the estimate
                vx = 0.5 * (vx + (c * o.vx + s * o.vy))
                vy = 0.5 * (vy + (-s * o.vx + c * o.vy))
            moving = vx * vx + vy * vy >= MIN_SPEED * MIN_SPEED
            clusters[i] = k = _Track(k.cx, k.cy, k.size, k.start, vx, vy, True, moving)
            if moving and o.moving:
                movers.append(k)
        if not movers:
            self.x = self.y = self.vx = self.vy = _EMPTY
            return
        parts = [points[:, k.start : k.start + k.size] for k in movers]
        xy = parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1)
        v = np.repeat(
            np.array([[k.vx for k in movers], [k.vy for k in movers]]),
            [k.size for k in movers],
            axis=1,
        )
        self.x, self.y, self.vx, self.vy = xy[0], xy[1], v[0], v[1]

    def _rays_of(self, geometry: ScanGeometry) -> _Rays:
        """The rays of ``geometry``: the last ones while it is the same (or an equal) one."""
        rays = self._rays
        if rays is not None and (rays.geometry is geometry or rays.geometry == geometry):
            return rays
        # base_points of 1 m returns from the base origin: its rays themselves, to the bit
        ux, uy = base_points(
            np.ones(geometry.count, dtype=np.float32), replace(geometry, origin_x=0.0, origin_y=0.0)
        )
        origin = (geometry.origin_x, geometry.origin_y) if geometry.has_origin else None
        bound = TRACK_RANGE + math.hypot(geometry.origin_x, geometry.origin_y)
        self._rays = rays = _Rays(geometry, np.stack((ux, uy)), origin, bound)
        return rays

    def _clusters(
        self,
        ranges: npt.NDArray[np.float32],
        geometry: ScanGeometry,
        masked: npt.NDArray[np.float32] | None,
    ) -> tuple[list[_Track], FloatArray]:
        """The trackable clusters, and the points ``(2, n)`` (x, y; base frame, m) of the
        returns within reach, in beam order, that they index."""
        rays = self._rays_of(geometry)
        if masked is None:
            near = ranges <= rays.bound
            near &= valid_returns(ranges, geometry)
        else:
            near = masked <= rays.bound
        beams = near.nonzero()[0]
        if beams.size < MIN_POINTS:
            return [], _NO_POINTS
        # base_points (the same products and sums, in the scan's dtype), then float64, of the
        # near beams (adding a zero origin would change nothing but the sign of a zero)
        xy = ranges * rays.unit
        if rays.origin is not None:
            xy[0] += rays.origin[0]
            xy[1] += rays.origin[1]
        p = xy.take(beams, axis=1).astype(np.float64)
        # one flat run, every x then every y: one numpy call covers both coordinates
        flat, n = p.ravel(), beams.size
        e = flat[1:] - flat[:-1]
        e *= e
        cuts = (e[: n - 1] + e[n:] > CLUSTER_GAP * CLUSTER_GAP).nonzero()[0].tolist()
        starts = [0, *[k + 1 for k in cuts]]
        counts = [b - a for a, b in zip(starts, [*starts[1:], n], strict=True)]
        big = [k for k, size in enumerate(counts) if size >= MIN_POINTS]
        if not big:
            return [], _NO_POINTS
        # each cluster's x, then each one's y, in the flat run: m reductions per coordinate
        m, parts = len(starts), np.array([*starts, *[n + a for a in starts]])
        hi = np.maximum.reduceat(flat, parts).tolist()
        lo = np.minimum.reduceat(flat, parts).tolist()
        ok = []
        for k in big:
            w, h = hi[k] - lo[k], hi[m + k] - lo[m + k]
            if w * w + h * h <= MAX_EXTENT * MAX_EXTENT:
                ok.append(k)
        if not ok:
            return [], _NO_POINTS
        sums = np.add.reduceat(flat, parts).tolist()
        return [
            _Track(sums[k] / counts[k], sums[m + k] / counts[k], counts[k], starts[k]) for k in ok
        ], p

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
    clusters: list[_Track],
    old: list[_Track],
    moved: list[tuple[float, float]],
    gate: float,
) -> list[int]:
    """Each cluster's match among the last scan's (``old``, centroids ``moved`` into this
    frame; -1: none): mutual nearest neighbours within ``gate`` m, of sizes within a factor of
    two (a wall's edge that comes into view is not a person who moved). Nearest is the first of
    the nearest, as numpy's argmin (the centroids are finite)."""
    back_d2 = [math.inf] * len(old)  # per old cluster: the squared distance to its nearest
    back = [0] * len(old)  # and which cluster that is
    nearest = []  # per cluster: its nearest old cluster and the squared distance
    for i, k in enumerate(clusters):
        best, arg = math.inf, 0
        for j, (ox, oy) in enumerate(moved):
            ex, ey = k.cx - ox, k.cy - oy
            d2 = ex * ex + ey * ey
            if d2 < best:
                best, arg = d2, j
            if d2 < back_d2[j]:
                back_d2[j], back[j] = d2, i
        nearest.append((arg, best))
    match = []
    for i, (k, (j, d2)) in enumerate(zip(clusters, nearest, strict=True)):
        ratio = k.size / old[j].size
        ok = back[j] == i and d2 <= gate * gate and 0.5 <= ratio <= 2.0
        match.append(j if ok else -1)
    return match


__all__ = ["APPROACH_STEP", "Movers"]
