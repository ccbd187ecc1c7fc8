"""What the safety monitor looked at for one scan, as shapes in the robot's base frame.

The node's ``~/markers`` (``ros_nodes.markers``, for RViz) and the simulator's snapshots
(``sim.snapshots``, drawn into the trajectory PNG) both draw :func:`safety_shapes`, so what a
person sees on the robot and in the README is the same geometry, taken from the same
:class:`aisra.control.Controller` after the same :meth:`~aisra.control.Controller.step`:

- the **stop sector**: the wedge of ``stop_distance`` within ``stop_half_angle`` of straight
  ahead (stage ``stop_zone``), ``occupied`` when a valid return lies in it;
- the **rear sector** likewise (``rear_check``; none when ``rear_stop_distance`` is 0);
- the **swept footprint**: the outline of the disc of ``clearance_half_width`` swept along the
  arc of the command the clearance stage checked (:attr:`Controller.checked`) for
  ``clearance_distance`` m, the centres of the discs it checks, and whether it was ``blocked``
  (the decision's reason is ``clearance``); for a command without forward motion, or with the
  sweep off, it is the disc where the robot stands;
- the **returns** the sweep used: the current and remembered points within its reach;
- a **label**: the class and its confidence (or the person's or teacher's twist), the command
  that went out and the stage that changed it.

Polygons are ``(n, 2)`` arrays of ``(x, y)`` in metres, open (the last vertex is not the first
again) and read-only (the sectors and footprints are cached: the same settings and command give
the same array); :meth:`SafetyShapes.moved` expresses them in another frame (the simulator's
world). Pure numpy, per call some µs: a caller throttles it (the node's ``markers_rate``).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from aisra.clearance import CLEARANCE
from aisra.control import POLICY, STOP_ZONE, Controller, Decision
from aisra.forward import motion_over

Polygon = npt.NDArray[np.float64]  # (n, 2)
ARC_SEGMENTS = 10  # segments of a sector's arc
SWEEP_SEGMENTS = 6  # segments along each side of the swept footprint and of each end cap
DISC_SEGMENTS = 12  # segments of the standing robot's disc
CACHED = 64  # polygons kept per kind (a policy's commands are a few table rows)
# The label's confidence in steps of this: a display, and a label that changes only when the
# confidence moves a step is resent less often (ros_nodes.markers sends what changed).
CONFIDENCE_STEP = 0.05


class SafetyShapes(NamedTuple):
    """The safety monitor's shapes for one scan (base frame, m; see the module doc)."""

    stop_sector: Polygon
    stop_occupied: bool  # a valid return within the stop sector nearer than stop_distance
    rear_sector: Polygon  # (0, 2) when the rear check is off
    rear_occupied: bool
    footprint: Polygon  # the swept footprint's outline
    sweep: Polygon  # the centres of the sweep's discs ((0, 2): nothing swept)
    sweep_command: tuple[float, float]  # (linear m/s, angular rad/s) swept
    blocked: bool  # the clearance stage stopped forward motion
    returns: Polygon  # the points the sweep used
    label: str
    reason: str  # the decision's

    def moved(self, x: float, y: float, theta: float) -> SafetyShapes:
        """The shapes in a frame where the base frame sits at ``(x, y)`` facing ``theta``."""
        c, s = math.cos(theta), math.sin(theta)
        rot = np.array([[c, s], [-s, c]])

        def move(p: Polygon) -> Polygon:
            return p @ rot + np.array([x, y]) if p.size else p

        return self._replace(
            stop_sector=move(self.stop_sector),
            rear_sector=move(self.rear_sector),
            footprint=move(self.footprint),
            sweep=move(self.sweep),
            returns=move(self.returns),
        )


_NONE = np.zeros((0, 2), dtype=np.float64)
_NONE.flags.writeable = False


def _frozen(p: Polygon) -> Polygon:
    p.flags.writeable = False
    return p


@lru_cache(maxsize=CACHED)
def sector_polygon(
    radius: float, centre: float, half_angle: float, segments: int = ARC_SEGMENTS
) -> Polygon:
    """The wedge from the origin to ``radius`` within ``half_angle`` of bearing ``centre``: the
    origin, then the arc counter-clockwise (a half-angle of π or more is the whole disc)."""
    half = min(half_angle, math.pi)
    a = centre + np.linspace(-half, half, segments + 1)
    arc = np.column_stack((radius * np.cos(a), radius * np.sin(a)))
    if half >= math.pi:
        return _frozen(arc[:-1])
    return _frozen(np.vstack(([0.0, 0.0], arc)))


@lru_cache(maxsize=CACHED)
def disc_polygon(x: float, y: float, radius: float, segments: int = DISC_SEGMENTS) -> Polygon:
    a = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    return _frozen(np.column_stack((x + radius * np.cos(a), y + radius * np.sin(a))))


