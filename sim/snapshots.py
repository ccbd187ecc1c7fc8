"""``aisra-sim drive --snapshots``: what the safety layer did, drawn into the trajectory PNG.

While the model drives (:class:`sim.drive.PolicyDriver`), a :class:`SnapshotRecorder` keeps the
shapes of :func:`aisra.safety_geometry.safety_shapes` (the very ones the node publishes on
``~/markers`` for RViz) for the scans where a stage of the safety monitor changed the command,
and for every :data:`EVERY`-th scan besides. After the run :meth:`SnapshotRecorder.choose` picks
a few moments, as many of each safety reason as it can in turn (the scans where the monitor
acted first, spread over the run; plain driving fills the rest), and :func:`draw_snapshots`
draws them: numbered on the trajectory panel, and each in a zoomed panel of its own (the map
around the robot, the stop and rear sectors, the swept footprint, the returns the sweep used,
and the label: class, confidence, command, reason).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from aisra.control import SAFETY_STAGES, Controller, Decision
from aisra.safety_geometry import SafetyShapes, safety_shapes
from sim.plot import draw_map

if TYPE_CHECKING:
    from sim.engine import Episode
    from sim.world import World

EVERY = 25  # every this many scans a plain moment is kept too (5 s at 5 Hz)
ZOOM = 0.6  # m: half the side of a zoomed panel
OCCUPIED_COLOR = "#d62728"
FREE_COLOR = "#2ca02c"
SWEEP_COLOR = "#17becf"
RETURNS_COLOR = "#ff7f0e"


@dataclass(frozen=True)
class Snapshot:
    """One moment: the scan's index in the episode, where the robot was, and the shapes."""

    scan: int
    t: float
    x: float
    y: float
    yaw: float
    shapes: SafetyShapes  # base frame

    def summary(self) -> dict[str, Any]:
        """For drive.json."""
        return {
            "t": round(self.t, 2),
            "x": round(self.x, 3),
            "y": round(self.y, 3),
            "yaw": round(self.yaw, 3),
            "reason": self.shapes.reason,
            "label": self.shapes.label,
            "blocked": self.shapes.blocked,
            "stop_occupied": self.shapes.stop_occupied,
        }


class SnapshotRecorder:
    """Keeps candidate moments of one model's drive (see the module doc)."""

    def __init__(self, every: int = EVERY) -> None:
        self.every = every
        self.scans = 0  # decisions seen: the index of the scan in the episode's trajectory
        self.kept: list[tuple[int, SafetyShapes]] = []

    def on_decision(self, controller: Controller, decision: Decision) -> None:
        """After each step of the model's controller."""
        i = self.scans
        self.scans += 1
        if decision.reason in SAFETY_STAGES or i % self.every == 0:
            self.kept.append((i, safety_shapes(controller, decision)))

    def choose(self, episode: Episode, count: int) -> list[Snapshot]:
        """``count`` moments of ``episode`` (the drive this recorder saw), in time order."""
        by_reason: dict[str, list[tuple[int, SafetyShapes]]] = {}
        plain: list[tuple[int, SafetyShapes]] = []
        for item in self.kept:
            if item[1].reason in SAFETY_STAGES:
                by_reason.setdefault(item[1].reason, []).append(item)
            else:
                plain.append(item)
        # as many of each reason in turn (the commonest first), then plain driving
        reasons = sorted(by_reason, key=lambda r: (-len(by_reason[r]), r))
        quota = dict.fromkeys(reasons, 0)
        left = count
        while left and any(quota[r] < len(by_reason[r]) for r in reasons):
            for r in reasons:
                if left and quota[r] < len(by_reason[r]):
                    quota[r] += 1
                    left -= 1
        picked = [it for r in reasons for it in _spread(by_reason[r], quota[r])]
        picked += _spread(plain, left)
        out = []
        for i, shapes in sorted(picked, key=lambda it: it[0]):
            if i < len(episode.trajectory):
                t, x, y, yaw = (float(v) for v in episode.trajectory[i])
                out.append(Snapshot(i, t, x, y, yaw, shapes))
        return out


def _spread(items: Sequence[Any], n: int) -> list[Any]:
    """``n`` of ``items`` evenly spaced (all of them when there are no more)."""
    if n <= 0 or not items:
        return []
    if n >= len(items):
        return list(items)
    if n == 1:
        return [items[len(items) // 2]]
    return [items[round(k * (len(items) - 1) / (n - 1))] for k in range(n)]


def draw_shapes(ax: Any, snap: Snapshot) -> None:
    """The snapshot's shapes, in the world frame, on a matplotlib axes."""
    s = snap.shapes.moved(snap.x, snap.y, snap.yaw)
    stop = OCCUPIED_COLOR if s.stop_occupied else FREE_COLOR
    ax.fill(*s.stop_sector.T, color=stop, alpha=0.25, lw=0)
    ax.fill(*s.stop_sector.T, fill=False, color=stop, lw=0.8)
    if s.rear_sector.size:
        rear = OCCUPIED_COLOR if s.rear_occupied else FREE_COLOR
        ax.fill(*s.rear_sector.T, fill=False, color=rear, lw=0.6, ls="--")
    sweep = OCCUPIED_COLOR if s.blocked else SWEEP_COLOR
    ax.fill(*s.footprint.T, fill=False, color=sweep, lw=1.0)
    if s.sweep.size:
        ax.plot(*s.sweep.T, ".", color=sweep, ms=2)
    if s.returns.size:
        ax.plot(*s.returns.T, "o", color=RETURNS_COLOR, ms=2.5, mec="none")
    heading = (snap.x + 0.08 * math.cos(snap.yaw), snap.y + 0.08 * math.sin(snap.yaw))
    ax.plot([snap.x, heading[0]], [snap.y, heading[1]], color="black", lw=1.2)


def draw_snapshots(
    world: World, main_ax: Any, axes: Sequence[Any], snapshots: Sequence[Snapshot]
) -> None:
    """Number the snapshots on the trajectory panel ``main_ax`` and zoom into each on ``axes``."""
    for k, snap in enumerate(snapshots, start=1):
        draw_shapes(main_ax, snap)
        main_ax.annotate(
            str(k),
            (snap.x, snap.y),
            xytext=(4, 4),
            textcoords="offset points",
            fontsize=7,
            weight="bold",
        )
    for k, (ax, snap) in enumerate(zip(axes, snapshots, strict=False), start=1):
        draw_map(ax, world)
        draw_shapes(ax, snap)
        ax.set_xlim(snap.x - ZOOM, snap.x + ZOOM)
        ax.set_ylim(snap.y - ZOOM, snap.y + ZOOM)
        ax.set_aspect("equal")
        ax.set_title(f"{k}: t {snap.t:.1f} s", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlabel(snap.shapes.label, fontsize=6.5, family="monospace")  # class, command
    for ax in axes[len(snapshots) :]:
        ax.set_visible(False)


__all__ = [
    "EVERY",
    "Snapshot",
    "SnapshotRecorder",
    "draw_shapes",
    "draw_snapshots",
]
