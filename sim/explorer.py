"""A second scripted teacher with memory: it explores, as a person walking through a building.

The gap-following :class:`sim.driver.ScriptedDriver` reacts to the scan in front of it and so
circles rooms. The explorer remembers. It integrates the commands it gave (what wheel odometry
would tell it; the frame starts afresh whenever it is picked up and put down) and draws each scan
into a map of its own (10 cm cells: seen free, seen occupied, never seen). Every few seconds, or
when it reaches its goal, it searches its map outward from where it is (breadth first, through
seen-free cells with room for its footprint) for the nearest *frontier*, a seen-free cell next
to the never seen (Yamauchi's frontier exploration), and follows that path, aiming at a point
about 0.8 m along it. When no frontier is left it heads for the reachable place it has been
near least. Near obstacles it keeps the demonstrator's reflexes: turn in place when the way ahead
closes, veer away from anything brushing its sides, and, after 8 s without getting anywhere,
turn to the most open heading. It always drives one of the nine classes at
:data:`aisra.labels.DEFAULT_VELOCITIES`, so it records ``/joy`` like the first teacher.

Its memory is state a single scan does not show; the suite reports both teachers so that what
memory is worth is measured.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from aisra.scan import ScanGeometry, canonical_angles
from sim.driver import Command, GapFinder, clean_ranges, command


@dataclass(frozen=True)
class ExplorerConfig:
    radius: float = 0.105
    margin: float = 0.08
    block_distance: float = 0.30  # turn in place when the way ahead is shorter than this
    clear_distance: float = 0.50  # …until this much is free
    side_distance: float = 0.20
    cell: float = 0.1  # m, its map
    size: float = 48.0  # m, the map's side (centred on where it was put down)
    range_max: float = 3.5  # m, beyond which a missing return says "free this far"
    room: float = 0.22  # m from seen obstacles for a cell to be on its paths
    wander_seconds: float = 5.0  # after a stall: gap following, no goal, this long
    replan_seconds: float = 4.0
    goal_seconds: float = 40.0  # a frontier not reached in this long is given up
    gain_weight: float = 3.0  # m of path a frontier wholly surrounded by the unseen is worth
    ahead_weight: float = 1.0  # m of path a frontier straight ahead is worth
    goal_reached: float = 0.4  # m
    lookahead: float = 0.8  # m along the path
    frontier_min: float = 0.6  # m: nearer frontiers are noise at its feet
    period: float = 0.2  # s between scans (the laser's rate), for its odometry
    turn_deg: float = 50.0  # bearing beyond which it turns on the spot towards its aim
    straight_deg: float = 12.0
    stall_seconds: float = 8.0  # no farther than stall_distance from one point this long…
    stall_distance: float = 0.3  # …and it turns to the most open heading


class ExplorerDriver:
    """The exploring teacher (seeded): frontier exploration on its own map, gap-following
    reflexes near obstacles."""

    name = "explorer"

    def __init__(self, config: ExplorerConfig | None = None, seed: int = 0) -> None:
        self.config = c = config or ExplorerConfig()
        self.rng = np.random.default_rng(seed)
        self.gaps = GapFinder(c.radius + c.margin, np.arange(-165.0, 180.0, 15.0))
        # the reflexes look along the footprint's own swath (a door jamb beside it is no block)
        self._front = GapFinder(c.radius + 0.03, [0.0])
        angles = canonical_angles(360)
        self._cos, self._sin = np.cos(angles), np.sin(angles)
        signed = np.where(angles > math.pi, angles - 2 * math.pi, angles)
        self._left = (signed > math.radians(25)) & (signed < math.radians(110))
        self._right = (signed < -math.radians(25)) & (signed > -math.radians(110))
        self._n = round(c.size / c.cell)
        self._steps = np.arange(0.0, c.range_max, c.cell * 0.7)
        k = math.ceil(0.45 / c.cell)
        dy, dx = np.mgrid[-k : k + 1, -k : k + 1]
        inside = np.hypot(dx, dy) * c.cell <= 0.45
        self._disc = (dy[inside] * self._n + dx[inside]).astype(np.intp)
        self.reset()

    def reset(self) -> None:
        """Picked up and put down: a new odometry frame, and an empty map in it."""
        n = self._n
        self.x = self.y = self.yaw = 0.0
        self.free_hits = np.zeros(n * n, dtype=np.int32)
        self.occ_hits = np.zeros(n * n, dtype=np.int32)
        self.near = np.zeros(n * n, dtype=np.int32)  # scans spent in each cell
        self.been = np.zeros(n * n, dtype=bool)  # cells it has passed within 0.45 m of
        self._last = (0.0, 0.0)
        self._path: list[int] = []
        self._goal: int | None = None
        self._since_plan = math.inf
        self._turning = 0
        self._anchor = (0.0, 0.0, 0.0)
        self._t = 0.0
        self._wander_until = 0.0
        self._goal_since = 0.0
        self._look = 1 if self.rng.random() < 0.5 else -1  # which way it looks round
        self.failed = np.zeros(self._n * self._n, dtype=bool)  # goals it could not reach

    # odometry and the map ------------------------------------------------------------------

    def _integrate(self) -> None:
        v, w = self._last
        dt = self.config.period
        if abs(w) < 1e-9:
            self.x += v * dt * math.cos(self.yaw)
            self.y += v * dt * math.sin(self.yaw)
        else:
            r = v / w
            self.x += r * (math.sin(self.yaw + w * dt) - math.sin(self.yaw))
            self.y -= r * (math.cos(self.yaw + w * dt) - math.cos(self.yaw))
        self.yaw = math.atan2(math.sin(self.yaw + w * dt), math.cos(self.yaw + w * dt))

    def _index(self, x: npt.ArrayLike, y: npt.ArrayLike) -> npt.NDArray[np.intp]:
        c, n = self.config.cell, self._n
        ix = np.clip(np.floor(np.asarray(x) / c).astype(np.intp) + n // 2, 0, n - 1)
        iy = np.clip(np.floor(np.asarray(y) / c).astype(np.intp) + n // 2, 0, n - 1)
        return iy * n + ix

    def _cell_xy(self, k: int) -> tuple[float, float]:
        c, n = self.config.cell, self._n
        iy, ix = divmod(k, n)
        return ((ix - n // 2 + 0.5) * c, (iy - n // 2 + 0.5) * c)

    def _draw(self, r: npt.NDArray[np.float64]) -> None:
        """Mark every beam: free up to its return, occupied at it."""
        c = self.config
        rr = r
        ca, sa = math.cos(self.yaw), math.sin(self.yaw)
        dx = ca * self._cos - sa * self._sin
        dy = sa * self._cos + ca * self._sin
        hit = rr < c.range_max - 0.02
        ts = self._steps[None, :]
        inside = ts < (rr[:, None] - c.cell * 0.6)
        px = self.x + dx[:, None] * ts
        py = self.y + dy[:, None] * ts
        free = self._index(px[inside], py[inside])
        self.free_hits[free] += 1  # once per scan and cell, however many beams cross it
        occ = self._index(self.x + dx[hit] * rr[hit], self.y + dy[hit] * rr[hit])
        self.occ_hits[occ] += 4
        here = int(self._index(self.x, self.y))
        self.near[here] += 1
        self.been[np.clip(here + self._disc, 0, self.been.size - 1)] = True

    # planning ------------------------------------------------------------------------------

    def _plan(self) -> None:
        """A path to the nearest frontier (or the least visited place) on its own map."""
        from scipy.ndimage import binary_dilation, distance_transform_edt, uniform_filter

        c, n = self.config, self._n
        known = (self.free_hits + self.occ_hits) > 0
        occupied = self.occ_hits > self.free_hits
        here = int(self._index(self.x, self.y))
        hy, hx = divmod(here, n)
        # work in the seen part of the map only
        ys, xs = np.nonzero(known.reshape(n, n))
        y0, y1 = max(0, min(int(ys.min()), hy) - 2), min(n, max(int(ys.max()), hy) + 3)
        x0, x1 = max(0, min(int(xs.min()), hx) - 2), min(n, max(int(xs.max()), hx) + 3)
        occ = occupied.reshape(n, n)[y0:y1, x0:x1]
        kn = known.reshape(n, n)[y0:y1, x0:x1]
        clear = np.asarray(distance_transform_edt(~occ), dtype=np.float64) * c.cell
        ok = kn & ~occ & (clear - 0.5 * c.cell >= c.room)
        # unseen cells right next to seen walls are wall the beams grazed, not unexplored space
        unknown = ~kn & ~binary_dilation(occ, iterations=2)
        h, w = occ.shape
        start = (hy - y0) * w + (hx - x0)
        # where it has not been: a free cell it has seen but not passed near, or one next to
        # the unseen (a frontier); worth more the more such space lies round it
        been = self.been.reshape(n, n)[y0:y1, x0:x1]
        fresh = (kn & ~occ & ~been) | unknown
        unseen_around = uniform_filter(fresh.astype(np.float64), size=9, mode="constant", cval=1.0)
        frontier = ok & ~been & ~self.failed.reshape(n, n)[y0:y1, x0:x1]
        frontier &= unseen_around >= 0.3
        # near where it stands (up to 0.6 m) less room will do: it must get out of corners
        tight = kn & ~occ & (clear - 0.5 * c.cell >= c.radius + 0.01)
        yy, xx = np.ogrid[0:h, 0:w]
        around = (yy - (hy - y0)) ** 2 + (xx - (hx - x0)) ** 2 <= (0.6 / c.cell) ** 2
        okf = (ok | (tight & around)).ravel()
        okf[start] = True  # where it stands is passable, whatever its map says
        parent = np.full(h * w, -1, dtype=np.int64)
        parent[start] = start
        queue = deque([start])
        order = []
        min_steps = c.frontier_min / c.cell
        found = -1
        sy, sx = divmod(start, w)
        frf = frontier.ravel()
        # keep the goal it has while it is still worth going to and can be reached
        keep = -1
        if self._goal is not None and self._t - self._goal_since < c.goal_seconds:
            gy, gx = divmod(self._goal, n)
            if y0 <= gy < y1 and x0 <= gx < x1:
                local = (gy - y0) * w + (gx - x0)
                if frf[local]:
                    keep = local
        steps = np.zeros(h * w, dtype=np.int64)
        cands: list[int] = []
        # a frontier found at path length L can only be beaten by one less than
        # L + (gain_weight + ahead_weight) away: the search stops there
        horizon = h * w
        while queue:
            k = queue.popleft()
            if steps[k] > horizon:
                break
            order.append(k)
            ky, kx = divmod(k, w)
            if k == keep:
                found = k
                break
            if frf[k] and math.hypot(ky - sy, kx - sx) >= min_steps:
                if not cands:
                    horizon = int(steps[k] + (c.gain_weight + c.ahead_weight) / c.cell) + 1
                cands.append(k)
            for nb in (k - 1, k + 1, k - w, k + w):
                if 0 <= nb < h * w and parent[nb] < 0 and okf[nb]:
                    if abs((nb % w) - kx) > 1:
                        continue
                    parent[nb] = k
                    steps[nb] = steps[k] + 1
                    queue.append(nb)
        if found < 0 and cands:
            # the nearest frontier by path, made nearer by how much unseen lies behind it and
            # by lying ahead
            ks = np.asarray(cands)
            ky, kx = np.divmod(ks, w)
            gain = unseen_around.ravel()[ks]
            ahead = np.cos(np.arctan2(ky - sy, kx - sx) - self.yaw)
            score = steps[ks] * c.cell - c.gain_weight * gain - c.ahead_weight * ahead
            found = int(ks[int(np.argmin(score))])
        if found < 0 and len(order) > 1:
            # everything seen: go where it has been least (among the far half of what it reaches)
            near = self.near.reshape(n, n)[y0:y1, x0:x1].ravel()
            cand = np.asarray(order[len(order) // 2 :])
            found = int(cand[np.argmin(near[cand] + 1e-3 * self.rng.random(cand.size))])
        self._since_plan = 0.0
        if found < 0:
            self._path, self._goal = [], None
            return
        path = []
        k = found
        while k != start:
            path.append(k)
            k = int(parent[k])
        path.reverse()
        to_full = [(p // w + y0) * n + (p % w + x0) for p in path]
        self._path = to_full
        goal = to_full[-1] if to_full else None
        if goal != self._goal:
            if self._goal is not None and keep < 0 and self._t - self._goal_since >= c.goal_seconds:
                self._fail(self._goal)  # it tried long enough
            self._goal_since = self._t
        self._goal = goal

    def _fail(self, goal: int) -> None:
        """Give up the frontier round ``goal``."""
        c = self.config
        gx, gy = self._cell_xy(goal)
        k = np.arange(-4, 5) * c.cell
        self.failed[self._index(gx + k[None, :], gy + k[:, None]).ravel()] = True

    def _aim(self) -> tuple[float, float] | None:
        """The point about ``lookahead`` along the path, dropping what it has passed."""
        c = self.config
        if not self._path:
            return None
        pts = [self._cell_xy(k) for k in self._path]
        d = [math.hypot(px - self.x, py - self.y) for px, py in pts]
        nearest = int(np.argmin(d))
        self._path = self._path[nearest:]
        pts = pts[nearest:]
        for px, py in pts:
            if math.hypot(px - self.x, py - self.y) >= c.lookahead:
                return (px, py)
        return pts[-1]

    # driving -------------------------------------------------------------------------------

    def _do(self, cmd: Command) -> Command:
        self._last = (cmd.linear, cmd.angular)
        return cmd

    def _turn(self, direction: int) -> Command:
        self._turning = direction
        return self._do(command("left" if direction > 0 else "right"))

    def decide(self, ranges: npt.ArrayLike, geometry: ScanGeometry) -> Command:
        c = self.config
        self._integrate()
        self._t += c.period
        self._since_plan += c.period
        r = clean_ranges(ranges, geometry)
        self._draw(r)
        stalled = False
        if math.hypot(self.x - self._anchor[0], self.y - self._anchor[1]) > c.stall_distance:
            self._anchor = (self.x, self.y, self._t)
        elif self._t - self._anchor[2] >= c.stall_seconds:
            stalled = True
            self._anchor = (self.x, self.y, self._t)
        ahead = float(self._front.free(r, 3.0)[0])
        free = self.gaps.free(r, 3.0)
        heads = self.gaps.headings
        if stalled:  # that goal is out of its reach: give it up, wander a while
            if self._goal is not None:
                self._fail(self._goal)
            self._path, self._goal = [], None
            self._wander_until = self._t + c.wander_seconds
            h = float(heads[int(np.argmax(free))])
            if abs(h) > math.radians(c.straight_deg):
                return self._turn(1 if h > 0 else -1)
        if self._turning:
            if ahead < c.clear_distance:
                return self._turn(self._turning)
            self._turning = 0
            self._since_plan = math.inf  # re-plan from the new view
        if ahead < c.block_distance:
            aim = self._aim()
            if aim is not None:
                bearing = self._bearing(aim)
                side = 1 if bearing >= 0 else -1
            else:
                side = 1 if float(free[heads > 0].max()) >= float(free[heads < 0].max()) else -1
            return self._turn(side)
        if self._t < self._wander_until:
            target = float(heads[int(np.argmax(np.minimum(free, 1.5) - 0.1 * np.abs(heads)))])
            return self._steer(target, r)
        goal_near = self._goal is not None and (
            math.hypot(*(np.subtract(self._cell_xy(self._goal), (self.x, self.y)))) < c.goal_reached
        )
        if self._goal is None or goal_near or self._since_plan >= c.replan_seconds:
            self._plan()
        aim = self._aim()
        if aim is None:  # nothing to go to yet: look round
            return self._turn(self._look)
        bearing = self._bearing(aim)
        # the open heading nearest the aim (open: as far free as the aim, or clear_distance)
        need = min(c.clear_distance, math.hypot(aim[0] - self.x, aim[1] - self.y))
        diff = np.abs(np.angle(np.exp(1j * (heads - bearing))))
        diff = np.where(free >= need, diff, np.inf)
        if not np.isfinite(diff).any():
            return self._turn(1 if bearing >= 0 else -1)
        return self._steer(float(heads[int(np.argmin(diff))]), r)

    def _steer(self, target: float, r: npt.NDArray[np.float64]) -> Command:
        """Drive towards the heading ``target`` (robot frame, rad)."""
        c = self.config
        if abs(target) > math.radians(c.turn_deg):
            return self._do(command("left" if target > 0 else "right"))
        near_left = float(r[self._left].min()) < c.side_distance
        near_right = float(r[self._right].min()) < c.side_distance
        if near_left and not near_right:
            return self._do(command("forward_right"))
        if near_right and not near_left:
            return self._do(command("forward_left"))
        if abs(target) <= math.radians(c.straight_deg):
            return self._do(command("forward"))
        return self._do(command("forward_left" if target > 0 else "forward_right"))

    def _bearing(self, aim: tuple[float, float]) -> float:
        b = math.atan2(aim[1] - self.y, aim[0] - self.x) - self.yaw
        return math.atan2(math.sin(b), math.cos(b))


__all__ = ["ExplorerConfig", "ExplorerDriver"]
