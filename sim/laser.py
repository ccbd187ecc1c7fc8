"""An LDS-01-like 2D laser: 360 beams over the full circle, 0.12–3.5 m, noise and dropouts.

Ray casting is vectorised over all beams at once: every beam is sampled at half-cell steps from
the free disc round the sensor (known from the world's distance transform) out to the maximum
range; between the last free and the first occupied sample the ray crosses at most one x and one
y cell boundary, and the first crossing into an occupied cell is the exact hit. Distances to
cell-aligned walls therefore come out exact, which the tests check against hand-computed values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt

from aisra.mounting import Mounting
from aisra.scan import ScanGeometry
from sim.beam_dropouts import DropoutModel, DropoutProcess, dark_grid
from sim.world import World

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class LaserConfig:
    """The sensor model; defaults follow the LDS-01 on a TurtleBot3 Burger."""

    beams: int = 360
    rate_hz: float = 5.0
    range_min: float = 0.12
    range_max: float = 3.5
    noise_std: float = 0.01  # m, Gaussian, on every valid return
    dropout: float = 0.01  # chance that a return is missing (reported as 0.0)
    angle_min: float = 0.0
    # A fitted sensor model (sim.profile, sim.beam_dropouts): structured dropouts, dead sectors,
    # dark surfaces, spurious far returns, on top of (usually instead of) ``dropout``.
    dropout_model: DropoutModel | None = None
    # The laser's mounting on the robot (base_link → base_scan): yaw (rad, CCW) and offset (m).
    # Scans are cast from there; drivers get them in the base frame (``base_geometry``), and a
    # recording gets the matching /tf_static.
    mount_yaw: float = 0.0
    mount_x: float = 0.0
    mount_y: float = 0.0

    @property
    def mounting(self) -> Mounting:
        return Mounting(self.mount_yaw, self.mount_x, self.mount_y)

    @property
    def base_geometry(self) -> ScanGeometry:
        """The scans' geometry in the robot's base frame (the yaw applied; the offset is not,
        as in ``aisra-extract`` without ``--reproject``)."""
        return self.mounting.geometry(self.geometry)

    def laser_pose(self, x: float, y: float, yaw: float) -> tuple[float, float, float]:
        """The laser's pose in the world for the robot's pose ``(x, y, yaw)``."""
        if not (self.mount_yaw or self.mount_x or self.mount_y):
            return x, y, yaw
        c, s = math.cos(yaw), math.sin(yaw)
        return (
            x + c * self.mount_x - s * self.mount_y,
            y + s * self.mount_x + c * self.mount_y,
            yaw + self.mount_yaw,
        )

    @property
    def angle_increment(self) -> float:
        return 2.0 * math.pi / self.beams

    @property
    def geometry(self) -> ScanGeometry:
        return ScanGeometry(
            angle_min=self.angle_min,
            angle_increment=self.angle_increment,
            count=self.beams,
            range_min=self.range_min,
            range_max=self.range_max,
        )

    @property
    def period(self) -> float:
        return 1.0 / self.rate_hz


class Laser:
    """Casts the beams of ``config`` in ``world``."""

    def __init__(self, world: World, config: LaserConfig | None = None) -> None:
        self.world = world
        self.config = config or LaserConfig()
        c = self.config
        beams = np.arange(c.beams, dtype=np.float64)
        self.angles: FloatArray = c.angle_min + beams * c.angle_increment
        self.step = world.resolution / 2.0
        m = c.dropout_model
        self.process = None if m is None or m.is_clean else DropoutProcess(m, self.angles)

    @cached_property
    def _dark(self) -> npt.NDArray[np.bool_]:
        m = self.config.dropout_model
        assert m is not None
        # with a one-cell border that is not dark, as World._padded, for unchecked lookups
        return np.pad(dark_grid(self.world.occupied, self.world.resolution, m), 1)

    def dark_within(self, x: float, y: float, radius: float) -> bool:
        """Whether a dark cell of the profile's dark surfaces lies within ``radius`` of
        ``(x, y)`` (what a collision there touched; False without dark surfaces)."""
        m = self.config.dropout_model
        if m is None or m.dark_share <= 0:
            return False
        w = self.world
        res = w.resolution
        ny, nx = w.shape
        k = math.ceil(radius / res) + 1
        cx, cy = w.cells(np.asarray([x]), np.asarray([y]))
        ix = np.arange(int(cx[0]) - k, int(cx[0]) + k + 1)
        iy = np.arange(int(cy[0]) - k, int(cy[0]) + k + 1)
        gx, gy = np.meshgrid(ix, iy)
        # the nearest point of each cell to (x, y)
        px = np.clip(x, w.origin[0] + gx * res, w.origin[0] + (gx + 1) * res)
        py = np.clip(y, w.origin[1] + gy * res, w.origin[1] + (gy + 1) * res)
        near = np.hypot(px - x, py - y) <= radius + 1e-9
        dark = self._dark[np.clip(gy + 1, 0, ny + 1), np.clip(gx + 1, 0, nx + 1)]
        return bool((near & dark).any())

    @cached_property
    def _normals(self) -> tuple[FloatArray, FloatArray, int, int]:
        """Outward surface normals per cell, flattened ``(nx, ny, margin, stride)`` with a margin
        as ``_lookup``'s (any point within the laser's reach indexes it unclipped): minus the
        gradient of the occupancy smoothed with a Gaussian of σ one cell, unit length, zero far
        from any obstacle. Looked up at the free cell just before a hit, they are the faces'
        normals for walls along the grid and follow a diagonal or round obstacle's outline
        rather than its cells' staircase."""
        from scipy.ndimage import gaussian_filter

        _, m, stride = self._lookup
        occ = np.pad(self.world.occupied.astype(np.float64), m, mode="edge")
        smooth = gaussian_filter(occ, sigma=1.0, mode="nearest")
        gy, gx = np.gradient(smooth)
        norm = np.hypot(gx, gy)
        with np.errstate(invalid="ignore", divide="ignore"):
            nx = np.where(norm > 1e-6, -gx / norm, 0.0)
            ny = np.where(norm > 1e-6, -gy / norm, 0.0)
        return np.ascontiguousarray(nx).ravel(), np.ascontiguousarray(ny).ravel(), m, stride

    def _glancing(self, x: float, y: float, yaw: float, true: FloatArray) -> npt.NDArray[np.intp]:
        """The beams whose hit is at an incidence angle (to the surface normal) beyond the
        profile's ``glancing_deg`` (about 30 µs a scan: one flat lookup per hit)."""
        m = self.config.dropout_model
        assert m is not None
        hit = np.flatnonzero(true < np.inf)
        if not hit.size:
            return hit
        gx, gy, margin, stride = self._normals
        w = self.world
        theta = self.angles[hit] + yaw
        dx, dy = np.cos(theta), np.sin(theta)
        t = true[hit] - 1e-6  # just before the surface: the free cell
        res = w.resolution
        ix = np.floor((x - w.origin[0] + dx * t) / res).astype(np.intp)
        iy = np.floor((y - w.origin[1] + dy * t) / res).astype(np.intp)
        k = (iy + margin) * stride + (ix + margin)
        nx, ny = gx[k], gy[k]
        cos_inc = np.abs(dx * nx + dy * ny)
        known = (nx != 0) | (ny != 0)  # not a walker's disc in open space
        return hit[known & (cos_inc < math.cos(math.radians(m.glancing_deg)))]

    @cached_property
    def _cos_sin(self) -> tuple[FloatArray, FloatArray]:
        return np.cos(self.angles), np.sin(self.angles)

    @cached_property
    def _offsets(self) -> FloatArray:
        n = math.ceil((self.config.range_max + self.world.resolution) / self.step) + 1
        return np.arange(n, dtype=np.float64) * self.step

    def cast(
        self, x: float, y: float, yaw: float, discs: npt.ArrayLike | None = None
    ) -> FloatArray:
        """True distance along each beam to the first occupied cell (``inf`` beyond range).

        ``discs`` (``(k, 3)``: centre x, centre y, radius) are moving obstacles (walkers) seen
        on top of the map.
        """
        dist = self._cast_map(x, y, yaw)
        if discs is not None:
            d = np.asarray(discs, dtype=np.float64).reshape(-1, 3)
            if len(d):
                dist = np.minimum(dist, self._cast_discs(x, y, yaw, d))
                dist = np.where(dist > self.config.range_max, np.inf, dist)
        return dist

    def _cast_discs(self, x: float, y: float, yaw: float, discs: FloatArray) -> FloatArray:
        """Distance along each beam to the nearest disc (``inf`` where a beam misses them all)."""
        theta = yaw + self.angles
        dx, dy = np.cos(theta)[:, None], np.sin(theta)[:, None]
        rx, ry, r = discs[None, :, 0] - x, discs[None, :, 1] - y, discs[None, :, 2]
        b = dx * rx + dy * ry  # along the beam to the closest approach
        c2 = rx * rx + ry * ry - r * r  # < 0: the sensor is inside the disc
        disc = b * b - c2
        with np.errstate(invalid="ignore"):
            t = np.where(c2 <= 0, 0.0, b - np.sqrt(np.maximum(disc, 0.0)))
        t = np.where((disc >= 0) & ((b > 0) | (c2 <= 0)), t, np.inf)
        return np.asarray(t.min(axis=1), dtype=np.float64)

    def _cast_map(self, x: float, y: float, yaw: float) -> FloatArray:
        w = self.world
        res = w.resolution
        theta = yaw + self.angles
        dx, dy = np.cos(theta), np.sin(theta)
        t0 = w.clearance_bound(x, y)
        ts = t0 + self._offsets
        ts = ts[ts <= self.config.range_max + res]
        if ts.size == 0:  # nothing within range in any direction (open space)
            return np.full(theta.shape, np.inf)
        hit = self._occupied_along(x, y, dx, dy, ts)
        any_hit = hit.any(axis=1)
        first = hit.argmax(axis=1)
        dist = self._refine(x, y, dx, dy, ts, first)
        dist = np.where(any_hit, dist, np.inf)
        dist = np.where(dist > self.config.range_max, np.inf, dist)
        return dist

    @cached_property
    def _lookup(self) -> tuple[npt.NDArray[np.bool_], int, int]:
        """The grid with an occupied margin wider than the laser's reach, flattened: a sample
        from anywhere on the map indexes it without clipping."""
        w = self.world
        m = math.ceil((self.config.range_max + 2 * w.resolution) / w.resolution) + 2
        big = np.pad(w.occupied, m, constant_values=True)
        return np.ascontiguousarray(big).ravel(), m, int(big.shape[1])

    def _occupied_along(
        self, x: float, y: float, dx: FloatArray, dy: FloatArray, ts: FloatArray
    ) -> npt.NDArray[np.bool_]:
        """Occupancy at ``(x, y) + t·(dx, dy)`` for every beam and sample (as World.cells)."""
        w = self.world
        flat, m, stride = self._lookup
        ny, nx = w.shape
        if not (
            0 <= x - w.origin[0] < nx * w.resolution and 0 <= y - w.origin[1] < ny * w.resolution
        ):
            return w.occupied_at_cells(*w.cells(x + dx[:, None] * ts, y + dy[:, None] * ts))
        res = w.resolution
        ix = np.floor((x + dx[:, None] * ts[None, :] - w.origin[0]) / res).astype(np.intp)
        iy = np.floor((y + dy[:, None] * ts[None, :] - w.origin[1]) / res).astype(np.intp)
        iy += m
        iy *= stride
        iy += ix
        iy += m
        return flat[iy]

    def _refine(
        self,
        x: float,
        y: float,
        dx: FloatArray,
        dy: FloatArray,
        ts: FloatArray,
        first: npt.NDArray[np.intp],
    ) -> FloatArray:
        """The exact distance at which each ray enters its first occupied cell.

        Between the last free sample and the first occupied one (half a cell apart) a ray
        crosses at most one x and one y cell boundary; the first crossing into an occupied cell
        is the hit.
        """
        w = self.world
        res = w.resolution
        t_prev = ts[np.maximum(first - 1, 0)]
        cx, cy = w.cells(x + dx * t_prev, y + dy * t_prev)
        sx = np.where(dx > 0, 1, -1)
        sy = np.where(dy > 0, 1, -1)
        bx = w.origin[0] + (cx + (sx > 0)) * res
        by = w.origin[1] + (cy + (sy > 0)) * res
        with np.errstate(divide="ignore", invalid="ignore"):
            tx = np.where(np.abs(dx) > 1e-12, (bx - x) / dx, np.inf)
            ty = np.where(np.abs(dy) > 1e-12, (by - y) / dy, np.inf)
        x_first = tx <= ty
        t1 = np.where(x_first, tx, ty)
        t2 = np.where(x_first, ty, tx)
        occ1 = w.occupied_at_cells(np.where(x_first, cx + sx, cx), np.where(x_first, cy, cy + sy))
        dist = np.where(occ1, t1, t2)
        dist = np.clip(dist, t_prev, ts[first])
        return np.where(first == 0, ts[0], dist)

    def scan(
        self,
        x: float,
        y: float,
        yaw: float,
        rng: np.random.Generator,
        discs: npt.ArrayLike | None = None,
    ) -> np.ndarray:
        """One LaserScan's ``ranges`` (float32): noisy, 0.0 where a return is missing.

        ``(x, y, yaw)`` is the robot's pose; the laser sits at its mounting on the robot.
        """
        c = self.config
        x, y, yaw = c.laser_pose(x, y, yaw)
        true = self.cast(x, y, yaw, discs)
        noisy = true + rng.normal(0.0, c.noise_std, size=true.shape) if c.noise_std > 0 else true
        valid = np.isfinite(noisy) & (noisy >= c.range_min) & (noisy <= c.range_max)
        if c.dropout > 0:
            valid &= rng.random(true.shape) >= c.dropout
        if self.process is not None:
            return self._modelled(x, y, yaw, true, noisy, valid, rng)
        return np.where(valid, noisy, 0.0).astype(np.float32)

    def _modelled(
        self,
        x: float,
        y: float,
        yaw: float,
        true: FloatArray,
        noisy: FloatArray,
        valid: npt.NDArray[np.bool_],
        rng: np.random.Generator,
    ) -> np.ndarray:
        """The fitted sensor model's invalid returns and spurious far returns
        (:mod:`sim.beam_dropouts`)."""
        m = self.config.dropout_model
        assert m is not None and self.process is not None
        valid &= ~self.process.draw(rng)
        if m.dark_share > 0:
            far = np.flatnonzero(np.isfinite(true) & (true > m.dark_range_m))
            if far.size:
                ca, sa = self._cos_sin
                cy, sy = math.cos(yaw), math.sin(yaw)
                t = true[far] + 1e-6  # just inside the surface that was hit
                dx = ca[far] * cy - sa[far] * sy  # cos(yaw + angle)
                dy = sa[far] * cy + ca[far] * sy
                ix, iy = self.world.cells(x + dx * t, y + dy * t)
                ny, nx = self.world.shape
                dark = self._dark[np.clip(iy + 1, 0, ny + 1), np.clip(ix + 1, 0, nx + 1)]
                valid[far[dark]] = False
        if m.glancing_share > 0 and m.glancing_deg < 90.0:
            glance = self._glancing(x, y, yaw, true)
            if m.glancing_share < 1.0:
                glance = glance[rng.random(glance.size) < m.glancing_share]
            valid[glance] = False
        out = np.where(valid, noisy, 0.0)
        if m.spurious_share > 0:
            k = int(rng.binomial(out.size, m.spurious_share))
            if k:
                idx = rng.integers(out.size, size=k)
                hi = min(m.spurious_max_m, self.config.range_max)
                out[idx] = rng.uniform(min(m.spurious_min_m, hi), hi, size=k)
        return out.astype(np.float32)
