"""Coverage: how much of a world a driver has been to, so that circling one loop scores low.

The *reachable free area* of a world is every free cell whose centre lies within
:data:`COVER_RADIUS` (0.5 m) of a place where the robot's centre can be: a cell of clearance at
least the robot's radius in a region (8-connected) that holds a start pose (clearance ≥ the
simulator's reset clearance). A drive *covers* the reachable cells whose centres came within
0.5 m of the robot's centre at some scan. Coverage is covered / reachable cells; its area in m²
per simulated minute is the *new area per minute*. The distances are exact (a k-d tree of the
scan positions, at most 4.4 cm apart at 0.22 m/s and 5 Hz).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from sim.world import World

COVER_RADIUS = 0.5  # m

BoolGrid = npt.NDArray[np.bool_]


def reachable_cells(world: World, robot_radius: float, start_clearance: float) -> BoolGrid:
    """Free cells within :data:`COVER_RADIUS` of where the robot's centre can go."""
    return _reachable(world, robot_radius, start_clearance)


def _reachable(world: World, robot_radius: float, start_clearance: float) -> BoolGrid:
    cached = getattr(world, "_coverage_reachable", None)
    key = (robot_radius, start_clearance)
    if cached is not None and cached[0] == key:
        return cached[1]  # type: ignore[no-any-return]
    from scipy.ndimage import distance_transform_edt, label

    centre_ok = _exact_clearance(world) >= robot_radius
    regions, _n = label(centre_ok, structure=np.ones((3, 3), dtype=bool))
    starts = np.unique(regions[centre_ok & (world.clearance_map >= start_clearance)])
    where = np.isin(regions, starts[starts > 0])
    near = distance_transform_edt(~where) * world.resolution <= COVER_RADIUS
    out = np.asarray(near & ~world.occupied, dtype=bool)
    world._coverage_reachable = (key, out)  # type: ignore[attr-defined]
    return out


def _exact_clearance(world: World) -> npt.NDArray[np.float64]:
    """Per cell: the distance from its centre to the nearest occupied cell's edge (m)."""
    from scipy.ndimage import distance_transform_edt

    # Centre-to-centre distance minus half a cell is exact along the axes and a close lower
    # bound elsewhere (the nearest point of a square seen from a centre).
    padded = np.pad(world.occupied, 1, constant_values=True)
    edt = np.asarray(distance_transform_edt(~padded), dtype=np.float64)[1:-1, 1:-1]
    return np.maximum(edt - 0.5, 0.0) * world.resolution


@lru_cache(maxsize=8)
def _centres(shape: tuple[int, int], res: float, ox: float, oy: float) -> npt.NDArray[np.float64]:
    ny, nx = shape
    yy, xx = np.mgrid[0:ny, 0:nx]
    return np.column_stack([ox + (xx.ravel() + 0.5) * res, oy + (yy.ravel() + 0.5) * res])


def covered_cells(world: World, xy: npt.ArrayLike, reachable: BoolGrid) -> BoolGrid:
    """The cells of ``reachable`` whose centres lie within 0.5 m of a point of ``xy``."""
    from scipy.spatial import cKDTree

    pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    out = np.zeros(world.shape, dtype=bool)
    if not len(pts):
        return out
    centres = _centres(world.shape, world.resolution, *world.origin)
    flat = reachable.ravel()
    candidates = np.nonzero(flat)[0]
    # Only cells near the path's bounding box can be covered.
    lo, hi = pts.min(axis=0) - COVER_RADIUS - 1e-6, pts.max(axis=0) + COVER_RADIUS + 1e-6
    c = centres[candidates]
    box = np.all((c >= lo) & (c <= hi), axis=1)
    candidates, c = candidates[box], c[box]
    if not len(c):
        return out
    dist, _ = cKDTree(pts).query(c, k=1, distance_upper_bound=COVER_RADIUS + 1e-9)
    out.ravel()[candidates[dist <= COVER_RADIUS + 1e-12]] = True
    return out


def coverage(
    world: World,
    xy: npt.ArrayLike,
    *,
    robot_radius: float = 0.105,
    start_clearance: float = 0.35,
    minutes: float | None = None,
) -> dict[str, float]:
    """Coverage of a path ``xy`` (``(n, 2)``, the robot's centre at each scan) in ``world``.

    ``coverage_pct``: covered / reachable area × 100; ``covered_m2``; ``reachable_m2``; with
    ``minutes``, ``new_area_m2_per_min`` (covered m² per simulated minute).
    """
    reach = _reachable(world, robot_radius, start_clearance)
    covered = covered_cells(world, xy, reach)
    cell = world.resolution**2
    n_reach = int(reach.sum())
    out = {
        "coverage_pct": 0.0 if n_reach == 0 else 100.0 * int(covered.sum()) / n_reach,
        "covered_m2": int(covered.sum()) * cell,
        "reachable_m2": n_reach * cell,
    }
    if minutes is not None and minutes > 0:
        out["new_area_m2_per_min"] = out["covered_m2"] / minutes
    return out


def disc_cells_area(resolution: float) -> float:
    """The area (m²) of the cells whose centres fall in a 0.5 m disc round a cell centre."""
    k = math.ceil(COVER_RADIUS / resolution) + 1
    i = np.arange(-k, k + 1) * resolution
    return float((np.hypot(i[None, :], i[:, None]) <= COVER_RADIUS + 1e-12).sum()) * resolution**2


__all__ = ["COVER_RADIUS", "coverage", "covered_cells", "disc_cells_area", "reachable_cells"]
