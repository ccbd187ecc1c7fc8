"""The forward model of the laser that the node rides a dropout through, and the ride-through.

A forward model maps the current preprocessed scan (canonical grid, metres, invalid returns at
``range_max``: "nothing seen") and the command about to be executed for one scan period to the
next scan (:class:`ForwardModel`). The product's is :class:`RigidForward`: the current scan
moved by the commanded motion over one period (:func:`rigid_predict`, pure geometry, no
training). The learned models it was measured against (a reservoir or a small network, alone or
correcting the rigid prediction) are :mod:`studies.forward_model`; on held-out blocks of two real
recordings and of simulated driving none beat rigid's median error at 10 steps
(docs/reference/node.md, "Riding through a laser dropout"), so none ships.

:class:`RideThrough` is the node's ride-through, free of ROS: after one scan period without a
scan it feeds the predicted scan to the :class:`~aisra.control.Controller` (source
``predicted``, the policy's command scaled by ``speed_scale`` before the safety monitor, which
acts on the predicted ranges), until a real scan arrives (the first real scan ends it) or
``horizon`` seconds on predicted scans are used up; then it asks for a stop.
:class:`PeriodMeter` measures the scan period it needs from the real scans' arrival times.
Runtime imports: numpy and ``aisra``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
import numpy.typing as npt

from aisra.errors import AisraError
from aisra.scan import TWO_PI, ScanGeometry, canonical_angles
from aisra.settings import check_value

if TYPE_CHECKING:
    from aisra.control import Controller, Decision

FloatArray = npt.NDArray[np.float64]
F32 = npt.NDArray[np.float32]

FORWARD_RIGID = "forward_rigid"
# Predicted ranges are kept at least this far (m): a preprocessed range below the geometry's
# range_min would count as an invalid return, i.e. as "nothing seen".
MIN_PREDICTED_RANGE = 0.01


# -- the geometric baseline ---------------------------------------------------------------


def motion_over(linear: FloatArray, angular: FloatArray, period: float) -> tuple[FloatArray, ...]:
    """``(dx, dy, dθ)`` of exact unicycle motion over ``period`` at constant velocities."""
    th = angular * period
    small = np.abs(angular) < 1e-9
    w = np.where(small, 1.0, angular)
    dx = np.where(small, linear * period, linear / w * np.sin(th))
    dy = np.where(small, 0.0, linear / w * (1.0 - np.cos(th)))
    return dx, dy, th


def rigid_predict(
    ranges: npt.ArrayLike,
    linear: npt.ArrayLike,
    angular: npt.ArrayLike,
    period: float,
    range_max: float,
) -> FloatArray:
    """The scan seen after the robot moves at ``(linear, angular)`` for ``period`` seconds.

    ``ranges`` ``(B,)`` or ``(N, B)`` on the canonical grid (beam ``i`` at ``i·2π/B``), hits
    below ``range_max``. Each hit becomes a point; neighbouring hits at similar ranges are joined
    into segments (a surface), all moved into the new robot frame, and each canonical ray takes
    its nearest intersection with a segment. So a planar wall is predicted exactly. A hit not on
    any segment is binned by its new bearing; beams that see nothing moved keep their current
    range (revealed space is not guessed). Results are clipped to ``[MIN_PREDICTED_RANGE,
    range_max]``.
    """
    r = np.asarray(ranges, dtype=np.float64)
    one = r.ndim == 1
    r = np.atleast_2d(r)
    n, b = r.shape
    v = np.broadcast_to(np.asarray(linear, dtype=np.float64), (n,))
    w = np.broadcast_to(np.asarray(angular, dtype=np.float64), (n,))
    step = TWO_PI / b
    theta = canonical_angles(b)
    hit = (r > 0.0) & (r < range_max - 1e-6)
    dx, dy, dth = motion_over(v, w, period)
    c, s = np.cos(dth)[:, None], np.sin(dth)[:, None]
    px = r * np.cos(theta) - dx[:, None]
    py = r * np.sin(theta) - dy[:, None]
    qx = c * px + s * py
    qy = -s * px + c * py
    out = np.full(n * b, np.inf)
    rows = (np.arange(n) * b)[:, None]
    # segments between beam j and j+1 (wrapping round)
    r1 = np.roll(r, -1, axis=1)
    joined = hit & np.roll(hit, -1, axis=1)
    joined &= np.abs(r - r1) <= 0.05 + 0.2 * np.minimum(r, r1)
    ax, ay = qx, qy
    bx, by = np.roll(qx, -1, axis=1), np.roll(qy, -1, axis=1)
    ba = np.arctan2(ay, ax)
    span = np.mod(np.arctan2(by, bx) - ba + math.pi, TWO_PI) - math.pi
    lo = np.where(span >= 0, ba, ba + span)
    width = np.abs(span)
    joined &= width < math.pi / 2
    first = np.ceil(lo / step - 1e-9)
    count = np.where(joined, np.floor((lo + width) / step + 1e-9) - first + 1, 0).astype(np.int64)
    ex, ey = bx - ax, by - ay
    cross_a = ax * ey - ay * ex
    for k in range(int(count.max(initial=0))):
        sel = count > k
        phi = (first + k) * step
        ux, uy = np.cos(phi), np.sin(phi)
        denom = ux * ey - uy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = cross_a / denom
        ok = sel & (np.abs(denom) > 1e-12) & (t > 0)
        beam = np.mod((first + k).astype(np.int64), b)
        np.minimum.at(out, (rows + beam)[ok], t[ok])
    part = joined | np.roll(joined, 1, axis=1)  # a hit that starts or ends a segment
    lone = hit & ~part
    if lone.any():
        near = np.mod(np.rint(np.arctan2(qy, qx) / step).astype(np.int64), b)
        np.minimum.at(out, (rows + near)[lone], np.hypot(qx, qy)[lone])
    res = out.reshape(n, b)
    res = np.where(np.isfinite(res), res, r)
    np.clip(res, MIN_PREDICTED_RANGE, range_max, out=res)
    return res[0] if one else res


# -- predictors ---------------------------------------------------------------------------


class ForwardModel(Protocol):
    """One scan period ahead: ``step(ranges, linear, angular)`` → the next scan (B,)."""

    kind: str
    beams: int
    period: float
    range_max: float

    def reset(self) -> None: ...

    def step(self, ranges: npt.ArrayLike, linear: float, angular: float) -> F32: ...


@dataclass
class RigidForward:
    """The current scan moved by the commanded motion over one period (:func:`rigid_predict`).

    ``beams``: the policy's; ``period``: s between scans (measured, :class:`PeriodMeter`);
    ``range_max``: the laser's, m. No defaults: a wrong period or range is a wrong prediction.
    """

    beams: int
    period: float
    range_max: float
    kind: str = FORWARD_RIGID

    def __post_init__(self) -> None:
        for name in ("beams", "period", "range_max"):
            value = getattr(self, name)
            ok = isinstance(value, int | float | np.number) and not isinstance(value, bool)
            if not (ok and math.isfinite(value) and value > 0):
                raise AisraError(f"rigid forward model: {name} must be positive, got {value!r}")

    def reset(self) -> None:
        pass

    def step(self, ranges: npt.ArrayLike, linear: float, angular: float) -> F32:
        out = rigid_predict(ranges, linear, angular, self.period, self.range_max)
        return out.astype(np.float32)


class PeriodMeter:
    """The scan period from the real scans' arrival times on the caller's clock.

    :meth:`add` each arrival; the period is the median of the first ``gaps`` gaps between
    consecutive arrivals (so one dropout or a late scan among them does not set it), None until
    then. A gap that is not positive (a clock that stood still or went back: a simulator
    restarted, a bag looped) is not counted. Once measured it stays.
    """

    def __init__(self, gaps: int = 5) -> None:
        if gaps < 1:
            raise ValueError("gaps must be at least 1")
        self.gaps = gaps
        self.period: float | None = None
        self._last: float | None = None
        self._seen: list[float] = []

    def add(self, now: float) -> float | None:
        """One real scan arrived at ``now`` (s); the period once measured."""
        if self.period is None:
            if self._last is not None and now > self._last:
                self._seen.append(now - self._last)
            self._last = now
            if len(self._seen) >= self.gaps:
                self.period = float(np.median(self._seen))
        return self.period


# -- riding through a dropout -------------------------------------------------------------


def canonical_geometry(beams: int, range_max: float) -> ScanGeometry:
    """The geometry of a predicted scan: the canonical grid in the base frame."""
    return ScanGeometry(0.0, TWO_PI / beams, beams, MIN_PREDICTED_RANGE / 2, range_max)


@dataclass(frozen=True)
class RideConfig:
    """``horizon``: s on predicted scans at most (hard bound); ``speed_scale`` on both
    velocities; ``margin``: s, how late the caller's clock ticks may be (stops that much early)."""

    horizon: float = 1.0
    speed_scale: float = 0.5
    margin: float = 0.0

    def validate(self) -> None:
        check_value("ride_through_horizon", self.horizon)
        check_value("ride_through_speed_scale", self.speed_scale)


