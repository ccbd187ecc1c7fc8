"""Where the laser sits on the robot, and a scan expressed in the robot's base frame.

A :class:`Mounting` is the planar part of the transform from the robot's base frame
(``base_link``, ``base_footprint``) to the scan's frame: the laser's yaw (its x axis measured
from the base's, counter-clockwise, REP 103), its offset ``x``/``y`` in metres, and whether it is
mounted upside down (its z axis pointing down: a roll, or pitch, of 180°, which mirrors the scan).

A scan in the base frame is the same ranges with another geometry
(:meth:`Mounting.geometry`): beam ``j`` of the laser points at ``yaw + s·(angle_min +
j·angle_increment)`` in the base frame, ``s = −1`` upside down, so ``angle_min' = yaw +
s·angle_min`` and ``angle_increment' = s·angle_increment``. Everything that works on a geometry
(the resampler and its cache, the stop zone) works unchanged on the transformed one, computed
once per geometry. With ``offset=True`` the geometry also carries the offset as its ray origin,
and :func:`aisra.scan.preprocess_scan` then bins the returns by their bearing and distance from
the base origin; :func:`nearest_in` is the stop zone's and the rear check's measure for such a
geometry.

Only numpy and the standard library: the node, the extractor and the simulator share it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from aisra.errors import AisraError
from aisra.scan import TWO_PI, ScanGeometry, valid_returns

# A laser tilted further than this from level (or from upside down) is refused: its returns are
# not in the plane of the base, and a planar mounting cannot describe it.
MAX_TILT = math.radians(10.0)


class MountingError(AisraError):
    """A transform that cannot be a laser's planar mounting (tilted, not finite)."""


def wrap_angle(a: float) -> float:
    """``a`` in [−π, π)."""
    return (a + math.pi) % TWO_PI - math.pi


def quaternion_matrix(x: float, y: float, z: float, w: float) -> npt.NDArray[np.float64]:
    """The 3×3 rotation matrix of a quaternion (normalised here; a zero quaternion raises)."""
    q = np.array([x, y, z, w], dtype=np.float64)
    n = float(np.linalg.norm(q))
    if not math.isfinite(n) or n < 1e-9:
        raise MountingError(f"rotation quaternion {tuple(q)} is not a rotation")
    x, y, z, w = q / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass(frozen=True)
