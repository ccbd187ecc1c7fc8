"""Moving obstacles: people walking waypoint paths through a world, seen by the laser.

A :class:`Walker` is a disc of a person's size (radius 0.25 m) that walks a polyline of
waypoints back and forth at a constant speed (0.3–1.2 m/s); where it is depends on the simulated
time alone, so every driver meets the same walkers at the same moments. The laser sees them as
discs on top of the map (:meth:`sim.laser.Laser.cast` with ``discs``). A footprint overlapping a
walker is a collision of the robot's when the robot was driving towards the walker, and a
*walker hit* (counted apart, not charged as an intervention) when it stood still or drove away.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from aisra.errors import AisraError
from sim.world import World

FloatArray = npt.NDArray[np.float64]

WALKER_RADIUS = 0.25  # m: a person seen by a laser at knee height, with some margin
SPEED_RANGE = (0.3, 1.2)  # m/s


@dataclass(frozen=True)
class Walker:
    """A disc walking ``waypoints`` (``(m, 2)``, m ≥ 2) forth and back at ``speed``."""

    waypoints: tuple[tuple[float, float], ...]
    speed: float
    radius: float = WALKER_RADIUS
    phase: float = 0.0  # metres along the path at t = 0

    def __post_init__(self) -> None:
        if len(self.waypoints) < 2:
            raise AisraError("a walker needs at least two waypoints")
        if not (math.isfinite(self.speed) and self.speed >= 0):
            raise AisraError(f"a walker's speed must be ≥ 0, got {self.speed}")

    @property
    def _points(self) -> FloatArray:
        return np.asarray(self.waypoints, dtype=np.float64)

    @property
    def length(self) -> float:
        """The path's length one way (m)."""
        return float(np.hypot(*np.diff(self._points, axis=0).T).sum())

    def position(self, t: float) -> tuple[float, float]:
        """Where the walker is at time ``t`` (s): forth along the path, then back, and again."""
        pts = self._points
        seg = np.hypot(*np.diff(pts, axis=0).T)
        total = float(seg.sum())
        if total <= 0:
            return (float(pts[0, 0]), float(pts[0, 1]))
        s = (self.phase + self.speed * t) % (2 * total)
        if s > total:
            s = 2 * total - s
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        k = min(int(np.searchsorted(cum, s, side="right")) - 1, len(seg) - 1)
        f = 0.0 if seg[k] <= 0 else (s - cum[k]) / seg[k]
        p = pts[k] + f * (pts[k + 1] - pts[k])
        return (float(p[0]), float(p[1]))


class Walkers:
    """The walkers of one world."""

    def __init__(self, walkers: Sequence[Walker]) -> None:
        self.walkers = list(walkers)

    def __len__(self) -> int:
        return len(self.walkers)

    def discs(self, t: float) -> FloatArray:
        """``(k, 3)``: each walker's centre and radius at time ``t``."""
        out = np.empty((len(self.walkers), 3), dtype=np.float64)
        for i, w in enumerate(self.walkers):
            out[i, :2] = w.position(t)
            out[i, 2] = w.radius
        return out

    def overlapping(self, x: float, y: float, radius: float, t: float) -> FloatArray:
        """Centres ``(j, 2)`` of the walkers a disc of ``radius`` at ``(x, y)`` overlaps."""
        d = self.discs(t)
        if not len(d):
            return d[:, :2]
        near = np.hypot(d[:, 0] - x, d[:, 1] - y) < d[:, 2] + radius
        return d[near, :2]

    def clear_of(self, x: float, y: float, clearance: float, t: float) -> bool:
        d = self.discs(t)
        return bool(np.all(np.hypot(d[:, 0] - x, d[:, 1] - y) >= d[:, 2] + clearance))


def robot_drove_into(x: float, y: float, yaw: float, linear: float, centres: npt.ArrayLike) -> bool:
    """Whether a robot at ``(x, y, yaw)`` driving at ``linear`` moves towards any of ``centres``."""
    c = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    if abs(linear) < 0.01 or not len(c):
        return False
    vx, vy = linear * math.cos(yaw), linear * math.sin(yaw)
    return bool(np.any(vx * (c[:, 0] - x) + vy * (c[:, 1] - y) > 0))


def _line_clear(world: World, a: FloatArray, b: FloatArray, clearance: float) -> bool:
    n = max(2, math.ceil(float(np.hypot(*(b - a))) / world.resolution) + 1)
    f = np.linspace(0.0, 1.0, n)
    px, py = a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])
    ix, iy = world.cells(px, py)
    ny, nx = world.shape
    inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    if not inside.all():
        return False
    return bool((world.clearance_map[iy, ix] >= clearance).all())


def random_walkers(
    world: World,
    n: int,
    seed: int,
    *,
    radius: float = WALKER_RADIUS,
    speeds: tuple[float, float] = SPEED_RANGE,
    waypoints: int = 4,
    min_leg: float = 1.5,
) -> Walkers:
    """``n`` walkers on paths through the free space of ``world`` (seeded).

    Each path joins up to ``waypoints`` points by straight legs at least ``min_leg`` long, every
    leg clear of the map by the walker's radius plus 5 cm.
    """
    rng = np.random.default_rng(seed)
    clearance = radius + 0.05
    iy, ix = np.nonzero(world.clearance_map >= clearance)
    if n and ix.size == 0:
        raise AisraError(f"world {world.name!r} has no room for walkers")
    ox, oy = world.origin
    res = world.resolution

    def point() -> FloatArray:
        k = int(rng.integers(ix.size))
        return np.array([ox + (ix[k] + 0.5) * res, oy + (iy[k] + 0.5) * res])

    out: list[Walker] = []
    for _ in range(n):
        path: list[FloatArray] = []
        for _try in range(400):
            if not path:
                path = [point()]
            q = point()
            if float(np.hypot(*(q - path[-1]))) >= min_leg and _line_clear(
                world, path[-1], q, clearance
            ):
                path.append(q)
                if len(path) >= waypoints:
                    break
            elif _try % 50 == 49 and len(path) < 2:
                path = []  # a start with no clear leg out: start elsewhere
        if len(path) < 2:
            raise AisraError(f"world {world.name!r}: no clear path found for a walker")
        speed = float(rng.uniform(*speeds))
        w = Walker(tuple((float(p[0]), float(p[1])) for p in path), speed, radius)
        out.append(Walker(w.waypoints, speed, radius, phase=float(rng.uniform(0, 2 * w.length))))
    return Walkers(out)


__all__ = [
    "SPEED_RANGE",
    "WALKER_RADIUS",
    "Walker",
    "Walkers",
    "random_walkers",
    "robot_drove_into",
]
