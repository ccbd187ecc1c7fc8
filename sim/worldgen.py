"""Generated worlds of graded difficulty for the benchmark suite, fixed by seed.

``gen:KIND:LEVEL:SEED`` names one (``aisra-sim drive --world gen:rooms:hard:3`` works too):

- ``rooms``: a building of rooms off a corridor, joined by doors, with furniture; some rooms
  have a single door (dead ends);
- ``clutter``: an open floor scattered with boxes, discs and thin posts;
- ``maze``: long corridors with turns, junctions and dead ends (a maze with a few loops);
- ``hall``: an open hall larger than the laser's range (20 × 16 m), a few pillars and islands.

The three levels set how wide the passages are and how dense the obstacles:

====== ================== ================= =====================
level  doors              maze corridors    clutter per 10 m²
====== ================== ================= =====================
easy   1.1–1.5 m          1.5–1.9 m         0.8
medium 0.7–1.0 m          1.1–1.4 m         1.5
hard   0.30–0.45 m        0.85–1.0 m        2.5
====== ================== ================= =====================

The hard doors are a few centimetres wider than the robot (0.21 m). Free pockets the robot's
centre cannot reach from the largest open region are filled in.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from aisra.errors import AisraError
from sim.world import World, _Canvas

KINDS = ("rooms", "clutter", "maze", "hall")
LEVELS = ("easy", "medium", "hard")
ROBOT_RADIUS = 0.105


@dataclass(frozen=True)
class Level:
    door: tuple[float, float]
    corridor: tuple[float, float]
    density: float  # obstacles per 10 m² of floor


LEVEL_PARAMS: dict[str, Level] = {
    "easy": Level(door=(1.1, 1.5), corridor=(1.5, 1.9), density=0.8),
    "medium": Level(door=(0.7, 1.0), corridor=(1.1, 1.4), density=1.5),
    "hard": Level(door=(0.30, 0.45), corridor=(0.85, 1.0), density=2.5),
}


def parse_spec(spec: str) -> tuple[str, str, int]:
    """``gen:KIND:LEVEL:SEED`` → ``(kind, level, seed)``; raise :class:`AisraError`."""
    parts = spec.split(":")
    if len(parts) != 4 or parts[0] != "gen":
        raise AisraError(f"generated worlds are named gen:KIND:LEVEL:SEED, got {spec!r}")
    _, kind, level, seed = parts
    if kind not in KINDS:
        raise AisraError(f"unknown generated world kind {kind!r}; the kinds are {', '.join(KINDS)}")
    if level not in LEVELS:
        raise AisraError(f"unknown difficulty {level!r}; the levels are {', '.join(LEVELS)}")
    try:
        n = int(seed)
    except ValueError:
        raise AisraError(f"the seed of {spec!r} must be an integer") from None
    return kind, level, n


def generated_world(spec: str) -> World:
    """The world ``gen:KIND:LEVEL:SEED``: the same grid for the same name, everywhere."""
    kind, level, seed = parse_spec(spec)
    # One stream per (kind, level, seed): seeds of different kinds do not share worlds.
    rng = np.random.default_rng([KINDS.index(kind), LEVELS.index(level), seed, 20261213])
    p = LEVEL_PARAMS[level]
    canvas = {"rooms": _rooms, "clutter": _clutter, "maze": _maze, "hall": _hall}[kind](rng, p)
    return _reachable_only(World(f"{kind}-{level}-{seed}", canvas.grid, canvas.res))


def _scatter(c: _Canvas, rng: np.random.Generator, n: int, x0: float, y0: float,
             x1: float, y1: float, big: float = 1.2) -> None:  # fmt: skip
    """``n`` obstacles in a rectangle: boxes, discs and thin posts."""
    if x1 <= x0 or y1 <= y0:
        return
    for _ in range(n):
        kind = rng.random()
        x, y = float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1))
        if kind < 0.45:
            w, h = (float(v) for v in rng.uniform(0.25, big, size=2))
            c.box(x - w / 2, y - h / 2, x + w / 2, y + h / 2)
        elif kind < 0.75:
            c.disc(x, y, float(rng.uniform(0.15, 0.4)))
        else:
            c.disc(x, y, float(rng.uniform(0.05, 0.12)))  # a chair or table leg


def _door(rng: np.random.Generator, p: Level, a: float, b: float) -> tuple[float, float]:
    w = float(rng.uniform(*p.door))
    lo = a + 0.3
    hi = max(lo, b - 0.3 - w)
    d0 = float(rng.uniform(lo, hi))
    return (d0, d0 + w)


def _rooms(rng: np.random.Generator, p: Level) -> _Canvas:
    """Rooms either side of a corridor along x; doors into the corridor, some between rooms."""
    w, h = 14.0, 10.0
    c = _Canvas(w, h)
    c.border()
    cw = float(rng.uniform(*p.corridor)) + 0.3
    y0 = float(rng.uniform(3.5, h - 3.5 - cw))
    y1 = y0 + cw
    cuts = np.sort(rng.uniform(2.5, w - 2.5, size=int(rng.integers(2, 4))))
    xs_low = [0.0, *[float(v) for v in cuts], w]
    cuts = np.sort(rng.uniform(2.5, w - 2.5, size=int(rng.integers(2, 4))))
    xs_high = [0.0, *[float(v) for v in cuts], w]
    for y_wall, xs, (ya, yb) in ((y0, xs_low, (0.15, y0)), (y1, xs_high, (y1, h - 0.15))):
        doors: list[tuple[float, float]] = []
        for a, b in itertools.pairwise(xs):
            if b - a < 1.2:
                continue
            if rng.random() < 0.85 or not doors:
                doors.append(_door(rng, p, a, b))
        c.hwall(y_wall, 0.0, w, doors=tuple(doors))
        for k, x in enumerate(xs[1:-1], start=1):
            between: tuple[tuple[float, float], ...] = ()
            if rng.random() < 0.35:  # a door between neighbouring rooms (a loop); else a dead end
                between = (_door(rng, p, ya, yb),)
            c.vwall(x, ya, yb, doors=between)
            del k
        for a, b in itertools.pairwise(xs):
            area = (b - a) * (yb - ya)
            n = int(rng.poisson(p.density * area / 10.0))
            _scatter(c, rng, n, a + 0.5, ya + 0.5, b - 0.5, yb - 0.5, big=1.0)
    # a few things in the corridor itself on the harder levels
    _scatter(c, rng, int(rng.poisson(p.density * 1.5)), 1.0, y0 + 0.3, w - 1.0, y1 - 0.3, big=0.3)
    return c


def _clutter(rng: np.random.Generator, p: Level) -> _Canvas:
    w, h = 12.0, 10.0
    c = _Canvas(w, h)
    c.border()
    if rng.random() < 0.6:  # a partition with a door
        x = float(rng.uniform(4.0, 8.0))
        c.vwall(x, 0.0, h, doors=(_door(rng, p, 0.5, h - 0.5),))
    n = round(p.density * w * h / 10.0 * float(rng.uniform(0.85, 1.15)))
    _scatter(c, rng, n, 0.5, 0.5, w - 0.5, h - 0.5)
    return c


def _maze(rng: np.random.Generator, p: Level) -> _Canvas:
    """A maze of corridors (depth-first) with a few extra openings: long runs and dead ends."""
    width = float(rng.uniform(*p.corridor))
    pitch = width + 0.1
    nx, ny = max(3, int(13.0 // pitch)), max(3, int(10.0 // pitch))
    nx, ny = min(nx, 12), min(ny, 10)
    w, h = nx * pitch + 0.2, ny * pitch + 0.2
    c = _Canvas(w, h)
    c.box(0, 0, w, h)  # solid; carve the corridors
    free = np.zeros_like(c.grid)
    ox = oy = 0.15

    def carve(x0: float, y0: float, x1: float, y1: float) -> None:
        inx = (c.xc >= x0) & (c.xc <= x1)
        iny = (c.yc >= y0) & (c.yc <= y1)
        free[np.ix_(iny, inx)] = True

    seen = np.zeros((ny, nx), dtype=bool)
    stack = [(int(rng.integers(nx)), int(rng.integers(ny)))]
    seen[stack[0][1], stack[0][0]] = True
    edges: list[tuple[tuple[int, int], tuple[int, int]]] = []
    while stack:
        i, j = stack[-1]
        nbrs = [(i + a, j + b) for a, b in ((1, 0), (-1, 0), (0, 1), (0, -1))]
        nbrs = [(a, b) for a, b in nbrs if 0 <= a < nx and 0 <= b < ny and not seen[b, a]]
        if not nbrs:
            stack.pop()
            continue
        nxt = nbrs[int(rng.integers(len(nbrs)))]
        seen[nxt[1], nxt[0]] = True
        edges.append(((i, j), nxt))
        stack.append(nxt)
    for _ in range(max(1, nx * ny // 12)):  # a few loops
        i, j = int(rng.integers(nx - 1)), int(rng.integers(ny))
        edges.append(((i, j), (i + 1, j)))
    for i, j in ((a, b) for a in range(nx) for b in range(ny)):
        x, y = ox + i * pitch, oy + j * pitch
        carve(x, y, x + width, y + width)
    for (i, j), (k, m) in edges:
        x0, y0 = ox + min(i, k) * pitch, oy + min(j, m) * pitch
        x1, y1 = ox + max(i, k) * pitch + width, oy + max(j, m) * pitch + width
        carve(x0, y0, x1, y1)
    c.grid &= ~free
    return c


def _hall(rng: np.random.Generator, p: Level) -> _Canvas:
    """An open hall: pillars on a wide grid and a few islands, open space beyond laser range."""
    w, h = 20.0, 16.0
    c = _Canvas(w, h)
    c.border()
    spacing = {"easy": 8.0, "medium": 6.0, "hard": 4.5}[_level_name(p)]
    for x in np.arange(spacing / 2, w - 0.5, spacing):
        for y in np.arange(spacing / 2, h - 0.5, spacing):
            if rng.random() < 0.7:
                c.disc(float(x), float(y), float(rng.uniform(0.15, 0.3)))
    n = int(rng.poisson(p.density * 3))
    # keep the middle open: islands only in a band along the walls
    for _ in range(n):
        if rng.random() < 0.5:
            _scatter(c, rng, 1, 1.0, 1.0, w - 1.0, 3.0)
        else:
            _scatter(c, rng, 1, 1.0, h - 3.0, w - 1.0, h - 1.0)
    return c


def _level_name(p: Level) -> str:
    return next(k for k, v in LEVEL_PARAMS.items() if v == p)


def _reachable_only(world: World) -> World:
    """Fill what the robot's centre cannot reach from the largest region it can stand in."""
    from scipy.ndimage import binary_dilation, distance_transform_edt, label

    padded = np.pad(world.occupied, 1, constant_values=True)
    edt = np.asarray(distance_transform_edt(~padded), dtype=np.float64)[1:-1, 1:-1]
    centre_ok = (edt - 0.5) * world.resolution >= ROBOT_RADIUS + 0.005
    regions, n = label(centre_ok, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        raise AisraError(f"generated world {world.name!r} has no room for the robot")
    sizes = np.bincount(regions.ravel())[1:]
    keep = regions == 1 + int(sizes.argmax())
    reach = binary_dilation(keep, iterations=math.ceil(ROBOT_RADIUS / world.resolution) + 1)
    return World(world.name, world.occupied | ~reach, world.resolution, world.origin)


__all__ = ["KINDS", "LEVELS", "LEVEL_PARAMS", "generated_world", "parse_spec"]
