"""Worlds as occupancy grids: the built-in ones, ROS map_server maps, and geometric queries.

A :class:`World` is a boolean grid ``occupied[iy, ix]``; row 0 is the bottom of the map (the
lowest ``y``), cell ``(ix, iy)`` covers ``[ox + ix·res, ox + (ix+1)·res) × [oy + iy·res, …)``.
Everything outside the grid counts as occupied, so a robot can never leave a map.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cached_property
from pathlib import Path

import numpy as np
import numpy.typing as npt

from aisra.errors import AisraError

BoolGrid = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]

DEFAULT_RESOLUTION = 0.05  # m per cell, as a typical SLAM map


class World:
    """An occupancy grid with the queries the robot, the laser and the scoring need."""

    def __init__(
        self,
        name: str,
        occupied: npt.ArrayLike,
        resolution: float = DEFAULT_RESOLUTION,
        origin: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        grid = np.asarray(occupied, dtype=bool)
        if grid.ndim != 2 or grid.size == 0:
            raise AisraError(f"world {name!r}: the occupancy grid must be a non-empty 2-D array")
        if not (math.isfinite(resolution) and resolution > 0):
            raise AisraError(f"world {name!r}: resolution must be positive, got {resolution}")
        self.name = name
        self.occupied: BoolGrid = np.ascontiguousarray(grid)
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        # The grid with a one-cell occupied border: lookups outside the map land on it.
        self._padded: BoolGrid = np.pad(self.occupied, 1, constant_values=True)

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.occupied.shape[0]), int(self.occupied.shape[1]))

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` in metres."""
        ny, nx = self.shape
        ox, oy = self.origin
        return (ox, ox + nx * self.resolution, oy, oy + ny * self.resolution)

    @property
    def size(self) -> tuple[float, float]:
        """Width and height in metres."""
        ny, nx = self.shape
        return (nx * self.resolution, ny * self.resolution)

    def cells(
        self, x: npt.ArrayLike, y: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
        """Cell indices ``(ix, iy)`` of points (may fall outside the grid)."""
        ix = np.floor((np.asarray(x, dtype=np.float64) - self.origin[0]) / self.resolution)
        iy = np.floor((np.asarray(y, dtype=np.float64) - self.origin[1]) / self.resolution)
        return ix.astype(np.intp), iy.astype(np.intp)

    def occupied_at_cells(
        self, ix: npt.NDArray[np.intp], iy: npt.NDArray[np.intp]
    ) -> npt.NDArray[np.bool_]:
        """Occupancy of cells by index; cells outside the grid are occupied."""
        ny, nx = self.shape
        return self._padded[np.clip(iy + 1, 0, ny + 1), np.clip(ix + 1, 0, nx + 1)]

    def occupied_at(self, x: npt.ArrayLike, y: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        return self.occupied_at_cells(*self.cells(x, y))

    @cached_property
    def clearance_map(self) -> FloatArray:
        """A lower bound, per cell, of the distance from any point in it to an obstacle (m)."""
        from scipy.ndimage import distance_transform_edt

        edt = distance_transform_edt(~self._padded)[1:-1, 1:-1] * self.resolution
        return np.maximum(np.asarray(edt, dtype=np.float64) - 1.5 * self.resolution, 0.0)

    def clearance_bound(self, x: float, y: float) -> float:
        """A cheap lower bound of :meth:`clearance` (0 outside the map)."""
        ix, iy = self.cells(x, y)
        ny, nx = self.shape
        if not (0 <= ix < nx and 0 <= iy < ny):
            return 0.0
        return float(self.clearance_map[iy, ix])

    def clearance(self, x: float, y: float, horizon: float = 0.5) -> float:
        """Exact distance from ``(x, y)`` to the nearest occupied cell, capped at ``horizon``."""
        res = self.resolution
        k = math.ceil(horizon / res) + 1
        cx, cy = self.cells(x, y)
        ix = np.arange(int(cx) - k, int(cx) + k + 1)
        iy = np.arange(int(cy) - k, int(cy) + k + 1)
        occ = self.occupied_at_cells(ix[None, :], iy[:, None])
        if not occ.any():
            return horizon
        x0 = self.origin[0] + ix * res  # cell edges along x
        y0 = self.origin[1] + iy * res
        dx = np.maximum(np.maximum(x0 - x, x - (x0 + res)), 0.0)
        dy = np.maximum(np.maximum(y0 - y, y - (y0 + res)), 0.0)
        d = np.hypot(dx[None, :], dy[:, None])
        return float(min(d[occ].min(), horizon))

    def collides(self, x: float, y: float, radius: float) -> bool:
        """Whether a disc of ``radius`` at ``(x, y)`` overlaps an occupied cell."""
        if self.clearance_bound(x, y) > radius:
            return False
        return self.clearance(x, y, horizon=radius + self.resolution) < radius

    def free_pose(
        self, rng: np.random.Generator, clearance: float, tries: int = 1000
    ) -> tuple[float, float, float]:
        """A random pose ``(x, y, yaw)`` at least ``clearance`` from every obstacle."""
        iy, ix = np.nonzero(self.clearance_map >= clearance)
        if ix.size == 0:
            raise AisraError(f"world {self.name!r} has no free place {clearance:.2f} m from walls")
        for _ in range(tries):
            k = int(rng.integers(ix.size))
            x = self.origin[0] + (ix[k] + rng.random()) * self.resolution
            y = self.origin[1] + (iy[k] + rng.random()) * self.resolution
            if self.clearance(x, y, horizon=clearance + 0.1) >= clearance:
                return (float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
        raise AisraError(f"world {self.name!r}: no free pose found in {tries} tries")


# Built-in worlds ----------------------------------------------------------------------------


class _Canvas:
    """Rasterise walls, boxes and discs (by cell centre) onto a free ``width × height`` grid."""

    def __init__(self, width: float, height: float, res: float = DEFAULT_RESOLUTION) -> None:
        self.res = res
        nx, ny = round(width / res), round(height / res)
        self.xc = (np.arange(nx) + 0.5) * res
        self.yc = (np.arange(ny) + 0.5) * res
        self.grid = np.zeros((ny, nx), dtype=bool)

    def box(self, x0: float, y0: float, x1: float, y1: float) -> None:
        inx = (self.xc >= min(x0, x1)) & (self.xc <= max(x0, x1))
        iny = (self.yc >= min(y0, y1)) & (self.yc <= max(y0, y1))
        self.grid |= iny[:, None] & inx[None, :]

    def disc(self, cx: float, cy: float, r: float) -> None:
        self.grid |= (self.xc[None, :] - cx) ** 2 + (self.yc[:, None] - cy) ** 2 <= r * r

    def border(self, thickness: float = 0.15) -> None:
        w, h = len(self.xc) * self.res, len(self.yc) * self.res
        self.box(0, 0, w, thickness)
        self.box(0, h - thickness, w, h)
        self.box(0, 0, thickness, h)
        self.box(w - thickness, 0, w, h)

    def hwall(self, y: float, x0: float, x1: float, doors: tuple[tuple[float, float], ...] = ()):
        """A horizontal wall 0.1 m thick along ``y`` from ``x0`` to ``x1`` with door gaps."""
        self._wall(x0, x1, doors, lambda a, b: self.box(a, y - 0.05, b, y + 0.05))

    def vwall(self, x: float, y0: float, y1: float, doors: tuple[tuple[float, float], ...] = ()):
        self._wall(y0, y1, doors, lambda a, b: self.box(x - 0.05, a, x + 0.05, b))

    @staticmethod
    def _wall(
        a: float,
        b: float,
        doors: tuple[tuple[float, float], ...],
        draw: Callable[[float, float], None],
    ) -> None:
        start = a
        for d0, d1 in sorted(doors):
            if d0 > start:
                draw(start, d0)
            start = d1
        if start < b:
            draw(start, b)


def room_world() -> World:
    """A 10 m × 10 m room full of boxes and round obstacles (the study's third environment)."""
    c = _Canvas(10.0, 10.0)
    c.border()
    for b in [
        (2.0, 2.0, 3.0, 2.6),
        (6.4, 1.4, 7.2, 3.0),
        (1.4, 6.0, 2.1, 8.0),
        (4.4, 4.4, 5.6, 5.4),
        (7.0, 6.6, 8.6, 7.2),
        (3.8, 8.0, 5.0, 8.6),
        (0.15, 4.0, 1.0, 4.4),
        (8.8, 2.0, 9.85, 2.5),
    ]:
        c.box(*b)
    for d in [
        (3.6, 3.9, 0.25),
        (7.9, 4.8, 0.30),
        (2.8, 5.0, 0.20),
        (6.1, 7.9, 0.25),
        (8.5, 8.7, 0.20),
        (5.0, 2.0, 0.15),
        (1.6, 3.1, 0.18),
        (6.6, 5.6, 0.15),
        (3.2, 6.9, 0.22),
        # thin posts: chair and table legs
        (1.0, 2.2, 0.10),
        (5.8, 3.4, 0.10),
        (8.0, 1.0, 0.12),
        (4.0, 6.2, 0.10),
        (9.0, 6.0, 0.12),
        (2.4, 9.0, 0.10),
    ]:
        c.disc(*d)
    return World("room", c.grid, c.res)


def corridor_world() -> World:
    """A pathway: a 1.2–1.4 m wide corridor looping round a 16 m × 10 m block, with pillars,
    a narrowing, an alcove and a dead-end branch."""
    c = _Canvas(16.0, 10.0)
    c.border()
    # The inner block leaves a corridor round it; a notch on the top side bends the corridor.
    c.box(1.5, 1.5, 14.5, 8.5)
    c.box(6.0, 8.5, 8.0, 8.9)
    # Carve an alcove and a dead-end branch out of the block (free space again).
    c.grid[np.ix_((c.yc > 1.4) & (c.yc < 3.2), (c.xc > 10.0) & (c.xc < 11.4))] = False
    c.grid[np.ix_((c.yc > 4.6) & (c.yc < 5.8), (c.xc > 1.4) & (c.xc < 6.0))] = False
    # Pillars and a narrowing in the corridor.
    c.disc(4.0, 0.85, 0.12)
    c.disc(15.2, 5.0, 0.15)
    c.box(12.0, 9.15, 12.6, 9.85)
    c.disc(0.75, 7.5, 0.12)
    return World("corridor", c.grid, c.res)


def house_world() -> World:
    """A 12 m × 10 m house: four rooms and a hall joined by 1 m doors, with furniture."""
    c = _Canvas(12.0, 10.0)
    c.border()
    c.vwall(5.0, 0.0, 10.0, doors=((2.0, 3.0), (7.0, 8.0)))
    c.hwall(5.0, 0.0, 5.0, doors=((2.0, 3.0),))
    c.hwall(6.0, 5.0, 12.0, doors=((8.0, 9.0),))
    c.vwall(9.0, 0.0, 6.0, doors=((2.5, 3.5),))
    for b in [
        (0.15, 8.2, 1.8, 9.85),  # bed
        (3.0, 6.2, 4.2, 7.0),  # table
        (1.0, 1.0, 2.4, 1.6),  # sofa
        (6.0, 0.15, 8.0, 0.8),  # kitchen counter
        (10.8, 0.15, 11.85, 2.0),  # wardrobe
        (6.5, 8.4, 8.5, 9.85),  # shelves
        (10.0, 7.5, 11.0, 8.5),  # desk
    ]:
        c.box(*b)
    for d in [
        (3.5, 2.8, 0.2),
        (7.0, 3.5, 0.25),
        (10.5, 4.5, 0.2),
        (6.2, 7.2, 0.15),
        # thin posts: chair and table legs, a lamp
        (1.2, 3.5, 0.10),
        (3.8, 8.5, 0.10),
        (7.5, 2.0, 0.12),
        (10.0, 6.8, 0.10),
        (5.8, 8.6, 0.10),
    ]:
        c.disc(*d)
    return World("house", c.grid, c.res)


def clutter_world(seed: int = 0) -> World:
    """A random 12 m × 10 m world (seeded): partition walls with doors, boxes and thin posts.

    Free pockets cut off from the largest open region are filled in, so every free pose is
    reachable from every other.
    """
    from scipy.ndimage import label

    rng = np.random.default_rng(seed)
    c = _Canvas(12.0, 10.0)
    c.border()
    for _ in range(int(rng.integers(2, 5))):  # partition walls, each with one or two doors
        door_width = float(rng.uniform(0.8, 1.3))
        if rng.random() < 0.5:
            x = float(rng.uniform(2.5, 9.5))
            d0 = float(rng.uniform(0.5, 10.0 - door_width - 0.5))
            c.vwall(x, 0.0, 10.0, doors=((d0, d0 + door_width),))
        else:
            y = float(rng.uniform(2.5, 7.5))
            d0 = float(rng.uniform(0.5, 12.0 - door_width - 0.5))
            c.hwall(y, 0.0, 12.0, doors=((d0, d0 + door_width),))
    for _ in range(int(rng.integers(6, 12))):  # boxes
        w, h = rng.uniform(0.3, 1.4, size=2)
        x, y = rng.uniform(0.4, 11.6 - w), rng.uniform(0.4, 9.6 - h)
        c.box(float(x), float(y), float(x + w), float(y + h))
    for _ in range(int(rng.integers(8, 16))):  # posts and round things
        r = float(rng.choice([rng.uniform(0.06, 0.14), rng.uniform(0.15, 0.35)]))
        c.disc(float(rng.uniform(0.5, 11.5)), float(rng.uniform(0.5, 9.5)), r)
    world = World(f"clutter{seed}", c.grid, c.res)
    roomy = world.clearance_map >= 0.2
    regions, n = label(roomy)
    if n > 1:
        sizes = np.bincount(regions.ravel())[1:]
        keep = regions == 1 + int(sizes.argmax())
        # fill what is neither the kept region nor within reach of it
        from scipy.ndimage import binary_dilation

        reach = binary_dilation(keep, iterations=int(np.ceil(0.45 / c.res)))
        world = World(world.name, c.grid | ~reach, c.res)
    return world


BUILTIN_WORLDS: dict[str, Callable[[], World]] = {
    "room": room_world,
    "corridor": corridor_world,
    "house": house_world,
}


# ROS map_server maps -------------------------------------------------------------------------


def load_map_yaml(path: Path | str) -> World:
    """Read a ROS map_server map (YAML + image); unknown cells count as occupied."""
    import yaml
    from PIL import Image, UnidentifiedImageError

    path = Path(path)
    try:
        meta = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise AisraError(f"cannot read the map: {e.strerror}", path) from None
    except yaml.YAMLError as e:
        raise AisraError(f"not valid YAML: {str(e).splitlines()[0]}", path) from None
    if not isinstance(meta, dict):
        raise AisraError("a map YAML must hold a mapping", path)
    missing = [k for k in ("image", "resolution", "origin") if k not in meta]
    if missing:
        raise AisraError(f"map YAML lacks {', '.join(missing)}", path)
    try:
        resolution = float(meta["resolution"])
        origin = [float(v) for v in meta["origin"]]
        occ_t = float(meta.get("occupied_thresh", 0.65))
        free_t = float(meta.get("free_thresh", 0.196))
        negate = int(meta.get("negate", 0))
    except (TypeError, ValueError):
        raise AisraError("resolution, origin and thresholds must be numbers", path) from None
    if len(origin) < 2 or not resolution > 0:
        raise AisraError("origin needs [x, y, yaw] and resolution must be positive", path)
    if len(origin) > 2 and abs(origin[2]) > 1e-9:
        raise AisraError("rotated map origins (yaw ≠ 0) are not supported", path)
    image = path.parent / str(meta["image"])
    try:
        with Image.open(image) as im:
            pixels = np.asarray(im.convert("L"), dtype=np.float64)
    except FileNotFoundError:
        raise AisraError("the map image does not exist", image) from None
    except (OSError, UnidentifiedImageError) as e:
        raise AisraError(f"cannot read the map image: {e}", image) from None
    p = pixels / 255.0 if negate else (255.0 - pixels) / 255.0
    occupied = p > occ_t
    unknown = ~occupied & ~(p < free_t)
    blocked = occupied | unknown  # a robot must not drive into the unexplored
    return World(path.stem, np.flipud(blocked), resolution, (origin[0], origin[1]))


def save_map_yaml(world: World, path: Path | str) -> Path:
    """Write ``world`` as a map_server map: ``path`` (YAML) beside ``<stem>.pgm``."""
    import yaml

    from aisra.atomic import write_bytes, write_text

    path = Path(path)
    pgm = path.with_suffix(".pgm")
    ny, nx = world.shape
    pixels = np.where(np.flipud(world.occupied), 0, 254).astype(np.uint8)
    write_bytes(pgm, f"P5\n{nx} {ny}\n255\n".encode("ascii") + pixels.tobytes())
    meta = {
        "image": pgm.name,
        "mode": "trinary",
        "resolution": world.resolution,
        "origin": [world.origin[0], world.origin[1], 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    write_text(path, yaml.safe_dump(meta, sort_keys=False))
    return path


def get_world(spec: str) -> World:
    """A built-in world by name, ``clutter:SEED`` (a random one), or a map_server YAML by path."""
    if spec in BUILTIN_WORLDS:
        return BUILTIN_WORLDS[spec]()
    if spec.startswith("gen:"):
        from sim.worldgen import generated_world

        return generated_world(spec)
    if spec.startswith("clutter:"):
        try:
            return clutter_world(int(spec.split(":", 1)[1]))
        except ValueError:
            raise AisraError(f"clutter worlds are named clutter:SEED, got {spec!r}") from None
    if spec.endswith((".yaml", ".yml")) or Path(spec).exists():
        return load_map_yaml(spec)
    raise AisraError(
        f"unknown world {spec!r}: give one of {', '.join(BUILTIN_WORLDS)}, clutter:SEED, "
        "gen:KIND:LEVEL:SEED or a map YAML path"
    )
