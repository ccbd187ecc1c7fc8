"""Closed-loop scoring: a model (through the node's own decision path), the scripted driver and
the trivial baseline drive the same world from the same start, and their scores sit side by side.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from aisra.scan import ScanGeometry
from sim.driver import BaselineDriver, Command, ScriptedDriver
from sim.engine import Driver, Episode, Progress, SimConfig, Simulator
from sim.world import World

if TYPE_CHECKING:
    from aisra.settings import Settings
    from sim.snapshots import SnapshotRecorder


class PolicyDriver:
    """A model driving through :class:`aisra.control.Controller`, exactly as the node does."""

    name = "model"

    def __init__(
        self,
        model_dir: Path | str,
        settings: Settings | None = None,
        recorder: SnapshotRecorder | None = None,
    ) -> None:
        from aisra.control import Controller
        from aisra.policy import OnnxPolicy

        self.controller = Controller(OnnxPolicy(model_dir, intra_op_threads=1), settings)
        self.recorder = recorder  # keeps the safety layer's shapes for --snapshots

    def reset(self) -> None:
        self.controller.reset()

    def decide(self, ranges: npt.NDArray[np.float32], geometry: ScanGeometry) -> Command:
        d = self.controller.step(ranges, geometry)
        if self.recorder is not None:
            self.recorder.on_decision(self.controller, d)
        name = d.class_name or d.reason
        if d.class_name and d.reason:
            name = f"{d.class_name}/{d.reason}"
        return Command(name, d.linear, d.angular)


def run_drivers(
    world: World,
    drivers: Sequence[Driver],
    *,
    minutes: float,
    seed: int,
    config: SimConfig | None = None,
    progress: Progress | None = None,
) -> list[Episode]:
    """Each driver in its own simulator with the same seed: same start, same sensor noise."""
    return [
        Simulator(world, config, seed=seed).run(d, minutes * 60.0, progress=progress)
        for d in drivers
    ]


def reference_drivers(seed: int) -> list[Driver]:
    return [ScriptedDriver(seed=seed), BaselineDriver()]


TABLE_ROWS: tuple[tuple[str, str, str], ...] = (
    ("autonomy_pct", "autonomy (%)", "{:.1f}"),
    ("interventions", "interventions", "{:d}"),
    ("collisions", "collisions", "{:d}"),
    ("stuck", "stuck (no progress)", "{:d}"),
    ("distance_m", "distance (m)", "{:.1f}"),
    ("collisions_per_km", "collisions per km", "{:.2f}"),
    ("mean_speed_mps", "mean speed (m/s)", "{:.3f}"),
    ("time_stopped_s", "time stopped (s)", "{:.1f}"),
    ("time_turning_in_place_s", "turning in place (s)", "{:.1f}"),
    ("elapsed_s", "simulated time (s)", "{:.0f}"),
    ("sim_speed_x", "sim speed (× real time)", "{:.0f}"),
)


def score_table(scores: Sequence[dict[str, Any]]) -> str:
    """The scores as a plain-text table, one column per driver."""
    header = ["metric", *(s["driver"] for s in scores)]
    rows = [header]
    for key, label, fmt in TABLE_ROWS:
        cells = [label]
        for s in scores:
            v = s.get(key)
            cells.append("—" if v is None else fmt.format(v))
        rows.append(cells)
    lines = text_table(rows)
    world = scores[0]["world"] if scores else ""
    return f"closed-loop score in world {world!r}\n" + "\n".join(lines)


def drive_report(
    episodes: Sequence[Episode],
    *,
    world: World,
    minutes: float,
    seed: int,
    model: str | None,
    config: SimConfig,
) -> dict[str, Any]:
    """The contents of ``drive.json``."""
    from dataclasses import asdict

    return {
        "world": world.name,
        "world_size_m": list(world.size),
        "minutes": minutes,
        "seed": seed,
        "model": model,
        "autonomy_formula": "(1 - interventions * 6 s / elapsed s) * 100, floored at 0",
        "sim": {
            "robot": asdict(config.robot),
            "laser": asdict(config.laser),
            "reset_clearance_m": config.reset_clearance,
            "stuck_seconds": config.stuck_seconds,
            "stuck_distance_m": config.stuck_distance,
        },
        "results": {ep.driver: ep.score() for ep in episodes},
        "events": {
            ep.driver: [
                {"t": round(e.t, 2), "x": round(e.x, 3), "y": round(e.y, 3), "kind": e.kind}
                for e in ep.events
            ]
            for ep in episodes
        },
    }


def text_table(rows: list[list[str]]) -> list[str]:
    """``rows`` (the first is the header) as aligned text lines: the first column left-aligned,
    the others right-aligned, a rule under the header."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [
        "  ".join(
            c.ljust(w) if i == 0 else c.rjust(w)
            for i, (c, w) in enumerate(zip(r, widths, strict=True))
        )
        for r in rows
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return lines