class Mounting:
    """The laser's planar mounting on the base: yaw (rad), offset x, y (m), upside down."""

    yaw: float = 0.0
    x: float = 0.0
    y: float = 0.0
    upside_down: bool = False

    def check(self) -> Mounting:
        """Raise :class:`MountingError` unless every number is finite; return self."""
        for name in ("yaw", "x", "y"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise MountingError(f"laser_{name} must be a finite number, got {v!r}")
        return self

    @property
    def has_offset(self) -> bool:
        return self.x != 0.0 or self.y != 0.0

    @property
    def is_identity(self) -> bool:
        return not self.has_offset and not self.upside_down and wrap_angle(self.yaw) == 0.0

    @classmethod
    def from_matrix(
        cls, rotation: npt.ArrayLike, translation: npt.ArrayLike = (0.0, 0.0, 0.0)
    ) -> Mounting:
        """The planar mounting of a 3D transform base → laser (rotation 3×3, translation xyz).

        Raises :class:`MountingError` when the laser's z axis is more than :data:`MAX_TILT`
        from vertical (up or down).
        """
        r = np.asarray(rotation, dtype=np.float64)
        t = np.asarray(translation, dtype=np.float64)
        if (
            r.shape != (3, 3)
            or t.shape != (3,)
            or not (np.isfinite(r).all() and np.isfinite(t).all())
        ):
            raise MountingError("a transform needs a finite 3×3 rotation and xyz translation")
        up = float(np.clip(r[2, 2], -1.0, 1.0))
        tilt = math.acos(abs(up))
        if tilt > MAX_TILT:
            raise MountingError(
                f"the laser is tilted {math.degrees(tilt):.1f}° from level; a planar scan needs a "
                f"level or upside-down laser (within {math.degrees(MAX_TILT):.0f}°)"
            )
        yaw = math.atan2(float(r[1, 0]), float(r[0, 0]))
        return cls(yaw=yaw, x=float(t[0]), y=float(t[1]), upside_down=up < 0.0)

    @classmethod
    def from_quaternion(
        cls, translation: tuple[float, float, float], rotation: tuple[float, float, float, float]
    ) -> Mounting:
        """From a TF transform: translation ``(x, y, z)`` and quaternion ``(x, y, z, w)``."""
        return cls.from_matrix(quaternion_matrix(*rotation), translation)

    def geometry(self, raw: ScanGeometry, *, offset: bool = False) -> ScanGeometry:
        """``raw`` (the laser's own geometry) expressed in the base frame.

        The yaw and the mirror always apply; the offset only with ``offset=True`` (it then
        becomes the rays' origin, and preprocessing reprojects the returns).
        """
        s = -1.0 if self.upside_down else 1.0
        c, n = math.cos(self.yaw), math.sin(self.yaw)
        # A ray origin already in the raw geometry moves with the laser.
        ox = raw.origin_x * c - s * raw.origin_y * n
        oy = raw.origin_x * n + s * raw.origin_y * c
        if offset:
            ox, oy = ox + self.x, oy + self.y
        return replace(
            raw,
            angle_min=wrap_angle(self.yaw + s * raw.angle_min),
            angle_increment=s * raw.angle_increment,
            origin_x=ox,
            origin_y=oy,
        )

    def describe(self) -> str:
        """One line: ``yaw 180.0°, x -0.102 m, y 0 m`` (and ``, upside down``)."""
        text = f"yaw {math.degrees(self.yaw):.1f}°, x {self.x:.3g} m, y {self.y:.3g} m"
        return text + (", upside down" if self.upside_down else "")

    def to_dict(self) -> dict[str, Any]:
        return {
            "yaw_rad": self.yaw,
            "yaw_deg": round(math.degrees(self.yaw), 4),
            "x": self.x,
            "y": self.y,
            "upside_down": self.upside_down,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Mounting:
        return cls(
            float(d.get("yaw_rad", 0.0)),
            float(d.get("x", 0.0)),
            float(d.get("y", 0.0)),
            bool(d.get("upside_down", False)),
        ).check()


IDENTITY = Mounting()


class _Rays(NamedTuple):
    cos: npt.NDArray[np.float32]
    sin: npt.NDArray[np.float32]


@lru_cache(maxsize=16)
def _rays(geometry: ScanGeometry) -> _Rays:
    a = geometry.angle_min + np.arange(geometry.count) * geometry.angle_increment
    return _Rays(np.cos(a).astype(np.float32), np.sin(a).astype(np.float32))


def base_points(
    ranges: npt.NDArray[np.float32], geometry: ScanGeometry
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
    """Every return as a point ``(x, y)`` in the geometry's frame (invalid ones included)."""
    rays = _rays(geometry)
    return geometry.origin_x + ranges * rays.cos, geometry.origin_y + ranges * rays.sin


def nearest_in(
    ranges: npt.NDArray[np.float32], geometry: ScanGeometry, centre: float, half_angle: float
) -> float:
    """Distance from the frame's origin to the nearest valid return whose bearing from the
    origin is within ``half_angle`` of ``centre`` (0: straight ahead, π: behind; inf: none).
    One scan, vectorised."""
    px, py = base_points(ranges, geometry)
    off = np.mod(np.arctan2(py, px) - centre + math.pi, TWO_PI) - math.pi
    ahead = np.abs(off) <= half_angle + 1e-9
    ahead &= valid_returns(ranges, geometry)
    if not ahead.any():
        return math.inf
    return float(np.hypot(px[ahead], py[ahead]).min())


__all__ = [
    "IDENTITY",
    "MAX_TILT",
    "Mounting",
    "MountingError",
    "base_points",
    "nearest_in",
    "quaternion_matrix",
    "wrap_angle",
]
