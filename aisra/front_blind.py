"""What the controller does when the front sector is mostly invalid (the front is "blind").

An invalid return (:func:`aisra.scan.valid_returns`) counts as "nothing there" for the stop
zone, so a dark obstacle straight ahead, which a real low-cost laser does not see (issue 17,
docs/reference/simulator.md "Laser profiles"), is invisible to it too.
``ControlConfig.front_blind`` says what to do when the share of the stop sector's raw beams that
are invalid is at least ``front_blind_share`` for ``front_blind_scans`` consecutive scans:

- ``free`` (the default; the behaviour before this setting): nothing;
- ``slow``: forward motion is scaled by ``front_blind_scale`` (turning and backing unchanged);
- ``stop``: forward motion is suppressed (linear ≤ 0), as the stop zone does; turning and backing
  stay allowed, so the robot can turn until it sees again.

The stop sector is the stop zone's: the sensor beams within ``stop_half_angle`` of straight ahead
(with a mounting offset, the beams whose direction is within it). The decision's reason is
:data:`FRONT_BLIND` when the setting changed the command (the stop zone, when it applies, comes
first). An unusable scan leaves the count of blind scans as it is; :meth:`FrontBlind.reset`
(the watchdog, re-enabling) starts it afresh.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from aisra.scan import ScanGeometry, valid_returns

FRONT_BLIND = "front_blind"  # a Decision's reason


def invalid_share(
    ranges: npt.NDArray[np.float32], geometry: ScanGeometry, beams: npt.NDArray[np.intp]
) -> float:
    """The share of the sector's beams ``beams`` whose raw returns are invalid (0: no beams)."""
    if not len(beams):
        return 0.0
    return 1.0 - float(np.count_nonzero(valid_returns(ranges[beams], geometry))) / len(beams)


class FrontBlind:
    """The count of consecutive blind scans, and the limit on forward motion it gives."""

    def __init__(self) -> None:
        self.run = 0  # consecutive scans with the front sector blind

    def update(self, share: float, threshold: float) -> None:
        self.run = self.run + 1 if share >= threshold else 0

    def limit(self, linear: float, mode: str, scale: float, scans: int) -> tuple[float, bool]:
        """``linear`` limited by ``mode`` when the front has been blind for ``scans`` scans,
        and whether it was."""
        if mode == "free" or self.run < scans or linear <= 0.0:
            return linear, False
        return (linear * scale if mode == "slow" else 0.0), True

    def reset(self) -> None:
        self.run = 0


__all__ = [
    "FRONT_BLIND",
    "FrontBlind",
    "invalid_share",
]