@lru_cache(maxsize=CACHED)
def swept_footprint(linear: float, angular: float, distance: float, half_width: float) -> Polygon:
    """The outline of a disc of ``half_width`` swept from the origin along the arc of
    ``(linear, angular)`` (``linear`` > 0) for ``distance`` m of travel: the left edge forward,
    the front cap, the right edge back, the rear cap."""
    if linear <= 0.0 or distance <= 0.0:
        return disc_polygon(0.0, 0.0, half_width)
    t = np.linspace(0.0, distance / linear, SWEEP_SEGMENTS + 1)
    px, py, th = (
        np.asarray(v, dtype=np.float64) for v in motion_over(linear * t, angular * t, 1.0)
    )
    nx, ny = -np.sin(th), np.cos(th)  # the left normal at each pose
    left = np.column_stack((px + half_width * nx, py + half_width * ny))
    right = np.column_stack((px - half_width * nx, py - half_width * ny))[::-1]
    caps = np.linspace(0.0, math.pi, SWEEP_SEGMENTS + 1)[1:-1]
    front_a = th[-1] + math.pi / 2 - caps  # from the left edge round the front to the right
    back_a = th[0] - math.pi / 2 - caps  # from the right edge round the back to the left
    front = np.column_stack(
        (px[-1] + half_width * np.cos(front_a), py[-1] + half_width * np.sin(front_a))
    )
    back = np.column_stack(
        (px[0] + half_width * np.cos(back_a), py[0] + half_width * np.sin(back_a))
    )
    return _frozen(np.vstack((left, front, right, back)))


def _percent(p: float) -> str:
    """``p`` as a percentage in :data:`CONFIDENCE_STEP` steps (``0.93`` → ``95%``)."""
    return f"{math.floor(p / CONFIDENCE_STEP + 0.5) * CONFIDENCE_STEP:.0%}"


def decision_label(decision: Decision) -> str:
    """Two lines: what the source wanted (class and confidence in :data:`CONFIDENCE_STEP`
    steps, or a twist), then what went out and the stage that changed it."""
    if not decision.probabilities.size:
        first = decision.reason or "no decision"
    elif decision.source != POLICY:
        first = f"{decision.source}"
        if decision.class_name:
            first += f" (model: {decision.class_name} {_percent(decision.confidence)})"
    elif decision.class_name:
        first = f"{decision.class_name} {_percent(decision.confidence)}"
    else:
        first = f"no class (top {_percent(decision.confidence)})"
    # + 0.0: a zero is shown as +0.00, never -0.00
    second = f"{decision.linear + 0.0:+.2f} m/s {decision.angular + 0.0:+.2f} rad/s"
    if decision.reason:
        second += f" [{decision.reason}]"
    return f"{first}\n{second}"


def safety_shapes(controller: Controller, decision: Decision) -> SafetyShapes:
    """The shapes of ``controller``'s last step (or stop), which gave ``decision``: from the
    settings, what the monitor measured and checked, and the clearance memory."""
    s = controller.settings
    stepped = decision.probabilities.size > 0  # the scan went through the safety monitor
    stop = sector_polygon(s.stop_distance, 0.0, s.stop_half_angle)
    rear_on = s.rear_stop_distance > 0.0
    rear = sector_polygon(s.rear_stop_distance, math.pi, s.rear_half_angle) if rear_on else _NONE
    behind = controller.behind if rear_on and stepped else math.inf  # as the monitor had it
    linear, angular = controller.checked if stepped else (0.0, 0.0)
    if decision.reason == STOP_ZONE:
        linear = 0.0  # the stop zone ended the monitor before the sweep
    sweep_on = s.clearance_distance > 0.0
    hw = s.clearance_half_width
    if sweep_on and linear > 0.0:
        footprint = swept_footprint(linear, angular, s.clearance_distance, hw)
        cx, cy = controller.clearance.sweep_poses(linear, angular, s.clearance_distance, hw)
        sweep = np.column_stack((cx, cy))
    else:
        footprint, sweep = disc_polygon(0.0, 0.0, hw), _NONE
    returns = _NONE
    if sweep_on and stepped:
        px, py = controller.clearance.points()
        if px.size:
            returns = np.column_stack((px, py))
    return SafetyShapes(
        stop_sector=stop,
        stop_occupied=decision.nearest_front < s.stop_distance,
        rear_sector=rear,
        rear_occupied=behind < s.rear_stop_distance,
        footprint=footprint,
        sweep=sweep,
        sweep_command=(linear, angular),
        blocked=decision.reason == CLEARANCE,
        returns=returns,
        label=decision_label(decision),
        reason=decision.reason,
    )


__all__ = [
    "CONFIDENCE_STEP",
    "SafetyShapes",
    "decision_label",
    "disc_polygon",
    "safety_shapes",
    "sector_polygon",
    "swept_footprint",
]