STOP = "stop"


class RideThrough:
    """Blind driving on predicted scans between the last real scan and the horizon.

    Call :meth:`on_real` after every real scan's decision (with the scan preprocessed for the
    forward model and the command sent) and :meth:`tick` often (the node: every
    ``period / 10``). ``tick`` returns None (nothing to do), a :class:`Decision` on a predicted
    scan to publish, or :data:`STOP` once, when the horizon is used up (the caller stops as its
    watchdog does). A command on a predicted scan is only issued when it ends within the horizon
    (``now − start + period + margin ≤ horizon``).
    """

    def __init__(self, model: ForwardModel, controller: Controller, config: RideConfig) -> None:
        config.validate()
        self.model = model
        self.controller = controller
        self.config = config
        self.period = float(model.period)
        self.geometry = canonical_geometry(model.beams, model.range_max)
        self.dropouts = 0
        self.ride_steps = 0
        self.ride_time = 0.0
        self.last_real: float | None = None
        self.ride_start: float | None = None
        self.steps = 0  # predicted steps in this dropout
        self.done = False  # this dropout's horizon is used up (stopped)
        self._next: F32 | None = None
        self.last_predicted: F32 | None = None  # the last predicted scan driven on

    @property
    def riding(self) -> bool:
        """Whether it drives on predicted scans now."""
        return self.ride_start is not None and not self.done

    def holds_watchdog(self, now: float) -> bool:
        """Whether the watchdog should leave the robot to the ride-through now."""
        if self.last_real is None or self.done or self._next is None:
            return False
        # a clock that went back (a simulator restarted, a bag looped) holds nothing
        return 0.0 <= now - self.last_real < self.period + self.config.horizon

    def on_real(self, ranges: npt.ArrayLike, linear: float, angular: float, now: float) -> None:
        """A real scan arrived (it wins: the ride-through ends); ``(linear, angular)`` was sent."""
        if self.ride_start is not None and not self.done:
            self.ride_time += now - self.ride_start
        self.ride_start = None
        self.done = False
        self.steps = 0
        self.last_real = now
        self._next = self.model.step(ranges, linear, angular)

    def reset(self) -> None:
        """Forget the last real scan (disengaged, the watchdog stopped, a frame error)."""
        self.model.reset()
        self._next = None
        self.last_real = None
        self.ride_start = None

    def tick(self, now: float) -> Decision | str | None:
        if self.last_real is None or self.done or self._next is None:
            return None
        due = self.last_real + self.period * (self.steps + 1) - 1e-9
        h, margin = self.config.horizon, self.config.margin
        start = self.ride_start
        if start is not None and now - start + margin >= h - 1e-9:
            return self._stop(now)
        if now < due:
            return None
        if self.ride_start is None:
            self.ride_start = now
            self.dropouts += 1
        if now - self.ride_start + self.period + margin > h + 1e-9:
            return self._stop(now)  # the next step would end beyond the horizon
        pred = self._next
        from aisra.control import PREDICTED  # (aisra.control imports this module)

        d = self.controller.step(
            pred, self.geometry, source=PREDICTED, scale=self.config.speed_scale
        )
        self.last_predicted = pred
        self._next = self.model.step(pred, d.linear, d.angular)
        self.steps += 1
        self.ride_steps += 1
        return d

    def _stop(self, now: float) -> str:
        self.done = True
        assert self.ride_start is not None
        self.ride_time += now - self.ride_start
        self.controller.stop()
        return STOP

    def ride_seconds(self, now: float) -> float:
        """Blind time so far, the current dropout included."""
        start = self.ride_start
        extra = now - start if start is not None and not self.done else 0.0
        return self.ride_time + max(0.0, extra)


__all__ = [
    "FORWARD_RIGID",
    "STOP",
    "ForwardModel",
    "PeriodMeter",
    "RideConfig",
    "RideThrough",
    "RigidForward",
    "canonical_geometry",
    "motion_over",
    "rigid_predict",
]
