"""The robot-independent decision: one raw scan in, a safe velocity command out.

The ROS node, the simulator's closed-loop driver and the latency benchmark all drive through
:class:`Controller`, so a policy behaves the same whether it runs on the robot or in the sim.

Per scan (:meth:`Controller.step`):

1. The scan is checked and preprocessed exactly as the dataset was
   (:meth:`aisra.policy.OnnxPolicy.preprocess`). A scan that cannot be used (no ranges, every
   return invalid, ``angle_increment`` 0, non-finite geometry, ranges that do not match the
   geometry) gives a zero command with reason :data:`UNUSABLE_SCAN`; it never raises.
2. The model gives class probabilities. If the top probability is below ``min_confidence`` the
   command is zero (``low_confidence="stop"``) or the last command (``"hold"``), reason
   :data:`LOW_CONFIDENCE`; a low-confidence prediction does not vote.
3. Otherwise the class is the majority vote over the last ``smoothing`` confident predictions
   (ties go to the most recent of the tied classes); ``smoothing=1`` is the plain argmax.
4. The class's velocity: ``model.json``'s, replaced by ``ControlConfig.velocities`` per class,
   times ``linear_scale`` / ``angular_scale``, clamped to ``±max_linear`` / ``±max_angular``.
5. The stop zone: if any *valid raw* return (:func:`aisra.scan.valid_returns`) within
   ``stop_half_angle`` of straight ahead is nearer than ``stop_distance``, forward motion is
   suppressed (linear ≤ 0), reason :data:`STOP_ZONE`. Backing away and turning stay allowed.
6. The blind front (:mod:`aisra.front_blind`): when at least ``front_blind_share`` of the stop
   sector's raw returns are invalid for ``front_blind_scans`` scans in a row, ``front_blind``
   ``slow`` scales forward motion by ``front_blind_scale`` and ``stop`` suppresses it, reason
   :data:`FRONT_BLIND`; ``free`` (the default) does nothing.
7. The clearance check (:mod:`aisra.clearance`), when ``clearance_distance`` > 0: forward
   motion is suppressed, reason :data:`CLEARANCE`, when sweeping a disc of
   ``clearance_half_width`` along the command's arc for ``clearance_distance`` m would bring it
   onto a valid return of this scan or of the last ``clearance_memory`` seconds (remembered
   returns moved by the commands sent since); a command that does not turn then turns in place
   at ``clearance_turn`` rad/s away from what blocks it (0: it stands). Off by default.
8. Turn hold, when ``turn_hold`` > 0: a command that turns on the spot (no forward or backward
   motion) the other way from a turn on the spot that went out within the last ``turn_hold``
   scans turns the way that one did, at its own speed; reason :data:`TURN_HOLD` where it had
   none. A held turn does not renew the hold: a model that keeps turning the other way gets
   its way after ``turn_hold`` scans, one that swings back and forth is held as long as it
   swings. The clearance check's turn away is never turned round (it knows the free side),
   but it holds like any other turn. Off by default.

"Straight ahead" is the geometry's angle 0: pass a geometry in the robot's base frame
(:meth:`aisra.mounting.Mounting.geometry`) and both the model input and the stop zone are the
robot's, whatever way the laser faces. With a mounting offset in the geometry (its ray origin),
the stop sector and ``stop_distance`` are measured from the base origin
(:func:`aisra.mounting.nearest_ahead`).

Angles are radians (REP 103): ``stop_half_angle`` defaults to ``math.radians(30)``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from aisra.clearance import (
    CLEARANCE,
    DEFAULT_CLEARANCE_DISTANCE,
    DEFAULT_CLEARANCE_HALF_WIDTH,
    DEFAULT_CLEARANCE_MEMORY,
    DEFAULT_CLEARANCE_TURN,
    Clearance,
    check_clearance,
    reach_of,
)
from aisra.errors import AisraError, ScanError
from aisra.front_blind import (
    DEFAULT_FRONT_BLIND_SCALE,
    DEFAULT_FRONT_BLIND_SCANS,
    DEFAULT_FRONT_BLIND_SHARE,
    FRONT_BLIND,
    FRONT_BLIND_MODES,
    FrontBlind,
    check_front_blind,
)
from aisra.labels import BURGER_MAX_ANGULAR, BURGER_MAX_LINEAR, CLASS_NAMES
from aisra.mounting import nearest_ahead
from aisra.scan import TWO_PI, ScanGeometry, valid_returns

if TYPE_CHECKING:
    from aisra.policy import OnnxPolicy

LowConfidence = Literal["stop", "hold"]
LOW_CONFIDENCE_MODES: tuple[str, ...] = ("stop", "hold")

# Why a decision is not simply the predicted class's velocity ("" when it is).
STOP_ZONE = "stop_zone"
LOW_CONFIDENCE = "low_confidence"
UNUSABLE_SCAN = "unusable_scan"
STOPPED = "stopped"  # Controller.stop(): watchdog, disengage
TURN_HOLD = "turn_hold"  # a turn on the spot kept the direction of the one before
REASONS: tuple[str, ...] = (
    STOP_ZONE,
    LOW_CONFIDENCE,
    UNUSABLE_SCAN,
    STOPPED,
    FRONT_BLIND,
    CLEARANCE,
    TURN_HOLD,
)
FrontBlindMode = Literal["free", "slow", "stop"]

DEFAULT_STOP_DISTANCE = 0.20  # m
DEFAULT_STOP_HALF_ANGLE = math.radians(30.0)  # rad


@dataclass(frozen=True)
class ControlConfig:
    """How a prediction becomes a command. Distances in m, angles in rad, speeds in m/s, rad/s.

    ``velocities`` overrides ``model.json``'s ``[linear, angular]`` for the classes it names.
    """

    stop_distance: float = DEFAULT_STOP_DISTANCE
    stop_half_angle: float = DEFAULT_STOP_HALF_ANGLE
    min_confidence: float = 0.0
    low_confidence: LowConfidence = "stop"
    smoothing: int = 1
    max_linear: float = BURGER_MAX_LINEAR
    max_angular: float = BURGER_MAX_ANGULAR
    linear_scale: float = 1.0
    angular_scale: float = 1.0
    velocities: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    # A mostly invalid stop sector (aisra.front_blind): free, slow or stop.
    front_blind: FrontBlindMode = "free"
    front_blind_share: float = DEFAULT_FRONT_BLIND_SHARE  # of the stop sector's beams invalid
    front_blind_scale: float = DEFAULT_FRONT_BLIND_SCALE  # slow: factor on forward speed
    front_blind_scans: int = DEFAULT_FRONT_BLIND_SCANS  # consecutive blind scans before it acts
    # The sweep along the commanded motion (aisra.clearance); 0 m: off.
    clearance_distance: float = DEFAULT_CLEARANCE_DISTANCE  # m of travel checked ahead
    clearance_half_width: float = DEFAULT_CLEARANCE_HALF_WIDTH  # m: footprint radius + margin
    clearance_memory: float = DEFAULT_CLEARANCE_MEMORY  # s a valid return is remembered
    clearance_turn: float = DEFAULT_CLEARANCE_TURN  # rad/s away when a straight command is blocked
    # Scans a turn on the spot keeps its direction against a turn the other way (0: off).
    turn_hold: int = 0

    def validate(self) -> None:
        """Raise :class:`AisraError` naming the first setting that cannot be used."""

        def finite(name: str, value: float, minimum: float = -math.inf) -> None:
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= minimum):
                bound = "" if minimum == -math.inf else f" and at least {minimum:g}"
                raise AisraError(f"{name} must be a finite number{bound}, got {value!r}")

        finite("stop_distance", self.stop_distance, 0.0)
        finite("stop_half_angle", self.stop_half_angle, 0.0)
        if self.stop_half_angle > math.pi:
            raise AisraError(
                f"stop_half_angle is in radians, at most π; got {self.stop_half_angle}"
            )
        finite("min_confidence", self.min_confidence, 0.0)
        if self.min_confidence > 1.0:
            raise AisraError(f"min_confidence must be in [0, 1], got {self.min_confidence}")
        if self.low_confidence not in LOW_CONFIDENCE_MODES:
            raise AisraError(
                f"low_confidence must be 'stop' or 'hold', got {self.low_confidence!r}"
            )
        if not isinstance(self.smoothing, int) or self.smoothing < 1:
            raise AisraError(f"smoothing must be an integer ≥ 1, got {self.smoothing!r}")
        finite("max_linear", self.max_linear, 0.0)
        finite("max_angular", self.max_angular, 0.0)
        finite("linear_scale", self.linear_scale)
        finite("angular_scale", self.angular_scale)
        for name, v in self.velocities.items():
            if name not in CLASS_NAMES:
                raise AisraError(
                    f"velocity override for unknown class {name!r}; the classes are "
                    f"{', '.join(CLASS_NAMES)}"
                )
            if len(v) != 2 or not all(isinstance(x, int | float) and math.isfinite(x) for x in v):
                raise AisraError(f"velocity override for {name!r} must be [linear, angular]")
        check_front_blind(
            self.front_blind, self.front_blind_share, self.front_blind_scale, self.front_blind_scans
        )
        check_clearance(
            self.clearance_distance,
            self.clearance_half_width,
            self.clearance_memory,
            self.clearance_turn,
        )
        check_turn_hold(self.turn_hold)


class Decision(NamedTuple):
    """One command and why. ``class_index`` is -1 (``class_name`` "") when no class was taken."""

    linear: float
    angular: float
    class_index: int
    class_name: str
    probabilities: npt.NDArray[np.float32]
    reason: str  # "" or one of REASONS
    nearest_front: float  # nearest valid raw return in the stop sector, m (inf: none)

    @property
    def confidence(self) -> float:
        return float(self.probabilities.max()) if self.probabilities.size else 0.0


@dataclass
class ControlStats:
    """Counters since the controller was made (the node's diagnostics read them)."""

    scans: int = 0
    unusable: int = 0
    stop_zone: int = 0
    low_confidence: int = 0
    front_blind: int = 0  # commands the front_blind setting slowed or stopped
    clearance: int = 0  # commands the clearance check stopped
    turn_hold: int = 0  # turns on the spot turned back to the direction of the one before


_NO_PROBABILITIES = np.zeros(0, dtype=np.float32)
_NO_PROBABILITIES.flags.writeable = False


def velocity_table(
    classes: list[str],
    model_velocities: Mapping[str, list[float] | tuple[float, float]],
    config: ControlConfig,
) -> npt.NDArray[np.float64]:
    """``(classes, 2)`` commands per class: overrides, scales and clamps applied, all finite."""
    table = np.zeros((len(classes), 2), dtype=np.float64)
    for i, name in enumerate(classes):
        lin, ang = config.velocities.get(name, model_velocities.get(name, (0.0, 0.0)))
        table[i] = (float(lin) * config.linear_scale, float(ang) * config.angular_scale)
    np.clip(table[:, 0], -config.max_linear, config.max_linear, out=table[:, 0])
    np.clip(table[:, 1], -config.max_angular, config.max_angular, out=table[:, 1])
    table[~np.isfinite(table)] = 0.0
    return table


def check_turn_hold(scans: object) -> None:
    """Raise :class:`AisraError` unless ``scans`` is a count (an integer ≥ 0, not a bool)."""
    if isinstance(scans, bool) or not isinstance(scans, int) or scans < 0:
        raise AisraError(f"turn_hold must be an integer ≥ 0, got {scans!r}")


class _TurnMemory:
    """The direction of the last turn on the spot that went out and how many scans ago."""

    def __init__(self) -> None:
        self.side = 0  # +1 left (counter-clockwise), -1 right, 0 none yet
        self.age = 0  # scans since
        self._before = (0, 0)

    def hold(self, linear: float, angular: float, scans: int, fixed: bool = False) -> bool:
        """Whether this scan's command, a turn on the spot against the last one within
        ``scans`` scans, is to be turned round (never when ``fixed``); records what goes out.
        A turn held round goes out but does not renew the hold."""
        flip = (
            not fixed
            and scans > 0
            and linear == 0.0
            and angular * self.side < 0.0
            and self.age < scans
        )
        if flip:
            self._before = (self.side, self.age)
            self.age += 1
        else:
            self.record(linear, angular)
        return flip

    def record(self, linear: float, angular: float) -> None:
        """The command that went out for this scan."""
        self._before = (self.side, self.age)
        if linear == 0.0 and angular != 0.0:
            self.side, self.age = (1 if angular > 0.0 else -1), 0
        else:
            self.age += 1

    def replace(self, linear: float, angular: float) -> None:
        """Another command went out for this scan than the one recorded."""
        self.side, self.age = self._before
        self.record(linear, angular)


class _FrontBeams(NamedTuple):
    beams: npt.NDArray[np.intp]  # sensor beams within stop_half_angle of straight ahead


class Controller:
    """Turns raw scans into commands with one :class:`~aisra.policy.OnnxPolicy` and a config."""

    def __init__(self, policy: OnnxPolicy, config: ControlConfig | None = None) -> None:
        self.policy = policy
        self.config = config or ControlConfig()
        self.config.validate()
        self.classes: list[str] = list(policy.classes)
        self.table = velocity_table(self.classes, policy.meta.velocities, self.config)
        self.stats = ControlStats()
        self._masks: dict[ScanGeometry, _FrontBeams] = {}
        self._window = np.zeros(self.config.smoothing, dtype=np.int64)
        self._filled = 0
        self._next = 0
        self._last = (0.0, 0.0)
        self._blind = FrontBlind()
        self._clearance = Clearance()
        self._turn = _TurnMemory()
        # A model with memory (aisra.policy.StepState): its state starts afresh here (node
        # start), on reset() (watchdog, re-enable) and when the scan stamps jump.
        self._stateful = bool(getattr(policy, "stateful", False))
        self._last_stamp: float | None = None
        self.state_resets = 0
        if self._stateful:
            policy.reset_state()

    # -- the per-scan path ------------------------------------------------------------------

    def step(
        self, ranges: npt.ArrayLike, geometry: ScanGeometry, stamp: float | None = None
    ) -> Decision:
        """The command for one raw scan (``ranges`` as the sensor gave them, ``geometry`` its).

        ``stamp`` (seconds, the scan's header stamp) lets a model with memory reset its state
        when the stamps jump back or forward by more than the model's ``reset_gap``. An unusable
        scan does not advance the state (nor its stamp).
        """
        self.stats.scans += 1
        try:
            r = np.asarray(ranges, dtype=np.float32)
            if r.ndim != 1:
                raise ScanError(f"one scan must be 1-D ranges, got shape {r.shape}")
            pre = self.policy.preprocess(r, geometry)
            if int(pre.invalid) >= geometry.count:
                raise ScanError("every return of the scan is invalid")
        except (ScanError, ValueError, TypeError):
            return self._unusable()
        if self._stateful:
            self._check_stamp(stamp)
            probs = self.policy.step_proba(pre.ranges)
        else:
            probs = self.policy.predict_proba(pre.ranges)[0]
        if not np.isfinite(probs).all():
            return self._unusable()
        nearest, blind_share = self._front(r, geometry)
        self._blind.update(blind_share, self.config.front_blind_share)
        c = self.config
        if c.clearance_distance > 0.0:
            reach = reach_of(c.clearance_distance, c.clearance_half_width)
            self._clearance.update(r, geometry, self._last, stamp, reach, c.clearance_memory)
        top = int(probs.argmax())
        if probs[top] < self.config.min_confidence:
            self.stats.low_confidence += 1
            linear, angular = (0.0, 0.0) if self.config.low_confidence == "stop" else self._last
            return self._finish(linear, angular, -1, probs, LOW_CONFIDENCE, nearest)
        cls = self._vote(top)
        linear, angular = self.table[cls]
        return self._finish(float(linear), float(angular), cls, probs, "", nearest)

    def _finish(
        self,
        linear: float,
        angular: float,
        cls: int,
        probs: npt.NDArray[np.float32],
        reason: str,
        nearest: float,
    ) -> Decision:
        turned_away = False  # the clearance check chose this turn: the free side
        if nearest < self.config.stop_distance and linear > 0.0:
            self.stats.stop_zone += 1
            linear, reason = 0.0, STOP_ZONE
        else:
            c = self.config
            linear, blind = self._blind.limit(
                linear, c.front_blind, c.front_blind_scale, c.front_blind_scans
            )
            if blind:
                self.stats.front_blind += 1
                reason = FRONT_BLIND
            if self._clearance.blocked(
                linear, angular, c.clearance_distance, c.clearance_half_width
            ):
                self.stats.clearance += 1
                linear, reason = 0.0, CLEARANCE
                if angular == 0.0:
                    angular = min(c.clearance_turn, c.max_angular) * self._clearance.side
                    turned_away = True
        if self._turn.hold(linear, angular, self.config.turn_hold, turned_away):
            angular = -angular
            self.stats.turn_hold += 1
            reason = reason or TURN_HOLD
        self._last = (linear, angular)
        name = self.classes[cls] if cls >= 0 else ""
        return Decision(linear, angular, cls, name, probs, reason, nearest)

    def sent(self, linear: float, angular: float) -> None:
        """The command that went out for the last scan, when it was not the controller's own
        (a person's, forwarded by the node): what the clearance memory is moved by, what
        ``low_confidence: hold`` holds, and the turn that ``turn_hold`` keeps to."""
        self._last = (float(linear), float(angular))
        self._turn.replace(self._last[0], self._last[1])

    def _unusable(self) -> Decision:
        self.stats.unusable += 1
        self._last = (0.0, 0.0)
        self._turn.record(0.0, 0.0)
        return Decision(0.0, 0.0, -1, "", _NO_PROBABILITIES, UNUSABLE_SCAN, math.inf)

    def _vote(self, cls: int) -> int:
        n = self.config.smoothing
        if n == 1:
            return cls
        self._window[self._next] = cls
        self._next = (self._next + 1) % n
        self._filled = min(self._filled + 1, n)
        if self._filled == 1:
            return cls
        votes = np.bincount(self._window[: self._filled], minlength=len(self.classes))
        best = votes.max()
        # Newest first; at most `smoothing` items, never per beam.
        for k in range(1, self._filled + 1):
            c = int(self._window[(self._next - k) % n])
            if votes[c] == best:
                return c
        return cls  # unreachable

    def _front(
        self, ranges: npt.NDArray[np.float32], geometry: ScanGeometry
    ) -> tuple[float, float]:
        """The nearest valid raw return in the stop sector (m; inf: none) and the share of the
        sector's beams whose returns are invalid, from one pass over the sector."""
        beams = self._front_beams(geometry)
        if not len(beams):
            share = 0.0
            ok = sector = None
        else:
            sector = ranges[beams]
            ok = valid_returns(sector, geometry)
            share = 1.0 - np.count_nonzero(ok) / len(beams)
        if geometry.has_origin:  # a mounting offset: bearings and distances from the base
            return nearest_ahead(ranges, geometry, self.config.stop_half_angle), share
        if ok is None or sector is None:
            return math.inf, share
        return float(np.where(ok, sector, np.inf).min()), share

    def _front_beams(self, geometry: ScanGeometry) -> npt.NDArray[np.intp]:
        """The sensor beams within ``stop_half_angle`` of straight ahead (cached per geometry)."""
        front = self._masks.get(geometry)
        return (front if front is not None else self._front_mask(geometry)).beams

    def _front_mask(self, geometry: ScanGeometry) -> _FrontBeams:
        angles = geometry.angle_min + np.arange(geometry.count) * geometry.angle_increment
        wrapped = np.abs(np.mod(angles + math.pi, TWO_PI) - math.pi)
        front = _FrontBeams(np.flatnonzero(wrapped <= self.config.stop_half_angle + 1e-9))
        if len(self._masks) >= 16:  # a sensor's geometry is fixed; bound it anyway
            self._masks.clear()
        self._masks[geometry] = front
        return front

    # -- run-time reconfiguration -----------------------------------------------------------

    def reconfigure(self, config: ControlConfig) -> None:
        """Use ``config`` from the next scan (the node's run-time parameters).

        Revalidates it, rebuilds the velocity table and the stop-sector masks, and starts a new
        vote window when ``smoothing`` changes; the held command and the counters stay. Raises
        :class:`AisraError` (and changes nothing) when ``config`` cannot be used.
        """
        config.validate()
        table = velocity_table(self.classes, self.policy.meta.velocities, config)
        if config.smoothing != self.config.smoothing:
            self._window = np.zeros(config.smoothing, dtype=np.int64)
            self._filled = 0
            self._next = 0
        if config.stop_half_angle != self.config.stop_half_angle:
            self._masks = {}
        old = self.config
        if (config.clearance_distance, config.clearance_memory) != (
            old.clearance_distance,
            old.clearance_memory,
        ):
            self._clearance.reset()  # no stale points from before the check was (re)configured
        self.config = config
        self.table = table

    # -- the watchdog and the enable switch -------------------------------------------------

    def reset(self) -> None:
        """Forget the vote window, the held command, the count of blind scans and a stateful
        model's memory (counters stay)."""
        self._blind.reset()
        self._clearance.reset()
        self._turn = _TurnMemory()
        self._filled = 0
        self._next = 0
        self._last = (0.0, 0.0)
        if self._stateful:
            self.reset_state()

    def reset_state(self) -> None:
        """Start a stateful model's memory afresh from the next scan."""
        self.policy.reset_state()
        self._last_stamp = None
        self.state_resets += 1

    def _check_stamp(self, stamp: float | None) -> None:
        if stamp is None:
            return
        last, self._last_stamp = self._last_stamp, stamp
        if last is not None:
            gap = self.policy.state.reset_gap if self.policy.state is not None else math.inf
            if not (-gap <= stamp - last <= gap):  # a jump either way (also NaN)
                self.policy.reset_state()
                self.state_resets += 1

    def stop(self, reason: str = STOPPED) -> Decision:
        """Reset and return a zero command (for the watchdog or when disengaged)."""
        self.reset()
        return Decision(0.0, 0.0, -1, "", _NO_PROBABILITIES, reason, math.inf)


__all__ = [
    "CLEARANCE",
    "FRONT_BLIND",
    "FRONT_BLIND_MODES",
    "LOW_CONFIDENCE",
    "REASONS",
    "STOPPED",
    "STOP_ZONE",
    "TURN_HOLD",
    "UNUSABLE_SCAN",
    "ControlConfig",
    "ControlStats",
    "Controller",
    "Decision",
    "check_turn_hold",
    "velocity_table",
]
