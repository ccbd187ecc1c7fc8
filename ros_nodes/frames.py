"""Which way the laser faces: the mounting of each scan ``frame_id`` in the node's base frame.

:class:`FrameResolver` answers, for a scan's ``frame_id``, the :class:`aisra.mounting.Mounting`
to express it in ``base_frame`` (and whether to apply its offset), or ``None`` while it cannot.
The node trusts nothing it can check, so the sources, in order:

1. TF, with ``use_tf`` and ``tf2_ros`` importable (it comes with ROS from apt; it is not on PyPI,
   so a pip-only install has no TF): ``base_frame`` → the scan's ``frame_id``, the latest
   transform. The first frame waits up to :data:`TF_GRACE_SECONDS` for TF (the node stops
   meanwhile). Where ``model.json`` recorded another mounting for that frame (the one the
   model was trained on, from the bags' TF), a warning says so (:attr:`FrameResolver.warning`,
   in ``/diagnostics``).
2. The ``laser_*`` parameters, when they were given (``explicit``): the person's word, for the
   first frame.
3. ``model.json``'s recorded mounting of that ``frame_id`` (``training.frame.mountings``, those
   the extractor took from TF or its options; not the ones it assumed), said in the frame's log
   line (``from model.json``).
4. Otherwise, when the model recorded mountings and none for this frame: no mounting can be
   trusted, so the node does not drive (reason :data:`UNKNOWN_FRAME`, an ERROR diagnostic
   saying what to set). A model that recorded none (older, or trained on a dataset without frame
   information) gets the ``laser_*`` parameters' defaults for the first frame, as before.

A scan whose ``frame_id`` then changes to a frame that cannot be resolved gets ``None``: the node
stops and reports ERROR until scans come from a frame it can resolve.

The offset (``laser_x``/``laser_y``) is applied, reprojecting the returns and measuring the stop
distance from the base origin, when it comes from the parameters, or from TF or ``model.json``
when the model was trained on reprojected scans (``aisra-extract --reproject``, recorded in
``model.json``), so the model sees at run time what it saw in training. Only the start of a frame
costs anything: the node calls :meth:`FrameResolver.resolve` when ``frame_id`` changes, not per
scan.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from aisra.mounting import Mounting, MountingError

UNKNOWN_FRAME = "unknown_frame"
TF_GRACE_SECONDS = 3.0
# How far TF may be from the mounting model.json recorded before the node warns.
YAW_TOLERANCE = math.radians(5.0)
OFFSET_TOLERANCE = 0.05  # m

# base_frame, frame_id -> the mounting, None when TF has no such transform (yet).
Lookup = Callable[[str, str], Mounting | None]


@dataclass(frozen=True)
class FrameMounting:
    """How one scan frame is brought into the base frame."""

    frame_id: str
    mounting: Mounting
    offset: bool  # apply mounting.x/y (reproject)
    source: str  # "tf", "parameters" or "model.json"

    def describe(self, base_frame: str) -> str:
        applied = (
            ""
            if not self.mounting.has_offset
            else (", offset applied" if self.offset else ", offset not applied")
        )
        return (
            f"scan frame {self.frame_id!r} in {base_frame}: {self.mounting.describe()} "
            f"(from {self.source}{applied})"
        )


class FrameResolver:
    """The mounting per scan ``frame_id`` (see the module doc); ``log(level, text)`` reports."""

    def __init__(
        self,
        base_frame: str,
        parameters: Mounting,
        *,
        lookup: Lookup | None,
        model_reprojected: bool,
        log: Callable[[str, str], None],
        clock: Callable[[], float] = time.monotonic,
        grace: float = TF_GRACE_SECONDS,
        recorded: dict[str, Mounting] | None = None,
        explicit: bool = True,
    ) -> None:
        self.base_frame = base_frame
        self.parameters = parameters
        self.recorded = dict(recorded or {})  # frame_id -> the mounting the model was trained on
        self.explicit = explicit  # the laser_* parameters were given
        self.warning = ""  # TF and model.json disagree
        self.lookup = lookup
        self.model_reprojected = model_reprojected
        self.log = log
        self.clock = clock
        self.grace = grace
        self.frames: dict[str, FrameMounting] = {}
        self.first: str | None = None
        self._first_seen = 0.0
        self._waiting_logged = False
        self.last_error = ""
        self.refused: set[str] = set()  # frames whose TF mounting cannot be used

    @property
    def waiting_for_tf(self) -> bool:
        """The first frame is still waiting for its TF (not an error yet)."""
        first = self.first
        return (
            self.lookup is not None
            and first is not None
            and first not in self.frames
            and first not in self.refused
        )

    def resolve(self, frame_id: str) -> FrameMounting | None:
        """The mounting of ``frame_id``, or None while it cannot be resolved."""
        known = self.frames.get(frame_id)
        if known is not None:
            return known
        if self.first is None:
            self.first = frame_id
            self._first_seen = self.clock()
        try:
            found = self._from_tf(frame_id)
        except MountingError as e:  # TF has it, and it cannot be used: no fallback
            self.last_error = f"TF {self.base_frame} -> {frame_id!r}: {e}; stopped"
            self.refused.add(frame_id)
            return None
        if found is None and frame_id == self.first and self.lookup is not None:
            if self.clock() - self._first_seen < self.grace:
                if not self._waiting_logged:
                    self._waiting_logged = True
                    self.log(
                        "info",
                        f"waiting up to {self.grace:g} s for TF {self.base_frame} -> "
                        f"{frame_id!r}; stopped meanwhile",
                    )
                return None
            self.log(
                "warning",
                f"no TF {self.base_frame} -> {frame_id!r} after {self.grace:g} s: using "
                f"{self._fallback_name(frame_id)}",
            )
        if found is None:
            found = self._without_tf(frame_id)
        if found is None:
            return None
        if found.source == "tf":
            self._compare(found)
        self.frames[frame_id] = found
        self.log("info", found.describe(self.base_frame))
        return found

    def _fallback_name(self, frame_id: str) -> str:
        if self.explicit or (not self.recorded and frame_id == self.first):
            return "the laser_* parameters"
        if frame_id.lstrip("/") in self.recorded:
            return "model.json's mounting"
        return "nothing: stopped"

    def _without_tf(self, frame_id: str) -> FrameMounting | None:
        """The mounting of ``frame_id`` from the parameters or ``model.json``, or None (with
        :attr:`last_error` saying why) when neither can be trusted."""
        params = FrameMounting(frame_id, self.parameters, self.parameters.has_offset, "parameters")
        if self.explicit and frame_id == self.first:
            return params
        rec = self.recorded.get(frame_id.lstrip("/"))
        if rec is not None:
            return FrameMounting(
                frame_id, rec, rec.has_offset and self.model_reprojected, "model.json"
            )
        how = "TF has no transform to it" if self.lookup is not None else "no TF here"
        if self.recorded:
            trained = ", ".join(repr(f) for f in sorted(self.recorded))
            self.last_error = (
                f"scan frame {frame_id!r} is not one the model was trained on ({trained}), {how}, "
                "and no laser_* parameter is set: stopped. Set laser_yaw (laser_x, laser_y, "
                f"laser_upside_down) to its mounting in {self.base_frame}, or publish TF"
            )
            self.refused.add(frame_id)
            return None
        if frame_id == self.first:
            return params
        self.last_error = (
            f"scan frame_id changed to {frame_id!r} ({how}; the laser_* parameters are "
            f"{self.first!r}'s): stopped"
        )
        return None

    def _compare(self, found: FrameMounting) -> None:
        """Warn when TF and the mounting ``model.json`` recorded for the frame differ."""
        rec = self.recorded.get(found.frame_id.lstrip("/"))
        m = found.mounting
        if rec is None:
            return
        yaw = abs(math.remainder(m.yaw - rec.yaw, 2.0 * math.pi))
        offset = math.hypot(m.x - rec.x, m.y - rec.y)
        if (
            yaw <= YAW_TOLERANCE
            and offset <= OFFSET_TOLERANCE
            and (m.upside_down == rec.upside_down)
        ):
            return
        self.warning = (
            f"TF {self.base_frame} -> {found.frame_id!r} ({m.describe()}) differs from the "
            f"mounting the model was trained on ({rec.describe()}, model.json): check the "
            "robot's TF or retrain"
        )
        self.log("warning", self.warning)

    def _from_tf(self, frame_id: str) -> FrameMounting | None:
        if self.lookup is None:
            return None
        m = self.lookup(self.base_frame, frame_id)
        if m is None:
            return None
        return FrameMounting(frame_id, m, m.has_offset and self.model_reprojected, "tf")


def tf_lookup(node: Any) -> Lookup | None:
    """A TF lookup on ``node`` (a tf2_ros Buffer and TransformListener), or None without
    ``tf2_ros``."""
    try:
        import tf2_ros
        from rclpy.time import Time
    except ImportError:
        return None
    buffer = tf2_ros.Buffer()
    node._aisra_tf_listener = tf2_ros.TransformListener(buffer, node)  # keep it alive
    errors = (
        tf2_ros.LookupException,
        tf2_ros.ConnectivityException,
        tf2_ros.ExtrapolationException,
    )

    def lookup(base_frame: str, frame_id: str) -> Mounting | None:
        try:
            t = buffer.lookup_transform(base_frame, frame_id, Time()).transform
        except errors:
            return None
        return Mounting.from_quaternion(
            (t.translation.x, t.translation.y, t.translation.z),
            (t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w),
        )

    return lookup


def recorded_mountings(training: dict[str, Any]) -> dict[str, Mounting]:
    """``model.json``'s ``training.frame.mountings`` that came from TF or the extractor's
    options (not assumed), per scan ``frame_id``; a frame recorded with two mountings has
    none (ambiguous)."""
    frame = training.get("frame") if isinstance(training, dict) else None
    entries = frame.get("mountings") if isinstance(frame, dict) else None
    out: dict[str, Mounting] = {}
    ambiguous: set[str] = set()
    for e in entries if isinstance(entries, list) else []:
        if not isinstance(e, dict) or e.get("source") in (None, "none"):
            continue
        try:
            fid, m = str(e["frame_id"]).lstrip("/"), Mounting.from_dict(e["mounting"])
        except (KeyError, TypeError, ValueError, MountingError):
            continue
        if fid in out and out[fid] != m:
            ambiguous.add(fid)
        out[fid] = m
    return {k: v for k, v in out.items() if k not in ambiguous}


def model_reprojected(training: dict[str, Any]) -> bool:
    """Whether ``model.json``'s training section says its scans were reprojected."""
    frame = training.get("frame") if isinstance(training, dict) else None
    return bool(isinstance(frame, dict) and frame.get("reprojected"))


__all__ = [
    "TF_GRACE_SECONDS",
    "UNKNOWN_FRAME",
    "FrameMounting",
    "FrameResolver",
    "model_reprojected",
    "recorded_mountings",
    "tf_lookup",
]
