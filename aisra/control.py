"""The command pipeline: one raw scan in, a safe velocity command out.

The ROS node, the simulator's closed-loop drivers, ``aisra-sim adapt`` and the latency benchmark
all drive through :class:`Controller`, so a command is made the same way on the robot and in the
simulator. Its settings are :class:`aisra.settings.Settings`. Per scan (:meth:`Controller.step`),
in this order (:data:`STAGES`), as Nav2 keeps its controller apart from the collision monitor
that is the last node before the motors:

**Perception.** The scan is checked and preprocessed exactly as the dataset was
(:meth:`aisra.policy.OnnxPolicy.preprocess`); the front and rear sectors' nearest valid raw
returns, the front's blind share and the clearance memory are updated from it. A scan that
cannot be used (no ranges, every return invalid, ``angle_increment`` 0, non-finite geometry,
ranges that do not match the geometry) gives a zero command with reason :data:`UNUSABLE_SCAN`,
whatever the source; it never raises.

**Source.** The policy's class and its velocity (``model.json``'s, replaced by
``velocities.<class>``, times ``linear_scale`` / ``angular_scale``), or a command given by the
caller (``command=``): the person's teleop (:data:`TELEOP`), the simulator's teacher
(:data:`TEACHER`). A predicted scan (riding through a dropout) is the policy on that scan,
scaled (``scale=``, :data:`PREDICTED`). The policy runs for every usable scan (its class and
probabilities are in the decision whoever drives).

**Behaviour filters** (the policy's command only):

1. ``low_confidence``: a top probability below ``min_confidence`` gives a zero command
   (``low_confidence: stop``) or the last command that went out (``last``), reason
   :data:`LOW_CONFIDENCE`; it does not vote.
2. ``smoothing``: the class is the majority vote over the last ``smoothing`` confident
   predictions (ties go to the most recent of the tied classes); 1 is the plain argmax.
3. ``turn_hold`` (``turn_hold`` > 0): a turn on the spot the other way from a turn on the spot
   that went out within the last ``turn_hold`` scans turns the way that one did, at its own
   speed, reason :data:`TURN_HOLD`. A held turn does not renew the hold.
4. ``recovery`` (:mod:`aisra.recovery`, ``recovery_scans`` > 0): when fewer than a fifth of
   the last ``recovery_scans`` commands that went out moved forward, the command turns on the
   spot to the most open heading and then drives straight for a few scans, reason
   :data:`RECOVERY` (class -1), until the monitor changes the drive.

**Safety monitor**, last, for every source:

5. ``clamp``: ``|linear| ≤ max_linear``, ``|angular| ≤ max_angular``; non-finite values are 0.
6. ``stop_zone``: a valid raw return (:func:`aisra.scan.valid_returns`) within
   ``stop_half_angle`` of straight ahead nearer than ``stop_distance`` suppresses forward motion
   (linear ≤ 0), reason :data:`STOP_ZONE`; backing away and turning stay allowed. With the
   clearance sweep on (``clearance_distance`` > 0), a command that does not turn then turns in
   place at ``clearance_turn`` rad/s away from what the sweep would meet, as the sweep does: a
   robot that only stood would stand for ever before a wall its policy keeps driving at.
7. ``rear_check``: likewise behind (within ``rear_half_angle`` of straight behind, nearer than
   ``rear_stop_distance``; 0 turns it off) for backward motion, reason :data:`REAR_CHECK`.
8. ``front_blind`` (:mod:`aisra.front_blind`): when at least ``front_blind_share`` of the stop
   sector's raw returns are invalid for ``front_blind_scans`` scans in a row, ``slow`` scales
   forward motion by ``front_blind_scale`` and ``stop`` suppresses it, reason
   :data:`FRONT_BLIND`; ``free`` (the default) does nothing.
9. ``clearance`` (:mod:`aisra.clearance`, ``clearance_distance`` > 0): forward motion is
   suppressed, reason :data:`CLEARANCE`, when sweeping a disc of ``clearance_half_width`` along
   the command's arc for ``clearance_distance`` m would bring it onto a valid return of this scan
   or of the last ``clearance_memory`` seconds (remembered returns moved by the commands sent);
   a command that does not turn then turns in place at ``clearance_turn`` rad/s away from what
   blocks it (0: it stands). With ``approach_time`` > 0 it also blocks a command that would
   meet, within that time, a return that moves between scans (a walker) where it will be
   (:mod:`aisra.tracking`).

Perception costs a handful of numpy calls per scan: one validity mask, one masked copy of the
ranges and one ``reduceat`` give both sectors' nearest returns and the whole scan's (the
clearance memory turns only the returns within its reach into points, and none when the
nearest is beyond); the sectors are made once per geometry.

Then the command that goes out is recorded (:meth:`Controller._sent`): what the clearance
memory is moved by, what ``low_confidence: last`` repeats, and the turn that ``turn_hold`` keeps
to. A decision's ``reason`` is the last stage that changed the command ("" when none did).

"Straight ahead" is the geometry's angle 0: pass a geometry in the robot's base frame
(:meth:`aisra.mounting.Mounting.geometry`) and the model input and both sectors are the robot's,
whatever way the laser faces. With a mounting offset in the geometry (its ray origin), the
sectors and their distances are measured from the base origin (:func:`aisra.mounting.nearest_in`).
Angles are radians (REP 103).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import numpy.typing as npt

from aisra.clearance import CLEARANCE, Clearance, reach_of
from aisra.errors import ScanError
from aisra.front_blind import FRONT_BLIND, FrontBlind
from aisra.mounting import base_points, nearest_in
from aisra.recovery import Recovery, open_heading
from aisra.scan import TWO_PI, ScanGeometry, valid_returns
from aisra.settings import Settings

if TYPE_CHECKING:
    from aisra.policy import OnnxPolicy

# Why a decision is not simply the source's command ("" when it is).
LOW_CONFIDENCE = "low_confidence"
TURN_HOLD = "turn_hold"  # a turn on the spot kept the direction of the one before
RECOVERY = "recovery"  # no way made for recovery_scans: the turn to open space and the drive
CLAMP = "clamp"
STOP_ZONE = "stop_zone"
REAR_CHECK = "rear_check"
UNUSABLE_SCAN = "unusable_scan"
STOPPED = "stopped"  # Controller.stop(): watchdog, disengage
# The stages in the order they run: behaviour filters, then the safety monitor.
BEHAVIOUR_STAGES: tuple[str, ...] = (LOW_CONFIDENCE, "smoothing", TURN_HOLD, RECOVERY)
SAFETY_STAGES: tuple[str, ...] = (CLAMP, STOP_ZONE, REAR_CHECK, FRONT_BLIND, CLEARANCE)
STAGES: tuple[str, ...] = (*BEHAVIOUR_STAGES, *SAFETY_STAGES)
# The stages that count what they changed (ControlStats.events, the /diagnostics keys).
EVENT_STAGES: tuple[str, ...] = tuple(s for s in STAGES if s != "smoothing")
REASONS: tuple[str, ...] = (*EVENT_STAGES, UNUSABLE_SCAN, STOPPED)

# Where a command comes from.
POLICY = "policy"
TELEOP = "teleop"
PREDICTED = "predicted"
TEACHER = "teacher"
SOURCES: tuple[str, ...] = (POLICY, TELEOP, PREDICTED, TEACHER)


class Decision(NamedTuple):
    """One command and why. ``class_index`` is -1 (``class_name`` "") when no class was taken."""

    linear: float
    angular: float
    class_index: int
    class_name: str
    probabilities: npt.NDArray[np.float32]
    reason: str  # "" or one of REASONS: the last stage that changed the command
    nearest_front: float  # nearest valid raw return in the stop sector, m (inf: none)
    source: str = POLICY  # one of SOURCES

    @property
    def confidence(self) -> float:
        return float(self.probabilities.max()) if self.probabilities.size else 0.0


@dataclass
class ControlStats:
    """Counters since the controller was made (the node's diagnostics read them): scans, the
    unusable ones, and per stage of :data:`EVENT_STAGES` the commands it changed."""

    scans: int = 0
    unusable: int = 0
    events: dict[str, int] = field(default_factory=lambda: dict.fromkeys(EVENT_STAGES, 0))


_NO_PROBABILITIES = np.zeros(0, dtype=np.float32)
_NO_PROBABILITIES.flags.writeable = False


def velocity_table(
    classes: list[str],
    model_velocities: Mapping[str, list[float] | tuple[float, float]],
    settings: Settings,
) -> npt.NDArray[np.float64]:
    """``(classes, 2)`` commands per class: overrides, scales and clamps applied, all finite."""
    table = np.zeros((len(classes), 2), dtype=np.float64)
    for i, name in enumerate(classes):
        lin, ang = settings.velocities.get(name, model_velocities.get(name, (0.0, 0.0)))
        table[i] = (float(lin) * settings.linear_scale, float(ang) * settings.angular_scale)
    np.clip(table[:, 0], -settings.max_linear, settings.max_linear, out=table[:, 0])
    np.clip(table[:, 1], -settings.max_angular, settings.max_angular, out=table[:, 1])
    table[~np.isfinite(table)] = 0.0
    return table


class _TurnMemory:
    """The direction of the last turn on the spot that went out and how many scans ago."""

    def __init__(self) -> None:
        self.side = 0  # +1 left (counter-clockwise), -1 right, 0 none yet
        self.age = 0  # scans since

    def against(self, linear: float, angular: float, scans: int) -> bool:
        """Whether ``(linear, angular)`` is a turn on the spot against the last one, within
        ``scans`` scans."""
        return scans > 0 and linear == 0.0 and angular * self.side < 0.0 and self.age < scans

    def record(self, linear: float, angular: float, held: bool) -> None:
        """The command that went out for this scan; a turn ``held`` round does not renew."""
        if not held and linear == 0.0 and angular != 0.0:
            self.side, self.age = (1 if angular > 0.0 else -1), 0
        else:
            self.age += 1


class _Sector(NamedTuple):
    beams: npt.NDArray[np.intp]  # sensor beams within the half-angle of the sector's centre


class _Tables:
    """What the perception of one geometry's scans needs, made once: the front and rear
    sectors, the order that gathers a scan as its front sector's beams, its rear's, then every
    beam, so that one ``np.minimum.reduceat`` gives the nearest valid return of each, and a
    buffer for the scan's ranges with the invalid returns masked."""

    def __init__(self, geometry: ScanGeometry, front: _Sector, rear: _Sector) -> None:
        self.geometry = geometry
        self.front, self.rear = front, rear
        sizes = (len(front.beams), len(rear.beams), geometry.count)
        self.order = np.concatenate((front.beams, rear.beams, np.arange(geometry.count)))
        self.order = self.order.astype(np.intp)
        self.front_size = sizes[0]
        # reduceat cannot reduce an empty part: the starts of the parts that are not, and
        # which of the three (front, rear, all) they are
        starts = np.cumsum((0, *sizes[:2]))
        self.parts = [k for k in range(3) if sizes[k]]
        self.starts = starts[self.parts].astype(np.intp)
        self.masked = np.empty(geometry.count, dtype=np.float32)


class Controller:
    """Runs the command pipeline (:data:`STAGES`) with one policy and one :class:`Settings`."""

    def __init__(self, policy: OnnxPolicy, settings: Settings | None = None) -> None:
        self.policy = policy
        self.settings = (settings or Settings()).validate()
        self.classes: list[str] = list(policy.classes)
        self.table = velocity_table(self.classes, policy.meta.velocities, self.settings)
        self.stats = ControlStats()
        self._sectors: dict[tuple[ScanGeometry, float, float], _Sector] = {}
        self._tables: dict[ScanGeometry, _Tables] = {}
        self._last_tables: _Tables | None = None
        self._window = np.zeros(self.settings.smoothing, dtype=np.int64)
        self._filled = 0
        self._next = 0
        self._last = (0.0, 0.0)
        self._blind = FrontBlind()
        self._clearance = Clearance()
        # The command the clearance stage checked for the last scan and the nearest return
        # behind it was checked against (read only: the markers).
        self.checked: tuple[float, float] = (0.0, 0.0)
        self.behind = math.inf
        self._turn = _TurnMemory()
        self._recovery = Recovery()
        # A model with memory (aisra.policy.StepState): its state starts afresh here (node
        # start), on reset() (watchdog, re-enable) and when the scan stamps jump.
        self._stateful = bool(getattr(policy, "stateful", False))
        self._last_stamp: float | None = None
        self.state_resets = 0
        if self._stateful:
            policy.reset_state()

    @property
    def table(self) -> npt.NDArray[np.float64]:
        """``(classes, 2)``: the command of each class (:func:`velocity_table`)."""
        return self._table

    @table.setter
    def table(self, table: npt.NDArray[np.float64]) -> None:
        self._table = table
        self._rows: list[tuple[float, float]] = [(float(v), float(w)) for v, w in table]

    # -- the per-scan pipeline --------------------------------------------------------------

    def step(
        self,
        ranges: npt.ArrayLike,
        geometry: ScanGeometry,
        stamp: float | None = None,
        command: tuple[float, float] | None = None,
        source: str | None = None,
        scale: float = 1.0,
    ) -> Decision:
        """The command for one raw scan (``ranges`` as the sensor gave them, ``geometry`` its).

        ``command`` replaces the policy's as the source (``source``: :data:`TELEOP`, the
        default with a command, or :data:`TEACHER`); the safety monitor acts on it all the same.
        ``scale`` multiplies the policy's command before the monitor (a predicted scan:
        ``source`` :data:`PREDICTED`). ``stamp`` (seconds, the scan's header stamp) lets a model
        with memory reset its state when the stamps jump by more than its ``reset_gap``, and
        times the clearance memory. An unusable scan does not advance the state (nor its stamp).
        """
        src = source or (TELEOP if command is not None else POLICY)
        self.stats.scans += 1
        try:
            r = np.asarray(ranges, dtype=np.float32)
            if r.ndim != 1:
                raise ScanError(f"one scan must be 1-D ranges, got shape {r.shape}")
            pre = self.policy.preprocess(r, geometry)
            if int(pre.invalid) >= geometry.count:
                raise ScanError("every return of the scan is invalid")
        except (ScanError, ValueError, TypeError):
            return self._unusable(src)
        if self._stateful:
            self._check_stamp(stamp)
            probs = self.policy.step_proba(pre.ranges)
        else:
            probs = self.policy.predict_proba(pre.ranges)[0]
        p = probs.tolist()  # a few classes: Python's checks cost less than numpy's calls
        if not all(map(math.isfinite, p)):
            return self._unusable(src)
        # perception: what the safety monitor checks against, from one validity mask
        s = self.settings
        nearest, blind_share, behind, closest, masked = self._perceive(r, geometry, pre.valid)
        self._blind.update(blind_share, s.front_blind_share)
        if s.clearance_distance > 0.0:
            reach = reach_of(s.clearance_distance, s.clearance_half_width)
            self._clearance.update(
                r,
                geometry,
                self._last,
                stamp,
                reach,
                s.clearance_memory,
                masked,
                closest,
                s.approach_time > 0.0,
            )
        # source and behaviour filters
        top = p.index(max(p))  # the first of the largest, as argmax
        held = False
        if command is not None:
            linear, angular = float(command[0]), float(command[1])
            cls, reason = (top if probs[top] >= s.min_confidence else -1), ""
        elif probs[top] < s.min_confidence:
            self.stats.events[LOW_CONFIDENCE] += 1
            linear, angular = (0.0, 0.0) if s.low_confidence == "stop" else self._last
            cls, reason = -1, LOW_CONFIDENCE
        else:
            cls, reason = self._vote(top), ""
            linear, angular = self._rows[cls]
            held = self._turn.against(linear, angular, s.turn_hold)
            if held:
                angular = -angular
                self.stats.events[TURN_HOLD] += 1
                reason = TURN_HOLD
        recovering = False
        if command is not None:
            self._recovery.reset()  # a person's or the teacher's: the count starts afresh
        elif s.recovery_scans > 0:
            rec = self._recovery
            heading = (
                self._open_heading(r, geometry, pre.valid) if rec.due(s.recovery_scans) else None
            )
            # idle with way made (nearly every scan): the policy's command, nothing worked out
            taken = (
                rec.command(heading, *self._recovery_speeds())
                if heading is not None or rec.active
                else None
            )
            if taken is not None:
                linear, angular = taken
                cls, held, recovering, reason = -1, False, True, RECOVERY
                self.stats.events[RECOVERY] += 1
        if scale != 1.0:
            linear, angular = linear * scale, angular * scale
        wanted = (linear, angular)
        linear, angular, reason = self.monitor(linear, angular, reason, nearest, behind)
        if s.recovery_scans > 0 and command is None:
            self._recovery.sent(linear, recovering, (linear, angular) != wanted)
        self._sent(linear, angular, held)
        name = self.classes[cls] if cls >= 0 else ""
        return Decision(linear, angular, cls, name, probs, reason, nearest, src)

    def monitor(
        self, linear: float, angular: float, reason: str, nearest: float, behind: float
    ) -> tuple[float, float, str]:
        """The safety monitor (:data:`SAFETY_STAGES`) on one command, against this scan's
        nearest returns ahead (``nearest``) and behind (``behind``), the blind front and the
        clearance memory: the command that may go out and the last reason."""
        s = self.settings
        events = self.stats.events
        self.behind = behind
        lin = min(max(linear, -s.max_linear), s.max_linear) if math.isfinite(linear) else 0.0
        ang = min(max(angular, -s.max_angular), s.max_angular) if math.isfinite(angular) else 0.0
        if (lin, ang) != (linear, angular):
            events[CLAMP] += 1
            reason = CLAMP
        if lin > 0.0 and nearest < s.stop_distance:
            events[STOP_ZONE] += 1
            if ang == 0.0 and s.clearance_distance > 0.0:
                # Turn away as the sweep does, rather than stand for ever before a wall while
                # the policy keeps asking for forward.
                side = self._clearance.turn_away(lin, s.clearance_distance, s.clearance_half_width)
                ang = min(s.clearance_turn, s.max_angular) * side
            self.checked = (0.0, ang)
            return 0.0, ang, STOP_ZONE
        if lin < 0.0 and behind < s.rear_stop_distance:
            events[REAR_CHECK] += 1
            lin, reason = 0.0, REAR_CHECK
        if s.front_blind != "free":  # "free" does nothing (FrontBlind.limit)
            lin, blind = self._blind.limit(
                lin, s.front_blind, s.front_blind_scale, s.front_blind_scans
            )
            if blind:
                events[FRONT_BLIND] += 1
                reason = FRONT_BLIND
        self.checked = (lin, ang)
        if self._clearance.blocked(
            lin, ang, s.clearance_distance, s.clearance_half_width, s.approach_time
        ):
            events[CLEARANCE] += 1
            lin, reason = 0.0, CLEARANCE
            if ang == 0.0:
                ang = min(s.clearance_turn, s.max_angular) * self._clearance.side
        return lin, ang, reason

    def _sent(self, linear: float, angular: float, held: bool = False) -> None:
        """Record the command that goes out for this scan: what the clearance memory is moved
        by, what ``low_confidence: last`` repeats, the turn that ``turn_hold`` keeps to."""
        self._last = (linear, angular)
        self._turn.record(linear, angular, held)

    def _unusable(self, source: str) -> Decision:
        self.stats.unusable += 1
        self._sent(0.0, 0.0)
        return Decision(0.0, 0.0, -1, "", _NO_PROBABILITIES, UNUSABLE_SCAN, math.inf, source)

    def _vote(self, cls: int) -> int:
        n = self.settings.smoothing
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

    def _perceive(
        self,
        ranges: npt.NDArray[np.float32],
        geometry: ScanGeometry,
        valid: npt.NDArray[np.bool_] | None = None,
    ) -> tuple[float, float, float, float, npt.NDArray[np.float32]]:
        """From one scan: the nearest valid raw return (:func:`aisra.scan.valid_returns`) in
        the stop sector (m; inf: none), the share of the sector's beams whose returns are
        invalid, the nearest valid return in the rear sector (inf when the rear check is off),
        the nearest of the whole scan, and the scan's ranges with every invalid return +inf (in
        beam order; a buffer reused next scan). With a mounting offset the sectors' nearest
        returns are measured from the base origin (:func:`aisra.mounting.nearest_in`).
        ``valid``: the scan's validity mask when the preprocessing has made it already."""
        t = self._last_tables
        if t is None or t.geometry is not geometry:
            t = self._tables_of(geometry)
        if valid is None or valid.shape != ranges.shape:
            valid = valid_returns(ranges, geometry)
        masked = t.masked
        masked.fill(np.inf)
        np.copyto(masked, ranges, where=valid)
        found = np.minimum.reduceat(masked[t.order], t.starts).tolist()
        if len(found) == 3:
            nearest, behind, closest = found
        else:
            nearest = behind = closest = math.inf
            for k, v in zip(t.parts, found, strict=True):
                if k == 0:
                    nearest = v
                elif k == 1:
                    behind = v
                else:
                    closest = v
        n = t.front_size
        share = 1.0 - int(np.count_nonzero(valid[t.front.beams])) / n if n else 0.0
        s = self.settings
        if s.rear_stop_distance <= 0.0:
            behind = math.inf
        if geometry.has_origin:  # a mounting offset: bearings and distances from the base
            nearest = nearest_in(ranges, geometry, 0.0, s.stop_half_angle)
            if s.rear_stop_distance > 0.0:
                behind = nearest_in(ranges, geometry, math.pi, s.rear_half_angle)
        return nearest, share, behind, closest, masked

    def _open_heading(
        self,
        ranges: npt.NDArray[np.float32],
        geometry: ScanGeometry,
        valid: npt.NDArray[np.bool_] | None,
    ) -> float:
        """:func:`aisra.recovery.open_heading` over this scan's valid returns and the clearance
        memory's points (base frame)."""
        if valid is None or valid.shape != ranges.shape:
            valid = valid_returns(ranges, geometry)
        px, py = base_points(ranges, geometry)
        mx, my = self._clearance.points()
        x = np.concatenate([px[valid], mx])
        y = np.concatenate([py[valid], my])
        return open_heading(x, y, self.settings.clearance_half_width, geometry.range_max)[0]

    def _recovery_speeds(self) -> tuple[float, float]:
        """The recovery's turn (``clearance_turn``, 1 rad/s where that is 0) and forward speed
        (the policy's fastest straight class; half ``max_linear`` without one)."""
        s = self.settings
        turn = min(s.clearance_turn if s.clearance_turn > 0.0 else 1.0, s.max_angular)
        straight = [v for v, w in self._rows if w == 0.0 and v > 0.0]
        return turn, max(straight) if straight else 0.5 * s.max_linear

    def _tables_of(self, geometry: ScanGeometry) -> _Tables:
        """The perception tables of ``geometry`` with the current settings: the last ones
        again while the geometry is the same object (it is frozen), else made once per
        geometry (:meth:`reconfigure` starts afresh)."""
        last = self._last_tables
        if last is not None and last.geometry is geometry:
            return last
        found = self._tables.get(geometry)
        if found is None:
            s = self.settings
            front = self._sector(geometry, 0.0, s.stop_half_angle)
            rear = self._sector(geometry, math.pi, s.rear_half_angle)
            if len(self._tables) >= 32:  # a sensor's geometry is fixed; bound it anyway
                self._tables.clear()
            found = self._tables[geometry] = _Tables(geometry, front, rear)
        self._last_tables = found
        return found

    def _sector(self, geometry: ScanGeometry, centre: float, half: float) -> _Sector:
        """The sensor beams within ``half`` of bearing ``centre`` (cached per geometry)."""
        key = (geometry, centre, half)
        found = self._sectors.get(key)
        if found is None:
            angles = geometry.angle_min + np.arange(geometry.count) * geometry.angle_increment
            off = np.abs(np.mod(angles - centre + math.pi, TWO_PI) - math.pi)
            found = _Sector(np.flatnonzero(off <= half + 1e-9))
            if len(self._sectors) >= 32:  # a sensor's geometry is fixed; bound it anyway
                self._sectors.clear()
            self._sectors[key] = found
        return found

    @property
    def clearance(self) -> Clearance:
        """The clearance memory and sweep (read only: the markers draw its points)."""
        return self._clearance

    # -- run-time reconfiguration -----------------------------------------------------------

    def reconfigure(self, settings: Settings) -> None:
        """Use ``settings`` from the next scan (the node's run-time parameters).

        Revalidates them, rebuilds the velocity table, and starts a new vote window when
        ``smoothing`` changes; the last command and the counters stay. Raises
        :class:`~aisra.errors.AisraError` (and changes nothing) when they cannot be used.
        """
        settings.validate()
        table = velocity_table(self.classes, self.policy.meta.velocities, settings)
        if settings.smoothing != self.settings.smoothing:
            self._window = np.zeros(settings.smoothing, dtype=np.int64)
            self._filled = 0
            self._next = 0
        old = self.settings
        if (settings.clearance_distance, settings.clearance_memory) != (
            old.clearance_distance,
            old.clearance_memory,
        ):
            self._clearance.reset()  # no stale points from before the check was (re)configured
        if settings.approach_time != old.approach_time:
            self._clearance.movers.reset()  # nor stale tracks
        self.settings = settings
        self.table = table
        self._tables.clear()  # the sectors' half-angles may have changed
        self._last_tables = None

    # -- the watchdog and the enable switch -------------------------------------------------

    def reset(self) -> None:
        """Forget the vote window, the last command, the count of blind scans and a stateful
        model's memory (counters stay)."""
        self._blind.reset()
        self._clearance.reset()
        self._turn = _TurnMemory()
        self._recovery.reset()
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
    "BEHAVIOUR_STAGES",
    "CLAMP",
    "CLEARANCE",
    "EVENT_STAGES",
    "FRONT_BLIND",
    "LOW_CONFIDENCE",
    "POLICY",
    "PREDICTED",
    "REAR_CHECK",
    "REASONS",
    "SAFETY_STAGES",
    "SOURCES",
    "STAGES",
    "STOPPED",
    "STOP_ZONE",
    "TEACHER",
    "TELEOP",
    "TURN_HOLD",
    "UNUSABLE_SCAN",
    "ControlStats",
    "Controller",
    "Decision",
    "velocity_table",
]
