"""Recovery: when the robot has stopped making way, turn to the most open heading and drive on.

A learned policy can keep a robot turning left and right in a corner, or standing before a
wall, for ever: the simulator's suite counts 30 s within 0.25 m as *stuck*, nearly every failure
of the demo's model under the clean laser (docs/studies/2026-12-20-recovery-and-margin.md).
As Nav2's behaviour server spins and backs up when the controller makes no progress,
:class:`Recovery` watches the commands that went out, and when fewer than
:data:`FORWARD_SHARE` of the last ``recovery_scans`` moved the robot forward it takes over:

1. **turn** on the spot towards the heading with the longest free corridor as wide as the
   robot (:func:`open_heading`, over the scan's valid returns and the clearance memory's), the
   way it lies, until the heading is within :data:`ALIGNED` ahead (at most
   :data:`MAX_TURN_SCANS`);
2. **drive** straight at the policy's forward speed for :data:`DRIVE_SCANS` scans.

The safety monitor acts on these commands as on any other, after them. When it changes the
drive (something in the way), or the turn finds no heading, the recovery ends; each end starts
the count afresh, so the policy drives again for at least ``recovery_scans`` scans. A command
that is not the policy's (a person's, the teacher's) is never replaced and also starts it
afresh. Pure numpy; the heading is worked out only while recovering.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import numpy.typing as npt

FORWARD_SHARE = 0.2  # under this share of forward commands in the window: no progress
ALIGNED = math.radians(15.0)  # the open heading this near straight ahead: drive
MAX_TURN_SCANS = 40  # a turn that has not found the heading by then gives up
DRIVE_SCANS = 25  # scans of driving straight after the turn (5 s at an LDS-01's 5 Hz)
HEADINGS = np.linspace(-math.pi, math.pi, 72, endpoint=False)  # candidates, 5° apart
_COS, _SIN = np.cos(HEADINGS)[:, None], np.sin(HEADINGS)[:, None]
TIE = 0.05  # m: corridors this near the longest count as long; the one nearest ahead wins

IDLE, TURN, DRIVE = "idle", "turn", "drive"


def open_heading(
    x: npt.NDArray[np.floating], y: npt.NDArray[np.floating], half_width: float, far: float
) -> tuple[float, float]:
    """The heading (rad, base frame, 0 ahead, CCW) along which a corridor ``2 * half_width``
    wide runs furthest before a point ``(x, y)`` (m) meets it, and that length (``far`` where
    none does); of corridors within :data:`TIE` of the longest, the one nearest straight ahead."""
    along = _COS * x + _SIN * y  # (headings, points)
    across = _COS * y - _SIN * x
    inside = (along > 0.0) & (np.abs(across) < half_width)
    free = np.where(inside, along, far).min(axis=1, initial=far)
    best = float(free.max())
    candidates = np.flatnonzero(free >= best - TIE)
    k = int(candidates[np.argmin(np.abs(HEADINGS[candidates]))])
    return float(HEADINGS[k]), float(free[k])


class Recovery:
    """The recovery's state (see the module doc) across one controller's scans."""

    def __init__(self) -> None:
        self._forward: deque[bool] = deque()
        self.phase = IDLE
        self._side = 0.0  # the turn's direction: +1 left (CCW), -1 right
        self._scans = 0  # in the current phase

    @property
    def active(self) -> bool:
        """Turning or driving: :meth:`command` makes this scan's command."""
        return self.phase != IDLE

    def reset(self) -> None:
        """Idle, the count afresh (also how a recovery ends)."""
        self._forward.clear()
        self.phase, self._scans = IDLE, 0

    def due(self, window: int) -> bool:
        """Whether this scan needs :func:`open_heading` (``window``: ``recovery_scans``):
        turning, or too few forward commands in the window to go on; call it every scan
        before :meth:`command`."""
        if self.phase != IDLE:
            return self.phase == TURN
        hist = self._forward
        if hist.maxlen != window:
            hist = self._forward = deque(hist, maxlen=window)
        return len(hist) == window and sum(hist) < FORWARD_SHARE * window

    def command(
        self, heading: float | None, turn: float, forward: float
    ) -> tuple[float, float] | None:
        """The recovery's command for this scan (None: the policy's goes out). ``heading``:
        :func:`open_heading`'s for this scan when :meth:`due` said so, else None; ``turn``
        (rad/s) and ``forward`` (m/s): its speeds."""
        if self.phase == IDLE:
            if heading is None:
                return None
            self.phase, self._scans = TURN, 0
            self._side = 1.0 if heading >= 0.0 else -1.0
        if self.phase == TURN:
            if heading is None:  # (not asked for: a caller that skipped due())
                self.reset()
                return None
            # the heading went by within the last turn's step: as good as ahead
            passed = heading * self._side < 0.0 and abs(heading) <= 2.0 * ALIGNED
            if abs(heading) <= ALIGNED or passed:
                self.phase, self._scans = DRIVE, 0
            elif self._scans >= MAX_TURN_SCANS:
                self.reset()
                return None
            else:
                self._scans += 1
                return 0.0, turn * self._side
        self._scans += 1
        if self._scans > DRIVE_SCANS:
            self.reset()
            return None
        return forward, 0.0

    def sent(self, linear: float, recovering: bool, changed: bool) -> None:
        """The command that went out for this scan: ``recovering``, it was the recovery's;
        ``changed``, the safety monitor changed it (a drive that meets something ends)."""
        if recovering:
            if changed and self.phase == DRIVE:
                self.reset()
            return
        self._forward.append(linear > 0.0)


__all__ = [
    "ALIGNED",
    "DRIVE_SCANS",
    "FORWARD_SHARE",
    "MAX_TURN_SCANS",
    "Recovery",
    "open_heading",
]
